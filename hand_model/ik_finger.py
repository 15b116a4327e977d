"""Finger IK from the DIP marker (the paper's section 2.4, made exact), closed form or 1-D in PIP.

In the finger base frame: ab-ad is the marker's azimuth (chosen in (-90, 90) deg); in the rotated
flexion plane the problem is a planar 2-link arm: link 1 = L1 (MCP -> PIP), link 2 = PIP -> marker =
(L2 + dx, h) in the middle-phalanx frame, length l2 = hypot(L2 + dx, h), angle offset
delta = atan2(h, L2 + dx); elbow angle theta2 = PIP - delta. DIP = c * PIP.
With h > 0 the elbow twins PIP and 2 delta - PIP give the same marker for PIP in [0, 2 delta]:
branch "upper" (PIP >= delta), "lower" (PIP <= delta), a bool array (True = upper) or "auto".

Skin-aware marker (`roll`, `slide`, see fk.dip_marker_local): the marker turns with roll x DIP and slides
with DIP = c PIP, so link 2 changes with PIP. With the MCP angle profiled out the marker's distance from
the MCP centre depends on PIP alone, r(PIP), rising to its maximum at PIP* and falling beyond (the twin
zone is around PIP*): each branch is a monotone 1-D problem, solved for all frames at once (a table for
the start, then Newton on sqrt(r_max^2 - r^2), which is nearly linear in PIP even at PIP*).
No per-frame loop.
"""
from __future__ import annotations

import numpy as np

from handcal.hand_model.fk import finger_marker_right, dip_marker_local
from handcal.hand_model.ik_result import REACH_TOL_MM, IKResult, clamp_to
from handcal.hand_model.geometry import apply, dot

TOUCH_TOL_MM = 0.05   # "auto": distance within this of its maximum = touching the singular pose
EXT_TOL_MM = 0.05     # "auto": a run is "upper" if it gets closer than (extended distance - this)


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def finger_plane(model, finger: str, marker):
    """Marker (N,3) hand frame -> (abad (N,), X (N,), Y (N,), reach_flag (N,)): the azimuth and the marker
    in the rotated flexion plane, X along the rotated x_f, Y = -z_f (so angles are positive in flexion)."""
    g = model.fingers[finger]
    m = np.asarray(marker, float)
    if m.ndim != 2 or m.shape[1] != 3:
        raise ValueError(f"marker: expected shape (N, 3) mm, got {m.shape}")
    if model.mirror != 1.0:
        m = m * np.array([1.0, -1.0, 1.0])
    loc = apply(g.base_rotation.T, m - g.mcp)                # rows: B^T (m - mcp)
    lx, ly, lz = loc[:, 0], loc[:, 1], loc[:, 2]
    oy = g.dip_marker_offset[1]
    h2 = lx * lx + ly * ly
    with np.errstate(invalid="ignore"):
        reach = h2 < oy * oy - REACH_TOL_MM
        rho0 = np.sqrt(np.maximum(h2 - oy * oy, 0.0))
        phi = np.arctan2(ly, lx)
        a_p = _wrap(phi - np.arctan2(oy, rho0))
        a_m = _wrap(phi - np.arctan2(oy, -rho0))
        pick = np.abs(a_p) <= np.abs(a_m)
    abad = np.where(pick, a_p, a_m)
    X = np.where(pick, rho0, -rho0)
    return abad, X, -lz, reach


def finger_links(g):
    """(L1, l2, delta) of a finger's geometry `g`: the planar 2-link arm of the flexion plane (module
    docstring): L1 mm (MCP -> PIP), l2 mm (PIP -> DIP marker) and its angle offset delta rad."""
    L1 = g.lengths[0]
    ox, oz = g.dip_marker_offset[0], g.dip_marker_offset[2]
    return L1, np.hypot(ox, oz), np.arctan2(oz, ox)


def _elbow(L1, l2, r):
    """|theta2| (N,) from the triangle (stable near the singular stretch), reach flag (N,)."""
    with np.errstate(invalid="ignore"):
        prod = (L1 + l2 + r) * (-L1 + l2 + r) * (L1 - l2 + r) * (L1 + l2 - r)
        t = np.arctan2(np.sqrt(np.maximum(prod, 0.0)), r * r - L1 * L1 - l2 * l2)
        flag = (r > L1 + l2 + REACH_TOL_MM) | (r < abs(L1 - l2) - REACH_TOL_MM)
    return t, flag


