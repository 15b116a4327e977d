"""The live plots' data: a preallocated rolling window of samples (`Rolling`) and per-column spans."""
from __future__ import annotations

import numpy as np


class Rolling:
    """Preallocated rolling window: t (cap,), y (cap, C); the newest `n` rows are at the end."""

    def __init__(self, capacity: int, width: int):
        self.capacity = int(capacity)
        self.t = np.full(self.capacity, np.nan)
        self.y = np.full((self.capacity, int(width)), np.nan)
        self.n = 0

    def append(self, t: np.ndarray, y: np.ndarray) -> None:
        k = t.shape[0]
        if k == 0:
            return
        if k >= self.capacity:
            self.t[:] = t[-self.capacity:]
            self.y[:] = y[-self.capacity:]
        else:
            self.t[:-k] = self.t[k:]
            self.y[:-k] = self.y[k:]
            self.t[-k:] = t
            self.y[-k:] = y
        self.n = min(self.capacity, self.n + k)

    def clear(self) -> None:
        self.t[:] = np.nan
        self.y[:] = np.nan
        self.n = 0

    @property
    def newest(self) -> float | None:
        return float(self.t[-1]) if self.n else None

    def window(self, t_ref: float, window_s: float, max_points: int):
        """(x (m,) s relative to t_ref, y (m, C)) of the last `window_s`, subsampled to <= max_points rows
        (the newest row always kept)."""
        if self.n == 0:
            return np.empty(0), np.empty((0, self.y.shape[1]))
        start = self.capacity - self.n
        x = self.t[start:] - t_ref
        first = int(np.searchsorted(x, -window_s))
        step = max(1, int(np.ceil((x.size - first) / max_points)))
        sl = slice(x.size - 1 - ((x.size - 1 - first) // step) * step, None, step)
        return x[sl], self.y[start:][sl]

    def at(self, t: np.ndarray) -> np.ndarray:
        """(k, C): the rows linearly interpolated at times t (NaN outside the stored span)."""
        out = np.full((t.size, self.y.shape[1]), np.nan)
        if self.n < 2 or t.size == 0:
            return out
        start = self.capacity - self.n
        ts, ys = self.t[start:], self.y[start:]
        j = np.clip(np.searchsorted(ts, t), 1, ts.size - 1)
        t0, t1 = ts[j - 1], ts[j]
        w = np.where(t1 > t0, (t - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0)[:, None]
        inside = (t >= ts[0]) & (t <= ts[-1])
        out[inside] = ((1.0 - w) * ys[j - 1] + w * ys[j])[inside]
        return out


def col_span(a):
    """(min (C,), max (C,)) of each column of a (m, C), NaN ignored (NaN: nothing finite)."""
    if a.shape[0] == 0:
        return np.full(a.shape[1], np.nan), np.full(a.shape[1], np.nan)
    return np.fmin.reduce(a, axis=0), np.fmax.reduce(a, axis=0)
