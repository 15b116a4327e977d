"""Qualisys QTM TSV exports of 3-D marker data -> MarkerData (mm, NaN missing).

The file starts with a key<TAB>value header block (NO_OF_FRAMES, FREQUENCY, NO_OF_MARKERS,
MARKER_NAMES, ...), then (in newer exports) a column line `Frame Time <name> X <name> Y ...`, then
one row per frame. Older exports omit the column line and/or the Frame and Time columns; both are
recognised from the number of fields. A missing sample is `nan`, an empty cell or 0,0,0 (QTM's
convention for an unlabelled/occluded marker); all three become NaN.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from handcal.core.errors import InputError
from handcal.core.reading import fast_float_table, float_cells, read_text
from handcal.devices.markers import MarkerData


def read_qualisys_tsv(path, *, unit_scale: float = 1.0, rate_hz: float | None = None) -> MarkerData:
    """Markers of a QTM TSV export, labels as in the file (mapping them: `session_io.read_markers`).
    The export states no units (QTM writes mm): unit_scale (mm per file unit, `tracker.units`) converts.
    rate_hz: not used (FREQUENCY; the arguments of every marker reader, `handcal.devices.files.marker_files`)."""
    path = Path(path)
    lines = read_text(path, fallback_encoding="latin-1").splitlines()
    meta: dict[str, list[str]] = {}
    row: dict[str, str] = {}                             # key -> "<path>: row N", for the messages
    i = 0
    while i < len(lines):
        fields = lines[i].rstrip("\r\n").split("\t")
        key = fields[0].strip()
        if not key:
            i += 1
            continue
        if key.replace("_", "").isalpha() and key.isupper():
            meta[key] = [f.strip() for f in fields[1:]]
            row[key] = f"{path}: row {i + 1}"
            i += 1
            continue
        break
    for need in ("FREQUENCY", "MARKER_NAMES"):
        if need not in meta:
            raise InputError(path, f"no {need} line (expected a Qualisys TSV export of 3-D data)")
    try:
        rate = float(meta["FREQUENCY"][0])
    except (ValueError, IndexError):
        raise InputError(row["FREQUENCY"], f"FREQUENCY {_first(meta['FREQUENCY'])} (expected a rate in Hz)") from None
    if not (np.isfinite(rate) and rate > 0):
        raise InputError(row["FREQUENCY"], f"FREQUENCY {rate} (expected a positive rate in Hz)")
    names = list(meta["MARKER_NAMES"])
    while names and not names[-1]:                       # a trailing tab
        names.pop()
    if not names:
        raise InputError(row["MARKER_NAMES"], "MARKER_NAMES lists no markers")
    if "" in names:
        k = names.index("")
        after = f" (after {names[k - 1]!r})" if k else ""
        raise InputError(row["MARKER_NAMES"], f"marker {k + 1} of MARKER_NAMES has no name{after}")
    n = len(names)
    if "NO_OF_MARKERS" in meta and meta["NO_OF_MARKERS"][:1] != [str(n)]:
        raise InputError(row["NO_OF_MARKERS"], f"NO_OF_MARKERS {_first(meta['NO_OF_MARKERS'])} but MARKER_NAMES "
                                               f"lists {n} names")
    first_col = 0
    col_line = i < len(lines) and (lines[i].split("\t")[0].strip().lower() == "frame"
                                   or any(c.strip().endswith(" X") for c in lines[i].split("\t")))
    if col_line:
        head_row = i
        cols = [c.strip() for c in lines[i].split("\t")]
        while cols and not cols[-1]:
            cols.pop()
        expect = [f"{nm} {ax}" for nm in names for ax in "XYZ"]
        if expect[0] not in cols:
            raise InputError(f"{path}: row {head_row + 1}", f"no column {expect[0]!r} (MARKER_NAMES starts with it)")
        first_col = cols.index(expect[0])
        got = cols[first_col:first_col + 3 * n]
        if got != expect:
            k = next(k for k in range(3 * n) if k >= len(got) or got[k] != expect[k])
            found = repr(got[k]) if k < len(got) else "missing"
            raise InputError(f"{path}: row {head_row + 1}, column {first_col + k + 1}",
                             f"{found} (expected {expect[k]!r} as in MARKER_NAMES)")
        i += 1
    data_idx = [k for k in range(i, len(lines)) if lines[k].strip()]
    if not data_idx:
        raise InputError(path, "no data rows")
    if not col_line:  # no column line: 3n fields (X, Y, Z only) or 3n + 2 (Frame, Time first)
        row0 = lines[data_idx[0]].split("\t")
        width = len(row0) - (row0[-1].strip() == "")
        first_col = 2 if width >= 3 * n + 2 else 0
    need = first_col + 3 * n
    # fast path: numpy's C parser (only the X, Y, Z columns; 'nan' parses)
    values = fast_float_table(lines, data_idx, "\t", range(first_col, need), (len(data_idx), 3 * n))
    if values is None:
        values = _slow_parse(path, lines, data_idx, first_col, need, names)
    points = values.reshape(len(data_idx), n, 3) * float(unit_scale)
    points[(points == 0).all(axis=2)] = np.nan
    points[~np.isfinite(points).all(axis=2)] = np.nan
    if "NO_OF_FRAMES" in meta:
        try:
            declared = int(meta["NO_OF_FRAMES"][0])
        except (ValueError, IndexError):
            declared = None
        if declared is not None and declared != len(data_idx):
            raise InputError(path, f"NO_OF_FRAMES {declared} but {len(data_idx)} data rows (truncated file?)")
    return MarkerData(tuple(names), points, rate, source=str(path),
                      extra={"qualisys": {k: v for k, v in meta.items() if k != "MARKER_NAMES"},
                             "units_stated": False})


def _first(values: list) -> str:
    """A header line's first value as said in a message: quoted, or '(no value)'."""
    return repr(values[0]) if values and values[0] else "(no value)"


def _slow_parse(path: Path, lines, data_idx, first_col: int, need: int, names) -> np.ndarray:
    """Parse with empty cells allowed (-> NaN); InputError naming row and column on a bad cell."""
    n = len(names)
    rows = [lines[k].rstrip("\r\n").split("\t") for k in data_idx]
    lens = np.fromiter((len(r) for r in rows), int, len(rows))
    short = np.flatnonzero(lens < need)
    if short.size:
        k = short[0]
        raise InputError(f"{path}: row {data_idx[k] + 1}", f"{lens[k]} fields (expected {need}: "
                         f"{'Frame, Time, ' if first_col else ''}X, Y, Z of {n} markers)")
    cells = np.array([r[first_col:need] for r in rows], dtype=str)
    cells = np.char.strip(cells)
    cells[np.isin(np.char.lower(cells), ("", "nan", "-nan", "null"))] = "nan"
    return float_cells(cells, path, lambda r, c: f"{path}: row {data_idx[r] + 1}, column '{names[c // 3]} {'XYZ'[c % 3]}'")
