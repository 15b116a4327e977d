"""One digit's planar chain over a whole take: every frame's angles and each marker's slow drift, jointly.

    DriftChainFit(knot_s=4.0, drift_sd_mm=0.5, noise_mm=0.3, frames=("segment",), max_iter=40, line_search=True,
                  coupling_gain_sd=None)
        .fit(g (12,), x (N,3,2) mm, time_s (N,), phi0 (N,3), coupling=None)
        phi_ (N,3) rad   the chain angles of every frame (proximal segment, joint 1, joint 2)
        drift_ (N,6) mm  each marker's offset from the chain model's (a1, h1, a2, h2, a3, h3), smooth in time
                         (frames ("hand",): the markers' in-plane positions; both: (N,12))
        params_ (12,)    the chain with the take's refitted constants (L1, L2, b1, b2, s1, s2)
        coef_ (K,6), knots_ (K+4,), iterations_, cost_ (the objective: halved sum of the weighted squares,
        markers, priors, gauge and coupling), frames_ (N,) bool used
        coupling_gain_   the take's gain k of the coupling curve (1.0 when not refitted), coupling_gain_post_sd_
                         its posterior SD (prior and data; inf when not refitted)
    .predict(time_s) -> (N,6) mm the drift at those times (0 outside the take)

The model is `handcal.calibration.cor.planar`'s chain (lengths L1, L2; each marker at (a, h) from its joint in
the proximal segment's frame turned by b x the joint angle and slid s mm per rad), with the markers' (a, h)
no longer constants but a + Δa(t), h + Δh(t): a cubic B-spline over the take with a knot every `knot_s`
seconds, each coefficient with a prior N(0, drift_sd_mm); the chain's lengths, rolls and slides are refitted
as constants of the take (prior `GLOBAL_SD` about the personalised values), the drift is held out of the
distal joint's gauge (`gauge_sd_mm`), and `coupling` adds a prior on joint 2 given joint 1: joint 2 ~ k x the
curve of joint 1, k 1 or (`coupling_gain_sd`) a constant of the take with the prior N(1, coupling_gain_sd). The
drift, slow, takes the distal joint's level but not its fast changes, which the markers see: they set k where the
curve's gain is off (fitted to a reference DIP that reads its changes low), the curve the level. The angles are free in every frame (no smoother:
nothing can lag a real movement); only the drift is smooth. Skin drifting over the bone moves a marker in its
segment's frame; a change of angle moves it along a circle about the joint: a take that moves its joints
tells the two apart (the drift is what stays put in the segment frame while the segment turns), a take that
holds still leaves the drift to the prior (and the angles as the per-frame fit reads them).

Solved by Gauss-Newton on the marker residuals (sigma noise_mm) with the frames' 3x3 angle blocks eliminated
(Schur complement: a (6K + 6)-square system, + 1 with the coupling's gain, K the number of knots, its B-spline sums taken over each row's
4 non-zero basis functions), angle steps limited to 0.3 rad, each step halved until the objective goes down
(`line_search`; undamped it cycled between basins and the answer depended on the iteration count), until the
largest step is below `tol` or `max_iter` (40: the angles within 0.1 deg RMS of 150 iterations' on the noisy
level). Frames without all three markers keep phi0 (the per-frame method's angles).
"""
from __future__ import annotations

import numpy as np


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


class _Band:
    """A cubic B-spline design matrix B (m, K) by its 4 non-zero columns per row, for sums over the rows
    of B[n, i] B[n, j] X[n] without the (m, K, K) product."""

    def __init__(self, B: np.ndarray, degree: int = 3):
        m, K = B.shape
        w = degree + 1
        first = np.clip(np.argmax(B > 0, axis=1), 0, max(K - w, 0))
        self.order = np.argsort(first, kind="stable")
        j = first[self.order]
        self.starts = np.flatnonzero(np.r_[True, j[1:] != j[:-1]])
        self.j = j[self.starts]
        cols = np.minimum(first[:, None] + np.arange(w), K - 1)
        bv = np.take_along_axis(B, cols, 1)
        bv[first[:, None] + np.arange(w) > K - 1] = 0.0
        self.pairs = (bv[:, :, None] * bv[:, None, :]).reshape(m, w * w)[self.order]     # (m, 16)
        self.K, self.w = K, w

    def gram(self, X: np.ndarray) -> np.ndarray:
        """(K, K, c) sum over n of B[n, i] B[n, j] X[n] for X (m, c)."""
        K, w = self.K, self.w
        sums = np.add.reduceat(self.pairs[:, :, None] * X[self.order][:, None, :], self.starts, axis=0)
        out = np.zeros((K + w, K + w, X.shape[1]))
        for p in range(w):
            for q in range(w):
                out[self.j + p, self.j + q] += sums[:, p * w + q]
        return out[:K, :K]


