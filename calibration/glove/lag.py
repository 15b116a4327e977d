"""Glove-to-tracker lag: the shift that best lines up each bend sensor with its target angle.

The glove's samples lag the tracker by an unknown few tens of ms: the glove sample stamped t shows the
hand as the tracker saw it at t - lag. For every candidate lag L (a 1 ms grid, searched coarse to
fine: every 5 ms, then every 1 ms near the minima; vectorised over samples and lags), the
target angle is sampled at glove time - L and compared with the raw counts mapped monotonically onto
the angle's scale by rank (quantile mapping: the sensor response is nonlinear but monotone, so no
sensor model is needed), less a constant and a direction-dependent offset c * tanh(v / 15 deg/s)
(sensor hysteresis would otherwise read as extra lag; v is the angle's velocity averaged over 0.12 s,
since differentiated tracker noise would scramble the direction and leave the hysteresis as lag). The mean squared misfit over L, each series
(trial x flexion sensor) scaled
by its own best misfit, is summed over series; its minimum, refined by a parabola, is the lag.
The spread of the per-series minima gives a standard error; the correlation of the mapped counts
with the aligned angle is the second confidence figure.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from handcal.devices.glove_5dt import SENSOR_TARGET

METHOD = "least misfit of rank-mapped flexion sensors to their target angles over candidate lags"
HYSTERESIS_V0 = 15.0     # deg/s: speed at which the direction-dependent (hysteresis) offset saturates
VELOCITY_SMOOTH_S = 0.12   # s: moving average of the angle's velocity before the hysteresis term
MAX_SAMPLES = 4000        # longer series are decimated (evenly) to bound memory: lags x samples


@dataclass(frozen=True)
class LagEstimate:
    """lag_s (glove time - lag_s = tracker time), stderr_s, peak_correlation (0..1), the curve.

    score (K,): n-weighted relative fit quality per candidate lag, 1 where every series is at its best.
    """

    lag_s: float
    stderr_s: float
    peak_correlation: float
    n_series: int
    lags_s: np.ndarray                      # (K,) candidates
    score: np.ndarray                       # (K,) relative fit quality (max 1)
    per_series: tuple                       # ((trial, sensor, lag_s, peak_correlation, n), ...)
    method: str = METHOD

    def to_dict(self) -> dict:
        return {"method": self.method, "stderr_s": float(self.stderr_s),
                "peak_correlation": float(self.peak_correlation), "n_series": int(self.n_series)}


def average_ranks(x):
    """Ranks (n,) 0..n-1 of a 1-D array, ties sharing their mean rank."""
    x = np.asarray(x, dtype=float)
    uniq, inv, counts = np.unique(x, return_inverse=True, return_counts=True)
    start = np.cumsum(counts) - counts
    return (start + (counts - 1) / 2.0)[inv]


def _refine_peak(lags, score, half_window):
    """Sub-grid peak of score: parabola through the points within half_window of the best."""
    k = int(np.nanargmax(score))
    sel = np.abs(lags - lags[k]) <= half_window + 1e-12
    sel &= np.isfinite(score)
    if sel.sum() >= 3:
        c = np.polyfit(lags[sel] - lags[k], score[sel], 2)
        if c[0] < 0:
            dx = -c[1] / (2 * c[0])
            if abs(dx) <= half_window:
                return float(lags[k] + dx), float(np.polyval(c, dx))
    return float(lags[k]), float(score[k])


def _finite_for_all_lags(t, table_t, angle, lag_lo, lag_hi):
    """(n,) bool: the angle at t - L is finite for every L in [lag_lo, lag_hi] (``sample_at`` rules:
    inside the trial and every tracker frame touched by the linear interpolation finite)."""
    tt = np.asarray(table_t, dtype=float)
    if tt.size < 2:
        return np.zeros(t.size, bool)
    a, b = t - lag_hi, t - lag_lo
    inside = (a >= tt[0]) & (b <= tt[-1])
    ia = np.clip(np.searchsorted(tt, a, side="right") - 1, 0, tt.size - 2)
    ib = np.clip(np.searchsorted(tt, b, side="right") - 1, 0, tt.size - 2)
    nan_before = np.r_[0, np.cumsum(~np.isfinite(angle))]
    return inside & (nan_before[ib + 2] - nan_before[ia] == 0)      # frames ia .. ib + 1 all finite


class _Series:
    """One (trial, sensor) series: the glove samples whose target angle is finite at every candidate
    lag (decimated evenly to MAX_SAMPLES), raw counts r (n,), and the angle at t - L for any lags."""

    def __init__(self, glove_t, raw, table_t, angle, lag_lo, lag_hi):
        t = np.asarray(glove_t, dtype=float)
        r = np.asarray(raw, dtype=float)
        if t.size > MAX_SAMPLES:
            keep = np.linspace(0, t.size - 1, MAX_SAMPLES).round().astype(int)
            t, r = t[keep], r[keep]
        self.tt = np.asarray(table_t, dtype=float)
        self.v = np.asarray(angle, dtype=float)
        ok = np.isfinite(r) & _finite_for_all_lags(t, self.tt, self.v, lag_lo, lag_hi)
        self.t, self.r = t[ok], r[ok]
        self.n = int(self.r.size)

    def angles(self, lags):
        """(len(lags), n) degrees: the target angle at glove time - each lag (no NaN by construction)."""
        return np.interp(self.t[None, :] - np.asarray(lags, dtype=float)[:, None], self.tt, self.v)


def _smooth(x, t, window_s):
    """Centred moving average (n,) of x over about window_s seconds of samples (edges: the part inside)."""
    dt = np.median(np.diff(t)) if t.size > 1 else 0.0
    m = int(round(window_s / dt)) if dt > 0 else 1
    m = min(m | 1, max(1, (x.size - 1) | 1))
    if m <= 1:
        return x
    box = np.ones(m)
    return np.convolve(x, box, mode="same") / np.convolve(np.ones(x.size), box, mode="same")


def _misfit_model(series, ref, q, v0_deg_s, smooth_s=VELOCITY_SMOOTH_S):
    """At a reference alignment ref (n,): (quantile-mapped counts yhat (n,), orthonormal basis (n, <=2)
    of the constant and hysteresis terms), or None when ref and the counts do not correlate."""
    c = np.corrcoef(ref, series.r)[0, 1]
    if not np.isfinite(c):
        return None
    yhat = np.quantile(ref, q if c >= 0 else 1.0 - q)
    t, n = series.t, series.n
    with np.errstate(invalid="ignore", divide="ignore"):
        vel = np.gradient(ref, t) if np.all(np.diff(t) > 0) else np.gradient(ref) * (n / max(np.ptp(t), 1e-9))
    vel = np.where(np.isfinite(vel), vel, 0.0)
    vel = _smooth(vel, t, smooth_s)
    Z = np.column_stack([np.ones(n), np.tanh(vel / v0_deg_s)])
    U, s, _ = np.linalg.svd(Z, full_matrices=False)
    return yhat, U[:, s > s[0] * max(Z.shape) * np.finfo(float).eps]


def _mse(series, lags, model):
    """Mean squared misfit (len(lags),) deg^2 after projecting out the constant and hysteresis terms."""
    yhat, Q = model
    E = series.angles(lags) - yhat[None, :]
    R = E - (E @ Q) @ Q.T
    return np.einsum("kn,kn->k", R, R) / series.n


def _fill(curve, idx, series, lags, model):
    """Evaluate the misfit at the grid indices idx not yet in curve (NaN = not evaluated), in place."""
    idx = np.asarray(idx, dtype=int)
    idx = idx[(idx >= 0) & (idx < curve.size)]
    idx = idx[np.isnan(curve[idx])]
    if idx.size:
        curve[idx] = _mse(series, lags[idx], model)
    return curve


def _window(k, half_steps):
    return np.arange(k - half_steps, k + half_steps + 1)


def _sparse_curve(series, lags, coarse, c, h, passes, v0_deg_s):
    """Misfit curve (K,) on the grid lags, NaN where not evaluated: the coarse indices (every c-th),
    then the grid points within 2c + h steps of the coarse minimum (2c in the earlier passes: the
    curve can be bumpy at the 1 ms scale, two near-equal minima a few ms apart); the quantile
    map and the hysteresis basis are re-made at each pass's best lag. -> (curve, model) | (None, None)."""
    n = series.n
    q = (average_ranks(series.r) + 0.5) / n
    k = int(np.argmin(np.abs(lags)))
    curve = model = None
    for p in range(max(1, passes)):
        model = _misfit_model(series, series.angles(lags[[k]])[0], q, v0_deg_s)
        if model is None:
            return None, None
        curve = _fill(np.full(lags.size, np.nan), coarse, series, lags, model)
        kc = int(np.nanargmin(curve))
        _fill(curve, _window(kc, 2 * c + (h if p == max(1, passes) - 1 else 0)), series, lags, model)
        k = int(np.nanargmin(curve))
    return curve, model


