"""Per-sensor glove models: raw counts -> angle in degrees (fit/predict, JSON dicts, never pickle).

Every model: ``fit(raw, angle_deg, weights=None)`` with raw (n,) counts (CrossTalk: (n, 1 + k), own
sensor first, then its neighbours), angle (n,) degrees, NaN pairs dropped; ``predict(raw) ->
(angle_deg (n,), out_of_range (n,) bool)`` (out_of_range: outside the raw range seen while fitting;
such values are still converted). Learned attributes end in ``_``; ``notes_`` says what the fit had
to give up (fallbacks). ``to_dict()`` -> ``{"type", "params", "raw_range", "notes"}``;
``model_from_dict(d)`` rebuilds any of them.

Models:
- ``LogLinear``: the paper's Eq. 10, phi = k1 + k2 R + k3 ln(sign (R - k4)) (sign +1 is the paper's
  form, k4 strictly below the smallest raw value seen; sign -1 mirrors it for sensors whose counts
  fall as they bend, k4 above the largest). Robust (soft-L1) fit; linear/constant fallback.
- ``MonotoneSpline``: monotone PCHIP through isotonic bin medians, linear beyond the end knots (above the last
  with the knots' slope over their top quarter).
- ``CrossTalk``: a LogLinear of the sensor's own counts plus a ridge-regularised linear correction
  from the neighbouring sensors' counts.
"""
from __future__ import annotations

import copy
import math

import numpy as np

from handcal.core.options import expected_one_of

MIRROR_ADVANTAGE = 0.8       # the mirrored Eq. 10 (sign -1) must cut the robust cost by 20 %
MIN_DISTINCT_LOGLINEAR = 5      # fewer distinct raw values: Eq. 10 is not identifiable -> linear
END_CHORD = 1.0 / 16.0     # beyond its range Eq. 10 goes on with its mean slope over this share of the range's end
SPLINE_TOP_SHARE = 0.25    # above its last knot the spline goes on with its knots' slope over this share of their span
_S_GRID = np.linspace(math.log(1e-3), math.log(1e2), 36)   # d = (Rmin - k4)/span on a log grid
_S_BOUNDS = (math.log(1e-4), math.log(1e3))
GRID_MAX_SAMPLES = 2000   # the linear grid search runs on at most this many (evenly decimated) samples
# what the fits raise on data they cannot fit (and only that: anything else is a bug, and raises):
# ArithmeticError (FloatingPointError "no finite Eq. 10 fit", OverflowError, ZeroDivisionError from `math`),
# ValueError (`_clean`'s "no finite pairs", a math domain error) and np.linalg.LinAlgError (a singular system)
FIT_ERRORS = (ArithmeticError, ValueError, np.linalg.LinAlgError)


def _clean(raw, angle, weights, ncols=None):
    """Finite pairs: raw (m,) or (m, ncols), angle (m,), weights (m,) > 0."""
    raw = np.asarray(raw, dtype=float)
    y = np.asarray(angle, dtype=float).reshape(-1)
    if ncols is None:
        raw = raw.reshape(-1)
        ok = np.isfinite(raw)
    else:
        raw = raw.reshape(raw.shape[0], -1) if raw.ndim > 1 else raw.reshape(-1, 1)
        ok = np.isfinite(raw).all(axis=1)
    if raw.shape[0] != y.size:
        raise ValueError(f"raw has {raw.shape[0]} samples but angle has {y.size}")
    w = np.ones(y.size) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
    ok &= np.isfinite(y) & np.isfinite(w) & (w > 0)
    if not ok.any():
        raise ValueError("no finite (raw, angle) pairs to fit")
    return raw[ok], y[ok], w[ok]


def _wmedian(x, w):
    order = np.argsort(x)
    cw = np.cumsum(w[order])
    return float(x[order][np.searchsorted(cw, 0.5 * cw[-1])])


def _wrms(r, w):
    return float(np.sqrt(np.sum(w * r * r) / np.sum(w)))


def _wlinear(x, y, w):
    """Weighted straight line y = a + b x; b = 0 when x has one value."""
    sw = w.sum()
    xm, ym = (w * x).sum() / sw, (w * y).sum() / sw
    sxx = (w * (x - xm) ** 2).sum()
    b = 0.0 if sxx <= 1e-12 * max(1.0, xm * xm) * sw else float((w * (x - xm) * (y - ym)).sum() / sxx)
    return float(ym - b * xm), b


