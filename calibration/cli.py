"""The headless `handcal` command (`shared/spec/cli.md`).

Exit codes: 0 success; 2 bad input or usage (one line on stderr, no traceback); 1 internal error.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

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

    a = sub.add_parser("angles", help="joint angles of every trial (or the named ones)")
    a.add_argument("session", type=Path)
    a.add_argument("--method", choices=("reference", "ik"), required=True)
    a.add_argument("-o", "--output", type=Path, default=None, help="output folder (default: SESSION.angles-METHOD)")
    a.add_argument("--trial", action="append", default=None, metavar="NAME", help="a trial name (repeatable)")

    pr = sub.add_parser("process", help="the whole pipeline: calibration.json and report.html")
    pr.add_argument("session", type=Path)
    pr.add_argument("-o", "--output", type=Path, default=None, help="output folder (default: SESSION.calibration)")
    pr.add_argument("--fingers", choices=("reference", "ik"), default="reference",
                    help="angles the finger sensors are calibrated against (default: reference)")
    pr.add_argument("--thumb", choices=("reference", "ik"), default="reference",
                    help="angles the thumb sensors are calibrated against (default: reference)")
    pr.add_argument("--lag", default="auto", help="glove-to-tracker lag in ms, or 'auto' (default)")
    pr.add_argument("--compare", action="store_true",
                    help="also calibrate the finger sensors against the other method and report both (Table 4)")

    ap = sub.add_parser("apply", help="raw glove samples to angles with a calibration file")
    ap.add_argument("calibration", type=Path)
    ap.add_argument("glove_csv", type=Path)
    ap.add_argument("-o", "--output", type=Path, default=None, help="output CSV (default: GLOVE.angles.csv)")

    s = sub.add_parser("simulate", help="write a complete simulated session (truth beside it)")
    s.add_argument("folder", type=Path)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--occlusion", type=float, default=0.02, help="fraction of marker samples occluded")
    s.add_argument("--duration-scale", type=float, default=1.0, help="scale every trial's duration")
    s.add_argument("--side", choices=("right", "left"), default="right")
    s.add_argument("--nominal", action="store_true",
                   help="the nominal subject (moderate deviations from anthropometry), as in the benchmarks")
    s.add_argument("--coupling", default="wide", metavar="C",
                   help="the subject's free-flexion DIP/PIP coupling: 'wide' (drawn over 0.3-1.0, default), "
                        "'paper' (the paper's +/-15 %%), a ratio, or four ratios index,middle,ring,little")
    return p


def _default_output(path: Path, suffix: str) -> Path:
    path = Path(path)
    name = path.name[:-len(".glove.csv")] if path.name.endswith(".glove.csv") else path.stem if path.is_file() else path.name
    return path.with_name(name + suffix)


def _cmd_wizard(args) -> int:
    from app.main import run_wizard  # Qt only here, lazily

    return run_wizard(simulate=True if args.simulate else None, data_root=args.data)


def _cmd_angles(args, progress) -> int:
    from calibration.pipeline import write_angle_tables

    out = args.output or _default_output(args.session, f".angles-{args.method}")
    written = write_angle_tables(args.session, args.method, out, trials=args.trial, progress=progress)
    print(f"{len(written)} angle file(s) in {out}")
    return EXIT_OK


def _cmd_process(args, progress) -> int:
    from calibration.pipeline import ProcessOptions, process_session, write_outputs
    from devices.errors import InputError

    if args.lag == "auto":
        lag = "auto"
    else:
        try:
            lag = float(args.lag) / 1000.0
        except ValueError:
            raise InputError("--lag", f"{args.lag!r} (expected milliseconds or 'auto')") from None
    options = ProcessOptions(calibrate_against={"fingers": args.fingers, "thumb": args.thumb}, lag=lag,
                             compare_methods=args.compare)
    result = process_session(args.session, options, progress=progress)
    out = args.output or _default_output(args.session, ".calibration")
    cal_path, report_path = write_outputs(result, out)
    print(result.summary_text)
    print(f"wrote {cal_path} and {report_path}")
    return EXIT_OK


def _cmd_apply(args, progress) -> int:
    from calibration.apply import apply_calibration
    from calibration.calibration_file import load_calibration
    from devices.glove_csv import read_glove_csv

    calibration = load_calibration(args.calibration)
    glove = read_glove_csv(args.glove_csv)
    table, out_of_range = apply_calibration(calibration, glove, source=str(args.glove_csv))
    out = args.output or _default_output(args.glove_csv, ".angles.csv")
    table.to_csv(out)
    n_flag = int(out_of_range.any(axis=1).sum())
    print(f"wrote {out}: {table.values.shape[0]} samples, {n_flag} outside the calibrated raw range")
    return EXIT_OK


def _coupling_arg(text: str):
    from devices.errors import InputError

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


def _cmd_simulate(args, progress) -> int:
    from devices.errors import InputError
    from devices.simulator import VirtualSubject, simulate_session

    if args.folder.exists() and any(args.folder.iterdir()):
        raise InputError(args.folder, "folder exists and is not empty (expected a new or empty folder)")
    if not (0.0 <= args.occlusion < 0.5):
        raise InputError("--occlusion", f"{args.occlusion} (expected a fraction in [0, 0.5))")
    if not (0.05 <= args.duration_scale <= 20):
        raise InputError("--duration-scale", f"{args.duration_scale} (expected 0.05-20)")
    subject = VirtualSubject(args.seed, side=args.side, nominal=args.nominal, coupling=_coupling_arg(args.coupling))
    simulate_session(args.folder, seed=args.seed, subject=subject, occlusion=args.occlusion,
                     duration_scale=args.duration_scale)
    print(f"wrote simulated session {args.folder} (ground truth in {args.folder}.truth)")
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    from devices.errors import InputError

    try:
        args = build_parser().parse_args(argv)
        if args.command in (None, "wizard"):
            if args.command is None:
                args = build_parser().parse_args(["wizard"])
            return _cmd_wizard(args)
        progress = _progress_printer(sys.stderr.isatty() and not os.environ.get("CI"))
        handler = {"angles": _cmd_angles, "process": _cmd_process, "apply": _cmd_apply,
                   "simulate": _cmd_simulate}[args.command]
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
