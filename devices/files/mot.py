"""OpenSim motion files (`.mot`, Storage version 1): a header, then a tab-separated table with a `time` column.

    write_mot(path, time_s (N,), columns (C,), values (N, C), in_degrees=True, name="")

Header: the name, `version=1`, `nRows`, `nColumns` (time included), `inDegrees=yes|no`, `endheader`;
then `time<TAB><column>…` and one row per sample. NaN is written `NaN` (OpenSim reads it as not a number).
"""
from __future__ import annotations

import io

import numpy as np

from handcal.core.atomic import atomic_write_text
from handcal.core.errors import InputError


def mot_text(time_s, columns, values, in_degrees: bool = True, name: str = "") -> str:
    t = np.asarray(time_s, float)
    v = np.asarray(values, float).reshape(t.size, len(columns))
    for c in columns:
        if not c or any(ch.isspace() for ch in c):
            raise InputError(name or "motion", f"column {c!r} cannot be a .mot column (expected a name without spaces)")
    buf = io.StringIO()
    buf.write(f"{name or 'motion'}\nversion=1\nnRows={t.size}\nnColumns={len(columns) + 1}\n"
              f"inDegrees={'yes' if in_degrees else 'no'}\nendheader\n")
    buf.write("time\t" + "\t".join(columns) + "\n")
    if t.size:
        body = io.StringIO()
        np.savetxt(body, np.column_stack([t, v]), fmt="%.6f", delimiter="\t")
        buf.write(body.getvalue().replace("nan", "NaN"))
    return buf.getvalue()


def write_mot(path, time_s, columns, values, in_degrees: bool = True, name: str = "") -> None:
    """Write the motion file atomically (see the module doc)."""
    atomic_write_text(path, mot_text(time_s, columns, values, in_degrees, name))
