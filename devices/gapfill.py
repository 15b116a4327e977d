"""Occlusion handling: fill marker gaps where it is safe, report what is missing.

fill_gaps(markers, rigid_groups=(DORSUM_LABELS,), max_gap_s=0.2, min_rigid=3, method="cubic") -> MarkerData
  1. rigid clusters (default the hand dorsum CAP, MCP2-MCP5): a missing member is placed from the
     members that are present in that frame (>= min_rigid of them), by the rigid-body transform
     (weighted Kabsch, vectorised over frames) of the cluster's reference shape. The shape is the
     median over frames where every member is present, after aligning those frames to each other.
     Any gap length: the estimate does not degrade with time.
  2. every other gap (and a cluster member's gap the cluster could not fill) is interpolated
     (a cubic Hermite curve between the measured samples either side, its slopes from the
     trajectory beyond them; or linear) if it lasts at most
     max_gap_s (a gap of k missing frames lasts k / rate_hz s) and has measured samples on both
     sides; longer gaps and gaps at the start or end of the trial stay NaN.
  `filled` is True exactly for the samples filled (plus those already filled on input).
gap_report(markers) -> {label: GapStats(missing_fraction, filled_fraction, longest_gap_s, n_gaps)}
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handcal.devices.markers import MarkerData
from handcal.hand_model.geometry import kabsch_weighted
from handcal.hand_model.marker_labels import DORSUM_LABELS

DEFAULT_MAX_GAP_S = 0.2


@dataclass(frozen=True)
class GapStats:
    missing_fraction: float  # NaN samples now / frames
    filled_fraction: float   # samples marked filled / frames
    longest_gap_s: float     # longest run of NaN samples, seconds (k frames = k / rate_hz)
    n_gaps: int              # number of NaN runs


def true_runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start (inclusive) and end (exclusive) indices of the True runs of a 1-D bool array."""
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def reference_shape(points: np.ndarray, iterations: int = 3) -> np.ndarray | None:
    """(g,3) median cluster shape (centred) over frames (F,g,3) where every member is present; None if none are."""
    complete = np.isfinite(points).all(axis=(1, 2))
    if not complete.any():
        return None
    pts = points[complete]
    shape = pts[0] - pts[0].mean(axis=0)
    w = np.ones(pts.shape[:2])
    for _ in range(iterations):
        r, t = kabsch_weighted(shape, pts, w)  # shape -> frame; bring the frames back: R^T (p - t)
        aligned = np.einsum("fkj,fik->fij", r, pts - t[:, None])
        shape = np.median(aligned, axis=0)
        shape = shape - shape.mean(axis=0)
    return shape


def _fill_rigid(points: np.ndarray, present: np.ndarray, min_rigid: int):
    """Fill (F,g,3) cluster points in place from the measured ones; returns the (F,g) mask filled."""
    g = points.shape[1]
    filled = np.zeros(present.shape, bool)
    shape = reference_shape(np.where(present[..., None], points, np.nan))
    if shape is None:
        return filled
    measured = np.where(present[..., None], points, np.nan)
    for j in range(g):
        w = present.astype(float)
        w[:, j] = 0.0
        frames = np.flatnonzero(~present[:, j] & (w.sum(axis=1) >= min_rigid))
        if frames.size == 0:
            continue
        r, t = kabsch_weighted(shape, measured[frames], w[frames])
        points[frames, j] = np.einsum("fjk,k->fj", r, shape[j]) + t
        filled[frames, j] = True
    return filled


def _fill_interp(y: np.ndarray, missing: np.ndarray, max_frames: int, method: str):
    """Interpolate the interior gaps of one marker (F,3) no longer than max_frames; returns the mask filled."""
    n = y.shape[0]
    starts, ends = true_runs(missing)
    ok = (starts > 0) & (ends < n) & (ends - starts <= max_frames)
    filled = np.zeros(n, bool)
    if not ok.any():
        return filled
    for s, e in zip(starts[ok], ends[ok]):
        filled[s:e] = True
    known = np.flatnonzero(~missing)
    fk = np.flatnonzero(filled)
    if method == "cubic" and known.size >= 4:
        _hermite_fill(y, missing, starts[ok], ends[ok])
    else:
        for c in range(3):
            y[fk, c] = np.interp(fk, known, y[known, c])
    return filled


