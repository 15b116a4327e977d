"""Accuracy against the simulator's ground truth, through the `handcal` CLI, over subjects.

For several simulated subjects (seeds): `handcal simulate`, `handcal process`, `handcal angles` (reference,
IK and live: what the wizard's live plot shows) and `handcal apply` on the validation trials; per-angle error (mean, SD, RMS, degrees) against the
truth the simulator wrote beside the session, next to the paper's Tables 3 and 4, then every subject's own
figures and their spread (mean, min-max, the worst column of any subject). Subjects' DIP-PIP coupling is drawn
over the range people span (free-flexion mean ratio 0.3-1.0, half of them non-linear, another coupling with
the MCP held); the default seeds include both ends of that range. `--paper-like` gives subjects whose coupling
matches the paper's (the former simulator) for a comparison with earlier figures.

    .venv/bin/python benchmarks/accuracy.py [--seeds ...] [--paper-like | --coupling C] [--jobs 2]
                                            [--compare-occlusion 0.05] [--full-deviation]
                                            [--levels ...]   (everything after it: accuracy_levels.py)

`--levels` runs benchmarks/accuracy_levels.py instead: subjects from a 140 mm to a 230 mm hand at the nominal
and the noisy level of skin and tracker disturbance, with and without label swaps, per column, optionally
against an earlier source tree (--before DIR).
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
from _common import errors, read_angle_csv, run, stats  # noqa: E402
from handcal.calibration.angles.methods import IK, LIVE, REFERENCE  # noqa: E402
from handcal.hand_model.digits import FINGERS  # noqa: E402

# The paper's Table 3 (IK vs reference, index finger / thumb) and Table 4 (glove vs reference, index,
# calibrated with reference angles), mean ± SD in degrees.
PAPER_T3 = {"index_mcp_abad": (3.4, 0.7), "index_mcp_fe": (2.4, 0.9), "index_pip_fe": (7.9, 4.7),
            "index_dip_fe": (6.7, 4.4), "thumb_cmc_fe": (-6.6, 7.4), "thumb_cmc_abad": (-12.4, 8.9),
            "thumb_mcp_fe": (-17.5, 1.3), "thumb_ip_fe": (0.6, 4.0)}
PAPER_T4 = {"index_middle_abad": (1.5, 1.7), "index_mcp_fe": (-1.5, 1.5), "index_pip_fe": (-0.6, 1.4),
            "thumb_cmc_fe": (0.8, 3.0), "thumb_cmc_abad": (2.4, 4.3), "thumb_ip_fe": (-1.7, 2.3)}
DEFAULT_SEEDS = [0, 1, 2, 3, 4, 5, 6, 7, 21, 65]      # 21, 65: mean ratios 0.33 and 0.31 (the range's low end)
# ik_fist: the IK on the flexion trials (full fists); live: the wizard's live plot (`angles --method live`, each
# take with the takes before it as geometry); live_static: the same with the static take alone (right after
# it is recorded); live_flat: the static take itself through the live estimator (should read zero)
METHODS = ("reference", "ik", "glove", "ik_fist", "live", "live_static", "live_flat")


def evaluate(seed: int, occlusion: float, work: Path, nominal: bool = True, coupling: str = "wide") -> dict:
    """{method: {column: errors (N,) deg}} of one simulated subject, and its mean free-flexion ratio."""
    session = work / f"s{seed}_occ{int(occlusion * 1000)}_{coupling.replace(',', '-')}"
    run("simulate", session, "--seed", seed, "--occlusion", occlusion, "--coupling", coupling,
        *(["--nominal"] if nominal else []))
    truth_dir = Path(str(session) + ".truth")
    run("process", session, "-o", session.with_name(session.name + ".cal"))
    meta = json.loads((session / "session.json").read_text())
    out: dict[str, dict[str, list]] = {m: defaultdict(list) for m in METHODS}
    for method in (REFERENCE, IK, LIVE):          # the joint fit over time (best): benchmarks/best_angles_levels.py
        adir = session.with_name(session.name + f".{method}")
        run("angles", session, "--method", method, "-o", adir)
        for trial in meta["trials"]:
            if trial["kind"] == "static":
                continue
            tt, truth = read_angle_csv(truth_dir / f"{trial['name']}.angles.csv")
            et, est = read_angle_csv(adir / f"{trial['name']}.csv")
            for k, d in errors(et, est, tt, truth).items():
                out[method][k].append(d)
                if method == "ik" and trial["kind"] == "flexion":
                    out["ik_fist"][k].append(d)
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
    geo = json.loads((truth_dir / "geometry.json").read_text())
    ratio = float(np.mean(list(geo["dip_pip_coupling"].values())))
    res = {m: {k: np.concatenate(v) for k, v in cols.items()} for m, cols in out.items()}
    return {"seed": seed, "ratio": ratio, "errors": res}


def _live_static_only(session, truth_dir, meta, out):
    """The wizard's live angles with the static take alone as geometry (the state right after it), every
    non-static take, into out['live_static']; the static take itself into out['live_flat'] (its angles,
    which should read zero: the flat pose)."""
    from dataclasses import replace

    from handcal.calibration.live.live_angles import LiveGeometry, live_trial_angles
    from handcal.devices.files.session_io import load_session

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
        for m, cols in r["errors"].items():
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


def group_rms(cols, digits, suffix=None):
    ds = [d for k, d in cols.items() if k.split("_")[0] in digits and d.size and (suffix is None or k.endswith(suffix))]
    return float(np.sqrt(np.mean(np.concatenate(ds) ** 2))) if ds else float("nan")


def worst_column(cols, digits):
    """(column, RMS) of the worst finger column."""
    best = (None, -np.inf)
    for k, d in cols.items():
        if k.split("_")[0] in digits and d.size:
            r = stats(d)[2]
            if r > best[1]:
                best = (k, r)
    return best


SUMMARY = (  # (label, method, digits, column suffix, target)
    ("reference fingers", "reference", FINGERS, None, 1.5),
    ("IK fingers", "ik", FINGERS, None, 2.0),
    ("IK fingers, full fists", "ik_fist", FINGERS, None, 2.0),
    ("IK DIP", "ik", FINGERS, "_dip_fe", 3.0),
    ("glove fingers", "glove", FINGERS, None, 2.5),
    ("glove DIP", "glove", FINGERS, "_dip_fe", 3.5),
    ("glove thumb", "glove", ("thumb",), None, 3.0),
    ("live fingers", "live", FINGERS, None, 3.0),
    ("live fingers, static only", "live_static", FINGERS, None, 3.0),
)


def subject_rows(results):
    print("\nPer subject (RMS, deg; worst = the worst finger column of the IK)")
    head = "".join(f"{lab[:14]:>16}" for lab, *_ in SUMMARY)
    print(f"  {'seed':>4} {'ratio':>6}{head}   IK worst column")
    per = []
    for r in results:
        e = r["errors"]
        vals = [group_rms(e[m], d, suf) for _, m, d, suf, _ in SUMMARY]
        w = worst_column(e["ik"], FINGERS)
        wf = worst_column(e["ik_fist"], FINGERS)
        per.append((vals, w, wf))
        print(f"  {r['seed']:>4} {r['ratio']:6.2f}" + "".join(f"{v:16.2f}" for v in vals)
              + f"   {w[0]} {w[1]:.2f}; fists {wf[0]} {wf[1]:.2f}")
    arr = np.array([p[0] for p in per])
    print(f"  {'mean':>11}" + "".join(f"{v:16.2f}" for v in arr.mean(0)))
    print(f"  {'min':>11}" + "".join(f"{v:16.2f}" for v in arr.min(0)))
    print(f"  {'max':>11}" + "".join(f"{v:16.2f}" for v in arr.max(0)))
    return per


def main():
    if "--levels" in sys.argv:
        import accuracy_levels

        i = sys.argv.index("--levels")
        sys.argv = [sys.argv[0]] + sys.argv[i + 1:]
        return accuracy_levels.main()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=None)
    ap.add_argument("--occlusion", type=float, default=0.02)
    ap.add_argument("--compare-occlusion", type=float, default=0.05)
    ap.add_argument("--full-deviation", action="store_true",
                    help="subjects with the full (not the nominal, half-size) deviations from anthropometry")
    ap.add_argument("--paper-like", action="store_true",
                    help="subjects whose DIP-PIP coupling matches the paper's (as the simulator drew it before; "
                         "default seeds 0 1 2)")
    ap.add_argument("--coupling", default=None, help="handcal simulate --coupling for every subject")
    ap.add_argument("--jobs", type=int, default=1, help="subjects simulated and processed in parallel")
    args = ap.parse_args()
    nominal = not args.full_deviation
    coupling = args.coupling or ("paper" if args.paper_like else "wide")
    seeds = args.seeds or ([0, 1, 2] if args.paper_like else DEFAULT_SEEDS)

    def all_seeds(occ, tmp):
        if args.jobs > 1:
            with ProcessPoolExecutor(args.jobs) as ex:
                futs = [ex.submit(evaluate, s, occ, Path(tmp), nominal, coupling) for s in seeds]
                return [f.result() for f in futs]
        return [evaluate(s, occ, Path(tmp), nominal, coupling) for s in seeds]

    with tempfile.TemporaryDirectory() as tmp:
        results = all_seeds(args.occlusion, tmp)
        base = merge(results)
        print(f"{'nominal' if nominal else 'full-deviation'} subjects, seeds {seeds}, coupling {coupling}, "
              f"occlusion {args.occlusion:.0%} (errors in degrees, estimate − truth)")
        print_table("Reference method vs truth", base["reference"])
        print_table("Inverse kinematics vs truth (paper: IK vs reference, Table 3)", base["ik"], PAPER_T3)
        print_table("Inverse kinematics vs truth, flexion trials only (full fists)", base["ik_fist"])
        print_table("Calibrated glove vs truth, validation trials (paper: Table 4, reference-calibrated)",
                    base["glove"], PAPER_T4)
        print_table("Live angles (the wizard's plot, `angles --method live`: each take with the takes before it)",
                    base["live"])
        print_table("Live angles with the static take alone as geometry (right after it is recorded)",
                    base["live_static"])
        per = subject_rows(results)
        print("\nTargets (pooled over the subjects; worst = the worst column of any one subject):")
        for label, m, digits, suf, target in SUMMARY:
            v = group_rms(base[m], digits, suf)
            print(f"  {label:<24} {v:6.2f} deg  (target <= {target})  {'OK' if v <= target else 'MISSED'}")
        for label, m in (("IK", "ik"), ("IK full fists", "ik_fist")):
            pooled = worst_column(base[m], FINGERS)
            k = 1 if m == "ik" else 2
            each = max(per, key=lambda p: p[k][1])[k]
            verdict = ("OK" if each[1] <= 4.0 else "OK pooled, MISSED in one subject") if pooled[1] <= 4.0 else "MISSED"
            print(f"  {label + ' worst column':<24} {pooled[1]:6.2f} deg pooled ({pooled[0]}), "
                  f"{each[1]:.2f} in one subject ({each[0]})  (target <= 4)  {verdict}")
        flat = max(abs(float(np.median(v))) for v in base["live_flat"].values() if v.size)
        print(f"  {'live static pose max|med|':<24} {flat:6.2f} deg  (target <= 2.0)  {'OK' if flat <= 2.0 else 'MISSED'}")
        if args.compare_occlusion:
            occ = merge(all_seeds(args.compare_occlusion, tmp))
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
