"""Preallocated, lock-protected ring buffer of timestamped samples (one writer, many readers).

A sample is a time stamp `t` (s, float64) and a row of shape `width` (float64). The writer thread
appends blocks; each reader keeps its own cursor, a sequence number = how many samples had been
written when it last read. `read_since(seq)` returns everything newer than the cursor and how many
samples were overwritten before the reader got to them.
"""
from __future__ import annotations

import threading

import numpy as np


class RingBuffer:
    """capacity samples of shape `width` (int or tuple), float64, with float64 time stamps."""

    def __init__(self, capacity: int, width: int | tuple):
        capacity = int(capacity)
        if capacity < 1:
            raise ValueError(f"RingBuffer capacity {capacity} (expected >= 1)")
        self.capacity = capacity
        self.width = (int(width),) if np.isscalar(width) else tuple(int(w) for w in width)
        self._t = np.zeros(capacity, dtype=np.float64)
        self._data = np.full((capacity, *self.width), np.nan, dtype=np.float64)
        self._seq = 0                    # total number of samples ever appended
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ writer
    def append(self, t, data) -> int:
        """Append k samples: t (k,), data (k, *width). Returns the new sequence number."""
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        data = np.asarray(data, dtype=np.float64).reshape((t.size, *self.width))
        k = t.size
        if k == 0:
            return self._seq
        if k > self.capacity:                         # only the newest `capacity` can be kept
            skip = k - self.capacity
            t, data = t[skip:], data[skip:]
        else:
            skip = 0
        n = t.size
        with self._lock:
            start = (self._seq + skip) % self.capacity
            first = min(n, self.capacity - start)
            self._t[start:start + first] = t[:first]
            self._data[start:start + first] = data[:first]
            if first < n:
                self._t[:n - first] = t[first:]
                self._data[:n - first] = data[first:]
            self._seq += k
            return self._seq

    # ----------------------------------------------------------------- readers
    @property
    def seq(self) -> int:
        """Total number of samples appended so far (the cursor of a reader that is up to date)."""
        with self._lock:
            return self._seq

    def __len__(self) -> int:
        """Number of samples currently held (<= capacity)."""
        with self._lock:
            return min(self._seq, self.capacity)

    def _copy_range(self, first: int, last: int):
        """Copy absolute samples [first, last) (caller holds the lock, range is held)."""
        n = last - first
        start = first % self.capacity
        idx = (start + np.arange(n)) % self.capacity
        return self._t[idx].copy(), self._data[idx].copy()

    def read_since(self, seq: int):
        """Samples appended after cursor `seq` -> (new_seq, t (m,), data (m, *width), dropped).

        `dropped` counts samples that were overwritten before this reader got them. A cursor from
        the future (seq > written) is treated as up to date.
        """
        seq = max(0, int(seq))
        with self._lock:
            total = self._seq
            oldest = max(0, total - self.capacity)
            seq = min(seq, total)
            dropped = max(0, oldest - seq)
            t, data = self._copy_range(max(seq, oldest), total)
        return total, t, data, dropped

    @property
    def newest_t(self) -> float | None:
        """Time stamp of the newest sample (None if nothing was appended yet)."""
        with self._lock:
            return float(self._t[(self._seq - 1) % self.capacity]) if self._seq else None

    def since_time(self, t0: float):
        """Held samples stamped at or after t0 -> (t (m,), data (m, *width)), oldest first.

        Stamps are assumed increasing, as a live source emits them (binary search)."""
        with self._lock:
            total = self._seq
            held = min(total, self.capacity)
            idx = ((total - held) + np.arange(held)) % self.capacity
            t = self._t[idx]
            first = int(np.searchsorted(t, t0, side="left")) if held else 0
            return self._copy_range(total - held + first, total)

    def latest(self, n: int):
        """The newest min(n, held) samples -> (t (m,), data (m, *width)), oldest first."""
        n = max(0, int(n))
        with self._lock:
            total = self._seq
            m = min(n, total, self.capacity)
            return self._copy_range(total - m, total)
