"""The headless `handcal` command (`docs/cli.md`).

Exit codes: 0 success; 2 bad input or usage (one line on stderr, no traceback); 1 internal error.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from handcal.calibration.angles.methods import (ANGLE_METHODS, BEST, CALIBRATION_TARGETS, GLOVE_COUPLING_SOURCES,
                                               GLOVE_ZERO_SOURCES, LIVE, REFERENCE, VALIDATION_METHODS)
from handcal.core.units import UNITS

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line and exit code 2."""

    def error(self, message):  # noqa: D401 - argparse API
        raise _UsageError(f"{self.prog}: {message}")


class _UsageError(Exception):
    pass


def _progress_printer(enabled: bool):
    """A `progress(fraction, message)` callable drawing one line on a terminal; silent otherwise."""
    if not enabled:
        return None

    def progress(fraction: float, message: str = "") -> None:
        width = 24
        done = int(round(max(0.0, min(1.0, fraction)) * width))
        sys.stderr.write(f"\r[{'#' * done}{'.' * (width - done)}] {fraction * 100:5.1f}% {message[:50]:<50}")
        if fraction >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return progress


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="handcal", description="Data-glove calibration against optical motion capture.")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)

    w = sub.add_parser("wizard", help="open the calibration wizard")
    w.add_argument("--simulate", action="store_true", help="use the simulated subject, glove and tracker")
    w.add_argument("--data", type=Path, default=None, help="data folder (default: platform data folder)")
    w.add_argument("--held-poses", action="store_true",
                   help="the protocol offers the two held poses (fist, bottle grasp; optional steps), recommended "
                        "when the subject will be re-donned later without markers (docs/redon.md)")

    a = sub.add_parser("angles", help="joint angles of every trial (or the named ones)")
    a.add_argument("session", type=Path)
    a.add_argument("--method", choices=ANGLE_METHODS, required=True,
                   help="live: what the wizard's live plot showed for each take (the takes before it as geometry)")
    _output_option(a, "output folder (default: SESSION.angles-METHOD)")
    a.add_argument("--trial", action="append", default=None, metavar="NAME", help="a trial name (repeatable)")
    _session_options(a)

    pr = sub.add_parser("process", help="the whole pipeline: calibration.json and report.html")
    pr.add_argument("session", type=Path)
    _output_option(pr, "output folder (default: SESSION.calibration)")
    pr.add_argument("--fingers", choices=CALIBRATION_TARGETS, default=BEST,
                    help="angles the finger sensors are calibrated against (default: best, the reference angles "
                         "refitted over each take; reference: the paper's; reference+best: the mean of the two)")
    pr.add_argument("--thumb", choices=CALIBRATION_TARGETS, default=REFERENCE,
                    help="angles the thumb sensors are calibrated against (default: reference)")
    pr.add_argument("--lag", default="auto", help="glove-to-tracker lag in ms, or 'auto' (default)")
    pr.add_argument("--compare", action="store_true",
                    help="also calibrate the finger sensors against the other method and report both (Table 4)")
    pr.add_argument("--validate-against", choices=VALIDATION_METHODS, default=BEST,
                    help="angles the verdict judges the glove by on the validation takes: best (default; the "
                         "reference's figures beside them) or reference (the paper's only; no best angles computed)")
    pr.add_argument("--glove-coupling", choices=GLOVE_COUPLING_SOURCES, default=GLOVE_COUPLING_SOURCES[0],
                    help="angles the glove's DIP-PIP coupling (its DIP from its PIP) is fitted on: reference+best "
                         "(default; the mean of the reference and best angles of the coupling's takes) or reference "
                         "(the session's coupling as the centres' fit measured it)")
    pr.add_argument("--glove-zero", choices=GLOVE_ZERO_SOURCES, default=GLOVE_ZERO_SOURCES[0],
                    help="where each sensor's curve takes its zero from: weighted (default; a share of the static "
                         "pin, weighed by how much the static takes disagree against the reference zero's error), "
                         "static (it reads 0 at the glove's counts in the static takes, the finger spread sensors "
                         "excepted) or target (the level the target angles give it, carrying their zero error)")
    _session_options(pr)

    lb = sub.add_parser("labels", help="a marker file's labels, rate, frames and gaps, and a suggested label map")
    lb.add_argument("marker_file", type=Path)
    _output_option(lb, "write the suggested map as MAP.json")
    lb.add_argument("--labels", default=None, metavar="MAP.json|PRESET", help="a map or preset to start from")
    lb.add_argument("--rate", type=float, default=None, help="the tracker's rate in Hz (a CSV without times)")
    lb.add_argument("--units", choices=UNITS, default=None, help="units of a file that does not state them")
    lb.add_argument("--window", default=None, metavar="START:END", help="only this part of the file (seconds)")

    ap = sub.add_parser("apply", help="raw glove samples to angles with a calibration file")
    ap.add_argument("calibration", type=Path)
    ap.add_argument("glove_csv", type=Path)
    _output_option(ap, "output CSV (default: GLOVE.angles.csv)")

    s = sub.add_parser("simulate", help="write a complete simulated session (truth beside it)")
    s.add_argument("folder", type=Path)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--occlusion", type=float, default=0.02, help="fraction of marker samples occluded")
    s.add_argument("--duration-scale", type=float, default=1.0, help="scale every trial's duration")
    s.add_argument("--side", choices=("right", "left"), default="right")
    s.add_argument("--nominal", action="store_true",
                   help="the nominal subject (moderate deviations from anthropometry), as in the benchmarks")
    s.add_argument("--joint-centres", action="store_true",
                   help="marker files hold the exact joint centres (a tracker's hand-model export), not skin markers")
    s.add_argument("--held-poses", action="store_true",
                   help="the session ends with the two held poses (fist, 50-mm cylinder grasp), for later re-donnings")
    s.add_argument("--donning", type=int, default=1, metavar="N",
                   help="the subject's N-th donning of the glove (2 or more: the glove put on again; default 1)")
    s.add_argument("--glove-only", action="store_true",
                   help="with --donning N: a glove-only re-donning session (static, open/close, spread, thumb "
                        "circles, held poses, plus two validation takes), not a full session")
    s.add_argument("--beyond", action="store_true",
                   help="with --donning N: the glove sits beyond what a re-donning can fix (a sensor slid off its joint)")
    s.add_argument("--coupling", default="wide", metavar="C",
                   help="the subject's free-flexion DIP/PIP coupling: 'wide' (drawn over 0.3-1.0, default), "
                        "'paper' (the paper's +/-15 %%), a ratio, or four ratios index,middle,ring,little")
    s.add_argument("--skin", choices=("nominal", "noisy"), default="nominal",
                   help="skin and tracker: nominal (0.1 mm noise, small skin motion; default) or noisy (0.1-0.3 mm "
                        "noise, markers sliding across their joints and drifting 0.5-1.5 mm)")
    s.add_argument("--hand-length", type=float, default=190.0, metavar="MM",
                   help="the subject's hand length, mm (default 190; labs calibrate 140-230)")
    s.add_argument("--palm-width", type=float, default=None, metavar="MM",
                   help="palm width, mm (default: in proportion, 85 mm for a 190 mm hand)")
    s.add_argument("--label-swaps", type=float, default=0.0, metavar="N",
                   help="about N labelling errors per take (neighbouring finger markers trading labels "
                        "for 0.2-0.7 s, as real trackers do; default 0)")
    s.add_argument("--drift", default="drawn", metavar="drawn|COUNTS",
                   help="the glove's warm-up drift over the session: 'drawn' (default: none to 60 counts, as gloves "
                        "span) or the largest sensor's move in counts (0: a glove that does not move)")
    s.add_argument("--drift-tau", type=float, default=None, metavar="S",
                   help="its settling time constant in seconds (default: drawn, 120-600)")

    rd = sub.add_parser("redon", help="re-donning: a calibration made valid for a new donning from a glove-only session")
    rd.add_argument("calibration", type=Path)
    rd.add_argument("session", type=Path)
    _output_option(rd, "output folder (default: SESSION.redon)")

    st = sub.add_parser("stream", help="calibrated joint angles, live, as a Lab Streaming Layer stream (JointAngles)")
    st.add_argument("calibration", type=Path)
    st.add_argument("--glove", default="5dt", metavar="simulated|5dt|FILE.glove.csv",
                    help="the glove: the 5DT over USB (default), the simulated glove, or a glove CSV replayed at its rate")
    st.add_argument("--name", default=None, help="LSL stream name (default: 'handcal <subject id>')")
    st.add_argument("--anonymous", action="store_true",
                    help="leave the subject's id and the calibration file's path out of the stream's name, "
                         "source id and description (every machine on the network can read them)")

    ss = sub.add_parser("streams", help="the LSL streams on the network and whether each can be a marker stream")
    ss.add_argument("--timeout", type=float, default=1.0, help="seconds to wait for streams to answer (default 1)")
    ss.add_argument("--json", action="store_true", help="one JSON list of the streams")

    rc = sub.add_parser("record", help="record one take headless with the wizard's recorder into a session folder")
    rc.add_argument("session", type=Path)
    rc.add_argument("--trial", required=True, help="the take's name")
    rc.add_argument("--kind", required=True, help="the trial kind (static, flexion, ...)")
    rc.add_argument("--seconds", type=float, required=True, help="how long to record (source clock)")
    rc.add_argument("--tracker", default="simulated", metavar="lsl:NAME|simulated|none",
                    help="the tracker: an LSL marker stream by name (or source id), simulated (default) or none")
    rc.add_argument("--glove", default="simulated", metavar="5dt|simulated|none",
                    help="the glove: the 5DT over USB, simulated (default) or none")
    rc.add_argument("--labels", default=None, metavar="MAP.json|PRESET",
                    help="label map for the stream's markers (default: session.json's labels)")
    rc.add_argument("--validation", action="store_true", help="the take is for validation, not calibration")
    rc.add_argument("--subject", default=None, help="a new session: the subject's id")
    rc.add_argument("--side", choices=("right", "left"), default=None, help="a new session: the hand")
    rc.add_argument("--hand-length", type=float, default=None, metavar="MM", help="a new session: hand length, mm")
    rc.add_argument("--palm-width", type=float, default=None, metavar="MM", help="a new session: palm width, mm")
    _study_parsers(sub)
    return p


