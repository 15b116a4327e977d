"""The glove's DIP coupling fitted on the reference angles or on the mean of the reference and `best`.

The glove has no DIP sensor: `apply` infers each finger's DIP from the calibrated PIP through the calibration's
`dip_coupling`. This processes each simulated session twice on the same files, `ProcessOptions(glove_coupling=
"reference")` (the session's coupling as `personalise` fits it on the reference angles) and `"reference+best"`
(the default since 2026-12-24: refitted on the per-sample mean of the reference and the best angles of the
coupling's takes), applies each calibration to the validation takes' glove files and prints the glove's RMS
against the simulator's truth per column, pooled, per subject, and the CPU time of `process_session`.

    .venv/bin/python benchmarks/glove_coupling.py [--subjects 0:140 1:170 2:190 3:210 4:230] \\
        [--levels nominal noisy] [--jobs 2]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import map_levels, print_glove_table  # noqa: E402
from accuracy_levels import DEFAULT_SUBJECTS, simulate  # noqa: E402
from glove_oracle import glove_errors, truth_tables  # noqa: E402

VARIANTS = ("reference", "reference+best")


def _job(job) -> dict:
    seed, hand, level, work = job
    from handcal.calibration.pipeline import ProcessOptions, process_session

    session = simulate(seed, hand, level, 0.0, Path(work))
    truth = truth_tables(session)
    out = {"label": f"{seed}:{hand:g}", "sq": {}, "cpu_s": {}}
    for v in VARIANTS:
        t0 = time.process_time()
        res = process_session(session, ProcessOptions(glove_coupling=v))
        out["cpu_s"][v] = time.process_time() - t0
        out["sq"][v] = {c: (float(np.sum(d * d)), int(d.size)) for c, d in
                        glove_errors(session, res.calibration, truth).items()}
    return out


def _rms(rows, variant, cols) -> float:
    s = sum(r["sq"][variant][c][0] for r in rows for c in cols if c in r["sq"][variant])
    n = sum(r["sq"][variant][c][1] for r in rows for c in cols if c in r["sq"][variant])
    return float(np.sqrt(s / n)) if n else float("nan")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=list(DEFAULT_SUBJECTS), metavar="SEED:HAND_MM")
    ap.add_argument("--levels", nargs="+", default=["nominal", "noisy"], choices=["nominal", "noisy"])
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    import os

    t0 = time.perf_counter()
    print(f"# {time.strftime('%Y-%m-%d %H:%M')} load average {os.getloadavg()[0]:.1f}; "
          f"subjects {' '.join(args.subjects)}")
    res = map_levels(_job, args.levels, args.subjects, (), args.jobs, "glove_coupling_")
    for level, rows in res.items():
        cols = list(rows[0]["sq"][VARIANTS[0]])
        fingers = [c for c in cols if not c.startswith("thumb")]
        print(f"\n## {level}: glove RMS against the truth (deg), pooled over {len(rows)} subjects\n")
        print_glove_table(cols, VARIANTS, lambda v, cs, rows=rows: _rms(rows, v, cs))
        print("\nper subject, glove fingers: " + ", ".join(
            f"{r['label']} " + " / ".join(f"{_rms([r], v, fingers):.2f}" for v in VARIANTS) for r in rows))
        print("process_session CPU s, mean: " + " / ".join(
            f"{np.mean([r['cpu_s'][v] for r in rows]):.1f}" for v in VARIANTS))
    print(f"\n# {time.perf_counter() - t0:.0f} s; load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
