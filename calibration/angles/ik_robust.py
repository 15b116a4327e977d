"""Finger angles from one DIP marker per finger, robust to skin drift: the estimator behind `ik_angles`.

    estimate_fingers(model, markers {finger: (N,3)}, marker_models {finger: (roll, slide)}, zeros, noise_mm,
                     prior=None, rate_hz=60) -> {finger: (q (N,4) rad, diagnostics)}   (all fingers of a trial)
    estimate_finger(model, finger, marker (N,3), roll, slide, ...) -> (q, diagnostics)      (one finger)

One DIP marker fixes ab-ad (its azimuth) and, with the MCP angle profiled out, only its distance r from
the MCP centre: r(PIP) rises to a maximum r_max at PIP* (15-30 deg, later the larger the DIP-PIP coupling)
and falls beyond, so near extension a PIP and its twin 2 PIP* - PIP give the same marker and r is stationary
(0.5 mm of drift moves a least-squares PIP by ~10 deg there). This module:
1. models the marker as the skin does (hand_model's roll-aware marker: it turns with roll x DIP and
   slides with DIP, DIP = the finger's coupling curve of PIP, `g.dip`; roll and slide from the personalised
   PIP/DIP fit, `PlanarJointFit` b_2, s_2);
2. estimates PIP on each branch as the posterior mean (and variance) given r, r ~ N(r(PIP), sigma) (sigma:
   skin drift plus the static trial's marker noise), prior = a uniform PIP over the limits mixed with a peak
   at the static (extended) pose, spike_weight fitted to the trial itself by EM (empirical Bayes: a trial
   without extended frames gets ~0). Both are 1-D look-up tables in r (built once per finger and session).
   The twin of a flexed PIP sits at the peak with a LARGER MCP, so (mcp_prior) the peak also carries an MCP
   distribution learned from the trial by EM (weighted median / MAD of the MCP the peak implies; the slab
   carries the trial's overall MCP distribution): a whole-hand flexion learns "extended means MCP near 0",
   an MCP-only trial a wide peak (no effect);
3. (coord_prior) learns the trial's own MCP-PIP line through the static pose, PIP = pip0 + b MCP, from the
   frames flexed past the twin zone, used only when they show it (correlation >= coord_min_corr over an MCP
   SD >= coord_min_mcp_sd_deg): each branch's PIP is pulled toward it where the marker leaves PIP uncertain
   (Gaussian product along the solution curve, coord_refine), and its evidence is part of the branch cost;
4. picks the branch of every frame by a two-state min-sum (Viterbi) over the whole series: unary = -log
   evidence of r on that branch (and of the line), pairwise = continuity of PIP and MCP between consecutive
   frames (step_sd), solved with prefix scans of 2x2 min-plus products (no per-frame loop), all fingers at once;
5. smooths the chosen PIP (second-difference prior smooth_accel_deg_s2, each frame weighted by its branch
   posterior's variance: the twin zone is bridged from the frames around it), one banded solve;
6. MCP from the marker's direction at that PIP; DIP = the coupling of PIP; ab-ad = the azimuth, its deviation
   from the static direction shrunk by the precision of the azimuth (lateral error over the marker's horizontal
   distance from the MCP axis, small in a fist) against a prior of abad_sd_deg (MCP ab-ad is small in
   flexion anyway: the collateral ligaments tighten).
The priors (`FingerPrior` defaults) are assumptions about skin markers and hands, not values fitted to
the simulator's truth; the spike weight, the peak's MCP distribution and the MCP-PIP line are the quantities
learned, per trial and finger, from the trial's own markers (docs/hand_model.md: what each term costs).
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
    coord_min_mcp_sd_deg: the MCP-PIP line (residual SD floor, and when to use it); coord_refine: the line also
    refines each branch's PIP; smooth_accel_deg_s2: the smoother's second-difference prior (0: off)."""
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
    smooth_accel_deg_s2: float = 720.0


def _logsumexp(a, axis):
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        return np.squeeze(m, axis) + np.log(np.sum(np.exp(a - m), axis=axis))


