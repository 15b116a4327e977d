"""Plain marker CSV (`docs/session-files.md`, "Other marker files") -> MarkerData (mm, NaN missing).

One header row, one row per frame. A coordinate column is named `<label>` plus `-X`/`_x`/`.x`/` X` (any
case) for x, y and z; every label needs all three. Optional: a time column (`time_s`, `Time`, `time`) in
seconds, else frame k is at k / rate_hz (the session's `tracker.rate_hz`); a frame-number column
(`Frame`, `frame`) is ignored, and so is any other column. Separators: comma, semicolon or tab (the
header's). An empty cell, `NaN` or an all-zero triplet is a missing sample. The file states no units:
`unit_scale` (mm per file unit, from `tracker.units`) converts them.

With a time column, rows are placed on the frame grid of the rate the times show (1 / median step): a
row must lie within a quarter frame of a grid point, times must increase; frames the export skipped
become NaN rows, and frames before the first row's time too (so frame k stays at k / rate from 0).
"""
from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np

from handcal.core.errors import InputError
from handcal.core.reading import fast_float_table, float_cells, read_text
from handcal.devices.markers import MarkerData

_COORD = re.compile(r"^(?P<label>.+?)(?:-|_|\.| )(?P<axis>[xyzXYZ])$")
TIME_NAMES = ("time_s", "time")
FRAME_NAMES = ("frame",)
MAX_LEAD_S = 3600.0       # a first row later than this on its own time axis is refused (not a trial clock)


def _split(line: str, sep: str) -> list[str]:
    return [c.strip().strip('"') for c in line.split(sep)]


def read_marker_csv(path, *, unit_scale: float = 1.0, rate_hz: float | None = None) -> MarkerData:
    """Markers of a plain CSV file. rate_hz: the tracker's rate (needed without a time column; with one it
    must agree within 1 %). unit_scale: mm per file unit. InputError names the file, row and column."""
    path = Path(path)
    lines = read_text(path).splitlines()
    head_row = next((k for k, line in enumerate(lines) if line.strip()), None)
    if head_row is None:
        raise InputError(path, "empty file (expected a header row of <label>-X, <label>-Y, <label>-Z columns)")
    header_line = lines[head_row]
    sep = max((",", ";", "\t"), key=header_line.count)
    header = _split(header_line, sep)
    coords: dict[str, dict[str, int]] = {}
    order: list[str] = []
    time_col = None
    for c, name in enumerate(header):
        low = name.lower()
        if low in TIME_NAMES:
            if time_col is not None:
                raise InputError(f"{path}: row {head_row + 1}", f"two time columns ({header[time_col]!r}, {name!r})")
            time_col = c
            continue
        if low in FRAME_NAMES:
            continue
        m = _COORD.match(name)
        if not m:
            continue
        label, axis = m.group("label").strip(), m.group("axis").upper()
        key = label.upper()
        if key not in coords:
            coords[key] = {}
            order.append(label)
        if axis in coords[key]:
            raise InputError(f"{path}: row {head_row + 1}", f"column {name!r}: {label} {axis} appears twice")
        coords[key][axis] = c
    if not order:
        raise InputError(f"{path}: row {head_row + 1}", "no marker columns (expected <label>-X, <label>-Y, "
                                                        "<label>-Z, or _x/.x/' X', for each marker)")
    for label in order:
        have = coords[label.upper()]
        lack = [a for a in "XYZ" if a not in have]
        if lack:
            raise InputError(f"{path}: row {head_row + 1}", f"marker {label!r} has no {', '.join(lack)} column "
                                                            "(expected X, Y and Z)")
    cols = [coords[lab.upper()][a] for lab in order for a in "XYZ"]
    use = ([time_col] if time_col is not None else []) + cols
    data_rows = [k for k in range(head_row + 1, len(lines)) if lines[k].strip()]
    if not data_rows:
        raise InputError(path, "no data rows")
    # fast path: numpy's C parser (fails on empty cells; then the cell-by-cell one)
    values = fast_float_table(lines, data_rows, sep, use, (len(data_rows), len(use)))
    if values is None:
        values = _slow_parse(path, lines, data_rows, sep, use, header)
    if time_col is not None:
        t, xyz = values[:, 0], values[:, 1:]
    else:
        t, xyz = None, values
    n = len(order)
    points = xyz.reshape(len(data_rows), n, 3) * float(unit_scale)
    points[~np.isfinite(points).all(axis=2)] = np.nan
    points[(points == 0).all(axis=2)] = np.nan
    if t is None:
        if rate_hz is None:
            raise InputError(path, "no time column (time_s, Time or time): set tracker.rate_hz in session.json "
                                   "to the tracker's rate")
        return MarkerData(tuple(order), points, float(rate_hz), source=str(path))
    rate, frame = _grid(path, data_rows, t, rate_hz, head_row)
    full = np.full((int(frame[-1]) + 1, n, 3), np.nan)
    full[frame] = points
    return MarkerData(tuple(order), full, rate, source=str(path))


