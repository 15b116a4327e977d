"""Marker trajectories of one trial: `MarkerData`, time-first `(frames, n, 3)` mm, NaN = missing."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from handcal.core.errors import InputError
from handcal.core.input_ranges import RATE_HZ
from handcal.hand_model.marker_labels import DORSUM_LABELS

CLUSTER_PREFIX = "dorsum:"     # labels of further markers rigid with the dorsum (a label map's `dorsum` list)


def rigid_labels(labels) -> tuple[str, ...]:
    """The labels of `labels` that move with the hand dorsum: CAP, MCP2-MCP5 (spec spelling) and the
    `dorsum:` cluster, in that order."""
    labels = tuple(labels)
    up = {lab.upper(): lab for lab in labels}
    spec = tuple(up[d] for d in DORSUM_LABELS if d in up)
    return spec + tuple(lab for lab in labels if lab.lower().startswith(CLUSTER_PREFIX))


@dataclass(frozen=True)
class MarkerData:
    """labels (n,), points (frames, n, 3) mm with NaN for missing, rate_hz, filled (frames, n) bool."""

    labels: tuple[str, ...]
    points: np.ndarray
    rate_hz: float
    filled: np.ndarray | None = None
    source: str = ""
    extra: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        pts = np.asarray(self.points, dtype=float)
        if pts.ndim != 3 or pts.shape[2] != 3 or pts.shape[1] != len(self.labels):
            raise InputError(self.source or "markers", f"points of shape {pts.shape} do not match "
                             f"{len(self.labels)} labels (expected (frames, {len(self.labels)}, 3))")
        problem = RATE_HZ.problem(float(self.rate_hz))
        if problem:
            raise InputError(self.source or "markers", f"rate: {problem}")
        object.__setattr__(self, "labels", tuple(self.labels))
        object.__setattr__(self, "points", pts)
        filled = np.zeros(pts.shape[:2], bool) if self.filled is None else np.asarray(self.filled, bool)
        object.__setattr__(self, "filled", filled)

    @property
    def n_frames(self) -> int:
        return self.points.shape[0]

    @property
    def time_s(self) -> np.ndarray:
        """(frames,) seconds from the trial's start: k / rate_hz."""
        return np.arange(self.n_frames) / self.rate_hz

    def index(self, label: str) -> int:
        up = label.upper()
        for i, lab in enumerate(self.labels):
            if lab.upper() == up:
                return i
        raise KeyError(label)

    def has(self, label: str) -> bool:
        try:
            self.index(label)
            return True
        except KeyError:
            return False

    def get(self, label: str) -> np.ndarray:
        """(frames, 3) of one label; all-NaN if the label is absent."""
        try:
            return self.points[:, self.index(label)]
        except KeyError:
            return np.full((self.n_frames, 3), np.nan)

    def subset(self, labels) -> "MarkerData":
        idx = [self.index(lab) for lab in labels]
        return MarkerData(tuple(self.labels[i] for i in idx), self.points[:, idx], self.rate_hz,
                          self.filled[:, idx], self.source, dict(self.extra))

    def mirrored(self) -> "MarkerData":
        """The same data with lab x negated: a left hand becomes a right hand (`docs/angles.md`)."""
        pts = self.points.copy()
        pts[..., 0] *= -1.0
        return MarkerData(self.labels, pts, self.rate_hz, self.filled.copy(), self.source, dict(self.extra))

    def with_points(self, points, filled=None) -> "MarkerData":
        return MarkerData(self.labels, points, self.rate_hz, self.filled if filled is None else filled, self.source,
                          dict(self.extra))

    def window(self, start_s: float, end_s: float) -> "MarkerData":
        """Frames k with start_s <= k / rate_hz <= end_s, re-timed so that the first of them is frame 0."""
        t = self.time_s
        keep = np.flatnonzero((t >= start_s - 1e-9) & (t <= end_s + 1e-9))
        k0 = int(keep[0]) if keep.size else 0
        extra = {**dict(self.extra), "window_s": (float(start_s), float(end_s)), "window_first_frame": k0}
        return MarkerData(self.labels, self.points[keep], self.rate_hz, self.filled[keep], self.source, extra)