def _range_flags(r, lo, hi):
    r = np.asarray(r, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.isfinite(r) & ((r < lo) | (r > hi))


def _soft_l1_cost(u, y, w, x, f):
    """sum rho(w res^2 / f^2) of phi = a + b u + c ln(u + e^s), rho(z) = 2 (sqrt(1 + z) - 1)."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        res = x[0] + x[1] * u + x[2] * np.log(u + math.exp(min(x[3], 700.0))) - y
        c = float(np.sum(2.0 * (np.sqrt(1.0 + w * res * res / (f * f)) - 1.0)))
    return c if math.isfinite(c) else math.inf


def _robust_lm(u, y, w, x0, f, max_iter=60, tol=1e-6):
    """(a, b, c, s) minimising sum rho(w res^2 / f^2) (soft L1) of phi = a + b u + c ln(u + e^s), from x0.

    Levenberg-Marquardt, Marquardt scaling, s kept inside _S_BOUNDS (a step that would leave them is
    clipped; on a bound with the descent pointing outward the step is taken in (a, b, c) alone, which
    reaches the bounded optimum in a few steps instead of creeping along the bound); the Gauss-Newton
    matrix carries the loss's curvature along each residual, w (1 + z)^-3/2 (as scipy's least_squares
    does), the gradient w (1 + z)^-1/2. Stops when the cost falls by less than tol (relative) or after
    max_iter.
    """
    lo_s, hi_s = _S_BOUNDS
    x = np.asarray(x0, dtype=float).copy()
    x[3] = min(max(x[3], lo_s), hi_s)
    ff = f * f

    def state(x):
        """(e^s, u + e^s, ln(u + e^s), residuals, sqrt(1 + z), cost) at x, z = w res^2 / f^2."""
        d = math.exp(x[3])
        ud = u + d
        L = np.log(ud)
        res = x[0] + x[1] * u + x[2] * L - y
        z = w * res * res / ff
        sq = np.sqrt(1.0 + z)
        return d, ud, L, res, sq, float(np.sum(2.0 * (sq - 1.0)))

    d, ud, L, res, sq, cost = state(x)
    lam, nu = 1e-3, 2.0
    J = np.empty((4, u.size))
    J[0] = 1.0
    J[1] = u
    for _ in range(max_iter):
        s1 = 1.0 / sq
        J[2] = L
        J[3] = x[2] * d / ud
        Jw = J * (w * s1)
        g = Jw @ res                                  # gradient weights rho'(z) = (1 + z)^-1/2
        H = (Jw * (s1 * s1)) @ J.T                    # curvature rho' + 2 rho'' z = (1 + z)^-3/2
        hd = H.diagonal().copy()
        hd = np.maximum(hd, 1e-12 * max(float(hd.max()), 1e-300))
        pinned = (x[3] <= lo_s and g[3] > 0) or (x[3] >= hi_s and g[3] < 0)     # s held on its bound
        free = 3 if pinned else 4
        improved = False
        for _ in range(12):
            Hl = H[:free, :free].copy()
            Hl.flat[::free + 1] += lam * hd[:free]
            try:
                step = np.zeros(4)
                step[:free] = np.linalg.solve(Hl, -g[:free])
            except np.linalg.LinAlgError:
                lam, nu = lam * nu, nu * 2.0
                continue
            xn = x + step
            xn[3] = min(max(xn[3], lo_s), hi_s)
            step = xn - x
            dn, udn, Ln, rn, sqn, cn = state(xn)
            predicted = -(2.0 / ff) * float(g @ step + 0.5 * step @ H @ step)
            if math.isfinite(cn) and cn <= cost:
                improved = True
                gain = (cost - cn) / predicted if predicted > 0 else 0.0
                lam, nu = lam * max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3), 2.0     # Nielsen's rule
                break
            lam, nu = lam * nu, nu * 2.0
        if not improved:
            break
        drop = cost - cn
        x, d, ud, L, res, sq, cost = xn, dn, udn, Ln, rn, sqn, cn
        if drop <= tol * max(cost, 1e-300):
            break
    return x


class SensorModel:
    """Base class: shared range bookkeeping and (de)serialisation."""

    type_name = "base"
    n_inputs = 1

    def __init__(self):
        self.raw_range_ = None
        self.notes_ = ()

    def _set_range(self, r):
        self.raw_range_ = (float(np.min(r)), float(np.max(r)))

    def _check_fitted(self):
        if self.raw_range_ is None:
            raise RuntimeError(f"{type(self).__name__} is not fitted")

    def fit_from(self, start, raw, angle, weights=None) -> "SensorModel":
        """fit() on data close to what the fitted model ``start`` saw (e.g. a cross-validation fold of
        it), started from ``start``; models without a warm start just fit."""
        return self.fit(raw, angle, weights)

    def shifted(self, deg: float) -> "SensorModel":
        """A copy of the fitted model whose every angle is ``deg`` degrees more (its curve moved up; the zero
        pinned to the static pose, `fit.pinned_to_zero`); nothing else changes."""
        self._check_fitted()
        m = copy.deepcopy(self)
        m._shift(float(deg))
        return m

    def _shift(self, deg: float) -> None:
        raise NotImplementedError

    def params(self) -> dict:
        raise NotImplementedError

    def to_dict(self) -> dict:
        self._check_fitted()
        return {"type": self.type_name, "params": self.params(), "raw_range": list(self.raw_range_),
                "notes": list(self.notes_)}

    @classmethod
    def from_dict(cls, d: dict) -> "SensorModel":
        if d.get("type") != cls.type_name:
            raise ValueError(f"model type {d.get('type')!r} is not {cls.type_name!r}")
        m = cls._from_params(d["params"])
        m.raw_range_ = (float(d["raw_range"][0]), float(d["raw_range"][1]))
        m.notes_ = tuple(d.get("notes", ()))
        return m


class LogLinear(SensorModel):
    """phi = k1 + k2 R + k3 ln(sign (R - k4)) degrees (Eq. 10 of the paper for sign = +1)."""

    type_name = "loglinear"

    def __init__(self, f_scale_deg: float | None = None):
        super().__init__()
        self.f_scale_deg = f_scale_deg
        self.k_ = None          # (k1, k2, k3, k4)
        self.sign_ = 1
        self.fallback_ = None   # None | "linear" | "constant"
        self.f_ = None          # the soft-L1 scale (deg) the fit used (not saved: only fit_from needs it)

    # -- fitting -----------------------------------------------------------------------------
    def fit(self, raw, angle, weights=None, grid_cache=None) -> "LogLinear":
        """grid_cache: see ``_grid``."""
        r, y, w = _clean(raw, angle, weights)
        self._set_range(r)
        lo, hi = self.raw_range_
        n_distinct = np.unique(r).size
        notes = []
        a, b = _wlinear(r, y, w)
        if n_distinct == 1:
            self._set_linear(_wmedian(y, w), 0.0, "constant")
            notes.append("one distinct raw value: constant angle (weighted median)")
        elif n_distinct < MIN_DISTINCT_LOGLINEAR or y.size < 8:
            self._set_linear(a, b, "linear")
            notes.append(f"only {n_distinct} distinct raw values / {y.size} samples: linear fit")
        else:
            try:
                grids = [self._grid(r, y, w, sign, lo, hi, grid_cache) for sign in (1, -1)]
                res0 = min(grids, key=lambda g: g[0])[2]
                f = self.f_scale_deg or max(1.4826 * float(np.median(np.abs(res0 - np.median(res0)))), 0.05)
                self.f_ = f
                cands = [self._refine(r, y, w, sign, lo, hi, g[1], f) for sign, g in zip((1, -1), grids)]
                best = cands[0]
                # the paper's orientation (singularity below the range) unless the mirrored one is
                # clearly better: a singularity just above the range ruins extrapolation to larger bends
                if cands[1] is not None and (best is None or cands[1][0] < MIRROR_ADVANTAGE * best[0]):
                    best = cands[1]
                if best is None:
                    raise FloatingPointError("no finite Eq. 10 fit")
                lin_cost = self._robust_cost(y - (a + b * r), w, f)
                if not best[0] < lin_cost:
                    self._set_linear(a, b, "linear")
                    notes.append("Eq. 10 no better than a straight line: linear fit")
                else:
                    _, k, sign = best
                    self.k_, self.sign_, self.fallback_ = k, sign, None
            except FIT_ERRORS as exc:   # never fail on real data: say so and fall back
                self._set_linear(a, b, "linear")
                notes.append(f"Eq. 10 fit failed ({type(exc).__name__}): linear fit")
        self.notes_ = tuple(notes)
        return self

    def _set_linear(self, k1, k2, kind):
        lo = self.raw_range_[0]
        span = max(self.raw_range_[1] - lo, 1.0)
        self.k_ = (float(k1), float(k2), 0.0, float(lo - span))
        self.sign_ = 1
        self.fallback_ = kind

    @staticmethod
    def _robust_cost(res, w, f):
        z = (res / f) ** 2
        return float(np.sum(w * 2.0 * (np.sqrt(1.0 + z) - 1.0)))

    @staticmethod
    def _u(r, sign, lo, hi):
        return (r - lo) / (hi - lo) if sign > 0 else (hi - r) / (hi - lo)     # in [0, 1]

    def _grid(self, r, y, w, sign, lo, hi, cache=None):
        """Least squares over a log grid of d (linear in a, b, c): (cost, x0, residuals), on at most
        GRID_MAX_SAMPLES evenly decimated samples (cost and residuals: all samples).

        All grid points at once: ln(u + d) = ln d + ln(1 + u/d), whose part orthogonal (weighted) to
        the straight line in u gives each point's c, cost and line in closed form (no per-point solve).
        cache: optional dict for fits of other angles y to the same counts r and weights w (CrossTalk's
        rounds): the grid's y-independent part is computed once per orientation.
        """
        key = (sign, lo, hi, r.size, float(r[0]), float(w[0]))
        pre = None if cache is None else cache.get(key)
        if pre is None:
            u_all = self._u(r, sign, lo, hi)
            step = -(-u_all.size // GRID_MAX_SAMPLES)               # the grid only seeds the refinement
            if step > 1 and np.unique(u_all[::step]).size < MIN_DISTINCT_LOGLINEAR:
                step = 1
            u, ws = u_all[::step], w[::step]
            sw = ws.sum()
            um = (ws @ u) / sw
            du = u - um
            suu = ws @ (du * du)
            D = np.exp(_S_GRID)
            M = np.log1p(u[None, :] / D[:, None])                  # (G, n) ln(u + d) - ln d
            Mm = M @ ws / sw
            b_M = M @ (ws * du) / suu
            sMM = (M * M) @ ws - sw * Mm * Mm - suu * b_M * b_M     # weighted |perp part|^2
            ok = sMM > 1e-12 * np.maximum((M * M) @ ws, 1e-300)
            pre = (u_all, step, ws, sw, um, du, suu, D, M, Mm, b_M, sMM, ok)
            if cache is not None:
                cache[key] = pre
        u_all, step, w_s, sw, um, du, suu, D, M, Mm, b_M, sMM, ok = pre
        y_all, w_all = y, w
        y, w = y[::step], w_s
        ym = (w @ y) / sw
        b_y = (w @ (du * (y - ym))) / suu
        y_perp = y - ym - b_y * du                              # y less its weighted straight line
        sMy = M @ (w * y_perp)
        c = np.where(ok, sMy / np.where(ok, sMM, 1.0), 0.0)
        cost = (w @ (y_perp * y_perp)) - c * sMy
        g = int(np.argmin(cost))
        bb = b_y - c[g] * b_M[g]
        aa = ym - c[g] * (Mm[g] + math.log(D[g])) - bb * um
        res = aa + bb * u_all + c[g] * np.log(u_all + D[g]) - y_all
        return float(w_all @ (res * res)), np.array([aa, bb, c[g], _S_GRID[g]]), res

    def _refine(self, r, y, w, sign, lo, hi, x0, f):
        """Robust (soft-L1, scale f) refinement of phi = a + b u + c ln(u + e^s): (cost, k, sign).

        Minimises sum rho(w res^2 / f^2), rho(z) = 2 (sqrt(1 + z) - 1), the objective scipy's
        least_squares(loss="soft_l1") has for residuals sqrt(w) res, by ``_robust_lm`` (4 x 4 steps)."""
        u = self._u(r, sign, lo, hi)
        x = _robust_lm(u, y, w, x0, f)
        k = self._k_from_x(x, sign, lo, hi)
        if k is None:
            return None
        pred = self._eval(r, k, sign)[0]
        if not np.all(np.isfinite(pred)):
            return None
        return self._robust_cost(pred - y, w, f), k, sign

    @staticmethod
    def _k_from_x(x, sign, lo, hi):
        """(a, b, c, s) of the unit-range form -> raw-count parameters (k1..k4); None if not finite."""
        aa, bb, cc, s = (float(v) for v in x[:4])
        d, span = math.exp(s), hi - lo
        # back to raw counts: u = sign (R - R0)/span, ln(u + d) = ln(sign (R - k4)) - ln(span)
        if sign > 0:
            k4, k2, k1 = lo - d * span, bb / span, aa - bb * lo / span - cc * math.log(span)
        else:
            k4, k2, k1 = hi + d * span, -bb / span, aa + bb * hi / span - cc * math.log(span)
        k = (k1, k2, cc, k4)
        return k if all(math.isfinite(v) for v in k) else None

    def _to_x(self, k, sign, lo, hi):
        """Raw-count parameters (k1..k4) -> (a, b, c, s) of the unit-range form (inverse of _refine)."""
        k1, k2, k3, k4 = k
        span = hi - lo
        if sign > 0:
            d, bb = (lo - k4) / span, k2 * span
            aa = k1 + bb * lo / span + k3 * math.log(span)
        else:
            d, bb = (k4 - hi) / span, -k2 * span
            aa = k1 - bb * hi / span + k3 * math.log(span)
        return np.array([aa, bb, k3, math.log(max(d, 1e-300))])

    def refit(self, raw, angle, weights=None, grid_cache=None) -> "LogLinear":
        """fit() started from this fitted model (same orientation, its parameters as one more start);
        used by CrossTalk's alternation, whose targets change little between rounds. grid_cache: see
        ``_grid``."""
        if self.k_ is None or self.fallback_ is not None:
            return self.fit(raw, angle, weights, grid_cache)
        sign, k_prev = self.sign_, self.k_
        r, y, w = _clean(raw, angle, weights)
        self._set_range(r)
        lo, hi = self.raw_range_
        if np.unique(r).size < MIN_DISTINCT_LOGLINEAR or y.size < 8:
            return self.fit(raw, angle, weights, grid_cache)
        try:
            a, b = _wlinear(r, y, w)
            cost, xg, res0 = self._grid(r, y, w, sign, lo, hi, grid_cache)
            f = self.f_scale_deg or max(1.4826 * float(np.median(np.abs(res0 - np.median(res0)))), 0.05)
            self.f_ = f
            xp = self._to_x(k_prev, sign, lo, hi)
            u = self._u(r, sign, lo, hi)
            starts = [xg] + ([xp] if np.all(np.isfinite(xp)) else [])
            x0 = min(starts, key=lambda x: _soft_l1_cost(u, y, w, x, f))
            best = self._refine(r, y, w, sign, lo, hi, x0, f)
            if best is None or not best[0] < self._robust_cost(y - (a + b * r), w, f):
                return self.fit(raw, angle, weights, grid_cache)
            self.k_, self.sign_, self.fallback_ = best[1], sign, None
            self.notes_ = ()
            return self
        except FIT_ERRORS:             # the warm start failed on these data: fit() from scratch
            return self.fit(raw, angle, weights, grid_cache)

    def refit_fallback(self, raw, angle, weights=None) -> "LogLinear":
        """This model's fallback (straight line or constant, as fit() sets them) fitted to new angles of the
        same counts; its notes stay. Anything else: fit()."""
        if self.fallback_ not in ("linear", "constant"):
            return self.fit(raw, angle, weights)
        r, y, w = _clean(raw, angle, weights)
        self._set_range(r)
        if self.fallback_ == "constant":
            self._set_linear(_wmedian(y, w), 0.0, "constant")
        else:
            self._set_linear(*_wlinear(r, y, w), "linear")
        return self

    def fit_from(self, start, raw, angle, weights=None) -> "LogLinear":
        """The robust refinement alone, from the fitted LogLinear ``start`` (its orientation, parameters and
        soft-L1 scale), on data close to what it saw, e.g. a cross-validation fold of its samples: no grid,
        no second orientation. Anything ``start`` cannot seed (a fallback, too few distinct values, a
        refinement no better than a straight line) falls back to fit()."""
        if not isinstance(start, LogLinear) or start.k_ is None or start.fallback_ is not None or start.f_ is None:
            return self.fit(raw, angle, weights)
        r, y, w = _clean(raw, angle, weights)
        if y.size < 8 or np.unique(r).size < MIN_DISTINCT_LOGLINEAR:
            return self.fit(raw, angle, weights)
        self._set_range(r)
        lo, hi = self.raw_range_
        f = self.f_scale_deg or start.f_
        try:
            x0 = self._to_x(start.k_, start.sign_, lo, hi)
            best = self._refine(r, y, w, start.sign_, lo, hi, x0, f) if np.all(np.isfinite(x0)) else None
            a, b = _wlinear(r, y, w)
            if best is None or not best[0] < self._robust_cost(y - (a + b * r), w, f):
                return self.fit(raw, angle, weights)
        except FIT_ERRORS:             # the warm start failed on these data: fit() from scratch
            return self.fit(raw, angle, weights)
        self.k_, self.sign_, self.fallback_, self.f_ = best[1], best[2], None, f
        self.notes_ = ()
        return self

    # -- prediction --------------------------------------------------------------------------
    @staticmethod
    def _eval(r, k, sign):
        k1, k2, k3, k4 = k
        r = np.asarray(r, dtype=float)
        arg = sign * (r - k4)
        eps = 1e-6 * max(abs(k4), 1.0)
        with np.errstate(invalid="ignore"):
            clamped = np.isfinite(r) & (arg < eps)
        arg = np.where(clamped, eps, arg)
        rr = np.where(clamped, k4 + sign * eps, r)
        with np.errstate(invalid="ignore", divide="ignore"):
            out = k1 + k2 * rr + (k3 * np.log(arg) if k3 != 0.0 else 0.0)
        return out, clamped

    def predict(self, raw):
        """raw (n,) counts -> (angle (n,) deg, out_of_range (n,) bool); NaN raw -> NaN, not flagged.

        Beyond the raw range seen while fitting, Eq. 10 goes on as a straight line from its value at the
        range's end with its mean slope over the range's outer END_CHORD (``_end_slopes``; as the spline
        goes on with its end segment's): its singularity, a few counts past the range or at its very edge,
        is not evidence."""
        self._check_fitted()
        r = np.asarray(raw, dtype=float).reshape(-1)
        out, clamped = self._eval(r, self.k_, self.sign_)
        lo, hi = self.raw_range_
        with np.errstate(invalid="ignore"):
            end = np.where(r < lo, lo, np.where(r > hi, hi, np.nan))
        past = np.isfinite(end)
        if past.any():
            e = end[past]
            at_end, bad = self._eval(e, self.k_, self.sign_)
            out[past] = at_end + self._end_slopes(e) * (r[past] - e)
            clamped[past] = bad
        return out, _range_flags(r, *self.raw_range_) | clamped

    def _shift(self, deg):
        k1, k2, k3, k4 = self.k_
        self.k_ = (k1 + deg, k2, k3, k4)

    def _end_slopes(self, e):
        """deg/count at the range's ends e (n,) (each lo or hi): Eq. 10's mean slope over the outer
        END_CHORD of the raw range (the chord from the end inwards), not its tangent at the end, which
        near the singularity (Eq. 10 allows it 1e-4 of the range past the smallest count) is the
        singularity's slope, not the sensor's: tens of degrees per count."""
        lo, hi = self.raw_range_
        span = hi - lo
        k1, k2, k3, k4 = self.k_
        if not span > 0 or k3 == 0.0:
            return np.full(e.shape, k2)
        inner = np.where(e <= lo, lo + END_CHORD * span, hi - END_CHORD * span)
        return (self._eval(e, self.k_, self.sign_)[0] - self._eval(inner, self.k_, self.sign_)[0]) / (e - inner)

    def params(self):
        k1, k2, k3, k4 = self.k_
        return {"k1": k1, "k2": k2, "k3": k3, "k4": k4, "sign": int(self.sign_), "fallback": self.fallback_}

    @classmethod
    def _from_params(cls, p):
        m = cls()
        m.k_ = (float(p["k1"]), float(p["k2"]), float(p["k3"]), float(p["k4"]))
        m.sign_ = int(p.get("sign", 1))
        m.fallback_ = p.get("fallback")
        return m


def _bin_medians(idx, v, counts, bins):
    """np.median(v[idx == b]) for every b in bins (counts: np.bincount(idx)), from one sort."""
    sv = v[np.lexsort((v, idx))]
    start = np.cumsum(counts) - counts
    c, s0 = counts[bins], start[bins]
    lo, hi = sv[s0 + (c - 1) // 2], sv[s0 + c // 2]
    return np.where(c % 2 == 1, lo, (lo + hi) / 2)


def _pava(y, w):
    """Weighted isotonic (non-decreasing) regression; returns block (start, stop, value) lists."""
    starts, stops, vals, wts = [], [], [], []
    for i in range(y.size):
        starts.append(i)
        stops.append(i + 1)
        vals.append(float(y[i]))
        wts.append(float(w[i]))
        while len(vals) > 1 and vals[-2] > vals[-1]:
            wv = wts[-2] + wts[-1]
            v = (vals[-2] * wts[-2] + vals[-1] * wts[-1]) / wv
            stops[-2] = stops[-1]
            vals[-2] = v
            wts[-2] = wv
            del starts[-1], stops[-1], vals[-1], wts[-1]
    return starts, stops, vals


class MonotoneSpline(SensorModel):
    """Monotone PCHIP through isotonic medians of raw-value bins; linear beyond the end knots."""

    type_name = "spline"

    def __init__(self, n_bins: int = 16, min_count: int = 3):
        super().__init__()
        self.n_bins = n_bins
        self.min_count = min_count
        self.knots_raw_ = None
        self.knots_angle_ = None
        self.slopes_ = None      # (below first knot, above last knot), deg/count

    def fit(self, raw, angle, weights=None) -> "MonotoneSpline":
        r, y, w = _clean(raw, angle, weights)
        self._set_range(r)
        lo, hi = self.raw_range_
        notes = []
        uniq = np.unique(r)
        if uniq.size <= self.n_bins:                         # few distinct values: one bin each
            idx = np.searchsorted(uniq, r)
            nb = uniq.size
        else:
            plo, phi = np.percentile(r, [0.5, 99.5])
            if not phi > plo:
                plo, phi = lo, hi
            edges = np.linspace(plo, phi, self.n_bins + 1)
            idx = np.clip(np.searchsorted(edges, r, side="right") - 1, 0, self.n_bins - 1)
            nb = self.n_bins
        counts = np.bincount(idx, minlength=nb)
        min_count = min(self.min_count, max(1, r.size // max(nb, 1)))
        keep = np.flatnonzero(counts >= min_count)
        xs, ys, cs = _bin_medians(idx, r, counts, keep), _bin_medians(idx, y, counts, keep), counts[keep].astype(float)
        if xs.size == 0:
            xs, ys, cs = np.array([_wmedian(r, w)]), np.array([_wmedian(y, w)]), np.array([1.0])
        direction = 1.0
        if xs.size > 1:
            _, slope = _wlinear(r, y, w)
            direction = -1.0 if slope < 0 else 1.0
        starts, stops, vals = _pava(direction * ys, cs)
        kx = np.array([np.average(xs[a:b], weights=cs[a:b]) for a, b in zip(starts, stops)])
        ky = direction * np.array(vals)
        if kx.size == 1:
            notes.append("a single knot: constant angle")
            self.slopes_ = (0.0, 0.0)
        else:
            # Above the last knot: the knots' weighted straight line over the top SPLINE_TOP_SHARE of their span,
            # not the chord of the last two, whose medians (few samples at the top of a take, each reference
            # angle's noise) gave 0.10 deg/count where the sensor's plateau was 0.06 (a little PIP 7 deg high
            # past the fitted range, docs/benchmarks.md 2026-12-24 "The little finger's glove DIP"). At a high
            # bend a 5DT sensor's counts per degree have reached their plateau (Fig. 5), so the top is a line;
            # the low end (the dead zone below the threshold, deg/count steep) keeps its chord.
            kw = np.array([cs[a:b].sum() for a, b in zip(starts, stops)])
            top = kx >= kx[-1] - SPLINE_TOP_SHARE * (kx[-1] - kx[0])
            top[-2:] = True
            high = _wlinear(kx[top], ky[top], kw[top])[1]
            self.slopes_ = (float((ky[1] - ky[0]) / (kx[1] - kx[0])), float(direction * max(direction * high, 0.0)))
        self.knots_raw_, self.knots_angle_ = kx, ky
        self.notes_ = tuple(notes)
        return self

    def predict(self, raw):
        """raw (n,) counts -> (angle (n,) deg, out_of_range (n,) bool)."""
        self._check_fitted()
        r = np.asarray(raw, dtype=float).reshape(-1)
        kx, ky = self.knots_raw_, self.knots_angle_
        if kx.size == 1:
            out = np.where(np.isfinite(r), ky[0], np.nan)
        else:
            from handcal.devices.interp import pchip

            inside = np.clip(r, kx[0], kx[-1])
            out = pchip(kx, ky, np.nan_to_num(inside, nan=kx[0]))
            out = np.where(r < kx[0], ky[0] + self.slopes_[0] * (r - kx[0]), out)
            out = np.where(r > kx[-1], ky[-1] + self.slopes_[1] * (r - kx[-1]), out)
            out = np.where(np.isfinite(r), out, np.nan)
        return out, _range_flags(r, *self.raw_range_)

    def _shift(self, deg):
        self.knots_angle_ = self.knots_angle_ + deg

    def params(self):
        return {"knots_raw": [float(v) for v in self.knots_raw_],
                "knots_angle": [float(v) for v in self.knots_angle_],
                "slope_low": self.slopes_[0], "slope_high": self.slopes_[1]}

    @classmethod
    def _from_params(cls, p):
        m = cls()
        m.knots_raw_ = np.asarray(p["knots_raw"], dtype=float)
        m.knots_angle_ = np.asarray(p["knots_angle"], dtype=float)
        m.slopes_ = (float(p["slope_low"]), float(p["slope_high"]))
        if m.knots_raw_.size < 1 or m.knots_raw_.size != m.knots_angle_.size or np.any(np.diff(m.knots_raw_) <= 0):
            raise ValueError("spline knots must be strictly increasing and as many as their angles")
        return m


class CrossTalk(SensorModel):
    """LogLinear(own counts) + sum_j coef_j (R_j - center_j)/scale_j over the neighbour sensors.

    fit/predict take raw (n, 1 + k): the own sensor, then the neighbours in ``neighbours`` order.
    ``predict(raw, sensors=names)`` also accepts a full (n, S) glove row with its column names.
    """

    type_name = "crosstalk"

    def __init__(self, neighbours: tuple[str, ...] = (), ridge: float = 1e-3, iterations: int = 3):
        super().__init__()
        self.neighbours = tuple(neighbours)
        self.ridge = ridge
        self.iterations = iterations
        self.base_ = None
        self.coef_ = None
        self.center_ = None
        self.scale_ = None
        self.neighbour_ranges_ = None

    @property
    def n_inputs(self):
        return 1 + len(self.neighbours)

    def _z(self, n):
        return (n - self.center_) / self.scale_

    def fit(self, raw, angle, weights=None, base0=None) -> "CrossTalk":
        """base0: optional LogLinear already fitted to (own counts, angle, weights) of exactly these samples
        (a cross-validation fold has it from the LogLinear candidate): the alternation's first Eq. 10,
        which it would otherwise fit again."""
        k = len(self.neighbours)
        X, y, w = _clean(raw, angle, weights, ncols=1 + k)
        if X.shape[1] != 1 + k:
            raise ValueError(f"CrossTalk needs {1 + k} raw columns, got {X.shape[1]}")
        own, nb = X[:, 0], X[:, 1:]
        self._set_range(own)
        self.neighbour_ranges_ = [(float(c.min()), float(c.max())) for c in nb.T]
        self.center_ = np.median(nb, axis=0) if k else np.zeros(0)
        spread = (np.percentile(nb, 95, axis=0) - np.percentile(nb, 5, axis=0)) if k else np.zeros(0)
        self.scale_ = np.where(spread > 1e-9, spread, 1.0)
        Z = self._z(nb)
        coef = np.zeros(k)
        base = LogLinear()
        notes = []
        grids = {}          # every round fits the same own counts and weights (to other targets)
        for it in range(max(1, self.iterations)):
            # later rounds start from the previous round's Eq. 10 (its targets moved only a little)
            if it == 0 and isinstance(base0, LogLinear) and base0.k_ is not None:
                base = copy.copy(base0)
            else:
                self._next_base(base, it == 0, own, y - Z @ coef, w, grids)
            if not k:
                break
            coef = self._irls_coef(base, own, y, w, Z, coef)
        self._next_base(base, not k, own, y - Z @ coef, w, grids)
        self.base_, self.coef_ = base, coef
        if base.notes_:
            notes.extend(f"base: {n}" for n in base.notes_)
        self.notes_ = tuple(notes)
        return self

    @staticmethod
    def _next_base(base, first, own, target, w, grids):
        """The alternation's Eq. 10 for the next round's target: fit (first round), refit from the previous
        round, or, once Eq. 10 has fallen back to a straight line or a constant (the own counts do not
        change between rounds), that same fallback again (``LogLinear.refit_fallback``)."""
        if first:
            base.fit(own, target, w, grid_cache=grids)
        elif base.fallback_ is not None:
            base.refit_fallback(own, target, w)
        else:
            base.refit(own, target, w, grid_cache=grids)

    def _irls_coef(self, base, own, y, w, Z, coef):
        """One Huber-like IRLS step of the neighbour coefficients given the Eq. 10 base (as in fit)."""
        k = Z.shape[1]
        res = y - base.predict(own)[0]
        sigma = max(1.4826 * float(np.median(np.abs(res - Z @ coef))), 0.05)
        ww = w / np.maximum(1.0, np.abs(res - Z @ coef) / (2.0 * sigma))    # Huber-like IRLS
        A = Z.T @ (ww[:, None] * Z) + self.ridge * ww.sum() * np.eye(k)
        return np.linalg.solve(A, Z.T @ (ww * res))

    def predict(self, raw, sensors=None, own: str | None = None):
        """raw (n, 1 + k) own-then-neighbours, or (n, S) with ``sensors`` names and ``own`` name."""
        self._check_fitted()
        X = np.asarray(raw, dtype=float)
        if sensors is not None:
            names = list(sensors)
            X = X[:, [names.index(own)] + [names.index(s) for s in self.neighbours]]
        X = X.reshape(X.shape[0], -1) if X.ndim > 1 else X.reshape(-1, 1)
        ang, flag = self.base_.predict(X[:, 0])
        for j in range(self.coef_.size):
            term, out = self.neighbour_term(j, X[:, 1 + j])
            ang = ang + term
            flag = flag | out
        return ang, flag

    def _shift(self, deg):
        self.base_ = self.base_.shifted(deg)

    def neighbour_term(self, j: int, counts):
        """The j-th neighbour's share of the angle: counts (n,) -> (deg (n,), out of its range (n,) bool).

        predict adds them to the base's angle one by one in ``neighbours`` order (a NaN neighbour adds 0),
        so a sample's angle does not depend on how many samples are predicted with it."""
        n = np.asarray(counts, dtype=float)
        z = np.nan_to_num((n - self.center_[j]) / self.scale_[j])
        return z * self.coef_[j], _range_flags(n, *self.neighbour_ranges_[j])

    def params(self):
        return {"base": self.base_.to_dict(), "neighbours": list(self.neighbours),
                "coef": [float(v) for v in self.coef_], "center": [float(v) for v in self.center_],
                "scale": [float(v) for v in self.scale_],
                "neighbour_ranges": [list(r) for r in self.neighbour_ranges_], "ridge": self.ridge}

    @classmethod
    def _from_params(cls, p):
        m = cls(neighbours=tuple(p["neighbours"]), ridge=float(p.get("ridge", 1e-3)))
        m.base_ = LogLinear.from_dict(p["base"])
        m.coef_ = np.asarray(p["coef"], dtype=float)
        m.center_ = np.asarray(p["center"], dtype=float)
        m.scale_ = np.asarray(p["scale"], dtype=float)
        m.neighbour_ranges_ = [tuple(map(float, r)) for r in p["neighbour_ranges"]]
        k = len(m.neighbours)
        if not (m.coef_.size == m.center_.size == m.scale_.size == len(m.neighbour_ranges_) == k):
            raise ValueError("crosstalk neighbours, coef, center, scale and ranges differ in length")
        return m


MODEL_TYPES = {cls.type_name: cls for cls in (LogLinear, MonotoneSpline, CrossTalk)}


def model_from_dict(d: dict) -> SensorModel:
    """Rebuild a fitted model from ``to_dict()`` output (ValueError/KeyError on a bad dict)."""
    cls = MODEL_TYPES.get(d.get("type"))
    if cls is None:
        raise ValueError(expected_one_of(d.get("type"), MODEL_TYPES, "unknown model type "))
    return cls.from_dict(d)