def _study_parsers(sub) -> None:
    """`batch` and `export` (app/cli/batch.py, app/cli/export.py)."""
    b = sub.add_parser("batch", help="process every session folder under a study folder, and summarise them")
    b.add_argument("study", type=Path)
    _output_option(b, "output folder (default: STUDY.batch)")
    b.add_argument("--jobs", type=int, default=None, metavar="N", help="processes (default: the cores available)")
    e = sub.add_parser("export", help="the subject's personalised hand model (and trials, angles) for OpenSim")
    e.add_argument("calibration", type=Path)
    e.add_argument("--opensim", type=Path, required=True, metavar="DIR", help="output folder")
    e.add_argument("--session", type=Path, default=None, help="a session: each trial's markers as DIR/<trial>.trc")
    e.add_argument("--angles", type=Path, nargs="+", default=(), metavar="ANGLES.csv",
                   help="angle CSVs (handcal angles/apply) as OpenSim motion files DIR/<name>.mot")


def _cmd_batch(args, progress) -> int:
    from handcal.app.cli.batch import batch_command

    return batch_command(args.study, args.output, args.jobs)


def _cmd_export(args, progress) -> int:
    from handcal.app.cli.export import export_command

    return export_command(args.calibration, args.opensim, args.session, list(args.angles))