class PipTables:
    """Per-branch look-up tables in r for one ReachCurve: posterior mean PIP, and the log evidence of the
    spike (extended) and slab (uniform) parts of the prior, on a grid of measured distances."""

    def __init__(self, curve, sigma_mm: float, spike_sd: float, pip0: float = 0.0, n_p: int = 241,
                 n_r: int = 321, slab_lo: float | None = None):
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
            if not mask.any():
                # r(PIP) is monotonic over the limits (the largest distance at a limit: a static pose flexed
                # or extended past the straight finger by more than the limit): this branch does not exist
                for part in ("spike", "slab"):
                    self.log_ev[(name, part)] = np.full(n_r, -np.inf)
                    self.mean[(name, part)] = np.full(n_r, float(curve.p_star))
                    self.m2[(name, part)] = np.full(n_r, float(curve.p_star) ** 2)
                continue
            # per branch: E = exp(ll - its row maximum) once, then every part's evidence, mean and second moment
            # as products of E with the part's prior weights (one exp of the grid instead of one per part)
            lb, pb = ll[:, mask], p[mask]
            top = lb.max(axis=1)
            E = np.exp(lb - top[:, None])
            cols, shifts = [], []
            for lp in (log_spike[mask], log_slab[mask]):
                c = float(np.max(lp))
                w = np.exp(lp - c)
                cols += [w, w * pb, w * pb * pb]
                shifts.append(c)
            S = E @ np.column_stack(cols)                                           # (n_r, 6)
            for k, part in enumerate(("spike", "slab")):
                s0, s1, s2 = S[:, 3 * k], S[:, 3 * k + 1], S[:, 3 * k + 2]
                ok = s0 > 0
                with np.errstate(divide="ignore", invalid="ignore"):
                    self.log_ev[(name, part)] = np.where(ok, np.log(np.where(ok, s0, 1.0)) + top + shifts[k], -np.inf)
                    # where the part's evidence underflows, its mean is the branch end nearest the likelihood
                    near = pb[np.argmax(lb, axis=1)]
                    self.mean[(name, part)] = np.where(ok, s1 / np.where(ok, s0, 1.0), near)
                    self.m2[(name, part)] = np.where(ok, s2 / np.where(ok, s0, 1.0), near * near)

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
        ed = np.exp(d)
        tot = cnt.sum() + 2 * pseudo
        for _ in range(iters):
            resp = 1.0 / (1.0 + ed * ((1.0 - weight) / weight))
            new = float(np.clip(((cnt @ resp) + 2 * pseudo * w0) / tot, 1e-3, 0.999))
            done = abs(new - weight) < 1e-5
            weight = new
            if done:
                break
        return weight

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


def _mm(A, B):
    """(..., 2, 2) @ (..., 2, 2), written out (no BLAS call per tiny product)."""
    out = np.empty(np.broadcast_shapes(A.shape, B.shape))
    out[..., 0, 0] = A[..., 0, 0] * B[..., 0, 0] + A[..., 0, 1] * B[..., 1, 0]
    out[..., 0, 1] = A[..., 0, 0] * B[..., 0, 1] + A[..., 0, 1] * B[..., 1, 1]
    out[..., 1, 0] = A[..., 1, 0] * B[..., 0, 0] + A[..., 1, 1] * B[..., 1, 0]
    out[..., 1, 1] = A[..., 1, 0] * B[..., 0, 1] + A[..., 1, 1] * B[..., 1, 1]
    return out


def _mv(A, v):
    """(..., 2, 2) @ (..., 2)."""
    return np.stack([A[..., 0, 0] * v[..., 0] + A[..., 0, 1] * v[..., 1],
                     A[..., 1, 0] * v[..., 0] + A[..., 1, 1] * v[..., 1]], axis=-1)


def _inv(A):
    """(..., 2, 2) inverses."""
    det = A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] * A[..., 1, 0]
    out = np.empty(A.shape)
    out[..., 0, 0], out[..., 1, 1] = A[..., 1, 1] / det, A[..., 0, 0] / det
    out[..., 0, 1], out[..., 1, 0] = -A[..., 0, 1] / det, -A[..., 1, 0] / det
    return out


