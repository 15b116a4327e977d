"""The glove as it warms: accuracy with and without warm-up drift, and whether the drift is found and said.

For each subject (seed; subjects drawn over the wide range, as `handcal simulate` draws them) two sessions of
the same subject, glove, donning and movements: one whose glove drifts (its largest sensor's move drawn in
20-60 counts, settling with a time constant drawn in 2-10 min, on the 15-20 min session clock) and one whose
glove does not. Each is processed with the drift modelled (the default) and, for the "before" figures, with
it only reported (`ProcessOptions(model_drift=False)`). Glove RMS (deg) against the simulator's truth:
- `later`: held-out takes of the same donning 40 min after donning (the settled glove; what the calibration
  is used for afterwards): two open/close and two spread takes;
- `in-session`: the session's own validation takes through `apply` (raw counts as recorded, mid-warm-up).
Found = `glove_drift.found`; said = a drift line among the run's warnings (and in the verdict).

    PYTHONPATH=. .venv/bin/python benchmarks/glove_drift.py [--seeds 0 1 2 3 4 5] [--jobs 1]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import errors, read_angle_csv  # noqa: E402
from handcal.hand_model.digits import FINGERS  # noqa: E402

LATER_S = 2400.0                 # held-out takes 40 min after donning
LATER_TAKES = (("flexion", 14.0), ("abad", 14.0), ("flexion", 14.0), ("abad", 14.0))


def _group_rms(errs: dict, digits) -> float:
    ds = [d for k, d in errs.items() if k.split("_")[0] in digits and d.size]
    return float(np.sqrt(np.mean(np.concatenate(ds) ** 2))) if ds else float("nan")


def _pool(into: dict, errs: dict):
    for k, d in errs.items():
        into.setdefault(k, []).append(d)


def _later_takes(seed: int, drift: float, tau: float):
    """[(GloveData, truth time_s, truth {angle: deg})] of held-out takes on the settled glove (same donning)."""
    from handcal.devices.glove import GloveData
    from handcal.devices.glove_5dt import SENSORS_5DT14
    from handcal.devices.simulator import kinematics as kin
    from handcal.devices.simulator.glove_model import GloveModel
    from handcal.devices.simulator.movements import Movement
    from handcal.devices.simulator.subject import VirtualSubject
    from handcal.devices.simulator.tracker_model import frame_times
    from handcal.devices.simulator.warmup import WarmupDrift
    from handcal.hand_model.angles import ANGLE_COLUMNS

    subject = VirtualSubject(seed, nominal=True)
    glove = GloveModel(seed, seed, warmup=WarmupDrift(seed, seed, drift, tau))
    out = []
    for k, (kind, dur) in enumerate(LATER_TAKES):
        rng = np.random.default_rng([seed, k, 9901])
        move = Movement(kind, dur, 90000 + seed * 10 + k, subject)
        tg = glove.sample_times(dur, rng)
        counts, _ = glove.raw(kin.spec_angles(move.angles(tg - glove.lag_s)), rng, t_session=LATER_S + tg)
        t = frame_times(dur)
        truth = kin.spec_angles(move.angles(t))
        out.append((GloveData(tg, SENSORS_5DT14, counts.astype(float), source=f"later{k}"), t,
                    {c: truth[:, j] for j, c in enumerate(ANGLE_COLUMNS)}))
    return out


def _glove_errors(cal, glove, truth_t, truth) -> dict:
    from handcal.calibration.glove.apply import apply_calibration

    table, _ = apply_calibration(cal, glove)
    est = {c: np.asarray(table.values)[:, j] for j, c in enumerate(table.columns)}
    return errors(np.asarray(table.time_s), est, truth_t, truth)


def evaluate(seed: int, work: str) -> dict:
    from handcal.calibration.pipeline import ProcessOptions, process_session
    from handcal.calibration.checks.verdict import review_verdict
    from handcal.devices.files.glove_csv import read_glove_csv
    from handcal.devices.simulator import VirtualSubject, simulate_session

    rng = np.random.default_rng([seed, 4401])
    drift, tau = float(rng.uniform(20.0, 60.0)), float(rng.uniform(120.0, 600.0))
    res = {"seed": seed, "drift_counts": drift, "tau_s": tau}
    for label, amp in (("drift", drift), ("steady", 0.0)):
        folder = Path(work) / f"s{seed}_{label}"
        simulate_session(folder, seed=seed, subject=VirtualSubject(seed, nominal=True), drift=amp, drift_tau_s=tau,
                         overwrite=True)
        meta = json.loads((folder / "session.json").read_text())
        truth_dir = Path(str(folder) + ".truth")
        later = _later_takes(seed, amp, tau)
        for mode, model in (("modelled", True), ("reported", False)):
            t0 = time.perf_counter()
            r = process_session(folder, ProcessOptions(model_drift=model))
            dt = time.perf_counter() - t0
            cal = r.calibration
            lat, ins = {}, {}
            for g, tt, tr in later:
                _pool(lat, _glove_errors(cal, g, tt, tr))
            for trial in meta["trials"]:
                if trial.get("validation"):
                    g = read_glove_csv(folder / trial["glove"])
                    tt, tr = read_angle_csv(truth_dir / f"{trial['name']}.angles.csv")
                    _pool(ins, _glove_errors(cal, g, tt, tr))
            lat = {k: np.concatenate(v) for k, v in lat.items()}
            ins = {k: np.concatenate(v) for k, v in ins.items()}
            gd = cal.get("glove_drift", {})
            v = review_verdict(r)
            said = any(w.topic == "glove drift" for w in r.warnings)
            res[f"{label}/{mode}"] = {
                "later_fingers": _group_rms(lat, FINGERS), "later_thumb": _group_rms(lat, ("thumb",)),
                "session_fingers": _group_rms(ins, FINGERS), "session_thumb": _group_rms(ins, ("thumb",)),
                "found": bool(gd.get("found")), "said": said, "tau_fit_s": gd.get("tau_s"),
                "refers_to": gd.get("refers_to"), "verdict": v.colour, "process_s": dt,
                "moved_max": max((abs(d["moved_counts"] or 0) for d in gd.get("sensors", {}).values()), default=0.0)}
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4, 5])
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="handcal-drift-") as work:
        if args.jobs > 1:
            with ProcessPoolExecutor(args.jobs) as ex:
                results = list(ex.map(evaluate, args.seeds, [work] * len(args.seeds)))
        else:
            results = [evaluate(s, work) for s in args.seeds]
    cols = ("later_fingers", "later_thumb", "session_fingers", "session_thumb")
    print("Glove RMS (deg) against the truth; later = held-out takes on the settled glove, 40 min after donning")
    print(f"{'seed':>4} {'drift':>6} {'tau':>5}  {'session':<16}" + "".join(f"{c:>16}" for c in cols)
          + "   found said refers_to       verdict")
    for r in results:
        for key in ("drift/reported", "drift/modelled", "steady/reported", "steady/modelled"):
            x = r[key]
            print(f"{r['seed']:>4} {r['drift_counts']:>6.0f} {r['tau_s']:>5.0f}  {key:<16}"
                  + "".join(f"{x[c]:>16.2f}" for c in cols)
                  + f"   {'yes' if x['found'] else 'no':>5} {'yes' if x['said'] else 'no':>4} {x['refers_to'] or '':<15} "
                    f"{x['verdict']}")
    print("\nMean over subjects (deg)")
    for key in ("drift/reported", "drift/modelled", "steady/modelled"):
        print(f"  {key:<16}" + "".join(f"{np.mean([r[key][c] for r in results]):>16.2f}" for c in cols))
    print("\nWith drift (modelled) minus the same subject without drift (deg): mean, worst")
    for c in cols:
        d = [r["drift/modelled"][c] - r["steady/modelled"][c] for r in results]
        print(f"  {c:<16} {np.mean(d):+6.2f} {max(d):+6.2f}")
    found = sum(r["drift/modelled"]["found"] and r["drift/modelled"]["said"] for r in results)
    false = sum(r["steady/modelled"]["found"] or r["steady/modelled"]["said"] for r in results)
    print(f"\ndrift found and said in {found} of {len(results)} drifted sessions; found or said in {false} of "
          f"{len(results)} steady sessions")
    print(f"process per session: {np.mean([r[k]['process_s'] for r in results for k in r if '/' in k]):.1f} s; "
          f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
