"""Marker files of every format behind one read function: the table of readers by file name suffix.

    read_marker_file(path, *, unit_scale=1.0, rate_hz=None) -> MarkerData   the file's labels as written
    MARKER_FORMATS  {suffix: MarkerFormat(name, read)}   .c3d, .tsv (Qualisys), .trc (OpenSim), .csv (plain)
    MARKER_EXTENSIONS  the suffixes, in that order (what session.json's `trials[].markers` may name)

Every reader takes the same arguments, `read(path, *, unit_scale=1.0, rate_hz=None) -> MarkerData`:
unit_scale is mm per file unit for a file that does not state its units (TSV, CSV, C3D without
POINT:UNITS; `TrackerInfo.unit_scale`), rate_hz the tracker's rate for a CSV without a time column; a
reader that does not need one ignores it. Mapping labels onto the spec and the cache of files read are
`handcal.devices.files.session_io.read_markers`, which reads through here.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Callable

from handcal.core.errors import InputError
from handcal.devices.files.c3d_io import read_c3d
from handcal.devices.files.marker_csv import read_marker_csv
from handcal.devices.files.qualisys_tsv import read_qualisys_tsv
from handcal.devices.files.trc import read_trc
from handcal.devices.markers import MarkerData


@dataclass(frozen=True)
class MarkerFormat:
    """name: what the file is called in messages and tables; read(path, *, unit_scale, rate_hz)."""
    name: str
    read: Callable[..., MarkerData]


MARKER_FORMATS = MappingProxyType({
    ".c3d": MarkerFormat("C3D", read_c3d),
    ".tsv": MarkerFormat("Qualisys TSV", read_qualisys_tsv),
    ".trc": MarkerFormat("OpenSim TRC", read_trc),
    ".csv": MarkerFormat("plain marker CSV", read_marker_csv),
})
MARKER_EXTENSIONS = tuple(MARKER_FORMATS)


def read_marker_file(path, *, unit_scale: float = 1.0, rate_hz: float | None = None) -> MarkerData:
    """A marker file's points under the labels as the file writes them (no map, no renaming), by its
    suffix (any case); InputError for a suffix not in MARKER_FORMATS."""
    path = Path(path)
    ext = path.suffix.lower()
    fmt = MARKER_FORMATS.get(ext)
    if fmt is None:
        raise InputError(path, f"unknown marker file type {ext or '(none)'!r} (expected {', '.join(MARKER_EXTENSIONS)})")
    return fmt.read(path, unit_scale=unit_scale, rate_hz=rate_hz)