def estimate_lag_full(pairs: Sequence, sensors: Mapping[str, str] = SENSOR_TARGET, max_lag_s: float = 0.15,
                      step_s: float = 0.001, min_range_deg: float = 10.0, min_correlation: float = 0.3,
                      flexion_only: bool = True, coarse_step_s: float = 0.005) -> LagEstimate:
    """pairs [(trial, GloveData, AngleTable)] -> LagEstimate. ValueError when nothing moved enough.

    Coarse to fine: each series' misfit is evaluated on a coarse_step_s sub-grid of the step_s grid
    over +-max_lag_s, then on the full grid near its minimum (and near the minimum of the sum), so
    the result equals the dense search wherever the curves are unimodal within coarse_step_s.
    ``lags_s``/``score`` hold the grid points evaluated for every series.
    """
    lags = np.arange(-max_lag_s, max_lag_s + step_s / 2, step_s)
    K = lags.size
    c = max(1, int(round(coarse_step_s / step_s)))
    coarse = np.unique(np.r_[np.arange(0, K, c), K - 1, np.argmin(np.abs(lags))])
    half = max(3 * step_s, 0.006)
    h = int(np.ceil(half / step_s - 1e-9))
    use = {s: a for s, a in sensors.items() if not flexion_only or a.endswith("_fe")} or dict(sensors)
    found = []              # (series, model, curve, n)
    per = []
    for name, glove, table in pairs:
        cols = list(table.columns)
        for sensor, angle in use.items():
            if sensor not in glove.sensors or angle not in cols:
                continue
            target = np.asarray(table.values, dtype=float)[:, cols.index(angle)]
            fin = target[np.isfinite(target)]
            if fin.size < 10 or np.ptp(fin) < min_range_deg:
                continue
            series = _Series(glove.time_s, glove.column(sensor), table.time_s, target, lags[0], lags[-1])
            if series.n < 10 or np.unique(series.r).size < 3:
                continue
            curve, model = _sparse_curve(series, lags, coarse, c, h, 2, HYSTERESIS_V0)
            if curve is None:
                continue
            k = int(np.nanargmin(curve))
            corr = float(np.corrcoef(series.angles(lags[[k]])[0], model[0])[0, 1])
            if not corr >= min_correlation:
                continue
            lag_i, _ = _refine_peak(lags, -curve, half)
            found.append((series, model, curve, series.n))
            per.append((name, sensor, lag_i, corr, series.n))
    if not found:
        raise ValueError("no sensor moved enough (and correlated with its angle) to estimate the lag")
    w = np.asarray([f[3] for f in found], dtype=float)
    mins = [max(float(np.nanmin(f[2])), 1e-12) for f in found]

    def total_at(idx):
        for series, model, curve, _ in found:
            _fill(curve, idx, series, lags, model)
        # misfit relative to the series' own best: sums like a log-likelihood over series
        return sum(n * curve[idx] / m for (_, _, curve, n), m in zip(found, mins))

    total = np.full(K, np.nan)
    total[coarse] = total_at(coarse)
    win = _window(int(np.nanargmin(total)), 2 * c + h)
    win = win[(win >= 0) & (win < K)]
    total[win] = total_at(win)
    lag, _ = _refine_peak(lags, -total, half)
    done = np.flatnonzero(np.isfinite(total))
    score = w.sum() / total[done]            # 1 at the best lag of every series, lower elsewhere
    peak = float(np.average([p[3] for p in per], weights=w))
    li = np.array([p[2] for p in per])
    if li.size > 1:
        mean = np.average(li, weights=w)
        sd = float(np.sqrt(np.average((li - mean) ** 2, weights=w) * li.size / (li.size - 1)))
        stderr = sd / np.sqrt(li.size)
    else:
        stderr = float("nan")
    return LagEstimate(lag_s=lag, stderr_s=stderr, peak_correlation=peak, n_series=len(per),
                       lags_s=lags[done], score=score, per_series=tuple(per))


def estimate_lag(pairs: Sequence, sensors: Mapping[str, str] = SENSOR_TARGET, max_lag_s: float = 0.15,
                 **kw) -> tuple[float, LagEstimate]:
    """-> (lag_s, LagEstimate with stderr_s and peak_correlation as the confidence figures)."""
    est = estimate_lag_full(pairs, sensors, max_lag_s=max_lag_s, **kw)
    return est.lag_s, est