def _end_slope(y: np.ndarray, missing: np.ndarray, i: np.ndarray, step: int) -> np.ndarray:
    """(g,3) slope per frame at anchors i, from the known samples on the side away from the gap
    (second-order one-sided difference, first-order when only one neighbour is known, else 0)."""
    n = y.shape[0]
    i1, i2 = i - step, i - 2 * step
    ok1 = (i1 >= 0) & (i1 < n)
    ok1[ok1] &= ~missing[i1[ok1]]
    ok2 = ok1 & (i2 >= 0) & (i2 < n)
    ok2[ok2] &= ~missing[i2[ok2]]
    j1, j2 = np.clip(i1, 0, n - 1), np.clip(i2, 0, n - 1)
    second = (3 * y[i] - 4 * y[j1] + y[j2]) / 2
    first = y[i] - y[j1]
    slope = np.where(ok2[:, None], second, np.where(ok1[:, None], first, 0.0))
    return slope * step          # slope along +frames


def _hermite_fill(y: np.ndarray, missing: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> None:
    """Fill the gaps [starts, ends) of y (F,3) in place with cubic Hermite curves between the known
    samples either side, slopes from the trajectory beyond them: smooth motion stays smooth."""
    a, b = starts - 1, ends
    ya, yb = y[a], y[b]
    da, db = _end_slope(y, missing, a, 1), _end_slope(y, missing, b, -1)
    lengths = ends - starts
    gap = np.repeat(np.arange(starts.size), lengths)
    frames = np.concatenate([np.arange(s, e) for s, e in zip(starts, ends)])
    h = (b - a)[gap].astype(float)
    t = ((frames - a[gap]) / h)[:, None]
    t2, t3 = t * t, t * t * t
    y[frames] = ((2 * t3 - 3 * t2 + 1) * ya[gap] + (t3 - 2 * t2 + t) * da[gap] * h[:, None]
                 + (-2 * t3 + 3 * t2) * yb[gap] + (t3 - t2) * db[gap] * h[:, None])


def fill_gaps(markers: MarkerData, rigid_groups=(DORSUM_LABELS,), max_gap_s: float = DEFAULT_MAX_GAP_S,
              min_rigid: int = 3, method: str = "cubic") -> MarkerData:
    """A copy of `markers` with safe gaps filled and `filled` marking them (see the module docstring)."""
    if method not in ("cubic", "linear"):
        raise ValueError(f"method {method!r} (expected 'cubic' or 'linear')")
    if min_rigid < 3:
        raise ValueError("min_rigid must be at least 3 (a rigid pose needs three points)")
    pts = markers.points.copy()
    filled = markers.filled.copy()
    present0 = np.isfinite(pts).all(axis=2)
    for group in rigid_groups:
        idx = [markers.index(lab) for lab in group if markers.has(lab)]
        if len(idx) < min_rigid + 1:
            continue
        sub = pts[:, idx]
        got = _fill_rigid(sub, present0[:, idx], min_rigid)
        pts[:, idx] = sub
        filled[:, idx] |= got
    max_frames = int(np.floor(max_gap_s * markers.rate_hz + 1e-9))
    if max_frames > 0:
        missing = ~np.isfinite(pts).all(axis=2)
        for i in np.flatnonzero(missing.any(axis=0) & (~missing).any(axis=0)):
            y = pts[:, i]
            y[missing[:, i]] = np.nan
            filled[:, i] |= _fill_interp(y, missing[:, i], max_frames, method)
    return MarkerData(markers.labels, pts, markers.rate_hz, filled, markers.source, dict(markers.extra))


def gap_report(markers: MarkerData) -> dict[str, GapStats]:
    """Per label: fraction of frames missing (NaN) and filled, the longest gap in s, the number of gaps."""
    missing = ~np.isfinite(markers.points).all(axis=2)
    n = max(markers.n_frames, 1)
    out = {}
    for i, lab in enumerate(markers.labels):
        starts, ends = true_runs(missing[:, i])
        longest = int((ends - starts).max()) if starts.size else 0
        out[lab] = GapStats(float(missing[:, i].sum() / n), float(markers.filled[:, i].sum() / n),
                            longest / markers.rate_hz, int(starts.size))
    return out
