"""`AngleTable`: joint angles of one trial, degrees, time-first, with the share of gap-filled input per column."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handcal.core.atomic import atomic_write_text
from handcal.core.errors import InputError


@dataclass(frozen=True)
class AngleTable:
    """time_s (N,) s; columns (C,) names of `handcal.hand_model.angles.ANGLE_COLUMNS`; values (N, C) degrees, NaN =
    not measurable; filled_fraction (C,) share of frames whose inputs rest on gap-filled samples; filled
    (N, C) bool, the samples that rest on gap-filled (or bridged) marker samples, when known (else None);
    flags (N, C) bool, samples flagged as implausible (outside the joint's range, or a step faster than a
    hand moves; kept, not smoothed away), when checked (else None)."""

    time_s: np.ndarray
    columns: tuple
    values: np.ndarray
    filled_fraction: np.ndarray | None = None
    filled: np.ndarray | None = None
    flags: np.ndarray | None = None

    def __post_init__(self):
        t = np.asarray(self.time_s, float)
        v = np.asarray(self.values, float)
        cols = tuple(self.columns)
        if t.ndim != 1 or v.shape != (t.size, len(cols)):
            raise ValueError(f"values of shape {v.shape} do not match {t.size} frames x {len(cols)} columns")
        ff = np.zeros(len(cols)) if self.filled_fraction is None else np.asarray(self.filled_fraction, float)
        if ff.shape != (len(cols),):
            raise ValueError(f"filled_fraction of shape {ff.shape} (expected ({len(cols)},))")
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "values", v)
        object.__setattr__(self, "columns", cols)
        object.__setattr__(self, "filled_fraction", ff)
        for name in ("filled", "flags"):
            mask = getattr(self, name)
            if mask is not None:
                mask = np.asarray(mask, bool)
                if mask.shape != v.shape:
                    raise ValueError(f"{name} of shape {mask.shape} (expected {v.shape})")
                object.__setattr__(self, name, mask)

    @property
    def n_frames(self) -> int:
        return self.time_s.size

    def column(self, name: str) -> np.ndarray:
        """(N,) degrees of one column; KeyError if absent."""
        try:
            return self.values[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(name) from None

    def csv_text(self) -> str:
        """The CSV file's text: header `time_s,<columns>`, one row a frame (time 6 decimals, degrees 4),
        NaN written as `nan`, `\n` line ends."""
        lines = [",".join(("time_s",) + self.columns)]
        body = np.column_stack([self.time_s, self.values])
        for row in body:
            lines.append(",".join(f"{row[0]:.6f}" if i == 0 else ("nan" if not np.isfinite(x) else f"{x:.4f}")
                                  for i, x in enumerate(row)))
        return "\n".join(lines) + "\n"

    def to_csv(self, path) -> None:
        """Write `csv_text()` to `path` atomically (`handcal.core.atomic`)."""
        atomic_write_text(path, self.csv_text())

    @classmethod
    def read_csv(cls, path) -> "AngleTable":
        """Read a table written by `to_csv` (or the simulator's truth `<trial>.angles.csv`)."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8").splitlines()
        except OSError as exc:
            raise InputError(str(path), f"cannot read ({exc.strerror})") from None
        if not text:
            raise InputError(str(path), "empty file (expected a header time_s,<angle>,...)")
        header = [h.strip() for h in text[0].split(",")]
        if header[0] != "time_s":
            raise InputError(f"{path}: row 1", f"first column {header[0]!r} (expected 'time_s')")
        rows = []
        for i, line in enumerate(text[1:], start=2):
            if not line.strip():
                continue
            parts = line.split(",")
            if len(parts) != len(header):
                raise InputError(f"{path}: row {i}", f"{len(parts)} fields (expected {len(header)})")
            try:
                rows.append([float(p) if p.strip() else np.nan for p in parts])
            except ValueError:
                raise InputError(f"{path}: row {i}", "a field is not a number") from None
        arr = np.array(rows, float).reshape(-1, len(header))
        return cls(arr[:, 0], tuple(header[1:]), arr[:, 1:])
