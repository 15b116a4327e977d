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
Refinement (`iterations` > 0, `thumb_refine`): the closed form with the hinge axis fitted so that the chain's
plane holds the CMC centre (exact for any lateral offsets) is the start of a batched Levenberg-Marquardt
least squares of all three markers, with the skin-aware marker model (roll / slide of fk.thumb_markers).
No per-frame loop.
"""
from __future__ import annotations

import numpy as np

from handcal.hand_model.fk import thumb_markers_right
from handcal.hand_model.ik_result import REACH_TOL_MM, IKResult, clamp_to, LIMIT_TOL_RAD
from handcal.hand_model.geometry import cross, dot, unit
from handcal.hand_model.marker_labels import THUMB_CHAIN
from handcal.hand_model.rotations import rotate_about, signed_angle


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


def thumb_ik(model, mcp1, ip1, tip1, reject_unnatural: bool = True, roll=(1.0, 1.0), slide=(0.0, 0.0),
             iterations: int | None = None) -> IKResult:
    """Thumb angles (N,5) rad (cmc_fe, cmc_abad, opposition, mcp, ip) from MCP1, IP1, TIP1 (N,3) mm.

    The closed form (steps 1-6 of the module doc) is exact for the rigid marker model with equal lateral
    offsets. iterations > 0 refines it by `thumb_refine` (least squares of all three markers, any offsets,
    the skin-aware marker model roll/slide of fk.thumb_markers); None: 0 for the rigid default, else 10."""
    rigid = tuple(map(float, roll)) == (1.0, 1.0) and tuple(map(float, slide)) == (0.0, 0.0)
    if iterations is None:
        iterations = 0 if rigid else REFINE_ITERATIONS
    if iterations <= 0:
        return _thumb_closed(model, mcp1, ip1, tip1, reject_unnatural)
    res = _thumb_closed(model, mcp1, ip1, tip1, reject_unnatural, hinge="cmc")
    return thumb_refine(model, mcp1, ip1, tip1, res.q, roll, slide, iterations)


REFINE_ITERATIONS = 10
HINGE_ITERATIONS = 4
STEP_TOL_RAD = 1e-10     # refinement stops early once no frame moves more than this


def _jacobian(model, P, parts, q, roll, slide):
    """(N,3,3,5) d marker / d q for the markers P {"MCP1","IP1","TIP1"} (N,3) at q (right-hand frame)."""
    th = model.thumb
    e_fe, e_ab = model.thumb_axes
    u, w, mcp, ip, x1, x2 = (parts[k] for k in ("u", "w", "mcp", "ip", "x1", "x2"))
    kb = rotate_about(e_fe, np.broadcast_to(e_ab, u.shape), q[:, 0])
    J = np.zeros(u.shape[:1] + (3, 3, 5))
    for k, lab in enumerate(THUMB_CHAIN):
        dc = P[lab] - th.cmc
        J[:, k, :, 0] = cross(e_fe, dc)
        J[:, k, :, 1] = cross(kb, dc)
        J[:, k, :, 2] = cross(u, dc)
        dm = cross(w, P[lab] - mcp)
        if lab == "MCP1":
            J[:, k, :, 3] = roll[0] * dm + slide[0] * x1
            continue
        J[:, k, :, 3] = dm
        di = cross(w, P[lab] - ip)
        J[:, k, :, 4] = roll[1] * di + slide[1] * x2 if lab == "IP1" else di
    return J


def thumb_refine(model, mcp1, ip1, tip1, q0, roll=(1.0, 1.0), slide=(0.0, 0.0),
                 iterations: int = REFINE_ITERATIONS) -> IKResult:
    """Least-squares thumb IK: q (N,5) rad minimising the summed squared distances of the model's MCP1, IP1,
    TIP1 (fk.thumb_markers with roll/slide) to the measured ones (N,3) mm, from the start q0 (N,5) (e.g. the
    closed form). Levenberg-Marquardt, all frames at once: analytic (N,9,5) Jacobian, batched 5x5 solves,
    a damping factor per frame, each step projected onto the joint limits. clamped: a limit is active (the
    last accepted unconstrained step would have left the box); residual_mm: RMS over the three markers. NaN rows stay NaN."""
    lim = model.limits.thumb
    M1, I1, T1 = _inputs(model, (mcp1, ip1, tip1))
    X = np.stack([M1, I1, T1], axis=1)                                 # (N,3,3)
    roll = tuple(float(x) for x in roll)
    slide = tuple(float(x) for x in slide)
    finite = np.isfinite(X).all(axis=(1, 2)) & np.isfinite(q0).all(axis=1)
    X = np.where(finite[:, None, None], X, 0.0)
    q = np.clip(np.where(finite[:, None], np.asarray(q0, float), 0.0), lim[:, 0], lim[:, 1])
    eye = np.eye(5)

    def evaluate(q):
        P, parts = thumb_markers_right(model, q, roll, slide, parts=True)
        r = np.stack([P["MCP1"], P["IP1"], P["TIP1"]], axis=1) - X
        return P, parts, r, (r * r).sum(axis=(1, 2))

    def step(q, P, parts, r, lam):
        J = _jacobian(model, P, parts, q, roll, slide).reshape(-1, 9, 5)
        Jt = J.transpose(0, 2, 1)
        H = Jt @ J                                                       # (N,5,5) (faster than einsum)
        g = (Jt @ r.reshape(-1, 9, 1))[..., 0]
        Hd = H + (lam[:, None, None] * np.einsum("nii->ni", H)[:, :, None] + 1e-12) * eye
        return -np.linalg.solve(Hd, g[..., None])[..., 0]

    def outside(x):   # (N,) a row beyond a limit
        return ((x < lim[:, 0] - LIMIT_TOL_RAD) | (x > lim[:, 1] + LIMIT_TOL_RAD)).any(axis=1)

    P, parts, r, cost = evaluate(q)
    flags = outside(np.where(finite[:, None], np.asarray(q0, float), 0.0))
    lam = np.full(q.shape[0], 1e-6)
    for _ in range(int(iterations)):
        raw = q + step(q, P, parts, r, lam)
        qn = np.clip(raw, lim[:, 0], lim[:, 1])
        Pn, partsn, rn, costn = evaluate(qn)
        ok = costn <= cost
        flags = np.where(ok, outside(raw), flags)      # the accepted step wanted to leave the box
        moved = float(np.max(np.abs(qn - q), initial=0.0))
        if ok.all():
            q, P, parts, r, cost = qn, Pn, partsn, rn, costn
        else:
            q = np.where(ok[:, None], qn, q)
            P, parts, r, cost = evaluate(q)
        lam = np.where(ok, lam * 0.1, lam * 10.0)
        lam = np.clip(lam, 1e-9, 1e6)
        if ok.all() and moved < STEP_TOL_RAD:
            break
    resid = np.sqrt(cost / 3.0)
    q[~finite] = np.nan
    resid[~finite] = np.nan
    return IKResult(q, flags & finite, resid)


def _hinge_through_cmc(th, pts, w, iterations: int = HINGE_ITERATIONS, cost: bool = False):
    """(N,3) hinge axis w (unit) with w . (marker_k - C) = lateral offset_k for MCP1, IP1, TIP1 in the least-
    squares sense (the chain's plane contains the CMC centre C; each marker lies its lateral offset off it,
    whatever its roll), by Gauss-Newton on the unit sphere from w (N,3). Exact for exact markers and any
    lateral offsets; the three markers alone are nearly collinear when the thumb is straight."""
    A = [p - th.cmc for p in pts]
    b = (th.mcp1_offset[1], th.ip1_offset[1], th.tip1_offset[1])
    for _ in range(iterations):
        t1 = unit(cross(w, th.u0 if abs(th.u0 @ th.w0) < 0.9 else np.cross(th.w0, th.u0)))
        t1 = np.where(np.isfinite(t1), t1, unit(cross(w, np.array([0.0, 0.0, 1.0]))))
        t2 = cross(w, t1)
        # residual_k + a . (A_k t1) x + a . (A_k t2) y = 0, k = 1..3: 2x2 normal equations per frame
        r = [dot(a, w) - bk for a, bk in zip(A, b)]
        g1 = [dot(a, t1) for a in A]
        g2 = [dot(a, t2) for a in A]
        h11 = sum(x * x for x in g1)
        h12 = sum(x * y for x, y in zip(g1, g2))
        h22 = sum(y * y for y in g2)
        r1 = sum(x * e for x, e in zip(g1, r))
        r2 = sum(y * e for y, e in zip(g2, r))
        det = h11 * h22 - h12 ** 2
        ok = det > 1e-12 * (h11 + h22) ** 2
        det = np.where(ok, det, 1.0)
        x = np.where(ok, -(h22 * r1 - h12 * r2) / det, 0.0)
        y = np.where(ok, -(h11 * r2 - h12 * r1) / det, 0.0)
        w = unit(w + x[:, None] * t1 + y[:, None] * t2)
    if cost:
        return w, sum((dot(a, w) - bk) ** 2 for a, bk in zip(A, b))
    return w


def _thumb_closed(model, mcp1, ip1, tip1, reject_unnatural: bool = True, hinge: str = "markers") -> IKResult:
    """The closed form of the module doc. hinge "markers": w = normal of the plane (MCP1, IP1, TIP1);
    "cmc": refined so that the chain's plane holds the CMC centre (`_hinge_through_cmc`)."""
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
        if hinge == "cmc":
            # start: the normals of the triangles of C, MCP1, IP1, TIP1 (C is far off the markers' line),
            # each turned to w0's side before they are summed (a hyperextended chain flips some of them)
            fan = np.zeros_like(M1)
            for pa, pb, pc in ((th.cmc, M1, I1), (th.cmc, I1, T1), (th.cmc, M1, T1), (M1, I1, T1)):
                nk = cross(pb - pa, pc - pa)
                fan += nk * np.where(_dot(nk, th.w0) < 0, -1.0, 1.0)[:, None]
            fan = np.where(np.isfinite(fan := unit(fan)).all(1)[:, None], fan, w)
            # both signs refined; the axis on w0's side (w . w0 > 0, true over the limit box) wins; if both
            # refined axes are on that side (a nearly straight thumb far from w0), the smaller residual
            (wp, cp), (wn, cn) = (_hinge_through_cmc(th, (M1, I1, T1), sg * fan, cost=True) for sg in (1.0, -1.0))
            okp, okn = _dot(wp, th.w0) > 0, _dot(wn, th.w0) > 0
            neg = okn & (~okp | (cn < cp))
            w = np.where(neg[:, None], wn, wp)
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
    pred = thumb_markers_right(model, q)
    with np.errstate(invalid="ignore"):
        resid = np.sqrt(sum(dot(pred[k] - x, pred[k] - x) for k, x in
                            (("MCP1", M1), ("IP1", I1), ("TIP1", T1))) / 3.0)
    finite = np.all(np.isfinite(M1) & np.isfinite(I1) & np.isfinite(T1), axis=1)
    q[~finite] = np.nan
    return IKResult(q, flags & finite, resid)
