"""Closed-form thumb IK from MCP1, IP1, TIP1 (the paper's Eqs. 6-9, configurations I-IV, made explicit).

1. hinge axis w = unit normal of the plane (MCP1, IP1, TIP1) (all on the dorsal midline, so the plane is
   perpendicular to the MCP/IP axis), sign fixed by w . w0 > 0 (true over the whole limit box);
2. distal direction d = IP1->TIP1 turned back by its known angle in that plane; IP centre
   p = IP1 - R_dist ip1_offset;
3. triangle CMC C (projected onto the plane), MCP, p with sides Lmet, Lprox, |p - C|: two candidates;
4. per candidate m = angle(u, v), i = angle(v, d) about w; configurations I (m>0,i>0), II (m<0,i<0),
   III (m<0,i>0, unnatural, rejected), IV (m>0,i<0); among natural in-limit candidates the one whose
   predicted MCP1 is closest to the measured MCP1 wins;
5. u -> (a, b) from u = R(e_fe,a) R(e_ab,b) u0; r from (R(e_fe,a) R(e_ab,b))^T w = R(u0, r) w0.
No per-frame loop.
"""
from __future__ import annotations

import numpy as np

from .fk import _thumb_markers_right
from .ik_result import REACH_TOL_MM, IKResult, clamp_to, LIMIT_TOL_RAD
from .rotations import cross, dot, rotate_about, signed_angle, unit


_dot = dot


def _turn(w, v, ang):
    """v (perpendicular to w) turned about w by ang: v cos + (w x v) sin."""
    return v * np.cos(ang)[..., None] + cross(w, v) * np.sin(ang)[..., None]


def _inputs(model, pts):
    out = []
    for nm, p in zip(("mcp1", "ip1", "tip1"), pts):
        p = np.asarray(p, float)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"{nm}: expected shape (N, 3) mm, got {p.shape}")
        out.append(p * np.array([1.0, -1.0, 1.0]) if model.mirror != 1.0 else p)
    if not (out[0].shape == out[1].shape == out[2].shape):
        raise ValueError("mcp1, ip1, tip1: expected equal shapes (N, 3)")
    return out


def cmc_angles(model, u, w):
    """(a, b, r) (N,) from the metacarpal direction u (N,3) and hinge axis w (N,3), right-hand frame."""
    th = model.thumb
    e_fe, e_ab = model.thumb_axes
    gamma = np.arctan2(np.linalg.norm(np.cross(e_fe, th.u0)), e_fe @ th.u0)
    b = np.arctan2(np.sqrt(dot(c := cross(u, e_fe), c)), _dot(u, e_fe)) - gamma
    v1 = rotate_about(e_ab, np.broadcast_to(th.u0, u.shape), b)
    a = signed_angle(v1, u, e_fe)
    wl = rotate_about(e_ab, rotate_about(e_fe, w, -a), -b)          # (R(e_fe,a) R(e_ab,b))^T w
    r = signed_angle(np.broadcast_to(th.w0, wl.shape), wl, th.u0)
    return a, b, r


def thumb_ik(model, mcp1, ip1, tip1, reject_unnatural: bool = True) -> IKResult:
    """Thumb angles (N,5) rad (cmc_fe, cmc_abad, opposition, mcp, ip) from MCP1, IP1, TIP1 (N,3) mm."""
    th = model.thumb
    lim = model.limits.thumb
    M1, I1, T1 = _inputs(model, (mcp1, ip1, tip1))
    n = M1.shape[0]
    Lmet, Lprox, _ = th.lengths
    o_m, o_i, o_t = th.mcp1_offset, th.ip1_offset, th.tip1_offset
    with np.errstate(invalid="ignore", divide="ignore"):
        # 1. hinge axis; markers' (equal) lateral offsets are removed along w afterwards
        nrm = cross(I1 - M1, T1 - I1)
        nn = np.linalg.norm(nrm, axis=1, keepdims=True)
        degenerate = nn[:, 0] <= 1e-12 * np.linalg.norm(T1 - M1, axis=1) ** 2
        w = np.where(degenerate[:, None], th.w0, nrm / np.where(nn > 0, nn, 1.0))
        w = np.where(degenerate[:, None], unit(w - _dot(w, unit(T1 - M1))[:, None] * unit(T1 - M1)), w)
        w = w * np.where(_dot(w, th.w0) < 0, -1.0, 1.0)[:, None]
        # 2. distal direction and IP centre
        e = (T1 - I1) - (o_t[1] - o_i[1]) * w
        e = unit(e - _dot(e, w)[:, None] * w)
        do = o_t - o_i
        phi = np.arctan2(-do[2], do[0])
        d = _turn(w, e, np.full(n, -phi))
        z_d = cross(d, w)
        p = I1 - (o_i[0] * d + o_i[1] * w + o_i[2] * z_d)
        # 3. triangle C, MCP, p in the plane through p with normal w
        C = th.cmc - _dot(th.cmc - p, w)[:, None] * w
        D = np.linalg.norm(p - C, axis=1)
        prod = (Lmet + D + Lprox) * (-Lmet + D + Lprox) * (Lmet - D + Lprox) * (Lmet + D - Lprox)
        alpha = np.arctan2(np.sqrt(np.maximum(prod, 0.0)), Lmet ** 2 + D ** 2 - Lprox ** 2)
        reach = (D > Lmet + Lprox + REACH_TOL_MM) | (D < abs(Lmet - Lprox) - REACH_TOL_MM)
        e1 = unit(p - C)
        cands = []
        for s in (1.0, -1.0):
            u = _turn(w, e1, s * alpha)
            mcp = C + Lmet * u
            v = unit(p - mcp)
            m = signed_angle(u, v, w)
            i = signed_angle(v, d, w)
            a, b, r = cmc_angles(model, u, w)
            q = np.stack([a, b, r, m, i], axis=1)
            pred = mcp + o_m[0] * v + o_m[1] * w + o_m[2] * cross(v, w)
            err = np.linalg.norm(pred - M1, axis=1)
            in_lim = np.all((q >= lim[:, 0] - LIMIT_TOL_RAD) & (q <= lim[:, 1] + LIMIT_TOL_RAD), axis=1)
            natural = ~((m < 0) & (i > 0)) if reject_unnatural else np.ones(n, bool)
            cands.append((q, err + np.where(natural, 0.0, 2e6) + np.where(in_lim, 0.0, 1e6)))
        (q1, k1), (q2, k2) = cands
        pick2 = k2 < k1
        q = np.where(pick2[:, None], q2, q1)
    flags = reach.copy()
    cols = []
    for j in range(5):
        c, f = clamp_to(q[:, j], lim[j, 0], lim[j, 1])
        cols.append(c)
        flags |= f
    q = np.column_stack(cols)
    pred = _thumb_markers_right(model, q)
    with np.errstate(invalid="ignore"):
        resid = np.sqrt(sum(dot(pred[k] - x, pred[k] - x) for k, x in
                            (("MCP1", M1), ("IP1", I1), ("TIP1", T1))) / 3.0)
    finite = np.all(np.isfinite(M1) & np.isfinite(I1) & np.isfinite(T1), axis=1)
    q[~finite] = np.nan
    return IKResult(q, flags & finite, resid)