def _output_option(p, what: str) -> None:
    """-o/--output PATH (default None: the command's own, which `what`, the help's words, says)."""
    p.add_argument("-o", "--output", type=Path, default=None, help=what)


def _session_options(p) -> None:
    p.add_argument("--labels", default=None, metavar="MAP.json|PRESET",
                   help="label map (a JSON file) or preset name, in place of session.json's labels")
    p.add_argument("--window", action="append", default=None, metavar="TRIAL=START:END",
                   help="only this part (seconds) of a trial's files, in place of its window_s (repeatable)")


def _window(text: str, where: str) -> tuple[float, float]:
    from handcal.core.errors import InputError

    try:
        a, b = text.split(":")
        return float(a), float(b)
    except ValueError:
        raise InputError(where, f"{text!r} (expected START:END in seconds, e.g. 2.5:7)") from None


def _windows(items) -> dict | None:
    from handcal.core.errors import InputError

    if not items:
        return None
    out = {}
    for item in items:
        if "=" not in item:
            raise InputError("--window", f"{item!r} (expected TRIAL=START:END, e.g. static=2.5:7)")
        name, span = item.split("=", 1)
        out[name.strip()] = _window(span, f"--window {name.strip()}")
    return out


def _print_warnings(warnings) -> None:
    for line in warnings.lines():
        print(line, file=sys.stderr)


