"""Numpy-only monotone cubic interpolation (PCHIP, Fritsch–Carlson): the same curve as scipy's
PchipInterpolator, without importing scipy.interpolate on the processing path. Its one caller,
`MonotoneSpline.predict`, builds the curve on every call; benchmarks/pchip_interp.py measures it against
PchipInterpolator on the calls `handcal process` makes (faster than building a PchipInterpolator each call,
and the import, 0.4-0.8 s, outweighs anything a cached one would save; docs/benchmarks.md)."""
from __future__ import annotations

import numpy as np


def pchip_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Knot slopes (n,) of the shape-preserving piecewise cubic through (x, y), x increasing."""
    h = np.diff(x)
    delta = np.diff(y) / h
    n = x.size
    d = np.zeros(n)
    if n == 2:
        return np.full(2, delta[0])
    w1 = 2 * h[1:] + h[:-1]
    w2 = h[1:] + 2 * h[:-1]
    same = (np.sign(delta[:-1]) * np.sign(delta[1:])) > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        harmonic = (w1 + w2) / (w1 / delta[:-1] + w2 / delta[1:])
    d[1:-1] = np.where(same, harmonic, 0.0)

    def end(h0, h1, m0, m1):
        s = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
        if np.sign(s) != np.sign(m0):
            return 0.0
        if np.sign(m0) != np.sign(m1) and abs(s) > abs(3 * m0):
            return 3 * m0
        return s

    d[0] = end(h[0], h[1], delta[0], delta[1])
    d[-1] = end(h[-1], h[-2], delta[-1], delta[-2])
    return d


def pchip(x, y, xq) -> np.ndarray:
    """PCHIP through knots (x, y) evaluated at xq (clamped to the knot range)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    xq = np.clip(np.asarray(xq, float), x[0], x[-1])
    d = pchip_slopes(x, y)
    k = np.clip(np.searchsorted(x, xq, side="right") - 1, 0, x.size - 2)
    h = x[k + 1] - x[k]
    t = (xq - x[k]) / h
    t2, t3 = t * t, t * t * t
    return ((2 * t3 - 3 * t2 + 1) * y[k] + (t3 - 2 * t2 + t) * h * d[k]
            + (-2 * t3 + 3 * t2) * y[k + 1] + (t3 - t2) * h * d[k + 1])