def _T(A):
    return np.swapaxes(A, -1, -2)


def _block_cr(D, B, b):
    """Solve the symmetric positive definite block-tridiagonal system D_k x_k + B_k x_k+1 + B_k-1^T x_k-1 = b_k
    (blocks 2x2 along axis -3: D (K,2,2), B (K-1,2,2), b (K,2)) by block cyclic reduction: the odd blocks are
    eliminated, the even ones solved recursively, then the odd ones back-substituted (log2 K vectorised
    rounds, about 2K block operations; no loop over frames)."""
    K = D.shape[0]
    if K == 1:
        return _mv(_inv(D), b)
    Di = _inv(D[1::2])                                 # odd blocks
    ne = (K + 1) // 2                                   # even blocks 0, 2, ...
    D2, b2 = D[0::2].copy(), b[0::2].copy()
    no = Di.shape[0]
    # the odd block to the right of even block k = 2j is 2j+1 (j < no); to the left of 2j is 2j-1 (j >= 1)
    R = B[0::2][:no]                                   # B_2j: even 2j -> odd 2j+1
    L = B[1::2]                                        # B_2j+1: odd 2j+1 -> even 2j+2
    RDi = _mm(R, Di)
    D2[:no] -= _mm(RDi, _T(R))
    b2[:no] -= _mv(RDi, b[1::2])
    LtDi = _mm(_T(L), Di[:L.shape[0]])
    D2[1:1 + L.shape[0]] -= _mm(LtDi, L)
    b2[1:1 + L.shape[0]] -= _mv(LtDi, b[1::2][:L.shape[0]])
    B2 = -_mm(RDi[:ne - 1], L[:ne - 1])                  # even 2j -> even 2j+2 through odd 2j+1
    xe = _block_cr(D2, B2, b2)
    x = np.empty(b.shape)
    x[0::2] = xe
    rhs = b[1::2] - _mv(_T(R), xe[:no])
    rhs[:L.shape[0]] -= _mv(L, xe[1:1 + L.shape[0]])
    x[1::2] = _mv(Di, rhs)
    return x


def solve_pentadiagonal(d0, d1, d2, b):
    """x (M,) with A x = b for the symmetric positive definite pentadiagonal A: main diagonal d0 (M,),
    A[i, i+1] = d1[i] (M-1,), A[i, i+2] = d2[i] (M-2,). Numpy only (block cyclic reduction of 2x2 blocks).
    What scipy.linalg.solveh_banded solves (to ~1e-12 rad), 1-20x slower per system than it, but the processing
    path imports no scipy module, and `import scipy.linalg` (0.17-0.4 s) costs a process 20x what all of a
    session's solves save (8-20 ms): benchmarks/banded_solve.py, docs/benchmarks.md."""
    m = d0.size
    if m % 2:                                           # pad with one unknown that stands alone
        d0, d1, d2, b = np.r_[d0, 1.0], np.r_[d1, 0.0], np.r_[d2, 0.0], np.r_[b, 0.0]
    k = d0.size // 2
    D = np.empty((k, 2, 2))
    D[:, 0, 0], D[:, 1, 1] = d0[0::2], d0[1::2]
    D[:, 0, 1] = D[:, 1, 0] = d1[0::2]
    B = np.zeros((k - 1, 2, 2))
    B[:, 0, 0] = d2[0::2]                               # A[2j, 2j+2]
    B[:, 1, 0] = d1[1::2][:k - 1]                       # A[2j+1, 2j+2]
    B[:, 1, 1] = d2[1::2][:k - 1]                       # A[2j+1, 2j+3]
    return _block_cr(D, B, b.reshape(k, 2)).ravel()[:m]