def auto_branch(r, r_max, r_ext, touch_tol_mm=TOUCH_TOL_MM, ext_tol_mm=EXT_TOL_MM):
    """(N,) bool, True = "upper", for a time series of marker distances r (N,) from the MCP centre.

    The series is cut into runs at the frame of largest r within each cluster of consecutive frames with
    r >= r_max - touch_tol (the only place the branch can change) and at missing frames; a run is
    "upper" if it ever comes closer than r_ext - ext_tol (PIP beyond the twin zone), otherwise "lower".
    The cluster's peak frame itself is fixed afterwards (in `finger_ik`) by continuity.
    Returns (upper (N,), peak frame indices (K,)).
    """
    r = np.asarray(r, float)
    n = r.shape[0]
    fin = np.isfinite(r)
    with np.errstate(invalid="ignore"):
        touch = fin & (r >= r_max - touch_tol_mm)
        below = fin & (r < r_ext - ext_tol_mm)
    idx = np.flatnonzero(touch)
    if idx.size:
        new_cluster = np.r_[True, np.diff(idx) > 1]
        cid = np.cumsum(new_cluster) - 1
        order = np.lexsort((-r[idx], cid))                     # by cluster, then r descending (stable)
        first = np.r_[True, np.diff(cid[order]) > 0]
        peaks = idx[order[first]]
    else:
        peaks = idx
    start = np.zeros(n, bool)
    if n:
        start[0] = True
    ends = np.zeros(n, bool)
    ends[peaks] = True
    ends |= ~fin
    start[1:] |= ends[:-1]
    start |= ~fin
    labels = np.cumsum(start) - 1
    has_below = np.bincount(labels, weights=below.astype(float), minlength=int(labels[-1]) + 1 if n else 0) > 0
    return has_below[labels] if n else np.zeros(0, bool), peaks


class ReachCurve:
    """r(PIP) of the DIP marker about the MCP centre, MCP angle profiled out (planar, mm, rad), for one
    finger geometry, marker model (roll, slide) and PIP/DIP limits. Attributes: p_star (PIP of the largest
    distance), r_max, r_ext (distance at the lower PIP limit), lo, hi (PIP limits)."""

    N_TABLE = 257

    def __init__(self, g, lim, roll: float = 0.0, slide: float = 0.0):
        self.g, self.roll, self.slide = g, float(roll), float(slide)
        self.coupling = g.dip_coupling
        self.L1 = g.lengths[0]
        self.lo, self.hi = float(lim[2, 0]), float(lim[2, 1])
        self.dlo, self.dhi = float(lim[3, 0]), float(lim[3, 1])
        p = np.linspace(self.lo, self.hi, 4 * self.N_TABLE)
        f = self.f(p)
        k = int(np.argmax(f))
        ps = p[k]
        for _ in range(30):   # refine the maximum: Newton on f'(p) = 0 (scalar)
            h = 1e-5
            d1 = self.df(np.array([ps]))[0]
            d2 = (self.df(np.array([ps + h]))[0] - self.df(np.array([ps - h]))[0]) / (2 * h)
            if not d2 < 0:
                break
            step = d1 / d2
            ps = float(np.clip(ps - step, max(self.lo, p[max(k - 1, 0)]), min(self.hi, p[min(k + 1, p.size - 1)])))
            if abs(step) < 1e-15:
                break
        self.p_star = ps
        self.f_star = float(self.f(np.array([ps]))[0])
        self.r_max = float(np.sqrt(self.f_star))
        self.r_ext = float(np.sqrt(self.f(np.array([self.lo]))[0]))
        # start tables: sqrt(f* - f) (increasing away from p*) on each branch
        self._tab = {}
        for name, a, b in (("lower", ps, self.lo), ("upper", ps, self.hi)):
            pp = np.linspace(a, b, self.N_TABLE)
            s_ = np.maximum.accumulate(np.sqrt(np.maximum(self.f_star - self.f(pp), 0.0)))
            self._tab[name] = (s_, pp)

    def _dip(self, p):
        return np.clip(self.coupling(p), self.dlo, self.dhi)

    def local(self, p):
        """(along (N,), dorsal (N,)): the marker in the middle-phalanx frame at PIP p (N,)."""
        return dip_marker_local(self.g, self._dip(p), self.roll, self.slide)

    def f(self, p):
        """(N,) squared distance r^2 (mm^2) at PIP p (N,)."""
        return self.f_df(p)[0]

    def df(self, p):
        """(N,) d r^2 / d PIP."""
        return self.f_df(p)[1]

    def f_df(self, p):
        """r^2 (N,) and its derivative in PIP (N,), sharing the trigonometry."""
        p = np.asarray(p, float)
        g, L1 = self.g, self.L1
        o = g.dip_marker_offset
        cp, sp = np.cos(p), np.sin(p)
        if self.roll == 0.0 and self.slide == 0.0:
            A, Z = o[0], o[2]
            f = L1 * L1 + A * A + Z * Z + 2 * L1 * (A * cp + Z * sp)
            return f, 2 * L1 * (Z * cp - A * sp)
        cpd = self.coupling(p)
        d = np.minimum(np.maximum(cpd, self.dlo), self.dhi)
        cd = np.where((cpd > self.dlo) & (cpd < self.dhi), self.coupling.slope(p), 0.0)
        L2 = g.lengths[1]
        u = (o[0] - L2) + self.slide * d
        t = self.roll * d
        ct, st = np.cos(t), np.sin(t)
        A = L2 + u * ct + o[2] * st
        Z = o[2] * ct - u * st
        dA = cd * (self.slide * ct + self.roll * Z)
        dZ = cd * (-self.slide * st - self.roll * (A - L2))
        f = L1 * L1 + A * A + Z * Z + 2 * L1 * (A * cp + Z * sp)
        df = 2 * (A * dA + Z * dZ) + 2 * L1 * (dA * cp - A * sp + dZ * sp + Z * cp)
        return f, df

    def solve(self, r, upper, iters: int = 2):
        """PIP (N,) on the chosen branch (upper (N,) bool) for distances r (N,) mm, and the reach flag (N,)
        (r outside that branch's range by more than REACH_TOL_MM; the PIP is then the branch's end)."""
        r = np.asarray(r, float)
        F = r * r
        with np.errstate(invalid="ignore"):
            s_t = np.sqrt(np.maximum(self.f_star - F, 0.0))
        p = np.empty_like(r)
        end = np.empty_like(r)
        for name, sel in (("lower", ~upper), ("upper", upper)):
            s_, pp = self._tab[name]
            p[sel] = np.interp(s_t[sel], s_, pp)
            end[sel] = pp[-1]
        a = np.minimum(self.p_star, end)
        b = np.maximum(self.p_star, end)
        with np.errstate(invalid="ignore", divide="ignore"):
            for _ in range(iters):
                f, df = self.f_df(p)
                sD = np.sqrt(np.maximum(self.f_star - f, 0.0))
                dh = df / np.where(sD > 0, -2.0 * sD, -np.inf)            # d sqrt(f* - f) / dp
                step = (sD - s_t) / np.where(dh == 0, np.inf, dh)
                p = np.minimum(np.maximum(p - step, a), b)
            r_end = np.sqrt(self.f(end))
            flag = (r > self.r_max + REACH_TOL_MM) | (r < r_end - REACH_TOL_MM)
        return p, flag

    def mcp(self, X, Y, p):
        """(N,) MCP flexion that turns the arm at PIP p onto the in-plane marker (X, Y)."""
        A, Z = self.local(p)
        cp, sp = np.cos(p), np.sin(p)
        return _wrap(np.arctan2(Y, X) - np.arctan2(A * sp - Z * cp, self.L1 + A * cp + Z * sp))


