"""Closed-form finger IK from one marker fixed to the middle phalanx (the paper's section 2.4, made exact).

In the finger base frame: ab-ad is the marker's azimuth (chosen in (-90, 90) deg); in the rotated
flexion plane the problem is a planar 2-link arm: link 1 = L1 (MCP -> PIP), link 2 = PIP -> marker =
(L2 + dx, h) in the middle-phalanx frame, length l2 = hypot(L2 + dx, h), angle offset
delta = atan2(h, L2 + dx); elbow angle theta2 = PIP - delta. DIP = c * PIP.
With h > 0 the elbow twins PIP and 2 delta - PIP give the same marker for PIP in [0, 2 delta]:
branch "upper" (PIP >= delta), "lower" (PIP <= delta), a bool array (True = upper) or "auto".
No per-frame loop.
"""
from __future__ import annotations

import numpy as np

from .fk import _finger_marker_right
from .ik_result import REACH_TOL_MM, IKResult, clamp_to
from .rotations import apply, dot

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


def _links(g):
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


def finger_ik(model, finger: str, marker, branch="auto", touch_tol_mm: float = TOUCH_TOL_MM,
              ext_tol_mm: float = EXT_TOL_MM) -> IKResult:
    """Finger angles (N,4) rad (abad, mcp, pip, dip) from the DIP marker (N,3) mm in the hand frame."""
    g = model.fingers[finger]
    lim = model.limits.finger
    L1, l2, delta = _links(g)
    abad, X, Y, flag = finger_plane(model, finger, marker)
    r = np.hypot(X, Y)
    t_abs, reach = _elbow(L1, l2, r)
    flag = flag | reach
    n = r.shape[0]

    if isinstance(branch, str):
        if branch == "upper":
            upper = np.ones(n, bool)
        elif branch == "lower":
            upper = np.zeros(n, bool)
        elif branch == "auto":
            r_ext = np.sqrt(L1 * L1 + l2 * l2 + 2 * L1 * l2 * np.cos(lim[2, 0] - delta))
            upper, peaks = auto_branch(r, L1 + l2, r_ext, touch_tol_mm, ext_tol_mm)
            if peaks.size:   # the frame nearest the crossing: the twin closer to its neighbours' mean
                pip_all = delta + np.where(upper, t_abs, -t_abs)
                nb = np.stack([np.r_[np.nan, pip_all[:-1]][peaks], np.r_[pip_all[1:], np.nan][peaks]])
                ok = np.isfinite(nb)
                mean_nb = np.where(ok.any(0), np.where(ok, nb, 0).sum(0) / np.maximum(ok.sum(0), 1), np.nan)
                with np.errstate(invalid="ignore"):
                    up_closer = np.abs(delta + t_abs[peaks] - mean_nb) < np.abs(delta - t_abs[peaks] - mean_nb)
                upper[peaks] = np.where(np.isfinite(mean_nb), up_closer, upper[peaks])
        else:
            raise ValueError(f"branch: expected 'auto', 'upper', 'lower' or a bool array, got {branch!r}")
    else:
        upper = np.broadcast_to(np.asarray(branch, bool), (n,))

    t2 = np.where(upper, t_abs, -t_abs)
    pip, f_pip = clamp_to(delta + t2, lim[2, 0], lim[2, 1])
    t2 = pip - delta
    mcp = _wrap(np.arctan2(Y, X) - np.arctan2(l2 * np.sin(t2), L1 + l2 * np.cos(t2)))
    mcp, f_mcp = clamp_to(mcp, lim[1, 0], lim[1, 1])
    abad, f_ab = clamp_to(abad, lim[0, 0], lim[0, 1])
    dip, f_dip = clamp_to(g.coupling * pip, lim[3, 0], lim[3, 1])
    q = np.column_stack([abad, mcp, pip, dip])

    m = np.asarray(marker, float)
    if model.mirror != 1.0:
        m = m * np.array([1.0, -1.0, 1.0])
    dm = _finger_marker_right(g, abad, mcp, pip) - m
    resid = np.sqrt(dot(dm, dm))
    clamped = (flag | f_pip | f_mcp | f_ab | f_dip) & np.all(np.isfinite(m), axis=1)
    return IKResult(q, clamped, resid)
