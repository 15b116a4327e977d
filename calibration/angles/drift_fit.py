"""One digit's planar chain over a whole take: every frame's angles and each marker's slow drift, jointly.

    DriftChainFit(knot_s=2.0, drift_sd_mm=1.0, noise_mm=0.3).fit(g (12,), x (N,3,2) mm, time_s (N,), phi0 (N,3))
        phi_ (N,3) rad   the chain angles of every frame (proximal segment, joint 1, joint 2), NaN where unfit
        drift_ (N,6) mm  each marker's offset from the chain model's (a1, h1, a2, h2, a3, h3), smooth in time
        coef_ (K,6), knots_ (K+4,), iterations_, cost_ (final, halved sum of squares), frames_ (N,) bool used
    .predict(time_s) -> (N,6) mm the drift at those times (0 outside the take)

The model is `handcal.calibration.cor.planar`'s chain (lengths L1, L2; each marker at (a, h) from its joint in
the proximal segment's frame turned by b x the joint angle and slid s mm per rad), with the markers' (a, h)
no longer constants but a + Δa(t), h + Δh(t): a cubic B-spline over the take with a knot every `knot_s`
seconds, each coefficient with a prior N(0, drift_sd_mm). The angles are free in every frame (no smoother:
nothing can lag a real movement); only the drift is smooth. Skin drifting over the bone moves a marker in its
segment's frame; a change of angle moves it along a circle about the joint: a take that moves its joints
tells the two apart (the drift is what stays put in the segment frame while the segment turns), a take that
holds still leaves the drift to the prior (and the angles as the per-frame fit reads them).

Solved by Gauss-Newton on the marker residuals (sigma noise_mm) with the frames' 3x3 angle blocks eliminated
(Schur complement: a 6K x 6K system, K the number of knots), steps limited to 0.3 rad, until the largest
step is below `tol`. Frames without all three markers keep phi0 (the per-frame method's angles).
"""
from __future__ import annotations

import numpy as np

from handcal.calibration.cor.planar import _chain_rows

OFFSET_INDEX = (2, 3, 5, 6, 8, 9)       # a1, h1, a2, h2, a3, h3 in the chain's 12 parameters


def _knots(t0: float, t1: float, knot_s: float, degree: int = 3) -> np.ndarray:
    """Clamped knot vector over [t0, t1] with interior knots about every knot_s seconds."""
    span = max(t1 - t0, 1e-6)
    n_int = max(int(np.floor(span / knot_s)), 0)
    inner = np.linspace(t0, t1, n_int + 2)
    return np.concatenate([[t0] * degree, inner, [t1] * degree])


def _design(knots: np.ndarray, t: np.ndarray, degree: int = 3) -> np.ndarray:
    """(N, K) dense B-spline design matrix (t clipped into the knots' span)."""
    from scipy.interpolate import BSpline

    tt = np.clip(np.asarray(t, float), knots[degree], knots[-degree - 1])
    return BSpline.design_matrix(tt, knots, degree).toarray()


def _offset_jacobian(gc, phi):
    """(N,6,6) d(marker rows m1x, m1y, m2x, m2y, m3x, m3y) / d(a1, h1, a2, h2, a3, h3): marker k moves by
    (cos r_k, sin r_k) per mm of a_k and (sin r_k, -cos r_k) per mm of h_k (r_k its frame's angle)."""
    b1, b2 = gc[4], gc[7]
    p0, t1, t2 = phi[:, 0], phi[:, 1], phi[:, 2]
    r = np.stack([p0 + b1 * t1, p0 + t1 + b2 * t2, p0 + t1 + t2], 1)
    c, s = np.cos(r), np.sin(r)
    jd = np.zeros((phi.shape[0], 6, 6))
    for k in range(3):
        jd[:, 2 * k, 2 * k], jd[:, 2 * k + 1, 2 * k] = c[:, k], s[:, k]
        jd[:, 2 * k, 2 * k + 1], jd[:, 2 * k + 1, 2 * k + 1] = s[:, k], -c[:, k]
    return jd