def reach_curve(model, finger: str, roll: float = 0.0, slide: float = 0.0) -> ReachCurve:
    """The ReachCurve of one finger of `model` (its PIP/DIP limits) for the given marker model."""
    return ReachCurve(model.fingers[finger], model.limits.finger, roll, slide)


def _choose_branch(branch, n, r, r_max, r_ext, touch_tol_mm, ext_tol_mm, twins):
    """(N,) bool upper from `branch`; twins(idx) -> (pip upper (K,), pip lower (K,)) at frames idx."""
    if isinstance(branch, str):
        if branch == "upper":
            return np.ones(n, bool)
        if branch == "lower":
            return np.zeros(n, bool)
        if branch == "auto":
            upper, peaks = auto_branch(r, r_max, r_ext, touch_tol_mm, ext_tol_mm)
            if peaks.size:   # the frame nearest the crossing: the twin closer to its neighbours' mean
                nb_idx = np.concatenate([peaks - 1, peaks + 1])
                valid = (nb_idx >= 0) & (nb_idx < n)
                nb_idx_c = np.clip(nb_idx, 0, n - 1)
                pu, pl = twins(nb_idx_c)
                nb = np.where(valid, np.where(upper[nb_idx_c], pu, pl), np.nan).reshape(2, -1)
                ok = np.isfinite(nb)
                mean_nb = np.where(ok.any(0), np.where(ok, nb, 0).sum(0) / np.maximum(ok.sum(0), 1), np.nan)
                tu, tl = twins(peaks)
                with np.errstate(invalid="ignore"):
                    up_closer = np.abs(tu - mean_nb) < np.abs(tl - mean_nb)
                upper[peaks] = np.where(np.isfinite(mean_nb), up_closer, upper[peaks])
            return upper
        raise ValueError(f"branch: expected 'auto', 'upper', 'lower' or a bool array, got {branch!r}")
    return np.broadcast_to(np.asarray(branch, bool), (n,)).copy()


