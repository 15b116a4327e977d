"""OpenSim TRC marker files (PathFileType 4, tab-separated) <-> MarkerData (mm, NaN missing).

Layout: line 1 `PathFileType 4 (X/Y/Z) <name>`, line 2 the keys DataRate CameraRate NumFrames
NumMarkers Units OrigDataRate OrigDataStartFrame OrigNumFrames, line 3 their values, line 4
`Frame# Time <label> <tab> <tab> ...`, line 5 `X1 Y1 Z1 X2 ...`, then (after an optional blank
line) one row per frame. A missing sample is written `NaN`; empty cells read as NaN too.
Units m / cm / mm are converted to mm.
"""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from handcal.core.atomic import atomic_write_text
from handcal.core.errors import InputError
from handcal.core.reading import fast_float_table, not_a_number, read_text
from handcal.devices.markers import MarkerData
from handcal.core.units import UNIT_TO_MM

_KEYS = ("DataRate", "CameraRate", "NumFrames", "NumMarkers", "Units", "OrigDataRate", "OrigDataStartFrame",
         "OrigNumFrames")


def write_trc(path, markers: MarkerData) -> None:
    """Write `markers` as a TRC file (mm) atomically."""
    path = Path(path)
    n_frames, n = markers.points.shape[:2]
    rate = float(markers.rate_hz)
    for lab in markers.labels:
        if "\t" in lab or "\n" in lab or not lab.strip():
            raise InputError(path, f"label {lab!r} cannot be a TRC column")
    buf = io.StringIO()
    buf.write(f"PathFileType\t4\t(X/Y/Z)\t{path.name}\n")
    buf.write("\t".join(_KEYS) + "\n")
    buf.write(f"{rate:g}\t{rate:g}\t{n_frames}\t{n}\tmm\t{rate:g}\t1\t{n_frames}\n")
    buf.write("Frame#\tTime\t" + "\t".join(f"{lab}\t\t" for lab in markers.labels) + "\n")
    buf.write("\t\t" + "\t".join(f"X{k + 1}\tY{k + 1}\tZ{k + 1}" for k in range(n)) + "\n")
    buf.write("\n")
    if n_frames:
        table = np.column_stack([np.arange(1, n_frames + 1), markers.time_s, markers.points.reshape(n_frames, 3 * n)])
        fmt = "\t".join(["%d", "%.6f"] + ["%.5f"] * (3 * n))
        text = io.StringIO()
        np.savetxt(text, table, fmt=fmt, delimiter="\t")
        buf.write(text.getvalue().replace("nan", "NaN"))
    atomic_write_text(path, buf.getvalue())


def read_trc(path, *, unit_scale: float = 1.0, rate_hz: float | None = None) -> MarkerData:
    """Markers of a TRC file; InputError naming the file and row on a malformed header or cell. unit_scale,
    rate_hz: not used (the file states Units and DataRate; the arguments of every marker reader,
    `handcal.devices.files.marker_files`)."""
    path = Path(path)
    lines = read_text(path, unreadable="cannot be read as text ({exc})").splitlines()
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise InputError(f"{path}: row 1", "expected 'PathFileType 4 ...' (an OpenSim TRC file)")
    keys = [k.strip() for k in lines[1].split("\t")]
    vals = [v.strip() for v in lines[2].split("\t")]
    meta = dict(zip(keys, vals))
    for key in ("DataRate", "NumMarkers", "Units"):
        if key not in meta:
            raise InputError(f"{path}: row 2", f"no {key} (expected {' '.join(_KEYS)})")
    try:
        rate = float(meta["DataRate"])
        n = int(meta["NumMarkers"])
        n_declared = int(meta["NumFrames"]) if "NumFrames" in meta else None
    except ValueError:
        raise InputError(f"{path}: row 3", "DataRate, NumFrames, NumMarkers must be numbers") from None
    if not (np.isfinite(rate) and rate > 0):
        raise InputError(f"{path}: row 3", f"DataRate {rate} (expected a positive rate in Hz)")
    unit = meta["Units"].lower()
    if unit not in UNIT_TO_MM:
        raise InputError(f"{path}: row 3", f"Units {meta['Units']!r} (expected mm, cm or m)")
    labels = [c.strip() for c in lines[3].split("\t")[2:] if c.strip()]
    if len(labels) != n:
        raise InputError(f"{path}: row 4", f"{len(labels)} marker labels but NumMarkers is {n}")
    data_idx = [k for k in range(5, len(lines)) if lines[k].strip()]
    need = 2 + 3 * n
    values = None
    if data_idx:
        values = fast_float_table(lines, data_idx, "\t", range(2, need), (len(data_idx), 3 * n))
        if values is None:
            values = _slow_parse(path, lines, data_idx, need, labels)
    else:
        values = np.zeros((0, 3 * n))
    if n_declared is not None and n_declared != len(data_idx):
        raise InputError(path, f"NumFrames {n_declared} but {len(data_idx)} data rows (truncated file?)")
    points = values.reshape(len(data_idx), n, 3) * UNIT_TO_MM[unit]
    points[~np.isfinite(points).all(axis=2)] = np.nan
    return MarkerData(tuple(labels), points, rate, source=str(path), extra={"units_stated": True})


def _slow_parse(path, lines, data_idx, need, labels) -> np.ndarray:
    out = np.full((len(data_idx), need - 2), np.nan)
    for r, k in enumerate(data_idx):
        fields = lines[k].split("\t")
        if len(fields) < need:
            raise InputError(f"{path}: row {k + 1}", f"{len(fields)} fields (expected {need})")
        for c in range(2, need):
            cell = fields[c].strip()
            if not cell:
                continue
            try:
                out[r, c - 2] = float(cell)
            except ValueError:
                raise not_a_number(f"{path}: row {k + 1}, column '{labels[(c - 2) // 3]} {'XYZ'[(c - 2) % 3]}'",
                                   cell) from None
    return out
