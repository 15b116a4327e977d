"""A study's summary (`handcal batch`): `summary.csv` and a self-contained `summary.html`, one row per session.

CSV columns: session, subject, date, verdict, `<sensor>_rms_deg` for every sensor any session calibrated (in
the order they were first met; empty where the session has no figure for it), warnings, status.
"""
from __future__ import annotations

import csv
import html
import io
import math
from pathlib import Path
from typing import Sequence

from handcal.calibration.batch import BatchRow

_VERDICT_CLASS = {"PASS": "green", "CHECK": "amber", "FAIL": "red"}


def sensors_of(rows: Sequence[BatchRow]) -> list[str]:
    out: list[str] = []
    for r in rows:
        out += [s for s in r.rms_deg if s not in out]
    return out


def _rms(row: BatchRow, sensor: str) -> str:
    v = row.rms_deg.get(sensor)
    return "" if v is None or not math.isfinite(v) else f"{v:.2f}"


def summary_csv(rows: Sequence[BatchRow]) -> str:
    sensors = sensors_of(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["session", "subject", "date", "verdict", *[f"{s}_rms_deg" for s in sensors], "warnings", "status"])
    for r in rows:
        w.writerow([r.session, r.subject, r.date, r.verdict, *[_rms(r, s) for s in sensors], r.warnings, r.status])
    return buf.getvalue()


def summary_html(rows: Sequence[BatchRow], study) -> str:
    """One page: the sessions' table with plain sensor names, each session linked to its report."""
    from handcal.calibration.output.report import REPORT_CSS
    from handcal.calibration.vocabulary import plain_words, sensor_short

    sensors = sensors_of(rows)
    fixed = ["session", "subject", "date", "verdict", "warnings", "status"]
    head = ("<tr>" + "".join(f"<th rowspan='2'{' class=status' if h == 'status' else ''}>{h}</th>" for h in fixed)
            + (f"<th colspan='{len(sensors)}' style='text-align:left'>validation RMS per sensor (°)</th>"
               if sensors else "") + "</tr><tr>"
            + "".join(f"<th>{html.escape(sensor_short(s).removesuffix(' sensor'))}</th>" for s in sensors) + "</tr>")
    body = []
    for r in rows:
        link = (f"<a href='{html.escape(Path(r.session, 'report.html').as_posix())}'>{html.escape(r.session)}</a>"
                if r.ok else html.escape(r.session))
        verdict = f"<td class='{_VERDICT_CLASS.get(r.verdict, '')}'>{html.escape(r.verdict or '–')}</td>"
        status = html.escape(r.status if r.ok else plain_words(r.status))
        body.append(f"<tr><td>{link}</td><td>{html.escape(r.subject or '–')}</td><td>{html.escape(r.date or '–')}</td>"
                    f"{verdict}<td>{r.warnings}</td><td class='status{'' if r.ok else ' red'}'>{status}</td>"
                    + "".join(f"<td>{_rms(r, s) or '–'}</td>" for s in sensors) + "</tr>")
    n_ok = sum(r.ok for r in rows)
    verdicts = {v: sum(r.verdict == v for r in rows) for v in _VERDICT_CLASS}
    line = (f"{len(rows)} sessions: {n_ok} processed, {len(rows) - n_ok} failed; verdicts "
            + ", ".join(f"{k} {v}" for k, v in verdicts.items()) + ".")
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>handcal study summary</title>"
            f"<style>{REPORT_CSS}td.status,th.status{{text-align:left;max-width:420px}}</style></head><body><h1>Study {html.escape(Path(study).name)}</h1>"
            f"<p>{html.escape(line)}</p><table>{head}{''.join(body)}</table>"
            "<p class='note'>Verdict per session: PASS when every sensor is within the paper's accuracy and nothing "
            "needs a look, CHECK when one needs a look, FAIL when one failed (the session's report says which and "
            "why). RMS: each sensor's validation error against the reference angles, in degrees. Warnings: how many "
            "warnings the session's processing gave (listed in its report).</p></body></html>\n")