def finger_ik(model, finger: str, marker, branch="auto", touch_tol_mm: float = TOUCH_TOL_MM,
              ext_tol_mm: float = EXT_TOL_MM, roll: float = 0.0, slide: float = 0.0,
              solver: str = "auto") -> IKResult:
    """Finger angles (N,4) rad (abad, mcp, pip, dip) from the DIP marker (N,3) mm in the hand frame.

    roll, slide: the skin-aware marker model (fk.dip_marker_local; default 0, 0: fixed to the middle
    phalanx). solver: "closed" (the triangle; rigid marker only), "newton" (1-D in PIP, any marker
    model) or "auto" (closed for a rigid marker, else newton)."""
    roll, slide = float(roll), float(slide)
    rigid = roll == 0.0 and slide == 0.0
    if solver not in ("auto", "closed", "newton"):
        raise ValueError(f"solver: expected 'auto', 'closed' or 'newton', got {solver!r}")
    if solver == "closed" and not rigid:
        raise ValueError("solver 'closed' needs the rigid marker (roll = slide = 0)")
    if solver == "newton" or not rigid:
        return _finger_ik_1d(model, finger, marker, branch, touch_tol_mm, ext_tol_mm, roll, slide)
    return _finger_ik_closed(model, finger, marker, branch, touch_tol_mm, ext_tol_mm)


def _finish(model, g, marker, abad, mcp, pip, flag, f_pip, roll, slide):
    lim = model.limits.finger
    mcp, f_mcp = clamp_to(mcp, lim[1, 0], lim[1, 1])
    abad, f_ab = clamp_to(abad, lim[0, 0], lim[0, 1])
    dip, f_dip = clamp_to(g.dip(pip), lim[3, 0], lim[3, 1])
    q = np.column_stack([abad, mcp, pip, dip])
    m = np.asarray(marker, float)
    if model.mirror != 1.0:
        m = m * np.array([1.0, -1.0, 1.0])
    dm = finger_marker_right(g, abad, mcp, pip, dip, roll, slide) - m
    resid = np.sqrt(dot(dm, dm))
    clamped = (flag | f_pip | f_mcp | f_ab | f_dip) & np.all(np.isfinite(m), axis=1)
    return IKResult(q, clamped, resid)


def _finger_ik_1d(model, finger, marker, branch, touch_tol_mm, ext_tol_mm, roll, slide):
    g = model.fingers[finger]
    curve = ReachCurve(g, model.limits.finger, roll, slide)
    abad, X, Y, flag = finger_plane(model, finger, marker)
    r = np.hypot(X, Y)
    n = r.shape[0]

    def twins(idx):
        k = idx.size
        p, _ = curve.solve(np.concatenate([r[idx], r[idx]]), np.r_[np.ones(k, bool), np.zeros(k, bool)])
        return p[:k], p[k:]

    upper = _choose_branch(branch, n, r, curve.r_max, curve.r_ext, touch_tol_mm, ext_tol_mm, twins)
    pip, reach = curve.solve(r, upper)
    mcp = curve.mcp(X, Y, pip)
    return _finish(model, g, marker, abad, mcp, pip, flag | reach, np.zeros(n, bool), roll, slide)


def _finger_ik_closed(model, finger, marker, branch, touch_tol_mm, ext_tol_mm) -> IKResult:
    g = model.fingers[finger]
    lim = model.limits.finger
    L1, l2, delta = finger_links(g)
    abad, X, Y, flag = finger_plane(model, finger, marker)
    r = np.hypot(X, Y)
    t_abs, reach = _elbow(L1, l2, r)
    flag = flag | reach
    n = r.shape[0]
    r_ext = np.sqrt(L1 * L1 + l2 * l2 + 2 * L1 * l2 * np.cos(lim[2, 0] - delta))
    upper = _choose_branch(branch, n, r, L1 + l2, r_ext, touch_tol_mm, ext_tol_mm,
                           lambda idx: (delta + t_abs[idx], delta - t_abs[idx]))
    t2 = np.where(upper, t_abs, -t_abs)
    pip, f_pip = clamp_to(delta + t2, lim[2, 0], lim[2, 1])
    t2 = pip - delta
    mcp = _wrap(np.arctan2(Y, X) - np.arctan2(l2 * np.sin(t2), L1 + l2 * np.cos(t2)))
    return _finish(model, g, marker, abad, mcp, pip, flag, f_pip, 0.0, 0.0)
