"""Accuracy against the simulator's ground truth, through the `handcal` CLI.

For several simulated subjects (seeds): `handcal simulate`, `handcal process`, `handcal angles` (reference
and IK) and `handcal apply` on the validation trials; per-angle error (mean, SD, RMS, degrees) against
the truth the simulator wrote beside the session, next to the paper's Tables 3 and 4.

    .venv/bin/python benchmarks/accuracy.py [--seeds 0 1 2] [--occlusion 0.02] [--compare-occlusion 0.05]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import errors, read_angle_csv, run, stats  # noqa: E402

# The paper's Table 3 (IK vs reference, index finger / thumb) and Table 4 (glove vs reference, index,
# calibrated with reference angles), mean ± SD in degrees.
PAPER_T3 = {"index_mcp_abad": (3.4, 0.7), "index_mcp_fe": (2.4, 0.9), "index_pip_fe": (7.9, 4.7),
            "index_dip_fe": (6.7, 4.4), "thumb_cmc_fe": (-6.6, 7.4), "thumb_cmc_abad": (-12.4, 8.9),
            "thumb_mcp_fe": (-17.5, 1.3), "thumb_ip_fe": (0.6, 4.0)}
PAPER_T4 = {"index_middle_abad": (1.5, 1.7), "index_mcp_fe": (-1.5, 1.5), "index_pip_fe": (-0.6, 1.4),
            "thumb_cmc_fe": (0.8, 3.0), "thumb_cmc_abad": (2.4, 4.3), "thumb_ip_fe": (-1.7, 2.3)}


NOMINAL = True


def evaluate(seed: int, occlusion: float, work: Path) -> dict[str, dict[str, np.ndarray]]:
    session = work / f"s{seed}_occ{int(occlusion * 1000)}"
    run("simulate", session, "--seed", seed, "--occlusion", occlusion, *(["--nominal"] if NOMINAL else []))
    truth_dir = Path(str(session) + ".truth")
    run("process", session, "-o", session.with_name(session.name + ".cal"))
    meta = json.loads((session / "session.json").read_text())
    out: dict[str, dict[str, list]] = {m: defaultdict(list) for m in METHODS}
    for method in ("reference", "ik", "live"):
        adir = session.with_name(session.name + f".{method}")
        run("angles", session, "--method", method, "-o", adir)
        for trial in meta["trials"]:
            if trial["kind"] == "static":
                continue
            tt, truth = read_angle_csv(truth_dir / f"{trial['name']}.angles.csv")
            et, est = read_angle_csv(adir / f"{trial['name']}.csv")
            for k, d in errors(et, est, tt, truth).items():
                out[method][k].append(d)
    cal = session.with_name(session.name + ".cal") / "calibration.json"
    for trial in meta["trials"]:
        if not trial.get("validation") or not trial.get("glove"):
            continue
        outcsv = session.with_name(session.name + f".{trial['name']}.glove-angles.csv")
        run("apply", cal, session / trial["glove"], "-o", outcsv)
        tt, truth = read_angle_csv(truth_dir / f"{trial['name']}.angles.csv")
        et, est = read_angle_csv(outcsv)
        for k, d in errors(et, est, tt, truth).items():
            out["glove"][k].append(d)
    _live_static_only(session, truth_dir, meta, out)
    return {m: {k: np.concatenate(v) for k, v in cols.items()} for m, cols in out.items()}


METHODS = ("reference", "ik", "glove", "live", "live_static", "live_flat")


def _live_static_only(session, truth_dir, meta, out):
    """The wizard's live angles with the static take alone as geometry (the state right after it), every
    non-static take, into out['live_static']; the static take itself into out['live_flat'] (its angles,
    which should read zero: the flat pose)."""
    from dataclasses import replace

    from calibration.live_angles import LiveGeometry, live_trial_angles
    from devices.session_io import load_session

    s = load_session(session)
    geo = LiveGeometry.from_session(replace(s, trials=(s.of_kind("static")[0],)), "reference")
    for trial in meta["trials"]:
        tab = live_trial_angles(s, trial["name"], geometry=geo)
        if trial["kind"] == "static":
            for j, c in enumerate(tab.columns):
                v = tab.values[:, j]
                out["live_flat"][c].append(v[np.isfinite(v)])
            continue
        tt, truth = read_angle_csv(truth_dir / f"{trial['name']}.angles.csv")
        est = {c: tab.values[:, j] for j, c in enumerate(tab.columns)}
        for k, d in errors(tab.time_s, est, tt, truth).items():
            out["live_static"][k].append(d)


def merge(results):
    merged = {m: defaultdict(list) for m in METHODS}
    for r in results:
        for m, cols in r.items():
            for k, d in cols.items():
                merged[m][k].append(d)
    return {m: {k: np.concatenate(v) for k, v in cols.items()} for m, cols in merged.items()}


def print_table(title, cols, paper=None):
    print(f"\n{title}")
    print(f"  {'angle':<20} {'mean':>7} {'SD':>6} {'RMS':>6} {'n':>7}" + ("   paper mean±SD" if paper else ""))
    for k in sorted(cols):
        m, s, r, n = stats(cols[k])
        ref = f"   {paper[k][0]:+.1f} ± {paper[k][1]:.1f}" if paper and k in paper else ""
        print(f"  {k:<20} {m:+7.2f} {s:6.2f} {r:6.2f} {n:7d}{ref}")


def group_rms(cols, digits):
    ds = [d for k, d in cols.items() if k.split("_")[0] in digits and d.size]
    return float(np.sqrt(np.mean(np.concatenate(ds) ** 2))) if ds else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--occlusion", type=float, default=0.02)
    ap.add_argument("--compare-occlusion", type=float, default=0.05)
    ap.add_argument("--full-deviation", action="store_true",
                    help="subjects with the full (not the nominal, half-size) deviations from anthropometry")
    args = ap.parse_args()
    global NOMINAL
    NOMINAL = not args.full_deviation
    fingers = ("index", "middle", "ring", "little")
    with tempfile.TemporaryDirectory() as tmp:
        base = merge([evaluate(s, args.occlusion, Path(tmp)) for s in args.seeds])
        print(f"{'nominal' if NOMINAL else 'full-deviation'} subjects, seeds {args.seeds}, occlusion "
              f"{args.occlusion:.0%} (errors in degrees, estimate − truth)")
        print_table("Reference method vs truth", base["reference"])
        print_table("Inverse kinematics vs truth (paper: IK vs reference, Table 3)", base["ik"], PAPER_T3)
        print_table("Calibrated glove vs truth, validation trials (paper: Table 4, reference-calibrated)",
                    base["glove"], PAPER_T4)
        print_table("Live angles (the wizard's plot, `angles --method live`: each take with the takes before it)",
                    base["live"])
        print_table("Live angles with the static take alone as geometry (right after it is recorded)",
                    base["live_static"])
        flat = {k: float(np.median(v)) for k, v in base["live_flat"].items() if v.size}
        summary = {
            "reference fingers RMS": (group_rms(base["reference"], fingers), 1.5),
            "IK fingers RMS": (group_rms(base["ik"], fingers), 2.5),
            "glove fingers RMS": (group_rms(base["glove"], fingers), 2.5),
            "glove thumb RMS": (group_rms(base["glove"], ("thumb",)), 3.0),
            "live fingers RMS": (group_rms(base["live"], fingers), 3.0),
            "live fingers, static only": (group_rms(base["live_static"], fingers), 3.0),
            "live static pose max|med|": (max(abs(v) for v in flat.values()), 2.0),
        }
        print(f"\nTargets (for the nominal subject; these are {'nominal' if NOMINAL else 'full-deviation'}):")
        for k, (v, target) in summary.items():
            print(f"  {k:<24} {v:6.2f} deg  (target <= {target})  {'OK' if v <= target else 'MISSED'}")
        if args.compare_occlusion:
            occ = merge([evaluate(s, args.compare_occlusion, Path(tmp)) for s in args.seeds])
            print(f"\nWith {args.compare_occlusion:.0%} occlusion instead of {args.occlusion:.0%} "
                  "(target: no angle worse by more than 0.5 deg):")
            for m in ("reference", "ik", "glove", "live"):
                worst = (None, -np.inf)
                for k in base[m]:
                    if k in occ[m] and base[m][k].size and occ[m][k].size:
                        dr = stats(occ[m][k])[2] - stats(base[m][k])[2]
                        if dr > worst[1]:
                            worst = (k, dr)
                print(f"  {m:<10} worst RMS change {worst[1]:+.2f} deg ({worst[0]})  "
                      f"{'OK' if worst[1] <= 0.5 else 'MISSED'}")

if __name__ == "__main__":
    main()