def _default_output(path: Path, suffix: str) -> Path:
    path = Path(path)
    name = path.name[:-len(".glove.csv")] if path.name.endswith(".glove.csv") else path.stem if path.is_file() else path.name
    return path.with_name(name + suffix)


def _cmd_wizard(args) -> int:
    from handcal.app.main import run_wizard  # Qt only here, lazily

    return run_wizard(simulate=True if args.simulate else None, data_root=args.data, held_poses=args.held_poses)


def _cmd_angles(args, progress) -> int:
    from handcal.calibration.pipeline import write_angle_tables
    from handcal.core.notices import Warnings

    out = args.output or _default_output(args.session, f".angles-{args.method}")
    warnings = Warnings()
    if args.method == LIVE:
        from handcal.calibration.live.live_angles import write_live_angle_tables

        written, found = write_live_angle_tables(args.session, out, trials=args.trial, progress=progress,
                                                 labels=args.labels, windows=_windows(args.window))
        for w in found:
            warnings.warn(w, topic="angle")
    else:
        written = write_angle_tables(args.session, args.method, out, trials=args.trial, progress=progress,
                                     warnings=warnings, labels=args.labels, windows=_windows(args.window))
    _print_warnings(warnings)
    print(f"{len(written)} angle file(s) in {out}")
    return EXIT_OK


def _cmd_process(args, progress) -> int:
    from handcal.calibration.pipeline import ProcessOptions, process_session, write_outputs
    from handcal.core.errors import InputError

    if args.lag == "auto":
        lag = "auto"
    else:
        try:
            lag = float(args.lag) / 1000.0
        except ValueError:
            raise InputError("--lag", f"{args.lag!r} (expected milliseconds or 'auto')") from None
    options = ProcessOptions(calibrate_against={"fingers": args.fingers, "thumb": args.thumb}, lag=lag,
                             compare_methods=args.compare, labels=args.labels, windows=_windows(args.window),
                             validate_against=args.validate_against, glove_coupling=args.glove_coupling,
                             glove_zero=args.glove_zero)
    result = process_session(args.session, options, progress=progress)
    out = args.output or _default_output(args.session, ".calibration")
    cal_path, report_path = write_outputs(result, out)
    if result.warnings is not None:
        _print_warnings(result.warnings)
    print(result.summary_text)
    print(f"wrote {cal_path} and {report_path}")
    return EXIT_OK


def _cmd_apply(args, progress) -> int:
    from handcal.calibration.glove.apply import apply_calibration
    from handcal.calibration.output.calibration_file import load_calibration
    from handcal.devices.files.glove_csv import read_glove_csv

    calibration = load_calibration(args.calibration)
    glove = read_glove_csv(args.glove_csv)
    table, out_of_range = apply_calibration(calibration, glove, source=str(args.glove_csv))
    from handcal.calibration.glove.apply import left_out_columns

    for why, cols in left_out_columns(calibration).items():
        print(f"handcal: warning: {', '.join(cols)}: NaN in every sample: {why}", file=sys.stderr)
    out = args.output or _default_output(args.glove_csv, ".angles.csv")
    table.to_csv(out)
    n_flag = int(out_of_range.any(axis=1).sum())
    print(f"wrote {out}: {table.values.shape[0]} samples, {n_flag} outside the calibrated raw range")
    return EXIT_OK


def _coupling_arg(text: str):
    from handcal.core.errors import InputError

    if text in ("wide", "paper"):
        return text
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) not in (1, 4) or not all(0.0 < v <= 1.5 for v in vals):
        raise InputError("--coupling", f"{text!r} (expected 'wide', 'paper', a ratio in (0, 1.5] or four "
                                       "comma-separated ratios index,middle,ring,little)")
    return vals[0] if len(vals) == 1 else vals


def _float_arg(flag, text, lo, hi) -> float:
    from handcal.core.errors import InputError

    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (lo <= v <= hi):
        raise InputError(flag, f"{text!r} (expected 'drawn' or a number {lo:g}-{hi:g})")
    return v