def smoothing_system(y, var, fin, accel_sd):
    """The pentadiagonal system of `_smooth`: (d0 (M,), d1 (M-1,), d2 (M-2,), b (M,)), M = the series' count k x
    frames N (the series one after the other, uncoupled), A = diag(w) + lam D2'D2 per series (w = 1 / var in
    rad^-2 on finite frames, 0 elsewhere; lam = 1 / accel_sd^2, accel_sd in rad per frame^2), b = w y."""
    shape = y.shape
    n = shape[-1]
    k = int(np.prod(shape[:-1], dtype=int))
    w = np.where(fin, 1.0 / np.maximum(var, 1e-10), 0.0).reshape(k, n)
    lam = 1.0 / accel_sd ** 2
    d0 = np.full(n, 6.0)
    d0[[0, -1]] = 1.0
    d0[[1, -2]] = 5.0
    d1 = np.full(n, -4.0)                               # A[t, t+1]; the last entry links to the next series: 0
    d1[[0, -2]] = -2.0
    d1[-1] = 0.0
    d2 = np.ones(n)                                     # A[t, t+2]; none across a series' end
    d2[-2:] = 0.0
    return ((w + lam * d0).ravel(), np.tile(lam * d1, k)[:-1], np.tile(lam * d2, k)[:-2],
            (w * np.where(fin, y, 0.0).reshape(k, n)).ravel())


def _smooth(y, var, fin, accel_sd):
    """Series y (..., N) with per-frame variances var (..., N) smoothed by a second-difference prior of SD
    accel_sd per frame^2: argmin sum (p - y)^2 / var + sum (p[t+1] - 2 p[t] + p[t-1])^2 / accel_sd^2 for each
    series, all in one pentadiagonal system (the series uncoupled; `smoothing_system`, `solve_pentadiagonal`).
    Missing frames (not fin) carry no weight and stay NaN."""
    if y.shape[-1] < 5:
        return y
    out = solve_pentadiagonal(*smoothing_system(y, var, fin, accel_sd)).reshape(y.shape)
    return np.where(fin, out, np.nan)


def _minplus(A, B):
    """(..., 2, 2) min-plus products A (x) B."""
    return np.minimum(A[..., :, 0, None] + B[..., None, 0, :], A[..., :, 1, None] + B[..., None, 1, :])


