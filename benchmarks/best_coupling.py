"""`best`'s DIP–PIP coupling prior refitted on the mean of the reference and `best`, or on `best` (one step).

Diagnostic and decision script: nothing here is used by an estimator. The hand model's coupling (`personalise`:
each finger's DIP–PIP curve fitted on the reference angles of the flexion take, `coupling`, and of the
pip_dip_fe take, `coupling_held`) is the prior of `best` (`best_angles.session_best_angles`). For each subject
and level the session is simulated (`handcal simulate --nominal --hand-length H --skin LEVEL`), personalised,
its reference angles computed (`trial_angles`), and `best` read three ways on every non-static take:

    reference   the coupling as `personalise` fits it (`coupling_refit=False`; as shipped until 2026-12-24)
    mean        `best` of the above, then both couplings refitted (`personalise.coupling_on_tables`, as the
                glove's `pipeline.glove_coupling` is) on, per sample, the mean of the reference and `best` angles
                of the coupling's takes (the extended takes' reference angles the anchor), then `best` again
    best        ... refitted on `best`'s angles of the coupling's takes, then `best` again (the method since
                2026-12-24, `best_angles.COUPLING_REFIT`, which refits as `best_angles.refitted_coupling` does)
    mean, ref sd / best, ref sd   (diagnostic) the curve refitted so, its weight (the cross-validated RMS, the
                prior's SD) the reference's: the refitted curve's shape apart from its tighter SD

Only what a session has goes into the refits; the simulator's truth only scores. RMS of estimate − truth
(degrees) over every non-static take, the fingers' columns and pooled, per subject; the seconds of each
`session_best_angles` pass (the refitted variants pay the first pass too).

    .venv/bin/python benchmarks/best_coupling.py [--subjects 5:150 6:200 7:170 8:220] [--levels nominal noisy]
                                                 [--variants mean best ...] [--jobs 1]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import map_levels, pool_errors, print_timed_header  # noqa: E402
from accuracy_levels import rms, simulate  # noqa: E402
from best_angles_levels import _errors, group  # noqa: E402
from handcal.hand_model.digits import FINGERS  # noqa: E402

VARIANTS = ("reference", "mean", "best", "mean, ref sd", "best, ref sd")
HELD_OUT = ("5:150", "6:200", "7:170", "8:220")


def refitted(session, pers, ref: dict, best: dict, on: str, keep_sd: bool = False):
    """`pers` with its coupling and held coupling refitted on the coupling's takes' `on` angles ("mean": the
    per-sample mean of the reference and `best`, "best"), the extended takes' reference angles the anchor;
    keep_sd: each refitted fit's cross-validated RMS (the prior's SD) set back to the reference fit's."""
    import copy

    from handcal.calibration.angles.best_angles import refitted_coupling
    from handcal.core.trial_kinds import COUPLING_SOURCES

    def mean(r, b):         # per sample, flagged by either: flagged (as the glove's coupling fit reads them)
        return dataclasses.replace(r, values=0.5 * (r.values + b.values), flags=r.flags | b.flags)

    trials = [(t.name, t.kind) for t in session.trials if not t.validation and t.name in ref]
    src = {n for n, k in trials if k in COUPLING_SOURCES}
    tables = {n: (mean(ref[n], best[n]) if on == "mean" else best[n]) if n in src else ref[n] for n, _ in trials}
    p = refitted_coupling(session, pers, tables)
    free, held = p.coupling, {f: c for f, c in p.coupling_held.items() if c is not pers.coupling_held[f]}
    if keep_sd:
        def sd_of(fit, old):
            fit = copy.copy(fit)
            fit.cv_rms_deg_ = old.cv_rms_deg_
            return fit
        free = {f: sd_of(c, pers.coupling[f]) for f, c in free.items()}
        held = {f: sd_of(c, pers.coupling_held[f]) for f, c in held.items()}
    return dataclasses.replace(pers, coupling=free, coupling_held={**pers.coupling_held, **held})


