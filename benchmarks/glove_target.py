"""Which angles to calibrate the glove's fingers against: the glove's TRUE error per column for each target.

`process --fingers reference|best|reference+best` fits the finger sensors to the reference method's angles, to the
best angles the session supports (`best_angles`: the reference's finger MCP f-e, PIP, DIP and thumb IP refitted over
each take, every other column the reference's) or to their mean. Each subject of `accuracy_levels.py` is simulated once per level (no label
swaps) and processed once per target in this process (`process_session`, the thumb against the reference, validated
against the reference only, which changes no fit); the calibration is applied to the validation takes' raw glove
files as `handcal apply` does and compared with the simulator's truth. Printed per level: RMS (deg) per glove column
pooled over the subjects, the fingers and the thumb pooled, per subject the fingers, the lag, the seconds.
Choose on subjects drawn with other seeds than the benchmark's five (e.g. `--subjects 5:150 6:200 7:170 8:220`).

    .venv/bin/python benchmarks/glove_target.py [--subjects 0:140 1:170 2:190 3:210 4:230] [--levels nominal noisy]
                                                [--targets reference best reference+best] [--jobs 1]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import errors, map_levels, print_glove_table, read_angle_csv  # noqa: E402
from accuracy_levels import DEFAULT_SUBJECTS, simulate  # noqa: E402


def evaluate(job) -> dict:
    """{"label", "skin", "targets": {target: {"sq": {column: [sum of squared errors, n]}, "lag_s", "s"}}}."""
    seed, hand, skin, work, targets, drifts = job
    from handcal.calibration.glove.apply import apply_calibration
    from handcal.calibration.pipeline import ProcessOptions, process_session
    from handcal.devices.files.session_io import load_session, load_trial_glove

    session_dir = simulate(seed, hand, skin, 0.0, Path(work))
    session = load_session(session_dir)
    truth_dir = Path(str(session_dir) + ".truth")
    out = {}
    for target, drift in ((t, d) for t in targets for d in drifts):
        t0 = time.perf_counter()
        result = process_session(session_dir, ProcessOptions(
            calibrate_against={"fingers": target, "thumb": "reference"}, validate_against="reference",
            target_drift=drift == "on"))
        dt = time.perf_counter() - t0
        err: dict[str, list] = defaultdict(list)
        for t in session.trials:
            if t.validation and t.glove:
                table, _ = apply_calibration(result.calibration, load_trial_glove(session, t), source=t.name)
                tt, truth = read_angle_csv(truth_dir / f"{t.name}.angles.csv")
                for c, d in errors(table.time_s, {c: table.column(c) for c in table.columns}, tt, truth).items():
                    err[c].append(d)
        out[label(target, drift)] = {"sq": {c: [float(sum(np.sum(x * x) for x in v)), int(sum(x.size for x in v))]
                              for c, v in err.items()}, "lag_s": result.lag_s, "s": dt}
    return {"label": f"{seed}:{hand:g}", "skin": skin, "targets": out}


def label(target: str, drift: str) -> str:
    """A run's column: the target, `/drift` when fitted with the target's slow drift per take (`--target-drift on`)."""
    return target + ("/drift" if drift == "on" else "")


def pooled(res, target, cols) -> float:
    s = sum(r["targets"][target]["sq"][c][0] for r in res for c in cols if c in r["targets"][target]["sq"])
    n = sum(r["targets"][target]["sq"][c][1] for r in res for c in cols if c in r["targets"][target]["sq"])
    return float(np.sqrt(s / n)) if n else float("nan")


def main():
    from handcal.calibration.angles.methods import CALIBRATION_TARGETS

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=list(DEFAULT_SUBJECTS), metavar="SEED:HAND_MM")
    ap.add_argument("--levels", nargs="+", default=["nominal", "noisy"], choices=("nominal", "noisy"))
    ap.add_argument("--targets", nargs="+", default=["reference", "best", "reference+best"],
                    choices=CALIBRATION_TARGETS)
    ap.add_argument("--target-drift", nargs="+", default=["off"], choices=("off", "on"),
                    help="fit the glove without (off) and/or with (on) each target's slow drift per take "
                         "(ProcessOptions.target_drift), every one on the same simulated sessions")
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args()
    runs = [label(t, d) for t in args.targets for d in args.target_drift]
    t0 = time.perf_counter()
    print(f"# {time.strftime('%Y-%m-%d %H:%M')} load average {os.getloadavg()[0]:.2f}; subjects "
          f"{' '.join(args.subjects)}; finger targets {' '.join(args.targets)}")
    by_level = map_levels(evaluate, args.levels, args.subjects, (args.targets, args.target_drift), args.jobs,
                          "glovetarget_")
    for skin, res in by_level.items():
        cols = list(dict.fromkeys(c for r in res for c in r["targets"][runs[0]]["sq"]))
        fingers = [c for c in cols if not c.startswith("thumb")]
        print(f"\n## {skin}: glove RMS against the truth (deg), pooled over {len(res)} subjects")
        print_glove_table(cols, runs, lambda t, cs, res=res: pooled(res, t, cs))
        for r in res:
            print(f"- {r['label']}: fingers " + ", ".join(f"{t} {pooled([r], t, fingers):.2f}" for t in runs)
                  + "; lag ms " + " / ".join(f"{1000 * r['targets'][t]['lag_s']:.1f}" for t in runs)
                  + "; s " + " / ".join(f"{r['targets'][t]['s']:.0f}" for t in runs))
    print(f"\n# {time.perf_counter() - t0:.0f} s; load average at the end {os.getloadavg()[0]:.2f}")
    print(json.dumps({"load_end": os.getloadavg()}))


if __name__ == "__main__":
    main()
