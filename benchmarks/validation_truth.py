"""How honest is the glove's validation figure? The reported validation RMS against the glove's true RMS error.

`handcal process` validates the calibrated glove on the held-out validation takes against a validator: the
reference angles (the paper's method) and the best angles the session supports (`best_angles`). The figure
it reports is RMS(validator - glove); what the operator wants to know is RMS(truth - glove), which only the
simulator knows. On the subjects of `accuracy_levels.py` (a child's 140 mm to a large adult's 230 mm), each
simulated at the nominal and the noisy level without label swaps, every session is processed in this process
(`process_session`, the default options: calibrated against the reference (--fingers best: the fingers against
the best angles), validated against both) and the
calibration applied to the validation takes' raw glove files as `handcal apply` does; its error against the
simulator's truth is the glove's true error. Per sensor (and the DIPs the glove infers): the true RMS, the
reported RMS with each validator, and the gap |reported - true|, pooled over the subjects; per level the mean
and worst gap, and the verdict's colours with each validator. Degrees.

    .venv/bin/python benchmarks/validation_truth.py [--subjects 0:140 1:170 2:190 3:210 4:230]
                                                    [--levels nominal noisy] [--jobs 1] [--fingers best]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import errors, map_levels, read_angle_csv  # noqa: E402
from accuracy_levels import DEFAULT_SUBJECTS, simulate  # noqa: E402

VALIDATORS = ("reference", "best")


def evaluate(job) -> dict:
    """{"rows": {column: {"truth": rms, "reference": rms, "best": rms}}, "verdict": {validator: colours}, "s": t}."""
    seed, hand, skin, work, fingers = job
    from handcal.calibration.checks.verdict import review_verdict
    from handcal.calibration.glove.apply import apply_calibration
    from handcal.calibration.pipeline import ProcessOptions, process_session
    from handcal.devices.files.session_io import load_session, load_trial_glove

    session_dir = simulate(seed, hand, skin, 0.0, Path(work))
    t0 = time.perf_counter()
    result = process_session(session_dir, ProcessOptions(calibrate_against={"fingers": fingers, "thumb": "reference"}))
    dt = time.perf_counter() - t0
    cal = result.calibration
    session = load_session(session_dir)
    truth_dir = Path(str(session_dir) + ".truth")
    true_err: dict[str, list] = defaultdict(list)
    for t in session.trials:
        if not t.validation or not t.glove:
            continue
        table, _ = apply_calibration(cal, load_trial_glove(session, t), source=t.name)
        tt, truth = read_angle_csv(truth_dir / f"{t.name}.angles.csv")
        est = {c: table.column(c) for c in table.columns}
        for c, d in errors(table.time_s, est, tt, truth).items():
            true_err[c].append(d)
    rows = {}
    for key in result.validation["reference"]:
        col = cal["sensors"][key]["angle"] if key in cal["sensors"] else key
        d = np.concatenate(true_err.get(col, [np.zeros(0)]))
        if d.size == 0:
            continue
        rows[col] = {"truth": float(np.sqrt(np.mean(d * d)))}
        for v in VALIDATORS:
            st = result.validation.get(v, {}).get(key)
            rows[col][v] = np.nan if st is None else st.rms_deg
    verdicts = {}
    for v in VALIDATORS:
        r = dataclasses.replace(result, validated_against=v)
        verdicts[v] = [s.colour for s in review_verdict(r).sensors]
    return {"rows": rows, "verdict": verdicts, "s": dt, "label": f"{seed}:{hand:g} {skin}"}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=list(DEFAULT_SUBJECTS), metavar="SEED:HAND_MM")
    ap.add_argument("--levels", nargs="+", default=["nominal", "noisy"], choices=("nominal", "noisy"))
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--fingers", choices=("reference", "best"), default="reference",
                    help="the angles the finger sensors are calibrated against (default: reference, as process)")
    args = ap.parse_args()
    print(f"# {time.strftime('%Y-%m-%d %H:%M')} load average {os.getloadavg()[0]:.2f} "
          f"{os.getloadavg()[1]:.2f}; subjects {' '.join(args.subjects)}; fingers calibrated against {args.fingers}")
    by_level = map_levels(evaluate, args.levels, args.subjects, (args.fingers,), args.jobs, "valtruth_")
    for skin, res in by_level.items():
        cols = list(dict.fromkeys(c for r in res for c in r["rows"]))
        print(f"\n## {skin}: RMS (deg) pooled over {len(res)} subjects; gap = |reported - true| per subject, mean")
        print("| column | glove true | reported vs reference | gap | reported vs best | gap |")
        print("|---|---|---|---|---|---|")
        gaps = {v: [] for v in VALIDATORS}
        signed = {v: [] for v in VALIDATORS}
        for c in cols:
            per = [r["rows"][c] for r in res if c in r["rows"]]
            pooled = {k: float(np.sqrt(np.nanmean([p[k] ** 2 for p in per]))) for k in ("truth", *VALIDATORS)}
            g = {v: [abs(p[v] - p["truth"]) for p in per] for v in VALIDATORS}
            for v in VALIDATORS:
                gaps[v] += g[v]
                signed[v] += [p[v] - p["truth"] for p in per]
            print(f"| {c} | {pooled['truth']:.2f} | {pooled['reference']:.2f} | {np.nanmean(g['reference']):.2f} | "
                  f"{pooled['best']:.2f} | {np.nanmean(g['best']):.2f} |")
        for v in VALIDATORS:
            a, s = np.asarray(gaps[v]), np.asarray(signed[v])
            print(f"- validated against {v}: gap mean {np.nanmean(a):.2f}, median {np.nanmedian(a):.2f}, worst "
                  f"{np.nanmax(a):.2f}; reported - true mean {np.nanmean(s):+.2f} (over {a.size} sensor-subjects)")
        for v in VALIDATORS:
            counts = defaultdict(int)
            for r in res:
                for col in r["verdict"][v]:
                    counts[col] += 1
            print(f"- verdict against {v}: " + ", ".join(f"{k} {counts[k]}" for k in ("green", "amber", "red")))
        print("- process_session s: " + ", ".join(f"{r['label']} {r['s']:.1f}" for r in res))
    print(json.dumps({"load_end": os.getloadavg()}))


if __name__ == "__main__":
    main()
