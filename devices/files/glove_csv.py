"""Glove CSV files (`docs/session-files.md`): header `time_s,<sensor>,...`, one row per sample.

write_glove_csv(path, GloveData)   raw counts as integers, time_s with microsecond resolution, atomic
read_glove_csv(path, sensors=None) -> GloveData   InputError naming file, row (1 = header) and column

Rows are the file's line numbers (the header is row 1); blank lines are skipped but counted.
"""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from handcal.core.atomic import atomic_write_text
from handcal.core.errors import InputError
from handcal.core.reading import decode_text, fast_float_table, parse_float, read_bytes
from handcal.devices.glove import GloveData


def write_glove_csv(path, glove: GloveData) -> None:
    """Write `glove` to `path` atomically: time_s (6 decimals) then one integer column per sensor."""
    raw = np.asarray(glove.raw, float)
    if not np.isfinite(raw).all():
        r, c = np.argwhere(~np.isfinite(raw))[0]
        raise InputError(path, f"sample {r}, sensor {glove.sensors[c]!r}: {raw[r, c]} cannot be written "
                               "as an integer count")
    for name in glove.sensors:
        if "," in name or "\n" in name or not name.strip():
            raise InputError(path, f"sensor name {name!r} cannot be a CSV column")
    buf = io.StringIO()
    buf.write(",".join(("time_s",) + tuple(glove.sensors)) + "\n")
    if glove.n_samples:
        ints = np.rint(raw).astype(np.int64)
        table = np.column_stack([np.asarray(glove.time_s, float)[:, None], ints]) if ints.size else \
            np.asarray(glove.time_s, float)[:, None]
        fmt = ",".join(["%.6f"] + ["%d"] * ints.shape[1])
        np.savetxt(buf, table, fmt=fmt, delimiter=",")
    atomic_write_text(path, buf.getvalue())


def read_glove_csv(path, sensors=None) -> GloveData:
    """Read a glove CSV; `sensors` (optional) are columns that must be present.

    Every problem is an InputError naming the file, the row and the column: no header, a missing,
    empty or duplicated column, no time_s, a row with the wrong number of fields, an empty or
    non-numeric cell, time_s not increasing, no data rows.
    """
    path = Path(path)
    return parse_glove_csv(read_bytes(path), path, sensors)


def parse_glove_csv(data: bytes, path, sensors=None) -> GloveData:
    """The bytes of a glove CSV -> GloveData; `path` only names the source in errors (see read_glove_csv)."""
    lines = decode_text(data, path).splitlines()
    rows = [i for i, line in enumerate(lines) if line.strip()]
    if not rows:
        raise InputError(path, "empty file (expected a header time_s,<sensor>,... and one row per sample)")
    head_row = rows[0]
    header = [h.strip() for h in lines[head_row].split(",")]
    where_h = f"{path}: row {head_row + 1}"
    for c, name in enumerate(header):
        if not name:
            raise InputError(f"{where_h}, column {c + 1}", "empty column name")
    lower = [h.lower() for h in header]
    for c, name in enumerate(lower):
        if lower.index(name) != c:
            raise InputError(f"{where_h}, column {c + 1}", f"{header[c]!r} appears twice (also column "
                                                            f"{lower.index(name) + 1})")
    if "time_s" not in lower:
        raise InputError(where_h, f"no time_s column (expected the header time_s,<sensor>,...; found "
                                  f"{','.join(header)[:80]})")
    for s in sensors or ():
        if s.lower() not in lower:
            raise InputError(where_h, f"missing column {s!r} (the session's glove has sensors "
                                      f"{', '.join(sensors)})")
    data_rows = rows[1:]
    if not data_rows:
        raise InputError(path, "no data rows after the header")
    ncol = len(header)
    values = fast_float_table(lines, data_rows, ",", shape=(len(data_rows), ncol))
    if values is None:
        _diagnose(path, lines, data_rows, header)  # raises with row and column
        raise InputError(path, "cannot be parsed as CSV numbers")  # pragma: no cover - _diagnose raises
    bad = ~np.isfinite(values)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise InputError(f"{path}: row {data_rows[r] + 1}, column {header[c]!r}",
                         f"{lines[data_rows[r]].split(',')[c].strip()!r} is not a finite number")
    ti = lower.index("time_s")
    t = values[:, ti]
    if t.size > 1:
        step = np.diff(t)
        if (step <= 0).any():
            k = int(np.argmax(step <= 0)) + 1
            what = "repeats" if step[k - 1] == 0 else "goes back from"
            raise InputError(f"{path}: row {data_rows[k] + 1}, column 'time_s'",
                             f"time {t[k]:.6f} s {what} the previous row's {t[k - 1]:.6f} s "
                             "(expected increasing times)")
    names = [h for c, h in enumerate(header) if c != ti]
    cols = [c for c in range(ncol) if c != ti]
    raw = values[:, cols]
    if sensors:
        order = [lower.index(s.lower()) for s in sensors]
        rest = [c for c in cols if c not in order]
        raw = values[:, order + rest]
        names = [header[c] for c in order + rest]
    return GloveData(t.copy(), tuple(names), np.ascontiguousarray(raw), source=str(path))


def _diagnose(path: Path, lines, data_rows, header) -> None:
    """Find the first bad row/cell (only on the error path: a Python loop is fine here)."""
    ncol = len(header)
    for i in data_rows:
        fields = lines[i].split(",")
        if len(fields) != ncol:
            raise InputError(f"{path}: row {i + 1}", f"{len(fields)} fields (expected {ncol} as in the header)")
        for c, cell in enumerate(fields):
            cell_s = cell.strip()
            if not cell_s:
                raise InputError(f"{path}: row {i + 1}, column {header[c]!r}", "empty cell (expected a number)")
            parse_float(cell_s, f"{path}: row {i + 1}, column {header[c]!r}")
