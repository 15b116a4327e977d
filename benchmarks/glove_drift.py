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

--subjects SEED:HAND_MM ... [--levels nominal noisy]: instead, the benchmark subjects (`accuracy_levels.py`'s
sessions, the warm-up drawn as `handcal simulate` draws it), each processed three times: the drift modelled
(on), only reported (off), and modelled from same-pose points picked and carried to the zero pose with the
simulator's true angles in place of the reference (truth; benchmark-side, what better same-pose moments
could give). Glove RMS per column on the session's validation takes (`apply`, as `accuracy_levels.py`), and
per session what the model made of the simulated warm-up: each sensor's move between its first and last
point (true / estimated), how far `refer`'s correction over the calibration and the validation takes is
from the true warm-up's (counts, a constant removed), the points' scatter about the true warm-up, and how
far each point is from the one the truth's angles give (its pose error).
"""
from __future__ import annotations

import argparse
import dataclasses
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


# ---------------------------------------------------------------- the benchmark subjects, per column
def _truth_tables(pairs, truth_dir):
    """The same pairs with each take's reference table replaced by the simulator's truth (benchmark-side)."""
    out = []
    for name, glove, table in pairs:
        tt, tr = read_angle_csv(truth_dir / f"{name}.angles.csv")
        vals = np.column_stack([np.interp(table.time_s, tt, tr[c]) if c in tr else np.full(len(table.time_s), np.nan)
                                for c in table.columns])
        out.append((name, glove, dataclasses.replace(table, values=vals)))
    return out


def evaluate_columns(job) -> dict:
    """One benchmark subject (seed, hand mm, level): glove errors per column with the drift modelled and only
    reported, and what the drift model saw against the simulator's warm-up (benchmark-side only)."""
    seed, hand, level, work = job
    import handcal.calibration.glove.drift as drift_mod
    from handcal.calibration.pipeline import ProcessOptions, process_session
    from handcal.devices.files.glove_csv import read_glove_csv

    from accuracy_levels import simulate

    folder = simulate(seed, hand, level, 0.0, Path(work))
    truth_dir = Path(str(folder) + ".truth")
    geo = json.loads((truth_dir / "geometry.json").read_text())
    meta = json.loads((folder / "session.json").read_text())
    wu = geo["warmup"]
    first = min(t["session_clock_start_s"] for t in geo["trials"].values())
    d_true, tau_true = np.asarray(wu["d_counts"]), np.asarray(wu["tau_s"])
    true_off = lambda s, t: float(d_true[wu["sensors"].index(s)] * (1 - np.exp(-(np.asarray(t) + first)
                                                                            / tau_true[wu["sensors"].index(s)])))
    seen = {}
    orig = drift_mod.same_pose_points

    def spy(pairs, starts, gcal, lag_s, static_names=()):
        if seen.get("oracle"):      # the truth's angles pick and carry the same-pose moments (benchmark-side)
            return orig(_truth_tables(pairs, truth_dir), starts, gcal, lag_s, static_names)
        pts = orig(pairs, starts, gcal, lag_s, static_names)
        seen.update(pairs=pairs, starts=starts, gcal=gcal, lag_s=lag_s, statics=static_names, pts=pts)
        return pts

    res = {"seed": seed, "hand": hand, "level": level, "amplitude_counts": wu["amplitude_counts"],
           "tau_true_s": wu["tau_glove_s"], "first_take_s": first}
    drift_mod.same_pose_points = spy
    try:
        for mode, model in (("on", True), ("off", False), ("truthpose", True)):
            seen["oracle"] = mode == "truthpose"
            r = process_session(folder, ProcessOptions(model_drift=model))
            cal = r.calibration
            errs = {}
            for trial in meta["trials"]:
                if trial.get("validation") and trial.get("glove"):
                    g = read_glove_csv(folder / trial["glove"])
                    tt, tr = read_angle_csv(truth_dir / f"{trial['name']}.angles.csv")
                    _pool(errs, _glove_errors(cal, g, tt, tr))
            res[mode] = {k: np.concatenate(v) for k, v in errs.items()}
            res[f"{mode}_drift"] = cal.get("glove_drift", {})
    finally:
        drift_mod.same_pose_points = orig
    # what the model estimated vs the simulated drift, per sensor, and its points' pose against the truth
    gd = drift_mod.fit_drift(seen["pts"], seen["starts"], None)
    tpts = orig(_truth_tables(seen["pairs"], truth_dir), seen["starts"], seen["gcal"], seen["lag_s"], seen["statics"])
    gd_truth = drift_mod.fit_drift(tpts, seen["starts"], None)
    val = [n for n, t in seen["starts"].items() if n not in {p[0] for p in seen["pairs"]}]
    tv = np.array([seen["starts"][n] for n in val])
    tc = np.array([seen["starts"][p[0]] + float(np.median(p[1].time_s)) for p in seen["pairs"]
                   if p[0] in seen["starts"]])
    per = {}
    for s, d in gd.sensors.items():
        t_pts = np.array([q[1] for q in d.points])
        # the correction `refer` applies between the validation takes and the reference, against the truth's
        est = gd.reference_offset(s) - gd.offset(s, tv) if gd.modelled else np.zeros_like(tv)
        t_ref = gd.span_s[1] if gd.refers_to != "settled" else 1e9
        tru = np.array([true_off(s, t_ref) - true_off(s, t) for t in tv])
        # ... and over the calibration takes (what the second fit sees), each take at its middle
        est_c = gd.reference_offset(s) - gd.offset(s, tc) if gd.modelled else np.zeros_like(tc)
        tru_c = np.array([true_off(s, t_ref) - true_off(s, t) for t in tc])
        dc = est_c - tru_c - np.mean(est_c - tru_c)
        # the points' pose error: the same takes' points with the truth's angles picking and carrying the moments
        mine = {q[0]: q[2] for q in seen["pts"].get(s, [])}
        oracle = {q[0]: q[2] for q in tpts.get(s, [])}
        common = [n for n in mine if n in oracle]
        pe = np.array([mine[n] - oracle[n] for n in common])
        # the points' scatter about the true warm-up (after one constant per kind)
        resid = np.array([q[2] - true_off(s, q[1]) for q in seen["pts"].get(s, [])])
        per[s] = {"true_moved": true_off(s, t_pts.max()) - true_off(s, t_pts.min()) if t_pts.size else float("nan"),
                  "est_moved": d.moved_counts, "found": d.found, "slope": d.slope_deg_per_count,
                  "val_true": tru.tolist(), "val_est": est.tolist(),
                  "val_err_counts": float(np.sqrt(np.mean((est - tru - np.mean(est - tru)) ** 2))) if tv.size else 0,
                  "true_spread": float(np.ptp(tru)) if tv.size else 0.0,
                  "cal_true_sd": float(np.std(tru_c)), "cal_err_counts": float(np.sqrt(np.mean(dc ** 2))),
                  "pose_err_counts": float(np.sqrt(np.mean((pe - pe.mean()) ** 2))) if pe.size else float("nan"),
                  "pts_resid": float(np.std(resid)) if resid.size else float("nan"),
                  "n_points": len(d.points), "n_oracle": len(tpts.get(s, []))}
    res["per_sensor"] = per
    res["fit"] = {"tau": gd.tau_s, "tau_range": gd.tau_range_s, "refers_to": gd.refers_to, "found": gd.found,
                  "tau_truthpose": gd_truth.tau_s, "found_truthpose": gd_truth.found,
                  "refers_truthpose": gd_truth.refers_to}
    return res