def _grid(path, data_rows, t, rate_hz, head_row):
    """(rate, frame index of every row) from the time column."""
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise InputError(f"{path}: row {data_rows[bad[0]] + 1}, column time", "empty or not a number")
    if t.size >= 2:
        dt = np.diff(t)
        back = np.flatnonzero(dt <= 0)
        if back.size:
            k = back[0] + 1
            raise InputError(f"{path}: row {data_rows[k] + 1}, column time",
                             f"{t[k]:g} s does not come after {t[k - 1]:g} s (expected increasing times)")
        rate0 = 1.0 / float(np.median(dt))
        span = float(t[-1] - t[0])
        steps = round(span * rate0)
        rate = steps / span if steps > 0 else rate0       # over the whole take: rounding of the times averages out
    elif rate_hz is not None:
        rate = float(rate_hz)
    else:
        raise InputError(path, "one row and no tracker.rate_hz: the rate is unknown")
    if rate_hz is not None and abs(rate - rate_hz) > 0.01 * rate_hz:
        raise InputError(f"{path}: column time", f"steps of {1000 / rate:.2f} ms ({rate:.2f} Hz) but "
                                                 f"tracker.rate_hz is {rate_hz:g}")
    if rate_hz is not None:
        rate = float(rate_hz)
    else:
        rate = float(np.round(rate, 3))
    if t[0] < -0.25 / rate or t[0] > MAX_LEAD_S:
        raise InputError(f"{path}: row {data_rows[0] + 1}, column time",
                         f"first time {t[0]:g} s (expected the trial's own clock, from 0 s)")
    frame = np.round(t * rate).astype(int)
    off = np.abs(t * rate - frame)
    far = np.flatnonzero(off > 0.25)
    if far.size:
        k = far[0]
        raise InputError(f"{path}: row {data_rows[k] + 1}, column time",
                         f"{t[k]:g} s is off the {rate:g} Hz frame grid (expected evenly spaced frames)")
    frame = np.maximum(frame, 0)
    if np.any(np.diff(frame) <= 0):
        k = int(np.flatnonzero(np.diff(frame) <= 0)[0]) + 1
        raise InputError(f"{path}: row {data_rows[k] + 1}, column time", "two rows fall on one frame")
    return rate, frame


def _slow_parse(path, lines, data_rows, sep, use, header) -> np.ndarray:
    """Empty cells and NaN spellings allowed; the first bad cell named (row, column)."""
    need = max(use) + 1
    rows = [_split(lines[k], sep) for k in data_rows]
    short = [r for r, cells in enumerate(rows) if len(cells) < need]
    if short:
        k = data_rows[short[0]]
        raise InputError(f"{path}: row {k + 1}", f"{len(rows[short[0]])} fields (expected {len(header)})")
    cells = np.array([[cells[c] for c in use] for cells in rows], dtype=str)
    cells[np.isin(np.char.lower(cells), ("", "nan", "-nan", "na", "null"))] = "nan"
    return float_cells(cells, path, lambda r, j: f"{path}: row {data_rows[r] + 1}, column {header[use[j]]!r}")


def write_marker_csv(path, markers: MarkerData, time_column: bool = True, style: str = "-X",
                     decimals: int = 4, unit_scale: float = 1.0) -> None:
    """Write markers as a plain CSV (for tests and exports): `time_s` (optional), then `<label>-X,-Y,-Z`
    (style "-X", "_x", ".x" or " X"), `decimals` places, in units of `unit_scale` mm; missing samples
    empty. Atomic."""
    from handcal.core.atomic import atomic_write_text

    suffix = {"-X": ("-X", "-Y", "-Z"), "_x": ("_x", "_y", "_z"), ".x": (".x", ".y", ".z"),
              " X": (" X", " Y", " Z")}[style]
    head = (["time_s"] if time_column else []) + [f"{lab}{s}" for lab in markers.labels for s in suffix]
    body = markers.points.reshape(markers.n_frames, -1) / float(unit_scale)
    if time_column:
        body = np.column_stack([markers.time_s, body])
    buf = io.StringIO()
    buf.write(",".join(head) + "\n")
    fmt = ["%.6f"] * time_column + [f"%.{int(decimals)}f"] * (body.shape[1] - time_column)
    text = io.StringIO()
    np.savetxt(text, body, fmt=fmt, delimiter=",")
    buf.write(text.getvalue().replace("nan", ""))
    atomic_write_text(path, buf.getvalue())
