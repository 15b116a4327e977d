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

import sys
import time
from pathlib import Path


sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import (map_levels, pooled_rms, print_glove_table, print_per_subject, print_run_footer,  # noqa: E402
                     print_run_header, squared_errors, glove_parser)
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
        out["sq"][v] = squared_errors(glove_errors(session, res.calibration, truth))
    return out


def main(argv=None) -> int:
    ap = glove_parser(__doc__, DEFAULT_SUBJECTS)
    args = ap.parse_args(argv)

    t0 = print_run_header(args.subjects)
    res = map_levels(_job, args.levels, args.subjects, (), args.jobs, "glove_coupling_")
    for level, rows in res.items():
        cols = list(rows[0]["sq"][VARIANTS[0]])
        fingers = [c for c in cols if not c.startswith("thumb")]
        print(f"\n## {level}: glove RMS against the truth (deg), pooled over {len(rows)} subjects\n")
        print_glove_table(cols, VARIANTS, lambda v, cs, rows=rows: pooled_rms(rows, v, cs))
        print_per_subject(rows, VARIANTS, fingers)
    print_run_footer(t0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
