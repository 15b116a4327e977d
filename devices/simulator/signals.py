"""Smooth random signals defined for any time: sums of sinusoids with seeded frequencies and phases.

A `SmoothNoise` is a deterministic function of time, so the recorded simulation and the live
streams (which ask for arbitrary, increasing times) see the same signal.
"""
from __future__ import annotations

import numpy as np


class SmoothNoise:
    """shape `channels` (int or tuple) of band-limited noise, `rms` per channel, f in [f_lo, f_hi] Hz."""

    def __init__(self, rng: np.random.Generator, channels, rms, f_lo: float, f_hi: float, n_terms: int = 5):
        self.shape = (int(channels),) if np.isscalar(channels) else tuple(int(c) for c in channels)
        n = int(np.prod(self.shape))
        self.freq = rng.uniform(f_lo, f_hi, size=(n_terms, n))
        self.phase = rng.uniform(0.0, 2.0 * np.pi, size=(n_terms, n))
        amp = rng.uniform(0.5, 1.0, size=(n_terms, n))
        # rms of a sum of sinusoids = sqrt(sum(a^2)/2): normalise to the wanted rms
        amp = amp / np.sqrt(np.sum(amp ** 2, axis=0) / 2.0)
        self.amp = amp * np.broadcast_to(np.asarray(rms, dtype=float), self.shape).reshape(n)

    def __call__(self, t) -> np.ndarray:
        """t (N,) s -> (N, *shape)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        arg = 2.0 * np.pi * t[:, None, None] * self.freq[None] + self.phase[None]
        out = np.einsum("nkc,kc->nc", np.sin(arg), self.amp)
        return out.reshape((t.size,) + self.shape)


def smoothstep(x) -> np.ndarray:
    """0 below 0, 1 above 1, C1-smooth in between."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)
