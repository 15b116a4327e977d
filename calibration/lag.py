"""Glove-to-tracker lag: the shift that best lines up each bend sensor with its target angle.

The glove's samples lag the tracker by an unknown few tens of ms: the glove sample stamped t shows the
hand as the tracker saw it at t - lag. For every candidate lag L (a sub-frame grid, vectorised), the
target angle is sampled at glove time - L and compared with the raw counts mapped monotonically onto
the angle's scale by rank (quantile mapping: the sensor response is nonlinear but monotone, so no
sensor model is needed), less a constant and a direction-dependent offset c * tanh(v / 15 deg/s)
(sensor hysteresis would otherwise read as extra lag). The mean squared misfit over L, each series
(trial x flexion sensor) scaled
by its own best misfit, is summed over series; its minimum, refined by a parabola, is the lag.
The spread of the per-series minima gives a standard error; the correlation of the mapped counts
with the aligned angle is the second confidence figure.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from calibration.glove_fit import sample_at
from devices.glove_5dt import SENSOR_TARGET

METHOD = "least misfit of rank-mapped flexion sensors to their target angles over candidate lags"
HYSTERESIS_V0 = 15.0     # deg/s: speed at which the direction-dependent (hysteresis) offset saturates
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


def _angles_at_lags(glove_t, raw, table_t, angle, lags):
    t = np.asarray(glove_t, dtype=float)
    r = np.asarray(raw, dtype=float)
    if t.size > MAX_SAMPLES:
        keep = np.linspace(0, t.size - 1, MAX_SAMPLES).round().astype(int)
        t, r = t[keep], r[keep]
    T = t[None, :] - lags[:, None]
    A = sample_at(table_t, angle, T.ravel()).reshape(T.shape)
    ok = np.isfinite(r) & np.isfinite(A).all(axis=0)
    return t[ok], r[ok], A[:, ok]


def series_curve(glove_t, raw, table_t, angle, lags, passes: int = 2, v0_deg_s: float = HYSTERESIS_V0):
    """Mean squared misfit (K,) deg^2 of the angle at glove_t - lags against the quantile-mapped raw
    counts, the correlation at the best lag, and n; (None, 0, n) when the series is unusable.

    The raw counts are mapped onto the angle's distribution by rank (a monotone map of either sign,
    so no sensor model is needed); the map is re-made at the first pass's best lag. A constant and a
    direction-dependent offset c * tanh(velocity / v0) are projected out of the misfit: sensor
    hysteresis (play) otherwise looks like extra lag.
    """
    t, r, A = _angles_at_lags(glove_t, raw, table_t, angle, lags)
    n = r.size
    if n < 10 or np.unique(r).size < 3:
        return None, 0.0, n
    q = (average_ranks(r) + 0.5) / n
    k = int(np.argmin(np.abs(lags)))
    for _ in range(max(1, passes)):
        ref = A[k]
        c = np.corrcoef(ref, r)[0, 1]
        if not np.isfinite(c):
            return None, 0.0, n
        yhat = np.quantile(ref, q if c >= 0 else 1.0 - q)
        E = A - yhat[None, :]                                           # (K, n) misfit per lag
        with np.errstate(invalid="ignore", divide="ignore"):
            vel = np.gradient(ref, t) if np.all(np.diff(t) > 0) else np.gradient(ref) * (n / max(np.ptp(t), 1e-9))
        vel = np.where(np.isfinite(vel), vel, 0.0)
        Z = np.column_stack([np.ones(n), np.tanh(vel / v0_deg_s)])
        coef, *_ = np.linalg.lstsq(Z, E.T, rcond=None)                # (2, K)
        mse = ((E.T - Z @ coef) ** 2).mean(axis=0)
        k = int(np.argmin(mse))
    corr = float(np.corrcoef(A[k], yhat)[0, 1])
    return mse, corr, n


def estimate_lag_full(pairs: Sequence, sensors: Mapping[str, str] = SENSOR_TARGET, max_lag_s: float = 0.15,
                      step_s: float = 0.001, min_range_deg: float = 10.0, min_correlation: float = 0.3,
                      flexion_only: bool = True) -> LagEstimate:
    """pairs [(trial, GloveData, AngleTable)] -> LagEstimate. ValueError when nothing moved enough."""
    lags = np.arange(-max_lag_s, max_lag_s + step_s / 2, step_s)
    use = {s: a for s, a in sensors.items() if not flexion_only or a.endswith("_fe")} or dict(sensors)
    curves, weights, per = [], [], []
    half = max(3 * step_s, 0.006)
    for name, glove, table in pairs:
        cols = list(table.columns)
        for sensor, angle in use.items():
            if sensor not in glove.sensors or angle not in cols:
                continue
            target = np.asarray(table.values, dtype=float)[:, cols.index(angle)]
            fin = target[np.isfinite(target)]
            if fin.size < 10 or np.ptp(fin) < min_range_deg:
                continue
            mse, corr, n = series_curve(glove.time_s, glove.column(sensor), table.time_s, target, lags)
            if mse is None or not corr >= min_correlation:
                continue
            lag_i, _ = _refine_peak(lags, -mse, half)
            # misfit relative to the series' own best: sums like a log-likelihood over series
            curves.append(n * mse / max(float(mse.min()), 1e-12)); weights.append(n)
            per.append((name, sensor, lag_i, corr, n))
    if not curves:
        raise ValueError("no sensor moved enough (and correlated with its angle) to estimate the lag")
    w = np.asarray(weights, dtype=float)
    total = np.asarray(curves).sum(axis=0)
    lag, _ = _refine_peak(lags, -total, half)
    score = w.sum() / total                   # 1 at the best lag of every series, lower elsewhere
    peak = float(np.average([p[3] for p in per], weights=w))
    li = np.array([p[2] for p in per])
    if li.size > 1:
        mean = np.average(li, weights=w)
        sd = float(np.sqrt(np.average((li - mean) ** 2, weights=w) * li.size / (li.size - 1)))
        stderr = sd / np.sqrt(li.size)
    else:
        stderr = float("nan")
    return LagEstimate(lag_s=lag, stderr_s=stderr, peak_correlation=peak, n_series=len(per),
                       lags_s=lags, score=score, per_series=tuple(per))


def estimate_lag(pairs: Sequence, sensors: Mapping[str, str] = SENSOR_TARGET, max_lag_s: float = 0.15,
                 **kw) -> tuple[float, LagEstimate]:
    """-> (lag_s, LagEstimate with stderr_s and peak_correlation as the confidence figures)."""
    est = estimate_lag_full(pairs, sensors, max_lag_s=max_lag_s, **kw)
    return est.lag_s, est