def _job(job) -> dict:
    seed, hand, level, work, variants = job
    from handcal.calibration.angles.best_angles import session_best_angles
    from handcal.calibration.angles.session_angles import trial_angles
    from handcal.calibration.personalised.personalise import personalise
    from handcal.devices.files.session_io import load_session

    folder = simulate(seed, hand, level, 0.0, Path(work))
    s = load_session(folder)
    pers = personalise(s)
    ref = trial_angles(s, "reference", personalised=pers)
    out = {"label": f"{seed}:{hand:g}", "err": {}, "secs": {}, "sd": {}}
    t0 = time.process_time()
    best = session_best_angles(s, pers, ref, coupling_refit=False)
    out["secs"]["reference"] = time.process_time() - t0
    out["err"]["reference"] = _errors(best, folder)
    out["sd"]["reference"] = {f: pers.coupling[f].cv_rms_deg_ for f in FINGERS}
    for v in variants:
        t0 = time.process_time()
        p = refitted(s, pers, ref, best, v.split(",")[0], keep_sd=v.endswith("ref sd"))
        b = session_best_angles(s, p, ref, coupling_refit=False)
        out["secs"][v] = time.process_time() - t0
        out["err"][v] = _errors(b, folder)
        out["sd"][v] = {f: p.coupling[f].cv_rms_deg_ for f in FINGERS}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=list(HELD_OUT), metavar="SEED:HAND_MM")
    ap.add_argument("--levels", nargs="+", default=["nominal", "noisy"], choices=["nominal", "noisy"])
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS[1:]), choices=VARIANTS[1:])
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args(argv)
    variants = ["reference", *args.variants]
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    res = map_levels(_job, args.levels, args.subjects, (args.variants,), args.jobs, "best_coupling_")
    print_timed_header(t0, load0, args.subjects)
    for level, rows in res.items():
        pools = pool_errors(rows, variants)
        print(f"\n## {level}: `best` RMS against the truth (deg), pooled over {len(rows)} subjects\n")
        print("| column | " + " | ".join(variants) + " |")
        print("|---" * (len(variants) + 1) + "|")
        cols = sorted(k for k in pools["reference"] if k.split("_")[0] in FINGERS and not k.endswith("abad"))
        for k in cols:
            a = rms(pools["reference"][k])
            cells = [f"{a:.2f}"] + [f"{rms(pools[v][k]):.2f}" + (" *" if rms(pools[v][k]) > a + 0.1 else "")
                                    for v in variants[1:]]
            print(f"| {k} | " + " | ".join(cells) + " |")
        for name, suffix in (("PIP", "_pip_fe"), ("DIP", "_dip_fe")):
            print(f"| {name} pooled | " + " | ".join(f"{rms(np.concatenate([d for k, d in pools[v].items() if k.endswith(suffix) and k.split('_')[0] in FINGERS])):.2f}" for v in variants) + " |")
        print("| **fingers pooled** | " + " | ".join(f"**{group(pools[v], FINGERS):.2f}**" for v in variants)
              + " |")
        print("\nper subject, best fingers (" + " / ".join(variants) + "): " + ", ".join(
            f"{r['label']} " + " / ".join(f"{group(r['err'][v], FINGERS):.2f}" for v in variants) for r in rows))
        print("coupling cv RMS (deg) per finger (" + " / ".join(variants) + "): " + "; ".join(
            f"{r['label']} " + ", ".join(f"{f[0]} " + "/".join(f"{r['sd'][v][f]:.2f}" if r['sd'][v][f] is not None
                                                                else "-" for v in variants) for f in FINGERS)
            for r in rows))
        print("CPU s per session, mean (reference: the pass; the others: the refit and the second pass, the first on top): " + " / ".join(
            f"{np.mean([r['secs'][v] for r in rows]):.1f}" for v in variants))
    return 0


if __name__ == "__main__":
    sys.exit(main())