def _cmd_simulate(args, progress) -> int:
    from handcal.core.errors import InputError
    from handcal.devices.simulator import VirtualSubject, simulate_session

    if args.folder.exists() and any(args.folder.iterdir()):
        raise InputError(args.folder, "folder exists and is not empty (expected a new or empty folder)")
    if not (0.0 <= args.occlusion < 0.5):
        raise InputError("--occlusion", f"{args.occlusion} (expected a fraction in [0, 0.5))")
    if not (0.05 <= args.duration_scale <= 20):
        raise InputError("--duration-scale", f"{args.duration_scale} (expected 0.05-20)")
    if not (0.0 <= args.label_swaps <= 10.0):
        raise InputError("--label-swaps", f"{args.label_swaps} (expected 0-10 swaps per take)")
    if not (100.0 <= args.hand_length <= 300.0):
        raise InputError("--hand-length", f"{args.hand_length} (expected 100-300 mm)")
    palm = args.palm_width if args.palm_width is not None else 85.0 * args.hand_length / 190.0
    if not (0.3 * args.hand_length <= palm <= 0.65 * args.hand_length):
        raise InputError("--palm-width", f"{palm} (expected 0.3-0.65 x the hand length)")
    subject = VirtualSubject(args.seed, args.hand_length, palm, side=args.side, nominal=args.nominal,
                             coupling=_coupling_arg(args.coupling))
    drift = None if args.drift == "drawn" else _float_arg("--drift", args.drift, 0.0, 500.0)
    if args.drift_tau is not None and not (1.0 <= args.drift_tau <= 7200.0):
        raise InputError("--drift-tau", f"{args.drift_tau} (expected seconds, 1-7200)")
    if args.donning < 1:
        raise InputError("--donning", f"{args.donning} (expected 1 or more)")
    if args.donning == 1 and (args.glove_only or args.beyond):
        raise InputError("--glove-only/--beyond", "only with --donning 2 or more (a later donning of the glove)")
    if args.donning > 1:
        from handcal.devices.simulator.donning import simulate_donning

        simulate_donning(args.folder, args.seed, args.donning, glove_only=args.glove_only,
                         beyond=True if args.beyond else False, subject=subject, occlusion=args.occlusion,
                         duration_scale=args.duration_scale, held_poses=args.held_poses or args.glove_only)
    else:
        simulate_session(args.folder, seed=args.seed, subject=subject, occlusion=args.occlusion,
                         duration_scale=args.duration_scale, joint_centres=args.joint_centres,
                         label_swaps=args.label_swaps, skin=args.skin, drift=drift, drift_tau_s=args.drift_tau,
                         held_poses=args.held_poses)
    print(f"wrote simulated session {args.folder} (ground truth in {args.folder}.truth)")
    return EXIT_OK


def _cmd_redon(args, progress) -> int:
    from handcal.app.cli.redon import run_redon_command

    return run_redon_command(args.calibration, args.session, args.output)


def _cmd_stream(args, progress) -> int:
    from handcal.app.cli.stream import stream_command

    return stream_command(args.calibration, args.glove, args.name, anonymous=args.anonymous)


def _cmd_streams(args, progress) -> int:
    from handcal.app.cli.streams import streams_command

    return streams_command(args.timeout, args.json)


def _cmd_record(args, progress) -> int:
    from handcal.app.cli.record import RecordOptions, record_command

    opts = RecordOptions(session=args.session, trial=args.trial, kind=args.kind, seconds=args.seconds,
                         tracker=args.tracker, glove=args.glove, labels=args.labels, validation=args.validation,
                         subject=args.subject, side=args.side, hand_length_mm=args.hand_length,
                         palm_width_mm=args.palm_width)
    return record_command(opts, progress)