def columns_main(args):
    import os

    from _common import map_jobs

    t0, load0 = time.time(), os.getloadavg()[0]
    specs = [(int(s.split(":")[0]), float(s.split(":")[1])) for s in args.subjects]
    with tempfile.TemporaryDirectory(prefix="handcal-drift-") as work:
        jobs = [(s, h, lv, work) for lv in args.levels for s, h in specs]
        results = map_jobs(evaluate_columns, jobs, args.jobs)
    print(f"subjects {' '.join(args.subjects)}, levels {' '.join(args.levels)}: {len(jobs)} sessions x 2 in "
          f"{time.time() - t0:.0f} s, load average {load0:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    rms = lambda d: float(np.sqrt(np.mean(d ** 2))) if d.size else float("nan")
    for lv in args.levels:
        rs = [r for r in results if r["level"] == lv]
        pooled = {m: {} for m in ("on", "off", "truthpose")}
        for r in rs:
            for m in pooled:
                _pool(pooled[m], r[m])
        pooled = {m: {k: np.concatenate(v) for k, v in c.items()} for m, c in pooled.items()}
        print(f"\n### {lv}: glove RMS (deg) against the truth, validation takes, drift modelled (on) / "
              f"reported only (off) / with the truth's angles picking the same-pose moments (truth)\n")
        print("| column | " + " | ".join(f"{r['seed']}:{r['hand']:.0f} on / off / truth" for r in rs)
              + " | pooled on / off / truth |")
        print("|" + "---|" * (len(rs) + 2))
        for k in sorted(pooled["on"]):
            cells = [f"{rms(r['on'][k]):.2f} / {rms(r['off'][k]):.2f} / {rms(r['truthpose'][k]):.2f}" for r in rs]
            print(f"| {k} | " + " | ".join(cells) + f" | {rms(pooled['on'][k]):.2f} / {rms(pooled['off'][k]):.2f}"
                  f" / {rms(pooled['truthpose'][k]):.2f} |")
        for label, digits in (("fingers", FINGERS), ("thumb", ("thumb",))):
            cells = [f"{_group_rms(r['on'], digits):.2f} / {_group_rms(r['off'], digits):.2f} / "
                     f"{_group_rms(r['truthpose'], digits):.2f}" for r in rs]
            print(f"| **{label}** | " + " | ".join(cells)
                  + f" | {_group_rms(pooled['on'], digits):.2f} / {_group_rms(pooled['off'], digits):.2f}"
                    f" / {_group_rms(pooled['truthpose'], digits):.2f} |")
    print("\n### Per session: the simulated warm-up and what the drift model made of it (benchmark-side)\n")
    for r in results:
        f = r["fit"]
        print(f"\n{r['seed']}:{r['hand']:.0f} {r['level']}: simulated largest move {r['amplitude_counts']:.0f} counts, "
              f"tau {r['tau_true_s']:.0f} s, first take {r['first_take_s']:.0f} s after donning; fitted tau "
              f"{f['tau']:.0f} s ({f['tau_range'][0]:.0f}-{f['tau_range'][1]:.0f}), found {f['found']}, refers to "
              f"{f['refers_to']}; with the truth's pose: tau {f['tau_truthpose']:.0f} s, found {f['found_truthpose']}")
        print("| sensor | points | moved true / est (counts) | deg/count | calibration takes: true SD / "
              "correction error | validation: true spread / correction error | point scatter about truth | "
              "pose error of points (counts) |")
        print("|---|---|---|---|---|---|---|---|")
        for s, p in r["per_sensor"].items():
            print(f"| {s} | {p['n_points']} ({p['n_oracle']}) | {p['true_moved']:+.1f} / {p['est_moved']:+.1f}"
                  f"{' *' if p['found'] else ''} | {p['slope']:.3f} | {p['cal_true_sd']:.1f} / {p['cal_err_counts']:.1f} | "
                  f"{p['true_spread']:.1f} / {p['val_err_counts']:.1f} | "
                  f"{p['pts_resid']:.1f} | {p['pose_err_counts']:.1f} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4, 5])
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--subjects", nargs="+", default=None, metavar="SEED:HAND_MM",
                    help="instead: the benchmark subjects (accuracy_levels' sessions, warm-up drawn), per column, "
                         "drift modelled and only reported, and what the model made of the simulated warm-up")
    ap.add_argument("--levels", nargs="+", default=["nominal", "noisy"], choices=("nominal", "noisy"))
    args = ap.parse_args(argv)
    if args.subjects:
        return columns_main(args)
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
