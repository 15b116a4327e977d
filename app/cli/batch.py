"""`handcal batch STUDY [-o DIR] [--jobs N]` (`docs/study.md`): every session of a study, and its summary.

One progress line per session on stdout as it finishes; DIR/summary.csv and DIR/summary.html at the end
(both or neither). Exit 0 once the summary is written, also when sessions failed (their rows say why, and
a `handcal: warning:` line names them); 2 for bad input (no session under STUDY, DIR inside a session,
a bad --jobs), with nothing written.
"""
from __future__ import annotations

import sys
from pathlib import Path


def batch_command(study: Path, out: Path | None, jobs: int | None) -> int:
    from handcal.calibration.batch import run_batch
    from handcal.calibration.output.batch_summary import summary_csv, summary_html
    from handcal.core.atomic import publish_files

    study = Path(study)
    out = Path(out) if out is not None else study.resolve().parent / (study.resolve().name + ".batch")

    def say(line: str) -> None:
        print(line, flush=True)

    rows = run_batch(study, out, jobs, say=say)
    csv_text, page = summary_csv(rows), summary_html(rows, study)
    publish_files(out, {"summary.csv": lambda p: p.write_text(csv_text, encoding="utf-8"),
                        "summary.html": lambda p: p.write_text(page, encoding="utf-8")})
    failed = [r for r in rows if not r.ok]
    redone = sum(r.processed for r in rows)
    print(f"{len(rows)} sessions: {redone} processed, {len(rows) - redone} up to date, {len(failed)} failed; "
          f"wrote {out / 'summary.csv'} and {out / 'summary.html'}")
    if failed:
        print(f"handcal: warning: {len(failed)} session(s) failed: {', '.join(r.session for r in failed)} "
              "(summary.csv says why)", file=sys.stderr)
    return 0
