"""Finger angles from one DIP marker per finger, robust to skin drift: the estimator behind `ik_angles`.

One DIP marker fixes ab-ad (its azimuth) and, with the MCP angle profiled out, only its distance r from
the MCP centre: r(PIP) rises to a maximum r_max at PIP* (10-25 deg) and falls beyond, so near
extension a PIP and its twin 2 PIP* - PIP give the same marker and r is stationary (0.5 mm of drift
moves a least-squares PIP by ~10 deg there). This module:
1. models the marker as the skin does (hand_model's roll-aware marker: it turns with roll x DIP and
   slides with DIP; roll and slide from the personalised PIP/DIP fit, `PlanarJointFit` b_2, s_2);
2. estimates PIP on each branch as the posterior mean given r, r ~ N(r(PIP), sigma) (sigma: skin drift
   plus the static trial's marker noise), prior = a uniform PIP over the limits mixed with a peak at the
   static (extended) pose, spike_weight fitted to the trial itself by EM (empirical Bayes: a trial
   without extended frames gets ~0). Both are 1-D look-up tables in r (built once per finger and trial).
   The twin of a flexed PIP sits at the peak with a LARGER MCP, so (mcp_prior) the peak also carries an MCP
   distribution learned from the trial by EM (weighted median / MAD of the MCP the peak implies; the slab
   carries the trial's overall MCP distribution): a whole-hand flexion learns "extended means MCP near 0",
   an MCP-only trial a wide peak (no effect);
3. picks the branch of every frame by a two-state min-sum (Viterbi) over the whole series: unary = -log
   evidence of r on that branch (plus, coord_prior, -log of the trial's own MCP-PIP line PIP = a + b MCP,
   fitted to the frames flexed past the twin zone, used only when they show it: correlation >=
   coord_min_corr over an MCP SD >= coord_min_mcp_sd_deg), pairwise = continuity of PIP and MCP between consecutive frames
   (step_sd), solved with parallel prefix scans of 2x2 min-plus products (no per-frame loop);
4. MCP from the marker's direction at that PIP; DIP = c PIP; ab-ad = the azimuth, its deviation from
   the static direction shrunk by the precision of the azimuth (lateral error over the marker's horizontal
   distance from the MCP axis, small in a fist) against a prior of abad_sd_deg (MCP ab-ad is small in
   flexion anyway: the collateral ligaments tighten).
The priors (`FingerPrior` defaults) are assumptions about skin markers and hands, not values fitted to
the simulator's truth; the spike weight, the peak's MCP distribution and the MCP-PIP line are the quantities
learned, per trial and finger, from the trial's own markers.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FingerPrior:
    """sigma_mm: marker error along r (skin drift; the static trial's noise is added in quadrature);
    spike_sd_deg: width of the extended-pose peak; spike_weight: its initial weight (EM-refined per trial
    unless fit_weight is False); step_sd_deg: PIP/MCP change between frames; abad_sd_deg: ab-ad prior SD;
    lateral_sd_mm, plane_tilt_sd_deg: the marker's lateral error, plus the flexion plane's tilt error times
    the marker's depth below the MCP (for the azimuth precision); mcp_prior, mcp_sd_floor_deg, mcp_iters: the
    peak's learned MCP distribution (SD floor, EM rounds); coord_prior, coord_sd_floor_deg, coord_min_corr,
    coord_min_mcp_sd_deg: the MCP-PIP line (residual SD floor, and when to use it)."""
    sigma_mm: float = 0.6
    spike_sd_deg: float = 3.0
    spike_weight: float = 0.8
    fit_weight: bool = True
    em_iters: int = 40
    weight_pseudo_frames: float = 100.0
    step_sd_deg: float = 4.0
    abad_sd_deg: float = 6.0
    lateral_sd_mm: float = 0.7
    plane_tilt_sd_deg: float = 2.0
    slab_lo_deg: float | None = None
    mcp_prior: bool = True
    mcp_sd_floor_deg: float = 4.0
    mcp_iters: int = 10
    coord_prior: bool = True
    coord_sd_floor_deg: float = 5.0
    coord_min_corr: float = 0.7
    coord_min_mcp_sd_deg: float = 4.0
    coord_refine: bool = True
    reach_shift_mm: float = 0.0
    smooth_accel_deg_s2: float = 720.0
    accel_sd_deg: float = 0.0


def _logsumexp(a, axis):
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        return np.squeeze(m, axis) + np.log(np.sum(np.exp(a - m), axis=axis))


class PipTables:
    """Per-branch look-up tables in r for one ReachCurve: posterior mean PIP, and the log evidence of the
    spike (extended) and slab (uniform) parts of the prior, on a grid of measured distances."""

    def __init__(self, curve, sigma_mm: float, spike_sd: float, pip0: float = 0.0, n_p: int = 401,
                 n_r: int = 601, slab_lo: float | None = None):
        self.curve = curve
        p = np.linspace(curve.lo, curve.hi, n_p)
        r = np.sqrt(curve.f(p))
        self.r_grid = np.linspace(r.min() - 5 * sigma_mm, r.max() + 5 * sigma_mm, n_r)
        ll = -0.5 * ((self.r_grid[:, None] - r[None, :]) / sigma_mm) ** 2          # (n_r, n_p)
        dp = p[1] - p[0]
        lo_s = curve.lo if slab_lo is None else max(curve.lo, slab_lo)
        log_slab = np.where(p >= lo_s, np.log(dp / (curve.hi - lo_s)), -np.inf)
        log_spike = -0.5 * ((p - pip0) / spike_sd) ** 2 + np.log(dp / (np.sqrt(2 * np.pi) * spike_sd))
        upper = p >= curve.p_star
        self.mean, self.m2, self.log_ev = {}, {}, {}
        for name, mask in (("lower", ~upper), ("upper", upper)):
            for part, lp in (("spike", log_spike), ("slab", log_slab)):
                a = np.where(mask[None, :], ll + lp[None, :], -np.inf)
                lev = _logsumexp(a, 1)
                self.log_ev[(name, part)] = lev
                w = np.exp(a - np.where(np.isfinite(lev), lev, 0.0)[:, None])
                self.mean[(name, part)] = w @ p
                self.m2[(name, part)] = w @ (p * p)

    def fit_weight(self, r, weight: float, iters: int, pseudo: float = 0.0) -> float:
        """MAP-EM for the spike weight on the histogram of r (N,) over the table's grid, with a Beta prior of
        `pseudo` frames on each side centred on the initial weight (pseudo = 0: maximum likelihood)."""
        k = np.clip(np.rint(np.interp(r, self.r_grid, np.arange(self.r_grid.size))).astype(int), 0, self.r_grid.size - 1)
        cnt = np.bincount(k, minlength=self.r_grid.size).astype(float)
        use = cnt > 0
        cnt = cnt[use]
        ls = _logsumexp(np.stack([self.log_ev[("lower", "spike")][use], self.log_ev[("upper", "spike")][use]]), 0)
        lb = _logsumexp(np.stack([self.log_ev[("lower", "slab")][use], self.log_ev[("upper", "slab")][use]]), 0)
        d = np.clip(lb - ls, -700, 700)
        w0 = weight
        for _ in range(iters):
            resp = 1.0 / (1.0 + np.exp(d) * (1.0 - weight) / weight)
            weight = float(np.clip(((cnt * resp).sum() + 2 * pseudo * w0) / (cnt.sum() + 2 * pseudo), 1e-3, 0.999))
        return weight

    def fit_shift(self, r, weight: float, iters: int, pseudo: float, max_mm: float, n: int = 25):
        """(shift mm, spike weight): the offset of the measured distances r (N,) from the model's (the marker's
        drift and the static offset's error, along r) that maximises the marginal likelihood of the trial, over
        a grid within +/- max_mm, the spike weight refitted at each."""
        k = np.clip(np.rint(np.interp(r, self.r_grid, np.arange(self.r_grid.size))).astype(int), 0, self.r_grid.size - 1)
        cnt = np.bincount(k, minlength=self.r_grid.size).astype(float)
        use = np.flatnonzero(cnt > 0)
        c = cnt[use]
        rg = self.r_grid[use]
        ev = {key: v for key, v in self.log_ev.items()}
        best = (-np.inf, 0.0, weight)
        for d in np.linspace(-max_mm, max_mm, n):
            x = rg - d
            ls = np.logaddexp(np.interp(x, self.r_grid, ev[("lower", "spike")]), np.interp(x, self.r_grid, ev[("upper", "spike")]))
            lb = np.logaddexp(np.interp(x, self.r_grid, ev[("lower", "slab")]), np.interp(x, self.r_grid, ev[("upper", "slab")]))
            dd = np.clip(lb - ls, -700, 700)
            w = weight
            for _ in range(iters):
                resp = 1.0 / (1.0 + np.exp(dd) * (1.0 - w) / w)
                w = float(np.clip(((c * resp).sum() + 2 * pseudo * weight) / (c.sum() + 2 * pseudo), 1e-3, 0.999))
            ll = float(c @ np.logaddexp(ls + np.log(w), lb + np.log(1 - w)))
            if ll > best[0]:
                best = (ll, float(d), w)
        return best[1], best[2]

    def lookup_parts(self, r, weight):
        """{(branch, part): (mean PIP (N,), log evidence incl. the part's log weight (N,), second moment (N,))}."""
        lw = {"spike": np.log(max(weight, 1e-12)), "slab": np.log(max(1.0 - weight, 1e-12))}
        return {(b, c): (np.interp(r, self.r_grid, self.mean[(b, c)]),
                         np.interp(r, self.r_grid, self.log_ev[(b, c)]) + lw[c],
                         np.interp(r, self.r_grid, self.m2[(b, c)]))
                for b in ("lower", "upper") for c in ("spike", "slab")}

    def lookup(self, r, weight):
        """For r (N,) and the spike weight: {branch: (mean PIP (N,), log evidence (N,))} and the spike
        responsibility (N,) over both branches (for EM)."""
        out, lev_all = {}, []
        lw = np.log(max(weight, 1e-12)), np.log(max(1.0 - weight, 1e-12))
        for name in ("lower", "upper"):
            ls = np.interp(r, self.r_grid, self.log_ev[(name, "spike")]) + lw[0]
            lb = np.interp(r, self.r_grid, self.log_ev[(name, "slab")]) + lw[1]
            ms = np.interp(r, self.r_grid, self.mean[(name, "spike")])
            mb = np.interp(r, self.r_grid, self.mean[(name, "slab")])
            top = np.maximum(np.maximum(ls, lb), -1e300)
            es, eb = np.exp(ls - top), np.exp(lb - top)
            tot = es + eb
            out[name] = ((es * ms + eb * mb) / np.where(tot > 0, tot, 1.0), top + np.log(np.where(tot > 0, tot, 1e-300)))
            lev_all.append((ls, lb))
        self._parts = lev_all
        spike = _logsumexp(np.stack([lev_all[0][0], lev_all[1][0]]), 0)
        slab = _logsumexp(np.stack([lev_all[0][1], lev_all[1][1]]), 0)
        with np.errstate(invalid="ignore"):
            resp = 1.0 / (1.0 + np.exp(np.clip(slab - spike, -700, 700)))
        return out, resp


def _smooth(y, var, fin, accel_sd):
    """The series y (N,) with per-frame variances var (N,) smoothed by a second-difference prior of SD
    accel_sd per frame^2: argmin sum (p - y)^2 / var + sum (p[t+1] - 2 p[t] + p[t-1])^2 / accel_sd^2, a
    pentadiagonal system (scipy.linalg.solveh_banded). Missing frames (not fin) carry no weight and stay NaN."""
    from scipy.linalg import solveh_banded

    n = y.size
    if n < 5:
        return y
    w = np.where(fin, 1.0 / np.maximum(var, 1e-10), 0.0)
    lam = 1.0 / accel_sd ** 2
    d0 = np.full(n, 6.0)
    d0[[0, -1]] = 1.0
    d0[[1, -2]] = 5.0
    d1 = np.full(n - 1, -4.0)
    d1[[0, -1]] = -2.0
    ab = np.zeros((3, n))
    ab[2] = w + lam * d0
    ab[1, 1:] = lam * d1
    ab[0, 2:] = lam
    out = solveh_banded(ab, w * np.where(fin, y, 0.0))
    return np.where(fin, out, np.nan)


def _minplus(A, B):
    """(N,K,K) min-plus products A (x) B."""
    if A.shape[-1] == 2:
        return np.minimum(A[:, :, 0, None] + B[:, None, 0, :], A[:, :, 1, None] + B[:, None, 1, :])
    return np.min(A[:, :, :, None] + B[:, None, :, :], axis=2)


def state_map(unary, pair):
    """Min-sum MAP states of a chain with K states: unary (N,K), pair (N-1,K,K) [prev, next] -> (N,) int
    (as two_state_map, for any K)."""
    n, k = unary.shape
    if n <= 1:
        return np.argmin(unary, axis=1)
    T = pair + unary[1:, None, :]
    P = T.copy()
    d = 1
    while d < n - 1:
        P[d:] = _minplus(P[:-d], P[d:])
        d *= 2
    alpha = np.empty((n, k))
    alpha[0] = unary[0]
    alpha[1:] = np.min(unary[0][None, :, None] + P, axis=1)
    Q = T.copy()
    d = 1
    while d < n - 1:
        Q[:-d] = _minplus(Q[:-d], Q[d:])
        d *= 2
    beta = np.zeros((n, k))
    beta[:-1] = Q.min(axis=2)
    return np.argmin(alpha + beta, axis=1)


def branch_map(unary, pair, p_b, m_b, fin, accel_sd):
    """Branch (N,) int of every frame by min-sum with the velocity kept across frames as well as the
    position: states are the branch pairs (s_t, s_t+1), a transition (a, b) -> (b, c) costs the PIP and MCP
    second differences of the branch sequence a, b, c over accel_sd (rad per frame^2). unary (N,2), pair
    (N-1,2,2) as for two_state_map; p_b, m_b (N,2)."""
    n = unary.shape[0]
    if n < 3:
        return two_state_map(unary, pair)
    a_, b_ = np.array([0, 0, 1, 1]), np.array([0, 1, 0, 1])          # pair state u = 2 a + b
    un = unary[:-1][:, a_] + pair[np.arange(n - 1)[:, None], a_[None, :], b_[None, :]]   # (N-1, 4)
    un[-1] += unary[-1][b_]
    big = 1e9
    # transition u_{t-1} = (a, b) -> u_t = (b', c): allowed if b == b'; cost of the second differences at t
    pa, pb, pc = p_b[:-2][:, a_[:, None]], p_b[1:-1][:, b_[:, None]], p_b[2:][:, b_[None, :]]
    ma, mb, mc = m_b[:-2][:, a_[:, None]], m_b[1:-1][:, b_[:, None]], m_b[2:][:, b_[None, :]]
    acc = ((pc - 2 * pb + pa) ** 2 + (mc - 2 * mb + ma) ** 2) / (2 * accel_sd ** 2)      # (N-2, 4 prev, 4 next)
    ok = (fin[:-2] & fin[1:-1] & fin[2:])[:, None, None]
    acc = np.where(ok & np.isfinite(acc), acc, 0.0)
    allowed = (b_[:, None] == a_[None, :])
    trans = np.where(allowed[None], acc, big)
    u = state_map(un, trans)
    return np.r_[a_[u], b_[u[-1]]]


def two_state_map(unary, pair):
    """Min-sum MAP states of a chain: unary (N,2), pair (N-1,2,2) [prev, next] -> states (N,) int.

    Forward and backward min-marginals by Hillis-Steele scans of the 2x2 min-plus transfer matrices
    (log2 N vectorised rounds); the state of each frame minimises its min-marginal."""
    n = unary.shape[0]
    if n == 0:
        return np.zeros(0, int)
    if n == 1:
        return np.argmin(unary, axis=1)
    T = pair + unary[1:, None, :]                           # (N-1, prev, next)
    # prefix products P_k = T_1 ... T_k
    P = T.copy()
    d = 1
    while d < n - 1:
        P[d:] = _minplus(P[:-d], P[d:])
        d *= 2
    alpha = np.empty((n, 2))
    alpha[0] = unary[0]
    alpha[1:] = np.minimum(unary[0, 0] + P[:, 0, :], unary[0, 1] + P[:, 1, :])
    # suffix products Q_k = T_{k+1} ... T_{N-1} (Q for frame k uses T[k:])
    Q = T.copy()
    d = 1
    while d < n - 1:
        Q[:-d] = _minplus(Q[:-d], Q[d:])
        d *= 2
    beta = np.zeros((n, 2))
    beta[:-1] = Q.min(axis=2)
    return np.argmin(alpha + beta, axis=1)


_TABLES: dict = {}


def pip_tables(curve, sigma_mm: float, spike_sd: float, pip0: float, slab_lo: float | None = None) -> PipTables:
    """PipTables, cached by geometry, marker model, limits and prior (a session builds each once)."""
    g = curve.g
    key = (g.lengths.tobytes(), g.dip_marker_offset.tobytes(), g.dip_coupling.key, curve.roll, curve.slide, curve.lo,
           curve.hi, curve.dlo, curve.dhi, round(sigma_mm, 9), spike_sd, pip0, slab_lo)
    tab = _TABLES.get(key)
    if tab is None:
        if len(_TABLES) > 64:
            _TABLES.clear()
        tab = _TABLES[key] = PipTables(curve, sigma_mm, spike_sd, pip0, slab_lo=slab_lo)
    return tab


def _wquantiles(xs, wt, qs):
    """Weighted quantiles qs of the sorted sample xs (N,) with weights wt (N,) in the same order."""
    c = np.cumsum(wt)
    return xs[np.minimum(np.searchsorted(c, np.asarray(qs) * c[-1]), xs.size - 1)]


def _robust_stats(xs, wt, floor):
    """(weighted median, 1.4826 x weighted median absolute deviation floored at `floor`) of the sorted xs."""
    med = float(_wquantiles(xs, wt, 0.5))
    d = np.abs(xs - med)
    o = np.argsort(d)
    return med, max(1.4826 * float(_wquantiles(d[o], wt[o], 0.5)), floor)


def _mcp_aware_branches(tab, curve, r, X, Y, w, fin, floor, iters):
    """Per branch (N,2): PIP posterior mean, MCP at it and log evidence, where the extended-pose peak of the
    prior also carries an MCP distribution learned from the trial (EM: weighted median / IQR of the MCP the
    peak implies, weighted by the peak's responsibility) and the uniform slab the trial's overall MCP
    distribution. The twin of a flexed PIP sits at the peak but with a larger MCP than the trial's extended
    frames have (a whole-hand flexion); a trial that flexes MCP with PIP extended learns a wide peak (no effect)."""
    parts = tab.lookup_parts(r, w)
    mcp = {k: curve.mcp(X, Y, v[0]) for k, v in parts.items()}
    lev = {k: v[1] for k, v in parts.items()}
    ok = fin & np.isfinite(mcp[("lower", "spike")]) & np.isfinite(mcp[("upper", "slab")])
    if ok.sum() < 10:
        return None
    slab_m = np.where(lev[("upper", "slab")] >= lev[("lower", "slab")], mcp[("upper", "slab")], mcp[("lower", "slab")])
    slab = _robust_stats(np.sort(slab_m[ok]), np.ones(int(ok.sum())), floor)
    ms = mcp[("lower", "spike")][ok]
    order = np.argsort(ms)
    ms = ms[order]
    ev = {k: v[ok] for k, v in lev.items()}
    mc = {k: v[ok] for k, v in mcp.items()}
    lb = np.logaddexp(*(ev[(b, "slab")] - 0.5 * ((mc[(b, "slab")] - slab[0]) / slab[1]) ** 2 for b in ("lower", "upper")))
    lb = lb - np.log(slab[1])
    spike = None
    for _ in range(iters):
        if spike is None:
            ls = np.logaddexp(ev[("lower", "spike")], ev[("upper", "spike")])
            lb0 = np.logaddexp(ev[("lower", "slab")], ev[("upper", "slab")])
        else:
            ls = np.logaddexp(*(ev[(b, "spike")] - 0.5 * ((mc[(b, "spike")] - spike[0]) / spike[1]) ** 2
                                for b in ("lower", "upper"))) - np.log(spike[1])
            lb0 = lb
        resp = 1.0 / (1.0 + np.exp(np.clip(lb0 - ls, -700, 700)))
        spike = _robust_stats(ms, resp[order] + 1e-9, floor)
    stats = {"spike": spike, "slab": slab}
    p_b, m_b, lev_b, v_b = [], [], [], []
    for b in ("lower", "upper"):
        lp = [lev[(b, c)] - 0.5 * ((mcp[(b, c)] - stats[c][0]) / stats[c][1]) ** 2 - np.log(stats[c][1])
              for c in ("spike", "slab")]
        with np.errstate(invalid="ignore"):
            tot = np.logaddexp(*lp)
        w_spike = np.exp(lp[0] - np.where(np.isfinite(tot), tot, 0.0))
        p = w_spike * parts[(b, "spike")][0] + (1.0 - w_spike) * parts[(b, "slab")][0]
        m2 = w_spike * parts[(b, "spike")][2] + (1.0 - w_spike) * parts[(b, "slab")][2]
        p_b.append(p)
        m_b.append(curve.mcp(X, Y, p))
        lev_b.append(tot)
        v_b.append(np.maximum(m2 - p * p, 1e-8))
    return np.stack(p_b, 1), np.stack(m_b, 1), np.stack(lev_b, 1), np.stack(v_b, 1)


def _coordination_line(p_b, m_b, r, fin, r_clear, prior, pip0: float = 0.0):
    """(a, b, sd) rad of the trial's own MCP-PIP line PIP = a + b MCP through the static pose (a = pip0 at
    MCP 0: a whole-hand flexion starts and ends there), b fitted to the frames flexed past the twin zone, used
    only when they show it (correlation and MCP SD as in _coordination_cost), or None. Through the static pose
    because the line is extrapolated into the twin zone, where a free intercept fitted to deep frames alone
    (PIP saturating while the MCP still flexes) can put PIP 40 deg at an extended MCP."""
    clear = fin & (r < r_clear)
    if clear.sum() < 30:
        return None
    x, y = m_b[clear, 1], p_b[clear, 1]
    if not (np.isfinite(x).all() and np.std(x) >= np.deg2rad(prior.coord_min_mcp_sd_deg)):
        return None
    c = np.corrcoef(x, y)[0, 1]
    if not c >= prior.coord_min_corr:
        return None
    b = float(x @ (y - pip0) / max(x @ x, 1e-12))
    if not b > 0:
        return None
    sd = max(float(np.std(y - (pip0 + b * x))), np.deg2rad(prior.coord_sd_floor_deg))
    return float(pip0), b, sd


def _refine_on_line(curve, X, Y, p_b, v_b, line, iters: int = 2):
    """Each branch's PIP (N,2) pulled toward the MCP-PIP line where the marker leaves it uncertain: the
    Gaussian product of the branch posterior N(p_b, v_b) with the line's N(a + b MCP(p), sd^2) along the
    solution curve (MCP(p) turns the arm onto the marker), linearised (Gauss-Newton, `iters` steps), kept in
    the branch. -> (p (N,2), MCP (N,2), cost (N,2) = -log of the line's evidence for the branch)."""
    a, b, sd = line
    lo = np.array([curve.lo, curve.p_star])
    hi = np.array([curve.p_star, curve.hi])
    Xc, Yc = X[:, None], Y[:, None]
    p = p_b.copy()
    h = 1e-4
    for _ in range(iters):
        m = curve.mcp(Xc, Yc, p)
        g = p - a - b * m
        dg = 1.0 - b * (curve.mcp(Xc, Yc, p + h) - m) / h
        # minimise (p - p_b)^2 / v_b + g(p)^2 / sd^2 by one Gauss-Newton step from p
        num = (p - p_b) / v_b + dg * g / sd ** 2
        den = 1.0 / v_b + dg * dg / sd ** 2
        p = np.clip(p - num / den, lo, hi)
    m = curve.mcp(Xc, Yc, p)
    g0 = p_b - a - b * curve.mcp(Xc, Yc, p_b)
    dg = 1.0 - b * (curve.mcp(Xc, Yc, p_b + h) - curve.mcp(Xc, Yc, p_b)) / h
    s2 = sd ** 2 + dg * dg * v_b
    cost = 0.5 * g0 * g0 / s2 + 0.5 * np.log(s2 / sd ** 2)
    return p, m, np.where(np.isfinite(cost), cost, 0.0)


def _coordination_cost(p_b, m_b, r, fin, r_clear, prior):
    """(N,2) -log prior of each branch's (MCP, PIP) under the trial's own MCP-PIP coordination: a line PIP = a +
    b MCP fitted to the frames whose branch is certain (r well below the extended reach: flexed past the twin
    zone), used only when those frames show it (correlation >= coord_min_corr over an MCP SD >= coord_min_mcp_sd_deg;
    a trial that flexes PIP alone or MCP alone gets 0)."""
    clear = fin & (r < r_clear)
    zero = np.zeros_like(p_b)
    if clear.sum() < 30:
        return zero
    x, y = m_b[clear, 1], p_b[clear, 1]
    if not (np.isfinite(x).all() and np.std(x) >= np.deg2rad(prior.coord_min_mcp_sd_deg)):
        return zero
    c = np.corrcoef(x, y)[0, 1]
    if not c >= prior.coord_min_corr:
        return zero
    b, a = np.polyfit(x, y, 1)
    sd = max(float(np.std(y - (a + b * x))), np.deg2rad(prior.coord_sd_floor_deg))
    cost = 0.5 * ((p_b - (a + b * m_b)) / sd) ** 2
    return np.where(fin[:, None] & np.isfinite(cost), cost, 0.0)


def estimate_finger(model, finger: str, marker, roll: float, slide: float, prior: FingerPrior | None = None,
                    abad0: float = 0.0, pip0: float = 0.0, noise_mm: float = 0.0, rate_hz: float = 60.0):
    """q (N,4) rad (abad, mcp, pip, dip) of one finger from its DIP marker (N,3) mm, hand frame (right-hand
    model), and a dict of diagnostics. NaN rows for missing markers. abad0, pip0: the static ab-ad and
    PIP (rad; the priors' centres); noise_mm: the static trial's marker noise (added to sigma_mm)."""
    from hand_model.ik_finger import finger_plane, reach_curve

    prior = prior if prior is not None else FingerPrior()
    g = model.fingers[finger]
    lim = model.limits.finger
    curve = reach_curve(model, finger, roll, slide)
    m = np.asarray(marker, float)
    abad, X, Y, _ = finger_plane(model, finger, m)
    r = np.hypot(X, Y)
    n = r.shape[0]
    fin = np.isfinite(r)
    slab_lo = None if prior.slab_lo_deg is None else pip0 + np.deg2rad(prior.slab_lo_deg)
    tab = pip_tables(curve, float(np.hypot(prior.sigma_mm, noise_mm)), np.deg2rad(prior.spike_sd_deg), float(pip0),
                     slab_lo)
    w = prior.spike_weight
    rf = r[fin]
    shift = 0.0
    if prior.reach_shift_mm > 0 and rf.size >= 30:
        shift, w = tab.fit_shift(rf, w, prior.em_iters, prior.weight_pseudo_frames, prior.reach_shift_mm)
        r = r - shift
        rf = r[fin]
    elif prior.fit_weight and rf.size:
        w = tab.fit_weight(rf, w, prior.em_iters, prior.weight_pseudo_frames)
    rr = np.where(fin, r, curve.r_max)
    mb = (_mcp_aware_branches(tab, curve, rr, X, Y, w, fin, np.deg2rad(prior.mcp_sd_floor_deg), prior.mcp_iters)
          if prior.mcp_prior else None)
    if mb is not None:
        p_b, m_b, lev_b, v_b = mb
    else:
        br, _ = tab.lookup(rr, w)
        p_b = np.stack([br["lower"][0], br["upper"][0]], 1)
        m_b = np.stack([curve.mcp(X, Y, p_b[:, 0]), curve.mcp(X, Y, p_b[:, 1])], 1)
        lev_b = np.stack([br["lower"][1], br["upper"][1]], 1)
        v_b = None
    unary = -lev_b
    if prior.coord_prior:
        r_clear = curve.r_ext - 2 * float(np.hypot(prior.sigma_mm, noise_mm))
        line = (_coordination_line(p_b, m_b, r, fin, r_clear, prior, float(pip0))
                if prior.coord_refine and v_b is not None else None)
        if line is not None:
            p_b, m_b, cost = _refine_on_line(curve, X, Y, p_b, v_b, line)
            unary = unary + np.where(fin[:, None], cost, 0.0)
        else:
            unary = unary + _coordination_cost(p_b, m_b, r, fin, r_clear, prior)
    unary = np.where(fin[:, None], unary - unary.min(axis=1, keepdims=True), 0.0)
    s2 = 2 * np.deg2rad(prior.step_sd_deg) ** 2
    dp = p_b[1:, None, :] - p_b[:-1, :, None]
    dm = m_b[1:, None, :] - m_b[:-1, :, None]
    pair = (dp * dp + dm * dm) / s2
    both = (fin[1:] & fin[:-1])[:, None, None]
    pair = np.where(both, pair, 0.0)
    if prior.accel_sd_deg > 0:
        state = branch_map(unary, pair, p_b, m_b, fin, np.deg2rad(prior.accel_sd_deg))
    else:
        state = two_state_map(unary, pair)
    pip = np.where(state == 1, p_b[:, 1], p_b[:, 0])
    mcp = np.where(state == 1, m_b[:, 1], m_b[:, 0])
    if prior.smooth_accel_deg_s2 > 0 and v_b is not None:
        var = np.where(state == 1, v_b[:, 1], v_b[:, 0])
        pip = _smooth(pip, var, fin, np.deg2rad(prior.smooth_accel_deg_s2) / float(rate_hz) ** 2)
        mcp = curve.mcp(X, Y, pip)
    # ab-ad: azimuth precision from the horizontal distance of the marker from the MCP axis
    rho = np.abs(X)
    tilt = np.deg2rad(prior.plane_tilt_sd_deg)
    var_meas = (prior.lateral_sd_mm ** 2 + (tilt * Y) ** 2) / np.maximum(rho, 1e-3) ** 2
    var_pri = np.deg2rad(prior.abad_sd_deg) ** 2
    abad = abad0 + (abad - abad0) * var_pri / (var_pri + var_meas)
    pip = np.clip(pip, lim[2, 0], lim[2, 1])
    mcp = np.clip(mcp, lim[1, 0], lim[1, 1])
    abad = np.clip(abad, lim[0, 0], lim[0, 1])
    dip = np.clip(g.dip(pip), lim[3, 0], lim[3, 1])
    q = np.column_stack([abad, mcp, pip, dip])
    q[~fin] = np.nan
    return q, {"spike_weight": w, "upper": state == 1, "r": r, "r_max": curve.r_max, "p_star": curve.p_star,
               "pip_branches": p_b, "mcp_branches": m_b, "reach_shift_mm": shift}


__all__ = ["FingerPrior", "PipTables", "two_state_map", "estimate_finger"]
