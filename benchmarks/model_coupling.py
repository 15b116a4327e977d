"""The hand model's own DIP–PIP coupling (the IK's and the live angles' DIP) fitted on the reference, `best` or their mean.

Decision script: nothing here is used by an estimator. The personalised model carries one DIP–PIP curve per
finger (`personalise`: fitted on the reference angles of the flexion take, `coupling`; the MCP-held one on the
pip_dip_fe take, `coupling_held`). The one-marker IK (`handcal angles --method ik`, `ik_angles`/`ik_robust`)
and the live angles of the reduced marker set (`live_angles`, the wizard's plot after processing:
`LiveAngleEstimator(coupling=fitted_coupling(result.personalised))`) infer DIP from PIP through it. For each
subject and level the session is simulated (`handcal simulate --nominal --hand-length H --skin LEVEL`),
personalised, its reference angles computed and `best` read with the session's coupling on every take
(`session_best_angles(coupling_refit=False)`: the first pass `process` pays), then the model's coupling is

    reference   as `personalise` fits it (as shipped)
    best        refitted on `best`'s angles of the coupling's takes (`best_angles.refitted_coupling` on the first
                pass, as `session_best_angles(coupling_refit=True)` builds `best`'s second prior)
    mean        the glove's (`pipeline.glove_coupling`: per sample the mean of the reference and `best`); the
                MCP-held curve refitted on the same mean of the pip_dip_fe take (`refitted_coupling`)

and the IK (every take, `trial_angles(..., "ik")`) and the live angles (every non-static take, the reduced set:
`live_angles_of` with `LiveGeometry.from_session(session, "ik")` and the variant's coupling) read again. Only what
a session has goes into the fits; the simulator's truth only scores. RMS of estimate − truth (degrees) over
every non-static take: fingers pooled, DIP per finger, the worst finger column.

    .venv/bin/python benchmarks/model_coupling.py [--subjects 5:150 6:200 7:170 8:220] [--levels nominal noisy]
                                                  [--jobs 1]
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

VARIANTS = ("reference", "best", "mean")
METHODS = ("ik", "live")
HELD_OUT = ("5:150", "6:200", "7:170", "8:220")


def with_model_coupling(pers, free: dict, held: dict):
    """`pers` (a copy) whose model carries `free` {finger: CouplingFit} (as `personalise._with_coupling` writes
    it) and whose MCP-held coupling is `held` (the pip_dip_fe takes' IK, `ik_angles.model_for_kind`)."""
    model = pers.model
    for f, fit in free.items():
        model = model.with_finger(f, provenance=fit.provenance_, coupling=fit.curve_.ratio, coupling_curve=fit.curve_)
    return dataclasses.replace(pers, model=model, coupling=dict(free), coupling_held=dict(held),
                               provenance={**pers.provenance, **{f"{f}.coupling": c.provenance_ for f, c in free.items()}})


def couplings(s, pers, ref: dict, best: dict) -> dict:
    """{variant: (free, held)} of the model's coupling (see the module doc)."""
    from handcal.calibration.angles.best_angles import refitted_coupling
    from handcal.calibration.pipeline import glove_coupling
    from handcal.core.trial_kinds import COUPLING_SOURCES, EXTENDED_KINDS

    trials = [(t.name, t.kind) for t in s.trials if not t.validation and t.name in ref]
    own = {n for n, k in trials if k in COUPLING_SOURCES}
    anchors = {n: ref[n] for n, k in trials if k in EXTENDED_KINDS}
    pb = refitted_coupling(s, pers, {**anchors, **{n: best[n] for n in own}})

    def mean(r, b):
        return dataclasses.replace(r, values=0.5 * (r.values + b.values), flags=r.flags | b.flags)

    pm = refitted_coupling(s, pers, {**anchors, **{n: mean(ref[n], best[n]) for n in own}})
    glove = glove_coupling(s, pers, ref, best)
    return {"reference": (pers.coupling, pers.coupling_held), "best": (pb.coupling, pb.coupling_held),
            "mean": (glove, pm.coupling_held)}


def live_tables(s, pers, free: dict) -> dict:
    """{take: AngleTable} of the reduced set's live angles with the model's coupling `free` (CouplingFit)."""
    from handcal.calibration.live.live_angles import LiveGeometry, live_angles_of
    from handcal.devices.files.session_io import load_trial_markers

    geo = LiveGeometry.from_session(s, "ik", personalised=pers).with_coupling({f: c.curve_ for f, c in free.items()})
    sub = s.subject
    return {t.name: live_angles_of(load_trial_markers(s, t), sub.hand_length_mm, sub.palm_width_mm, sub.side, geo)
            for t in s.trials if t.markers and t.kind != "static"}


def _job(job) -> dict:
    seed, hand, level, work = job
    from handcal.calibration.angles.best_angles import session_best_angles
    from handcal.calibration.angles.session_angles import trial_angles
    from handcal.calibration.personalised.personalise import personalise
    from handcal.devices.files.session_io import load_session

    folder = simulate(seed, hand, level, 0.0, Path(work))
    s = load_session(folder)
    pers = personalise(s)
    ref = trial_angles(s, "reference", personalised=pers)
    t0 = time.process_time()
    best = session_best_angles(s, pers, ref, coupling_refit=False)
    secs = {"best": time.process_time() - t0}
    out = {"label": f"{seed}:{hand:g}", "err": {}, "secs": secs, "c45": {}}
    t0 = time.process_time()
    cs = couplings(s, pers, ref, best)
    secs["refits"] = time.process_time() - t0
    for v, (free, held) in cs.items():
        p = with_model_coupling(pers, free, held)
        t0 = time.process_time()
        out["err"][("ik", v)] = _errors(trial_angles(s, "ik", personalised=p), folder)
        secs[f"ik {v}"] = time.process_time() - t0
        t0 = time.process_time()
        out["err"][("live", v)] = _errors(live_tables(s, pers, free), folder)
        secs[f"live {v}"] = time.process_time() - t0
        out["c45"][v] = {f: float(np.rad2deg(free[f].curve_(np.deg2rad(45.0)))) for f in FINGERS}
    return out


def worst(cols: dict) -> tuple[float, str]:
    k = max((k for k in cols if k.split("_")[0] in FINGERS), key=lambda k: rms(cols[k]))
    return rms(cols[k]), k


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=list(HELD_OUT), metavar="SEED:HAND_MM")
    ap.add_argument("--levels", nargs="+", default=["nominal", "noisy"], choices=["nominal", "noisy"])
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    res = map_levels(_job, args.levels, args.subjects, (), args.jobs, "model_coupling_")
    print_timed_header(t0, load0, args.subjects)
    keys = [(m, v) for m in METHODS for v in VARIANTS]
    for level, rows in res.items():
        pools = pool_errors(rows, keys)
        print(f"\n## {level}: RMS against the truth (deg), pooled over {len(rows)} subjects\n")
        print("| | " + " | ".join(f"{m} {v}" for m, v in keys) + " |")
        print("|---" * (len(keys) + 1) + "|")
        print("| **fingers pooled** | " + " | ".join(f"**{group(pools[k], FINGERS):.2f}**" for k in keys) + " |")
        for name, suffix in (("PIP pooled", "_pip_fe"), ("DIP pooled", "_dip_fe"), ("MCP f-e pooled", "_mcp_fe")):
            print(f"| {name} | " + " | ".join(f"{rms(np.concatenate([d for c, d in pools[k].items() if c.endswith(suffix) and c.split('_')[0] in FINGERS])):.2f}" for k in keys) + " |")
        for f in FINGERS:
            print(f"| {f} DIP | " + " | ".join(f"{rms(pools[k][f'{f}_dip_fe']):.2f}" for k in keys) + " |")
        print("| worst finger column | " + " | ".join("{:.2f} ({})".format(*worst(pools[k])) for k in keys) + " |")
        for m in METHODS:
            print(f"\nper subject, {m} fingers (" + " / ".join(VARIANTS) + "): " + ", ".join(
                f"{r['label']} " + " / ".join(f"{group(r['err'][(m, v)], FINGERS):.2f}" for v in VARIANTS)
                for r in rows))
        print("DIP at PIP 45 deg per finger (" + " / ".join(VARIANTS) + "): " + "; ".join(
            f"{r['label']} " + ", ".join(f"{f[0]} " + "/".join(f"{r['c45'][v][f]:.1f}" for v in VARIANTS)
                                         for f in FINGERS) for r in rows))
        secs = sorted({k for r in rows for k in r["secs"]})
        print("CPU s per session, mean: " + ", ".join(f"{k} {np.mean([r['secs'][k] for r in rows]):.1f}"
                                                      for k in secs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
