"""The thumb in `best` (issue 24 point 4): what refitting the thumb's chain over time reaches, by variant.

Diagnostic only: nothing here is used by an estimator. Each subject and level is simulated as
`accuracy_levels.py` does (no label swaps), personalised once, read by the reference method (`trial_angles`) and
then by `best_angles.session_best_angles` on the thumb alone (`digits=("thumb",)`, no coupling: the thumb has
none) with each variant's refit and DriftChainFit settings. RMS of estimate − truth (deg, the simulator's truth
only) over every non-static take, per thumb column, pooled over the subjects.

    .venv/bin/python benchmarks/thumb_best.py [--subjects 0:140 2:190] [--levels noisy] [--variants ...]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import map_jobs  # noqa: E402
from accuracy_levels import rms, simulate  # noqa: E402
from best_angles_levels import _errors  # noqa: E402

THUMB = ("thumb_cmc_fe", "thumb_cmc_abad", "thumb_mcp_fe", "thumb_ip_fe")
# name: (refit, DriftChainFit keywords)
VARIANTS = {"ip": ((2,), {}),
            "ip, drift 0.2": ((2,), {"drift_sd_mm": 0.2}),
            "ip, drift 0.05": ((2,), {"drift_sd_mm": 0.05}),
            "ip, drift 0.1": ((2,), {"drift_sd_mm": 0.1}),
            "mcp+ip, drift 0.1": ((1, 2), {"drift_sd_mm": 0.1}),
            "ip, drift 0.1, level": ((2,), {"drift_sd_mm": 0.1}, "level"),
            "ip, drift 0.15": ((2,), {"drift_sd_mm": 0.15}),
            "ip, drift 0.25": ((2,), {"drift_sd_mm": 0.25}),
            "ip, knot 8 s": ((2,), {"knot_s": 8.0}),
            "mcp+ip": ((1, 2), {}),
            "mcp+ip, drift 0.2": ((1, 2), {"drift_sd_mm": 0.2}),
            "all": ((0, 1, 2), {}),
            "ip, drift 0.3": ((2,), {"drift_sd_mm": 0.3}),
            "ip, constants fixed": ((2,), {"global_sd": (1e-4,) * 6}),
            "ip, drift 0.2, constants fixed": ((2,), {"drift_sd_mm": 0.2, "global_sd": (1e-4,) * 6}),
            "ip, no gauge": ((2,), {"gauge_sd_mm": None}),
            "ip, hand frame": ((2,), {"frames": ("hand",)}),
            # level: each take's refitted column moved by its mean difference to the reference method's (the take's
            # level the reference's, the changes within it the joint fit's)
            "ip, level": ((2,), {}, "level"),
            "ip, drift 0.3, level": ((2,), {"drift_sd_mm": 0.3}, "level"),
            "ip, drift 0.2, level": ((2,), {"drift_sd_mm": 0.2}, "level"),
            "mcp+ip, drift 0.2, level": ((1, 2), {"drift_sd_mm": 0.2}, "level"),
            "mcp+ip, level": ((1, 2), {}, "level"),
            # oracles (the simulator's truth, here only): each take's level of the IP the truth's, the changes
            # within the take the reference method's or the joint fit's: what is left once the level is known
            "reference, true level": (None, {}, "true level"),
            "ip, drift 0.1, true level": ((2,), {"drift_sd_mm": 0.1}, "true level"),
            "ip, true level": ((2,), {}, "true level")}


def _true_level(tables: dict, folder: Path) -> dict:
    """tables with each take's thumb IP moved by its mean difference to the simulator's truth (an oracle)."""
    import dataclasses

    from _common import read_angle_csv

    out = {}
    for name, t in tables.items():
        v = t.values.copy()
        i = t.columns.index("thumb_ip_fe")
        tt, tr = read_angle_csv(Path(str(folder) + ".truth") / f"{name}.angles.csv")
        d = v[:, i] - np.interp(t.time_s, tt, tr["thumb_ip_fe"], left=np.nan, right=np.nan)
        if np.isfinite(d).any():
            v[:, i] -= np.nanmean(d)
        out[name] = dataclasses.replace(t, values=v)
    return out


def _level(best: dict, ref: dict, refit) -> dict:
    """best with each take's refitted thumb columns moved by their mean difference to the reference's."""
    import dataclasses

    cols = [c for j, c in ((1, "thumb_mcp_fe"), (2, "thumb_ip_fe")) if j in refit]
    out = {}
    for name, t in best.items():
        v = t.values.copy()
        for c in cols:
            i = t.columns.index(c)
            d = v[:, i] - ref[name].values[:, i]
            if np.isfinite(d).any():
                v[:, i] -= np.nanmean(d)
        out[name] = dataclasses.replace(t, values=v)
    return out


def _one(job):
    seed, hand, level, work, variants = job
    from handcal.calibration.angles.best_angles import session_best_angles
    from handcal.calibration.angles.drift_fit import DriftChainFit
    from handcal.calibration.angles.session_angles import trial_angles
    from handcal.calibration.personalised.personalise import personalise
    from handcal.devices.files.session_io import load_session

    folder = simulate(seed, hand, level, 0.0, Path(work))
    s = load_session(folder)
    pers = personalise(s)
    ref = trial_angles(s, "reference", personalised=pers)
    res, secs = {"reference": _errors(ref, folder)}, {}
    for v in variants:
        refit, kw = VARIANTS[v][:2]
        t0 = time.perf_counter()
        best = ref if refit is None else session_best_angles(s, pers, ref, digits=("thumb",), refit=refit,
                                                            fit=DriftChainFit(**kw), session_gain=False,
                                                            thumb_refit=None)
        if VARIANTS[v][2:] == ("level",):
            best = _level(best, ref, refit)
        if VARIANTS[v][2:] == ("true level",):
            best = _true_level(best, folder)
        secs[v] = time.perf_counter() - t0
        res[v] = _errors(best, folder)
    return (seed, hand, level), res, secs


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=["0:140", "2:190"], metavar="SEED:HAND_MM")
    ap.add_argument("--levels", nargs="+", default=["noisy"], choices=("nominal", "noisy"))
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=tuple(VARIANTS))
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args()
    subjects = [(int(x.split(":")[0]), float(x.split(":")[1])) for x in args.subjects]
    t0, load0 = time.time(), os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        jobs = [(sd, h, lv, tmp, args.variants) for lv in args.levels for sd, h in subjects]
        results = map_jobs(_one, jobs, args.jobs)
    print(f"subjects {' '.join(args.subjects)}; {len(jobs)} sessions in {time.time() - t0:.0f} s, load average "
          f"{load0:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    names = ["reference"] + list(args.variants)
    for lv in args.levels:
        pool = {n: defaultdict(list) for n in names}
        for (_s, _h, l2), res, _ in results:
            if l2 == lv:
                for n in names:
                    for k in THUMB:
                        pool[n][k].append(res[n][k])
        print(f"\n### {lv}: thumb RMS (deg), pooled\n")
        print("| column | " + " | ".join(names) + " |")
        print("|" + "---|" * (1 + len(names)))
        for k in THUMB:
            print(f"| {k} | " + " | ".join(f"{rms(np.concatenate(pool[n][k])):.2f}" for n in names) + " |")
        print("| thumb pooled | " + " | ".join(
            f"{rms(np.concatenate([np.concatenate(pool[n][k]) for k in THUMB])):.2f}" for n in names) + " |")
        for (sd, h, l2), res, secs in results:
            if l2 == lv:
                print(f"- seed {sd}, {h:.0f} mm, IP: " + ", ".join(f"{n} {rms(res[n]['thumb_ip_fe']):.2f}" for n in names)
                      + "; s: " + ", ".join(f"{secs[n]:.1f}" for n in secs))


if __name__ == "__main__":
    main()