GLOBAL_INDEX = (0, 1, 4, 7, 10, 11)     # L1, L2, b1, b2, s1, s2: constants of the take, refitted
GLOBAL_SD = (2.0, 2.0, 0.2, 0.2, 2.0, 2.0)   # their priors' SD about the personalised fit (mm, mm, -, -, mm/rad)
DRIFT_FRAMES = ("segment", "hand")


class DriftChainFit:
    """Joint fit of a planar chain's angles (every frame), its markers' slow drift and the take's chain
    constants (lengths, rolls, slides) (see the module). frames: where the drift is slow, "segment" (each
    marker's offset (a, h) in its segment's frame: skin over the bone), "hand" (the marker's in-plane
    position in the hand frame) or both (12 drift components, each with the prior drift_sd_mm)."""

    def __init__(self, knot_s: float = 4.0, drift_sd_mm=0.5, noise_mm: float = 0.3,
                 max_iter: int = 40, tol: float = 1e-4, max_step_rad: float = 0.3, global_sd=GLOBAL_SD,
                 gauge_sd_mm: float | None = 0.01, frames=("segment",), line_search: bool = True,
                 coupling_gain_sd: float | None = None):
        self.knot_s, self.noise_mm = float(knot_s), float(noise_mm)
        self.drift_sd_mm = drift_sd_mm
        self.max_iter, self.tol, self.max_step_rad = int(max_iter), float(tol), float(max_step_rad)
        self.global_sd = global_sd
        self.gauge_sd_mm = gauge_sd_mm
        self.frames = tuple(frames)
        self.line_search = bool(line_search)
        self.coupling_gain_sd = None if coupling_gain_sd is None else float(coupling_gain_sd)
        bad = [f for f in self.frames if f not in DRIFT_FRAMES]
        if bad or not self.frames:
            raise ValueError(f"frames {frames!r} (expected one or both of {', '.join(DRIFT_FRAMES)})")

    def settings(self) -> dict:
        return {"knot_s": self.knot_s, "drift_sd_mm": self.drift_sd_mm, "noise_mm": self.noise_mm,
                "max_iter": self.max_iter, "tol": self.tol, "max_step_rad": self.max_step_rad,
                "global_sd": self.global_sd, "gauge_sd_mm": self.gauge_sd_mm, "frames": self.frames,
                "line_search": self.line_search, "coupling_gain_sd": self.coupling_gain_sd}

    def fit(self, g, x, time_s, phi0, coupling=None):
        """g (12,) the personalised chain, x (N,3,2) the markers in its plane (mm, relative to the base),
        time_s (N,), phi0 (N,3) rad the per-frame angles to start from (and to keep where x is incomplete).
        coupling: None, or (curve, zero1, zero2, sd_rad): a prior joint2 - zero2 ~ N(curve(joint1 - zero1),
        sd_rad) in every frame (the subject's DIP-PIP coupling, `hand_model.coupling.DipCoupling`, with the
        chain's zero and the SD it fitted with)."""
        from handcal.calibration.cor.planar import chain_jacobian

        g = np.asarray(g, float)
        x = np.asarray(x, float)
        t = np.asarray(time_s, float)
        phi0 = np.asarray(phi0, float)
        n = x.shape[0]
        seg, hand = "segment" in self.frames, "hand" in self.frames
        nd = 6 * (seg + hand)
        use = np.isfinite(x).all(axis=(1, 2)) & np.isfinite(phi0).all(1)
        self.frames_ = use
        self.phi_ = phi0.copy()
        self.params_ = g.copy()
        self.iterations_ = 0
        self.cost_ = float("nan")
        self.coupling_gain_, self.coupling_gain_post_sd_ = 1.0, float("inf")
        self.knots_ = _knots(float(t[use][0]) if use.any() else 0.0, float(t[use][-1]) if use.any() else 1.0,
                             self.knot_s)
        self.coef_ = np.zeros((self.knots_.size - 4, nd))
        self.drift_ = np.zeros((n, nd))
        if use.sum() < 10:
            return self
        B = _design(self.knots_, t[use])                      # (m, K)
        K = B.shape[1]
        band = _Band(B)
        xs = x[use].reshape(-1, 6)
        phi = phi0[use].copy()
        coef = np.zeros((K, nd))
        # the take's constants: the chain's six, and (coupling_gain_sd) the coupling curve's gain k
        gain = coupling is not None and self.coupling_gain_sd is not None
        ng = 6 + gain
        g0 = np.concatenate([g[list(GLOBAL_INDEX)], [1.0] if gain else []])
        gl = g0.copy()
        w = 1.0 / self.noise_mm ** 2
        prior = np.broadcast_to(1.0 / np.asarray(self.drift_sd_mm, float) ** 2, (nd,))
        gprior = np.concatenate([np.broadcast_to(1.0 / np.asarray(self.global_sd, float) ** 2, (6,)),
                                 [1.0 / self.coupling_gain_sd ** 2] if gain else []])
        cols = (list(OFFSET_INDEX) if seg else []) + list(GLOBAL_INDEX)
        # the distal joint's gauge: turning the distal segment by d and its two markers back about the joint
        # by d is the same data; the segment drift is held out of that direction (as the per-frame fit holds it)
        gp = np.zeros((nd, nd))
        if self.gauge_sd_mm is not None and seg:
            gv = np.array([0.0, 0.0, -g[7] * g[6], g[7] * g[5], -g[9], g[8]])
            gv /= np.linalg.norm(gv)
            gp[:6, :6] = np.outer(gv, gv) / self.gauge_sd_mm ** 2
        nz = nd * K + ng
        eye = np.broadcast_to(np.eye(6), (B.shape[0], 6, 6))

        def params_of(phi, coef, gl):
            """the chain's constants per frame (n, len(g)) and the drift's values there (n, nd)."""
            gg = np.tile(g, (phi.shape[0], 1))
            d = B @ coef
            if seg:
                gg[:, list(OFFSET_INDEX)] += d[:, :6]
            gg[:, list(GLOBAL_INDEX)] = gl[:6]
            return gg, d

        def rows_of(phi, coef, gl):
            gg, d = params_of(phi, coef, gl)
            m, jp, jg, _, _ = chain_jacobian(gg, phi, params=True)
            rows = m.reshape(-1, 6)
            jz = jg[:, :, cols]
            if hand:
                rows = rows + d[:, -6:]
                jz = np.concatenate([jz[:, :, :6], eye, jz[:, :, -6:]] if seg else [eye, jz], axis=2)
            if gain:                                          # the markers do not see the coupling's gain
                jz = np.concatenate([jz, np.zeros(jz.shape[:2] + (1,))], axis=2)
            return rows, jp, jz

        def coupling_terms(phi, k=1.0):
            """the coupling prior's residual (m,), its gradient in the angles (m,3) and in the gain k (m,),
            weighted (sqrt of the weight): joint2 - zero2 ~ N(k curve(joint1 - zero1), sd)."""
            curve, z1, z2, sd = coupling
            p = phi[:, 1] - z1
            cp = curve(p)
            rc = (phi[:, 2] - z2 - k * cp) / sd
            jc = np.zeros((phi.shape[0], 3))
            jc[:, 1] = -k * curve.slope(p) / sd
            jc[:, 2] = 1.0 / sd
            return rc, jc, -cp / sd

        def cost_of(phi, coef, gl):
            """the objective: halved sum of the weighted squares (markers, drift, constants, gauge, coupling)."""
            gg, d = params_of(phi, coef, gl)
            rows = chain_jacobian(gg, phi, params=False)[0].reshape(-1, 6)
            if hand:
                rows = rows + d[:, -6:]
            cc = 0.0 if coupling is None else float((coupling_terms(phi, gl[6] if gain else 1.0)[0] ** 2).sum())
            return float(0.5 * (w * ((rows - xs) ** 2).sum() + (prior * coef ** 2).sum()
                                + (gprior * (gl - g0) ** 2).sum() + cc
                                + np.einsum("ka,ab,kb->", coef, gp, coef)))

        cost = cost_of(phi, coef, gl)
        for it in range(self.max_iter):
            rows, jp, jz = rows_of(phi, coef, gl)
            res = rows - xs                                   # (m,6)
            jpt, jzt = jp.transpose(0, 2, 1), jz.transpose(0, 2, 1)
            app = w * (jpt @ jp) + 1e-9 * np.eye(3)
            apz = w * (jpt @ jz)                              # (m,3,nd+ng)
            azz = w * (jzt @ jz)
            bp = w * (jpt @ res[:, :, None])[:, :, 0]
            bz = w * (jzt @ res[:, :, None])[:, :, 0]
            if coupling is not None:
                rc, jc, jk = coupling_terms(phi, gl[6] if gain else 1.0)
                app = app + jc[:, :, None] * jc[:, None, :]
                bp = bp + jc * rc[:, None]
                if gain:
                    apz[:, :, -1] += jc * jk[:, None]
                    azz[:, -1, -1] += jk * jk
                    bz[:, -1] += jk * rc
            inv = np.linalg.inv(app)
            ta = apz.transpose(0, 2, 1) @ inv
            M = azz - ta @ apz                                # (m,nd+6,nd+6): the angles eliminated
            rz = bz - (ta @ bp[:, :, None])[:, :, 0]
            S = np.zeros((nz, nz))
            oo = band.gram(M[:, :nd, :nd].reshape(-1, nd * nd))
            S[:nd * K, :nd * K] = oo.reshape(K, K, nd, nd).transpose(0, 2, 1, 3).reshape(nd * K, nd * K)
            og = (B.T @ M[:, :nd, nd:].reshape(-1, nd * ng)).reshape(nd * K, ng)
            S[:nd * K, nd * K:] = og
            S[nd * K:, :nd * K] = og.T
            S[nd * K:, nd * K:] = M[:, nd:, nd:].sum(0)
            S[np.diag_indices(nz)] += np.concatenate([np.tile(prior, K), gprior])
            for k in range(K):
                S[nd * k:nd * (k + 1), nd * k:nd * (k + 1)] += gp
            r = np.concatenate([(B.T @ rz[:, :nd] + prior * coef + coef @ gp).reshape(-1),
                                rz[:, nd:].sum(0) + gprior * (gl - g0)])
            dz = np.linalg.solve(S, r)
            dc, dg = dz[:nd * K].reshape(K, nd), dz[nd * K:]
            dzf = np.concatenate([B @ dc, np.broadcast_to(dg, (B.shape[0], ng))], 1)
            dphi = np.einsum("nab,nb->na", inv, bp - np.einsum("nab,nb->na", apz, dzf))
            np.clip(dphi, -self.max_step_rad, self.max_step_rad, out=dphi)
            # the Gauss-Newton step, halved until the objective goes down (undamped, it cycles between
            # basins and the answer depends on max_iter: docs/benchmarks.md, 2026-12-24 "best, traced")
            a = 1.0
            for _ in range(10 if self.line_search else 1):
                new = (phi - a * dphi, coef - a * dc, gl - a * dg)
                c_new = cost_of(*new)
                if not self.line_search or c_new <= cost:
                    break
                a *= 0.5
            else:
                self.iterations_ = it + 1
                break
            phi, coef, gl = new
            cost = c_new
            self.iterations_ = it + 1
            if a * np.abs(dphi).max() < self.tol and a * np.abs(dz).max() < self.tol * 10:
                break
        self.cost_ = cost_of(phi, coef, gl)
        self.coef_ = coef
        self.params_[list(GLOBAL_INDEX)] = gl[:6]
        self.coupling_gain_ = float(gl[6]) if gain else 1.0
        if gain:                                              # the last step's system: the gain's posterior SD
            e = np.zeros(nz)
            e[-1] = 1.0
            self.coupling_gain_post_sd_ = float(np.sqrt(max(np.linalg.solve(S, e)[-1], 0.0)))
        self.phi_[use] = phi
        self.drift_ = self.predict(t)
        return self

    def predict(self, time_s) -> np.ndarray:
        """(N, 6 per drift frame) mm the fitted drift at time_s (0 outside the fitted take): per frame in
        `frames` order, segment (a1, h1, a2, h2, a3, h3) and/or hand (m1x, m1y, m2x, m2y, m3x, m3y)."""
        t = np.asarray(time_s, float)
        out = np.zeros((t.size, self.coef_.shape[1]))
        k = self.knots_
        inside = (t >= k[3]) & (t <= k[-4])
        if inside.any() and np.any(self.coef_):
            out[inside] = _design(k, t[inside]) @ self.coef_
        return out