class DriftChainFit:
    """Joint fit of a planar chain's angles (every frame) and its markers' slow drift (see the module)."""

    def __init__(self, knot_s: float = 2.0, drift_sd_mm: float = 1.0, noise_mm: float = 0.3,
                 max_iter: int = 12, tol: float = 1e-4, max_step_rad: float = 0.3):
        self.knot_s, self.drift_sd_mm, self.noise_mm = float(knot_s), float(drift_sd_mm), float(noise_mm)
        self.max_iter, self.tol, self.max_step_rad = int(max_iter), float(tol), float(max_step_rad)

    def _rows(self, g, phi, drift):
        gc = [np.full(phi.shape[0], v) for v in np.asarray(g, float)]
        for j, idx in enumerate(OFFSET_INDEX):
            gc[idx] = gc[idx] + drift[:, j]
        rows, j0, j1, j2 = _chain_rows(tuple(gc), phi[:, 0], phi[:, 1], phi[:, 2])
        return rows.T, np.stack([j0.T, j1.T, j2.T], -1), _offset_jacobian(gc, phi)   # (n,6), (n,6,3), (n,6,6)

    def fit(self, g, x, time_s, phi0):
        g = np.asarray(g, float)
        x = np.asarray(x, float)
        t = np.asarray(time_s, float)
        phi0 = np.asarray(phi0, float)
        n = x.shape[0]
        use = np.isfinite(x).all(axis=(1, 2)) & np.isfinite(phi0).all(1)
        self.frames_ = use
        self.phi_ = phi0.copy()
        self.drift_ = np.zeros((n, 6))
        self.iterations_ = 0
        self.cost_ = float("nan")
        if use.sum() < 10:
            self.knots_ = _knots(float(t[0]) if n else 0.0, float(t[-1]) if n else 1.0, self.knot_s)
            self.coef_ = np.zeros((self.knots_.size - 4, 6))
            return self
        tu = t[use]
        self.knots_ = _knots(float(tu[0]), float(tu[-1]), self.knot_s)
        B = _design(self.knots_, tu)                          # (m, K)
        K = B.shape[1]
        xs = x[use].reshape(-1, 6)
        phi = phi0[use].copy()
        coef = np.zeros((K, 6))
        w = 1.0 / self.noise_mm ** 2
        prior = 1.0 / self.drift_sd_mm ** 2
        cost = np.inf
        for it in range(self.max_iter):
            drift = B @ coef
            rows, jp, jd = self._rows(g, phi, drift)
            res = rows - xs                                   # (m,6)
            cost = 0.5 * (w * (res ** 2).sum() + prior * (coef ** 2).sum())
            app = w * np.einsum("nra,nrb->nab", jp, jp) + 1e-9 * np.eye(3)
            apd = w * np.einsum("nra,nrb->nab", jp, jd)       # (m,3,6)
            add = w * np.einsum("nra,nrb->nab", jd, jd)       # (m,6,6)
            bp = w * np.einsum("nra,nr->na", jp, res)
            bd = w * np.einsum("nra,nr->na", jd, res)
            inv = np.linalg.inv(app)
            ta = np.einsum("nab,nac->nbc", apd, inv)          # (m,6,3) = A_dp A_pp^-1
            M = add - np.einsum("nbc,ncd->nbd", ta, apd)      # (m,6,6)
            rhs = bd - np.einsum("nbc,nc->nb", ta, bp)        # (m,6)
            S = np.tensordot(B, B[:, :, None] * M.reshape(-1, 1, 36), axes=(0, 0))   # (K,K,36)
            S = S.reshape(K, K, 6, 6).transpose(0, 2, 1, 3).reshape(6 * K, 6 * K)
            S[np.diag_indices_from(S)] += prior
            r = (B.T @ rhs).reshape(-1) + prior * coef.reshape(-1)
            dc = np.linalg.solve(S, r).reshape(K, 6)
            dd = B @ dc                                       # (m,6)
            dphi = np.einsum("nab,nb->na", inv, bp - np.einsum("nab,nb->na", apd, dd))
            np.clip(dphi, -self.max_step_rad, self.max_step_rad, out=dphi)
            coef = coef - dc
            phi = phi - dphi
            self.iterations_ = it + 1
            if np.abs(dphi).max() < self.tol and np.abs(dc).max() < self.tol * 10:
                break
        drift = B @ coef
        rows, _, _ = self._rows(g, phi, drift)
        self.cost_ = float(0.5 * (w * ((rows - xs) ** 2).sum() + prior * (coef ** 2).sum()))
        self.coef_ = coef
        self.phi_[use] = phi
        self.drift_ = self.predict(t)
        return self

    def predict(self, time_s) -> np.ndarray:
        """(N,6) mm the fitted drift of (a1, h1, a2, h2, a3, h3) at time_s (0 outside the fitted take)."""
        t = np.asarray(time_s, float)
        out = np.zeros((t.size, 6))
        k = self.knots_
        inside = (t >= k[3]) & (t <= k[-4])
        if inside.any() and np.any(self.coef_):
            out[inside] = _design(k, t[inside]) @ self.coef_
        return out
