"""Re-donning accuracy against the simulator's truth (`docs/redon.md`, issue 23).

For each subject (seed; drawn over the wide range unless --nominal): the first donning's calibration session with
the held poses, processed; then for each later donning of the glove (offset, gain and bend onset moved,
`handcal.devices.simulator.donning`) a glove-only re-donning session and, for the floor, a full marker session of the
same donning. On the new donning's validation takes (open/close, spread), RMS of angle − truth (degrees) for:

    unchanged      the first donning's calibration as it is
    naive re-zero  the same, each angle shifted so the new static take reads what it read before
    re-zero        `RedonEstimator(free=("offset",))` on the static take (offsets in counts only: the stream's re-zero)
    redon          `handcal redon` (held poses used)
    redon, no held the same without held poses (calibration and session without them)
    full           a full marker calibration of the new donning (`handcal process` of its full session)

Fingers: every finger angle the glove measures (MCP, PIP, spreads; not the inferred DIP); thumb: CMC f-e, CMC
ab-ad, IP. Then the verdicts: every donning drawn beyond what the method can fix (`--beyond` donnings) must be
"recalibrate with markers", every donning it fixes within 2.5 deg "usable".

    .venv/bin/python benchmarks/redon.py [--seeds 0 1 2 3 4 5] [--donnings 2 3] [--nominal] [--jobs 1]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import errors, read_angle_csv  # noqa: E402

METHODS = ("unchanged", "naive re-zero", "re-zero", "redon", "redon, no held", "full")
HELD = ("fist", "grasp_cylinder")
THUMB = ("thumb_cmc_fe", "thumb_cmc_abad", "thumb_ip_fe")


def _validation_errors(cal, session_dir: Path, shift=None) -> dict:
    """{column: errors (n,)} of `cal` applied to the validation takes of session_dir, against its truth."""
    from handcal.calibration.glove.apply import apply_calibration
    from handcal.devices.files.session_io import load_session, load_trial_glove

    ses = load_session(session_dir)
    truth = Path(str(session_dir) + ".truth")
    out = defaultdict(list)
    for t in ses.trials:
        if not t.validation:
            continue
        tab, _ = apply_calibration(cal, load_trial_glove(ses, t))
        tt, tr = read_angle_csv(truth / f"{t.name}.angles.csv")
        est = {c: tab.column(c) - (shift or {}).get(c, 0.0) for c in tab.columns if not c.endswith("dip_fe")}
        for c, e in errors(tab.time_s, est, tt, tr).items():
            out[c].append(e)
    return {c: np.concatenate(v) for c, v in out.items()}


def _groups(errs: dict) -> tuple[float, float, float]:
    """(fingers RMS, thumb RMS, worst column RMS) deg."""
    rms = lambda cols: float(np.sqrt(np.mean(np.concatenate(cols) ** 2))) if cols else float("nan")  # noqa: E731
    fingers = [e for c, e in errs.items() if not c.startswith("thumb")]
    thumb = [e for c, e in errs.items() if c in THUMB]
    worst = max(float(np.sqrt(np.mean(e ** 2))) for e in errs.values())
    return rms(fingers), rms(thumb), worst


def _without_held(cal: dict) -> dict:
    out = json.loads(json.dumps(cal))
    for k in HELD:
        (out.get("redon_anchors") or {}).get("poses", {}).pop(k, None)
    return out


def evaluate(seed: int, donnings, work: Path, nominal: bool) -> list[dict]:
    from handcal.calibration.glove.apply import apply_calibration
    from handcal.calibration.output.calibration_file import validate_calibration
    from handcal.calibration.pipeline import process_session
    from handcal.calibration.redon.carry_over import RedonEstimator, take_durations
    from handcal.devices.files.session_io import load_session, load_trial_glove
    from handcal.devices.simulator.donning import simulate_donning
    from handcal.devices.simulator.session import simulate_session
    from handcal.devices.simulator.subject import VirtualSubject

    subject = VirtualSubject(seed, nominal=nominal)
    first = work / f"s{seed}_d1"
    simulate_session(first, seed=seed, subject=subject, held_poses=True)
    cal = process_session(first).calibration
    rows = []
    for donning, beyond in [(d, False) for d in donnings] + [(max(donnings) + 1, True)]:
        glove_only = work / f"s{seed}_d{donning}_redon"
        sim = simulate_donning(glove_only, seed, donning, glove_only=True, beyond=beyond, subject=subject)
        changes = json.loads((sim.truth_folder / "geometry.json").read_text())["settings"]["donning_changes"]
        ses = load_session(glove_only)
        takes = [(t.name, t.kind, load_trial_glove(ses, t)) for t in ses.trials if not t.validation]
        row = {"seed": seed, "donning": donning, "beyond": bool(changes["beyond"]), "slipped": changes["slipped"]}
        res = {}
        res["unchanged"] = _validation_errors(cal, glove_only)
        static = next(g for _, k, g in takes if k == "static")
        tab, _ = apply_calibration(cal, static)
        before = cal["redon_anchors"]["poses"]["static"]["angles_deg"]
        shift = {c: float(np.nanmedian(tab.column(c))) - float(before.get(c, 0.0)) for c in tab.columns}
        res["naive re-zero"] = _validation_errors(cal, glove_only, shift)
        rz = RedonEstimator(free=("offset",)).fit(cal, [("static", static)])
        res["re-zero"] = _validation_errors(rz.calibration(cal, source_file="cal", session="s", trials=["static"]),
                                            glove_only)
        est = RedonEstimator().fit(cal, [(k, g) for _, k, g in takes])
        new = validate_calibration(json.loads(json.dumps(est.calibration(
            cal, source_file="cal", session="s", trials=[n for n, _, _ in takes],
            extra_reasons=take_durations(takes)))))
        res["redon"] = _validation_errors(new, glove_only)
        row["verdict"] = new["redon"]["verdict"]
        nh = _without_held(cal)
        est2 = RedonEstimator().fit(nh, [(k, g) for _, k, g in takes if k not in HELD])
        new2 = est2.calibration(nh, source_file="cal", session="s", trials=[])
        res["redon, no held"] = _validation_errors(new2, glove_only)
        row["verdict_no_held"] = new2["redon"]["verdict"]
        if not beyond:
            full = work / f"s{seed}_d{donning}_full"
            simulate_donning(full, seed, donning, glove_only=False, beyond=False, subject=subject)
            res["full"] = _validation_errors(process_session(full).calibration, glove_only)
        row["rms"] = {m: _groups(e) for m, e in res.items()}
        rows.append(row)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4, 5])
    ap.add_argument("--donnings", type=int, nargs="+", default=[2, 3])
    ap.add_argument("--nominal", action="store_true", help="nominal subjects (default: drawn over the wide range)")
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        if args.jobs > 1:
            with ProcessPoolExecutor(args.jobs) as ex:
                rows = [r for rs in ex.map(evaluate, args.seeds, [args.donnings] * len(args.seeds),
                                           [work] * len(args.seeds), [args.nominal] * len(args.seeds)) for r in rs]
        else:
            rows = [r for s in args.seeds for r in evaluate(s, args.donnings, work, args.nominal)]
    fixable = [r for r in rows if not r["beyond"]]
    print(f"{len(args.seeds)} subjects ({'nominal' if args.nominal else 'wide range'}), donnings {args.donnings} "
          f"+ one beyond per subject; RMS deg on the new donning's validation takes (pooled as RMS of the donnings' RMS)")
    print(f"{'method':<16} {'fingers':>8} {'thumb':>7} {'worst':>7}   fingers min-max    thumb min-max")
    for m in METHODS:
        v = np.array([r["rms"][m] for r in fixable if m in r["rms"]])
        pooled = np.sqrt(np.mean(v ** 2, axis=0))
        print(f"{m:<16} {pooled[0]:8.2f} {pooled[1]:7.2f} {pooled[2]:7.2f}   {v[:, 0].min():5.2f}-{v[:, 0].max():<5.2f}"
              f"        {v[:, 1].min():5.2f}-{v[:, 1].max():<5.2f}")
    print("\nper donning: fingers/thumb RMS  redon | naive re-zero | re-zero | full   redon/naive  redon/re-zero  verdict")
    for r in rows:
        g = r["rms"]
        full = g.get("full", (np.nan, np.nan))
        print(f"  s{r['seed']} d{r['donning']}{' beyond' if r['beyond'] else '       '} "
              f"{g['redon'][0]:.2f}/{g['redon'][1]:.2f} | {g['naive re-zero'][0]:.2f}/{g['naive re-zero'][1]:.2f} | "
              f"{g['re-zero'][0]:.2f}/{g['re-zero'][1]:.2f} | {full[0]:.2f}/{full[1]:.2f}   "
              f"{g['redon'][0] / g['naive re-zero'][0]:.0%}/{g['redon'][1] / g['naive re-zero'][1]:.0%}  "
              f"{g['redon'][0] / g['re-zero'][0]:.0%}/{g['redon'][1] / g['re-zero'][1]:.0%}  "
              f"{'usable' if r['verdict']['usable'] else 'RECALIBRATE'}; no held: "
              f"{'usable' if r['verdict_no_held']['usable'] else 'RECALIBRATE'}")
        if r["beyond"] or not r["verdict"]["usable"]:
            print(f"      slipped: {', '.join(r['slipped']) or '-'}; verdict: {r['verdict']['text'][:150]}")
    within = [r for r in fixable if max(r["rms"]["redon"][:2]) <= 2.5]
    beyond = [r for r in rows if r["beyond"]]
    unfixed = [r for r in beyond if r["rms"]["redon"][2] > 2.5 * 1.5]
    print(f"\nverdicts: ordinary donnings fixed within 2.5 deg (fingers and thumb) -> usable "
          f"{sum(r['verdict']['usable'] for r in within)}/{len(within)}; ordinary donnings not fixed within 2.5: "
          f"{len(fixable) - len(within)}")
    print(f"          beyond -> recalibrate {sum(not r['verdict']['usable'] for r in beyond)}/{len(beyond)}; "
          f"of them with a worst angle above 3.75 deg RMS (not fixed) -> recalibrate "
          f"{sum(not r['verdict']['usable'] for r in unfixed)}/{len(unfixed)}")
    for r in beyond:
        print(f"    s{r['seed']} d{r['donning']} beyond: worst angle {r['rms']['redon'][2]:.1f} deg, "
              f"{'usable' if r['verdict']['usable'] else 'recalibrate'}; slipped {', '.join(r['slipped'])}")


if __name__ == "__main__":
    main()