def _cmd_labels(args, progress) -> int:
    import json

    from handcal.calibration.angles.determinacy import coverage
    from handcal.calibration.checks.marker_support import marker_support
    from handcal.core.atomic import atomic_write_text
    from handcal.devices.labels import PRESETS
    from handcal.devices.files.marker_survey import survey_marker_file
    from handcal.core.input_ranges import RATE_HZ
    from handcal.core.units import unit_scale

    given = args.labels
    if given is not None and (given.lower().endswith(".json") or Path(given).is_file()):
        from handcal.core.errors import InputError
        from handcal.core.reading import parse_json
        try:
            text = Path(given).read_text(encoding="utf-8-sig")
        except FileNotFoundError:
            raise InputError(args.labels, f"not found (expected a MAP.json or a preset: {', '.join(PRESETS)})") from None
        given = parse_json(text, args.labels)
    if args.rate is not None and RATE_HZ.problem(args.rate):
        from handcal.core.errors import InputError
        raise InputError("--rate", RATE_HZ.problem(args.rate))
    window = _window(args.window, "--window") if args.window else None
    sv = survey_marker_file(args.marker_file, given, unit_scale(args.units), args.rate, window)
    sug = sv.suggestion
    units = sv.units + ("" if sv.units_stated else " (the file does not say; --units to change)")
    print(f"{sv.path}: {sv.format}, {sv.rate_hz:g} Hz, {sv.n_frames} frames ({sv.duration_s:.2f} s), "
          f"{len(sv.labels)} labels, units {units}")
    width = max([len(s.label) for s in sv.labels] + [5])
    print(f"  {'label':<{width}}  {'spec':<6} {'seen':>6} {'gaps':>5} {'longest gap':>12}")
    for st in sv.labels:
        spec = sv.spec_of(st.label) or ""
        gap = f"{st.longest_gap_s:.2f} s" if st.n_gaps else "-"
        print(f"  {st.label:<{width}}  {spec:<6} {100 * st.seen_fraction:5.1f}% {st.n_gaps:5d} {gap:>12}")
    src = f" (from preset {sug.preset})" if sug.preset else ""
    print(f"suggested map{src}: {len(sug.mapping)} of 21 spec labels"
          + (f", dorsum cluster {', '.join(sug.dorsum)}" if sug.dorsum else ""))
    for spec, f in sug.mapping.items():
        print(f"  {spec:<5} <- {f}  ({sug.how[spec]})")
    print("missing: " + (", ".join(sug.missing) if sug.missing else "nothing"))
    if sv.hand_frame:
        print(f"hand frame: {', '.join(sv.hand_frame)} ({len(sv.hand_frame)} markers rigid with the dorsum)")
    else:
        print("hand frame: fewer than three markers rigid with the dorsum (CAP, MCP2-MCP5 or a dorsum cluster "
              "in the map): no angles can be computed")
    present = set(sug.mapping)
    for method, cols in coverage(present).items():
        ok = [c for c, miss in cols.items() if not miss]
        lacking: dict[tuple, list] = {}
        for c, miss in cols.items():
            if miss:
                lacking.setdefault(miss, []).append(c)
        name = "reference method" if method == "reference" else "inverse kinematics"
        print(f"{name}: {len(ok) if sv.hand_frame else 0} of {len(cols)} angles"
              + (f": {', '.join(ok)}" if ok and sv.hand_frame and len(ok) < len(cols) else ""))
        for miss, cs in lacking.items():
            print(f"  without {', '.join(miss)}: no {', '.join(cs)}")
        print(f"  {marker_support(present, method, sug.dorsum).headline()}")    # the wizard's words
    if args.output is not None:
        atomic_write_text(args.output, json.dumps(sug.to_map(), indent=2) + "\n")
        print(f"wrote {args.output} (use it as session.json \"labels\" or with --labels)")
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    from handcal.core.errors import InputError

    try:
        args = build_parser().parse_args(argv)
        if args.command in (None, "wizard"):
            if args.command is None:
                args = build_parser().parse_args(["wizard"])
            return _cmd_wizard(args)
        progress = _progress_printer(sys.stderr.isatty() and not os.environ.get("CI"))
        handler = {"angles": _cmd_angles, "process": _cmd_process, "apply": _cmd_apply,
                   "simulate": _cmd_simulate, "stream": _cmd_stream, "streams": _cmd_streams,
                   "record": _cmd_record, "labels": _cmd_labels, "batch": _cmd_batch,
                   "export": _cmd_export, "redon": _cmd_redon}[args.command]
        return handler(args, progress)
    except _UsageError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_INPUT
    except InputError as exc:
        print(f"handcal: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except FileNotFoundError as exc:
        print(f"handcal: {exc.filename or exc}: no such file or folder", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("handcal: interrupted", file=sys.stderr)
        return 130
    except SystemExit as exc:  # argparse --help
        return int(exc.code or 0)
    except Exception as exc:  # noqa: BLE001 - the one place that reports internal errors
        if os.environ.get("HANDCAL_DEBUG"):
            raise
        print(f"handcal: internal error: {type(exc).__name__}: {exc} (set HANDCAL_DEBUG=1 for a traceback)",
              file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