def _scan(T, op):
    """Inclusive prefix 'products' along axis -3 of T (..., M, 2, 2) with an associative op: out[k] = T[0] op ...
    op T[k]. Pairwise reduction (Blelloch): about 2 M products in log2 M vectorised rounds, no per-frame loop."""
    m = T.shape[-3]
    if m == 1:
        return T.copy()
    even, odd = T[..., 0:m - 1:2, :, :], T[..., 1::2, :, :]
    S = _scan(op(even, odd), op)                            # S[k] = T[0] op ... op T[2k+1]
    out = np.empty_like(T)
    out[..., 1::2, :, :] = S
    out[..., 0, :, :] = T[..., 0, :, :]
    if m > 2:
        out[..., 2::2, :, :] = op(S[..., :(m - 1) // 2, :, :], T[..., 2::2, :, :])
    return out


def two_state_map(unary, pair):
    """Min-sum MAP states of a chain: unary (..., N, 2), pair (..., N-1, 2, 2) [prev, next] -> states (..., N)
    int; leading axes are independent chains (the fingers of a trial, solved together).

    Forward and backward min-marginals by prefix scans of the 2x2 min-plus transfer matrices (`_scan`, log2 N
    vectorised rounds); the state of each frame minimises its min-marginal."""
    n = unary.shape[-2]
    if n == 0:
        return np.zeros(unary.shape[:-1], int)
    if n == 1:
        return np.argmin(unary, axis=-1)
    T = pair + unary[..., 1:, None, :]                      # (..., N-1, prev, next)
    P = _scan(T, _minplus)                                  # prefix products P_k = T_1 ... T_k
    alpha = np.empty(unary.shape)
    alpha[..., 0, :] = unary[..., 0, :]
    alpha[..., 1:, :] = np.minimum(unary[..., 0:1, 0, None] + P[..., 0, :], unary[..., 0:1, 1, None] + P[..., 1, :])
    # suffix products Q_k = T_{k+1} ... T_{N-1} (Q for frame k uses T[k:])
    Q = _scan(T[..., ::-1, :, :], lambda a, b: _minplus(b, a))[..., ::-1, :, :]
    beta = np.zeros(unary.shape)
    beta[..., :-1, :] = Q.min(axis=-1)
    return np.argmin(alpha + beta, axis=-1)


_TABLES: dict = {}
_CURVES: dict = {}


def _curve_key(g, lim, roll, slide):
    return (g.lengths.tobytes(), g.dip_marker_offset.tobytes(), g.dip_coupling.key, float(roll), float(slide),
            lim[2:].tobytes())


def cached_reach_curve(model, finger: str, roll: float, slide: float):
    """handcal.hand_model.ik_finger.ReachCurve of the finger, cached by geometry, coupling, marker model and limits."""
    from handcal.hand_model.ik_finger import ReachCurve

    g, lim = model.fingers[finger], model.limits.finger
    key = _curve_key(g, lim, roll, slide)
    curve = _CURVES.get(key)
    if curve is None:
        if len(_CURVES) > 64:
            _CURVES.clear()
        curve = _CURVES[key] = ReachCurve(g, lim, roll, slide)
    return curve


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


HIST_BIN = np.deg2rad(0.25)      # resolution of the weighted medians of the MCP priors


def _robust_stats(xs, wt, floor):
    """(weighted median, 1.4826 x weighted median absolute deviation floored at `floor`) of xs (N,) rad with
    weights wt (N,), on a 0.25 deg histogram (no sort)."""
    lo = float(xs.min())
    nb = int((float(xs.max()) - lo) / HIST_BIN) + 2
    c = np.cumsum(np.bincount(((xs - lo) / HIST_BIN).astype(int), wt, nb))
    med = lo + (np.searchsorted(c, 0.5 * c[-1]) + 0.5) * HIST_BIN
    d = np.abs(xs - med)
    c = np.cumsum(np.bincount((d / HIST_BIN).astype(int), wt, int(float(d.max()) / HIST_BIN) + 2))
    mad = (np.searchsorted(c, 0.5 * c[-1]) + 0.5) * HIST_BIN
    return float(med), max(1.4826 * float(mad), floor)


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
    slab = _robust_stats(slab_m[ok], np.ones(int(ok.sum())), floor)
    ms = mcp[("lower", "spike")][ok]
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
        new = _robust_stats(ms, resp + 1e-9, floor)
        done = spike is not None and abs(new[0] - spike[0]) < HIST_BIN and abs(new[1] - spike[1]) < HIST_BIN
        spike = new
        if done:
            break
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


def _coordinated_frames(p_b, m_b, r, fin, r_clear, prior):
    """(MCP (n,), PIP (n,)) rad of branch 1 on the frames whose branch is certain (r below r_clear: flexed past
    the twin zone), or None unless they show a coordination: at least 30 frames, MCP SD >= coord_min_mcp_sd_deg,
    correlation >= coord_min_corr."""
    clear = fin & (r < r_clear)
    if clear.sum() < 30:
        return None
    x, y = m_b[clear, 1], p_b[clear, 1]
    if not (np.isfinite(x).all() and np.std(x) >= np.deg2rad(prior.coord_min_mcp_sd_deg)):
        return None
    if not np.corrcoef(x, y)[0, 1] >= prior.coord_min_corr:
        return None
    return x, y


def _coordination_line(p_b, m_b, r, fin, r_clear, prior, pip0: float = 0.0):
    """(a, b, sd) rad of the trial's own MCP-PIP line PIP = a + b MCP through the static pose (a = pip0 at
    MCP 0: a whole-hand flexion starts and ends there), b fitted to the frames flexed past the twin zone, used
    only when they show it (`_coordinated_frames`), or None. Through the static pose
    because the line is extrapolated into the twin zone, where a free intercept fitted to deep frames alone
    (PIP saturating while the MCP still flexes) can put PIP 40 deg at an extended MCP."""
    xy = _coordinated_frames(p_b, m_b, r, fin, r_clear, prior)
    if xy is None:
        return None
    x, y = xy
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
    cost = None
    for _ in range(iters):
        m = curve.mcp(Xc, Yc, p)
        g = p - a - b * m
        dg = 1.0 - b * (curve.mcp(Xc, Yc, p + h) - m) / h
        if cost is None:      # at p = p_b: the line's evidence for the branch (the prediction's variance)
            s2 = sd ** 2 + dg * dg * v_b
            cost = 0.5 * g * g / s2 + 0.5 * np.log(s2 / sd ** 2)
        # minimise (p - p_b)^2 / v_b + g(p)^2 / sd^2 by one Gauss-Newton step from p
        num = (p - p_b) / v_b + dg * g / sd ** 2
        den = 1.0 / v_b + dg * dg / sd ** 2
        p = np.clip(p - num / den, lo, hi)
    m = curve.mcp(Xc, Yc, p)
    return p, m, np.where(np.isfinite(cost), cost, 0.0)


def _coordination_cost(p_b, m_b, r, fin, r_clear, prior):
    """(N,2) -log prior of each branch's (MCP, PIP) under the trial's own MCP-PIP coordination: a line PIP = a +
    b MCP fitted to the frames whose branch is certain (r well below the extended reach: flexed past the twin
    zone), used only when those frames show it (correlation >= coord_min_corr over an MCP SD >= coord_min_mcp_sd_deg;
    a trial that flexes PIP alone or MCP alone gets 0)."""
    xy = _coordinated_frames(p_b, m_b, r, fin, r_clear, prior)
    if xy is None:
        return np.zeros_like(p_b)
    x, y = xy
    b, a = np.polyfit(x, y, 1)
    sd = max(float(np.std(y - (a + b * x))), np.deg2rad(prior.coord_sd_floor_deg))
    cost = 0.5 * ((p_b - (a + b * m_b)) / sd) ** 2
    return np.where(fin[:, None] & np.isfinite(cost), cost, 0.0)


def estimate_finger(model, finger: str, marker, roll: float, slide: float, prior: FingerPrior | None = None,
                    abad0: float = 0.0, pip0: float = 0.0, noise_mm: float = 0.0, rate_hz: float = 60.0):
    """q (N,4) rad (abad, mcp, pip, dip) of one finger from its DIP marker (N,3) mm, hand frame (right-hand
    model), and a dict of diagnostics. NaN rows for missing markers. abad0, pip0: the static ab-ad and
    PIP (rad; the priors' centres); noise_mm: the static trial's marker noise (added to sigma_mm); rate_hz: the
    marker rate (the smoother's prior is per second squared)."""
    return estimate_fingers(model, {finger: marker}, {finger: (roll, slide)}, {finger: (abad0, 0.0, pip0, 0.0)},
                            {finger: noise_mm}, prior, rate_hz)[finger]


def _branches(model, finger, marker, roll, slide, prior, abad0, pip0, noise_mm) -> dict:
    """Everything before the branch choice of one finger: the marker in its flexion plane, each branch's
    posterior PIP (mean, variance), MCP and the chain's unary / pairwise costs."""
    from handcal.hand_model.ik_finger import finger_plane

    curve = cached_reach_curve(model, finger, roll, slide)
    m = np.asarray(marker, float)
    abad, X, Y, _ = finger_plane(model, finger, m)
    r = np.hypot(X, Y)
    fin = np.isfinite(r)
    sigma = float(np.hypot(prior.sigma_mm, noise_mm))
    slab_lo = None if prior.slab_lo_deg is None else pip0 + np.deg2rad(prior.slab_lo_deg)
    tab = pip_tables(curve, sigma, np.deg2rad(prior.spike_sd_deg), float(pip0), slab_lo)
    w = prior.spike_weight
    rf = r[fin]
    if prior.fit_weight and rf.size:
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
        r_clear = curve.r_ext - 2 * sigma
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
    pair = np.where((fin[1:] & fin[:-1])[:, None, None], (dp * dp + dm * dm) / s2, 0.0)
    return {"curve": curve, "abad": abad, "X": X, "Y": Y, "r": r, "fin": fin, "w": w, "p_b": p_b, "m_b": m_b,
            "v_b": v_b, "unary": unary, "pair": pair}


def estimate_fingers(model, markers: dict, marker_models: dict, zeros: dict | None = None,
                     noise_mm: dict | None = None, prior: FingerPrior | None = None, rate_hz: float = 60.0) -> dict:
    """{finger: (q (N,4) rad, diagnostics)} of every finger in `markers` {finger: DIP marker (N,3) mm, hand frame,
    the same N for all}; marker_models {finger: (roll, slide)}; zeros {finger: (4,) rad} the static angles (the
    priors' centres); noise_mm {finger: mm} the static trial's marker noise. The branch choice and the smoother
    run for all fingers at once."""
    prior = prior if prior is not None else FingerPrior()
    zeros, noise_mm = zeros or {}, noise_mm or {}
    names = list(markers)
    if not names:
        return {}
    ctx = {}
    for f in names:
        z = np.asarray(zeros.get(f, np.zeros(4)), float)
        roll, slide = marker_models[f]
        ctx[f] = _branches(model, f, markers[f], roll, slide, prior, float(z[0]), float(z[2]),
                           float(noise_mm.get(f, 0.0)))
        ctx[f]["abad0"] = float(z[0])
    sizes = {c["r"].shape[0] for c in ctx.values()}
    if len(sizes) != 1:
        raise ValueError(f"markers: expected the same number of frames for every finger, got {sorted(sizes)}")
    states = two_state_map(np.stack([ctx[f]["unary"] for f in names]), np.stack([ctx[f]["pair"] for f in names]))
    pick = lambda a, st: np.where(st == 1, a[:, 1], a[:, 0])
    pips = np.stack([pick(ctx[f]["p_b"], st) for f, st in zip(names, states)])
    smooth = prior.smooth_accel_deg_s2 > 0 and all(ctx[f]["v_b"] is not None for f in names)
    if smooth:
        var = np.stack([pick(ctx[f]["v_b"], st) for f, st in zip(names, states)])
        fin = np.stack([ctx[f]["fin"] for f in names])
        pips = _smooth(pips, var, fin, np.deg2rad(prior.smooth_accel_deg_s2) / float(rate_hz) ** 2)
    out = {}
    lim = model.limits.finger
    for f, st, pip in zip(names, states, pips):
        c = ctx[f]
        curve, X, Y = c["curve"], c["X"], c["Y"]
        mcp = curve.mcp(X, Y, pip) if smooth else pick(c["m_b"], st)
        # ab-ad: azimuth precision from the horizontal distance of the marker from the MCP axis
        tilt = np.deg2rad(prior.plane_tilt_sd_deg)
        var_meas = (prior.lateral_sd_mm ** 2 + (tilt * Y) ** 2) / np.maximum(np.abs(X), 1e-3) ** 2
        var_pri = np.deg2rad(prior.abad_sd_deg) ** 2
        abad = c["abad0"] + (c["abad"] - c["abad0"]) * var_pri / (var_pri + var_meas)
        pip = np.clip(pip, lim[2, 0], lim[2, 1])
        mcp = np.clip(mcp, lim[1, 0], lim[1, 1])
        abad = np.clip(abad, lim[0, 0], lim[0, 1])
        dip = np.clip(model.fingers[f].dip(pip), lim[3, 0], lim[3, 1])
        q = np.column_stack([abad, mcp, pip, dip])
        q[~c["fin"]] = np.nan
        out[f] = (q, {"spike_weight": c["w"], "upper": st == 1, "r": c["r"], "r_max": curve.r_max,
                      "p_star": curve.p_star, "pip_branches": c["p_b"], "mcp_branches": c["m_b"]})
    return out


def clear_caches() -> None:
    """Forget the look-up tables and reach curves (benchmarks: the cost of a fresh process)."""
    _TABLES.clear()
    _CURVES.clear()


__all__ = ["FingerPrior", "PipTables", "two_state_map", "estimate_finger", "estimate_fingers", "clear_caches"]
