"""Sample weights of the centre-of-rotation fits: inverse relative frequency of the movement angle (so the
pauses of a movement do not bias a fit), balanced frame subsets, weighted means."""
from __future__ import annotations

import numpy as np

BIN_DEG = 5.0


def inverse_frequency_weights(angle, bin_deg: float = BIN_DEG) -> np.ndarray:
    """(N,) weights 1/count of the histogram bin of each sample, mean 1 over finite samples, 0 for NaN.

    angle: (N,) rad, or (N, k) rad for a k-D histogram (e.g. two direction angles).
    """
    a = np.asarray(angle, float)
    if a.ndim == 1:
        a = a[:, None]
    ok = np.isfinite(a).all(axis=1)
    w = np.zeros(a.shape[0])
    if not ok.any():
        return w
    idx = np.floor(np.rad2deg(a[ok]) / bin_deg).astype(np.int64)
    _, inv, counts = np.unique(idx, axis=0, return_inverse=True, return_counts=True)
    wk = 1.0 / counts[inv.ravel()]
    w[ok] = wk / wk.mean()
    return w


def balanced_subset(w, m: int):
    """(idx (k,), counts (k,)): at most m frames drawn in proportion to the weights w (N,) by systematic
    sampling (deterministic), each with the number of times it was drawn. With inverse-frequency weights the
    subset is balanced over postures; with N <= m every frame with a positive weight, counts = w."""
    w = np.asarray(w, float)
    pos = np.flatnonzero(w > 0)
    if pos.size <= m:
        return pos, w[pos] / w[pos].mean() if pos.size else w[pos]
    c = np.cumsum(w[pos])
    at = (np.arange(m) + 0.5) / m * c[-1]
    idx, counts = np.unique(np.minimum(np.searchsorted(c, at), pos.size - 1), return_counts=True)
    return pos[idx], counts.astype(float)


def weighted_mean(x, w, axis=0):
    """The mean of `x` along `axis` weighted by `w` (the length of that axis)."""
    return np.tensordot(w, x, axes=(0, axis)) / w.sum()
