"""Glove samples of one trial: `GloveData`, time_s (n,) s and raw (n, sensors) counts."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handcal.core.errors import InputError


@dataclass(frozen=True)
class GloveData:
    """time_s (n,) seconds on the trial's clock, sensors (s,), raw (n, s) counts as float."""

    time_s: np.ndarray
    sensors: tuple[str, ...]
    raw: np.ndarray
    source: str = ""

    def __post_init__(self):
        t = np.asarray(self.time_s, dtype=float)
        raw = np.asarray(self.raw, dtype=float)
        if t.ndim != 1 or raw.ndim != 2 or raw.shape != (t.size, len(self.sensors)):
            raise InputError(self.source or "glove", f"raw of shape {raw.shape} does not match "
                             f"{t.size} samples x {len(self.sensors)} sensors")
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "raw", raw)
        object.__setattr__(self, "sensors", tuple(self.sensors))

    @property
    def n_samples(self) -> int:
        return self.time_s.size

    def column(self, sensor: str) -> np.ndarray:
        return self.raw[:, self.sensors.index(sensor)]

    def without(self, sensors) -> "GloveData":
        """The same samples without the columns of `sensors` (names it does not have are ignored); self when
        none of them is here."""
        drop = set(sensors)
        keep = [j for j, s in enumerate(self.sensors) if s not in drop]
        if len(keep) == len(self.sensors):
            return self
        return GloveData(self.time_s, tuple(self.sensors[j] for j in keep), self.raw[:, keep], self.source)
