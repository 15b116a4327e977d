"""Planar two-joint chains (the paper's planar method, Eq. 2, Fig. 3a): the PIP and DIP centres of a finger,
the MCP and IP centres of the thumb (`PlanarJointFit`), the chain's points and Jacobian, and
`solve_angles`, the chain angles of any frame (vectorised Gauss-Newton, analytic Jacobian, optional prior)."""
from __future__ import annotations

import numpy as np

from handcal.calibration.cor.fit_quality import FORMAT_VERSION, FitQuality, as_list, judge
from handcal.calibration.cor.weights import balanced_subset, inverse_frequency_weights
from handcal.hand_model.geometry import normalise


N_PARAMS = 12


def _u(phi):
    return np.stack([np.cos(phi), np.sin(phi)], axis=-1)


def _cols(g):
    """The 12 chain parameters as (1,) or (N,) arrays (g (12,) or (N, 12))."""
    g = np.asarray(g, float)
    g = g[None] if g.ndim == 1 else g
    return tuple(g[:, k] for k in range(N_PARAMS))


def chain_points(g, phi):
    """Planar digit chain. g (12,) or (N,12) = L1, L2, a1, h1, b1, a2, h2, b2, a3, h3, s1, s2; phi (N,3) =
    absolute angle of the proximal segment, joint-1 and joint-2 flexion (rad). Returns (j1, j2, m1, m2, m3)
    each (N,2) mm, relative to the base centre. A marker over a joint sits at (a, h) from the joint centre in
    the proximal segment's frame turned by b x the joint angle (b = 0 rides on the proximal, 1 on the distal
    segment) and slides s mm per rad of the joint angle along the bone (skin pulled over a bending joint)."""
    m, _, _, j1, j2 = chain_jacobian(g, phi, params=False)
    return j1, j2, m[:, 0], m[:, 1], m[:, 2]


def chain_jacobian(g, phi, params: bool = True):
    """Markers m (N,3,2) of the chain, their derivatives d m / d phi (N,6,3) and (params=True) d m / d g
    (N,6,12) (rows m1x, m1y, m2x, m2y, m3x, m3y), and the joint centres j1, j2 (N,2). Analytic."""
    l1, l2, a1, h1, b1, a2, h2, b2, a3, h3, s1, s2 = _cols(g)
    phi = np.asarray(phi, float)
    p0, t1, t2 = phi[:, 0], phi[:, 1], phi[:, 2]
    q1 = p0 + t1
    c0, s0, cq, sq = np.cos(p0), np.sin(p0), np.cos(q1), np.sin(q1)
    j1x, j1y = l1 * c0, l1 * s0
    j2x, j2y = j1x + l2 * cq, j1y + l2 * sq
    n = p0.shape[0]
    m = np.empty((n, 3, 2))
    jp = np.zeros((n, 6, 3))
    jg = np.zeros((n, 6, N_PARAMS)) if params else None
    d1p = (-l1 * s0, l1 * c0)                      # d j1 / d p0
    d2p = (d1p[0] - l2 * sq, d1p[1] + l2 * cq)     # d j2 / d p0
    d2t = (-l2 * sq, l2 * cq)                      # d j2 / d t1
    zero = np.zeros(n)
    specs = ((0, p0 + b1 * t1, a1 + s1 * t1, h1, (j1x, j1y), d1p, (zero, zero)),
             (1, q1 + b2 * t2, a2 + s2 * t2, h2, (j2x, j2y), d2p, d2t),
             (2, q1 + t2, a3, h3, (j2x, j2y), d2p, d2t))
    for k, r, along, h, (jx, jy), djp, djt in specs:
        cr, sr = np.cos(r), np.sin(r)
        m[:, k, 0] = jx + along * cr + h * sr
        m[:, k, 1] = jy + along * sr - h * cr
        dx, dy = -along * sr + h * cr, along * cr + h * sr      # d m / d r
        x, y = 2 * k, 2 * k + 1
        jp[:, x, 0], jp[:, y, 0] = djp[0] + dx, djp[1] + dy
        if k == 0:
            jp[:, x, 1], jp[:, y, 1] = b1 * dx + s1 * cr, b1 * dy + s1 * sr
        elif k == 1:
            jp[:, x, 1], jp[:, y, 1] = djt[0] + dx, djt[1] + dy
            jp[:, x, 2], jp[:, y, 2] = b2 * dx + s2 * cr, b2 * dy + s2 * sr
        else:
            jp[:, x, 1], jp[:, y, 1] = djt[0] + dx, djt[1] + dy
            jp[:, x, 2], jp[:, y, 2] = dx, dy
        if params:
            jg[:, x, 0], jg[:, y, 0] = c0, s0                   # L1 moves every marker
            if k > 0:
                jg[:, x, 1], jg[:, y, 1] = cq, sq               # L2 moves the distal two
            ia, ih, ib, is_ = ((2, 3, 4, 10), (5, 6, 7, 11), (8, 9, None, None))[k]
            jg[:, x, ia], jg[:, y, ia] = cr, sr
            jg[:, x, ih], jg[:, y, ih] = sr, -cr
            if ib is not None:
                t = t1 if k == 0 else t2
                jg[:, x, ib], jg[:, y, ib] = t * dx, t * dy
                jg[:, x, is_], jg[:, y, is_] = t * cr, t * sr
    return m, jp, jg, np.stack([j1x, j1y], 1), np.stack([j2x, j2y], 1)


def _initial_phi(x):
    """(N,3) rough angles from the markers x (N,3,2) (m1, m2, m3 relative to the base)."""
    ang = lambda v: np.arctan2(v[:, 1], v[:, 0])
    p0 = ang(x[:, 0])
    p1 = ang(x[:, 1] - x[:, 0])
    p2 = ang(x[:, 2] - x[:, 1])
    wrap = lambda a: (a + np.pi) % (2 * np.pi) - np.pi
    return np.stack([p0, wrap(p1 - p0), wrap(p2 - p1)], axis=1)


def model_initial_phi(g, x):
    """(N,3) starting angles from markers x (N,3,2) corrected for the model's marker offsets (heights and
    the nail marker's along offset), so that Gauss-Newton starts close; NaN where a marker is missing."""
    l1, l2, a1, h1, b1, a2, h2, b2, a3, h3, s1, s2 = _cols(g)
    ang = lambda v: np.arctan2(v[:, 1], v[:, 0])
    wrap = lambda a: (a + np.pi) % (2 * np.pi) - np.pi
    p0 = ang(x[:, 0]) + np.arctan2(h1, l1)
    q1 = ang(x[:, 1] - x[:, 0]) + np.arctan2(h2 - h1, l2)       # the middle phalanx, markers h1 -> h2 above it
    r3 = ang(x[:, 2] - x[:, 1]) + np.arctan2(h3 - h2, a3)       # the distal phalanx, DIP marker -> nail marker
    return np.stack([wrap(p0), wrap(q1 - p0), wrap(r3 - q1)], axis=1)


def chain_rows(gc, p0, t1, t2):
    """The chain's six marker coordinates (6, N) (rows m1x, m1y, m2x, m2y, m3x, m3y) and their derivatives
    by (p0, t1, t2), each (6, N) (t2 does not move m1: zero rows). gc: the 12 parameters as scalars or (N,)
    arrays. Same model as `chain_jacobian`, laid out for speed (stacked: few numpy calls per iteration)."""
    l1, l2, a1, h1, b1, a2, h2, b2, a3, h3, s1, s2 = gc
    n = p0.shape[0]
    q1 = p0 + t1
    j1x, j1y = l1 * np.cos(p0), l1 * np.sin(p0)
    cq, sq = np.cos(q1), np.sin(q1)
    d2tx, d2ty = -l2 * sq, l2 * cq
    j2x, j2y = j1x + l2 * cq, j1y + l2 * sq
    d2px, d2py = d2tx - j1y, d2ty + j1x
    r = np.empty((3, n))
    r[0] = p0 + b1 * t1
    r[1] = q1 + b2 * t2
    r[2] = q1 + t2
    along = np.empty((3, n))
    along[0] = a1 + s1 * t1
    along[1] = a2 + s2 * t2
    along[2] = a3
    h = np.empty((3, n))
    h[0], h[1], h[2] = h1, h2, h3
    cr, sr = np.cos(r), np.sin(r)
    dx, dy = h * cr - along * sr, along * cr + h * sr
    jx = np.empty((3, n))
    jx[0], jx[1], jx[2] = j1x, j2x, j2x
    jy = np.empty((3, n))
    jy[0], jy[1], jy[2] = j1y, j2y, j2y
    rows = np.empty((3, 2, n))
    rows[:, 0] = jx + along * cr + h * sr
    rows[:, 1] = jy + along * sr - h * cr
    J0 = np.empty((3, 2, n))
    J0[0, 0], J0[0, 1] = dx[0] - j1y, dy[0] + j1x
    J0[1:, 0], J0[1:, 1] = d2px + dx[1:], d2py + dy[1:]
    J1 = np.empty((3, 2, n))
    J1[0, 0], J1[0, 1] = b1 * dx[0] + s1 * cr[0], b1 * dy[0] + s1 * sr[0]
    J1[1:, 0], J1[1:, 1] = d2tx + dx[1:], d2ty + dy[1:]
    J2 = np.zeros((3, 2, n))
    J2[1, 0], J2[1, 1] = b2 * dx[1] + s2 * cr[1], b2 * dy[1] + s2 * sr[1]
    J2[2, 0], J2[2, 1] = dx[2], dy[2]
    return rows.reshape(6, n), J0.reshape(6, n), J1.reshape(6, n), J2.reshape(6, n)


# cofactors of the symmetric 3x3 normal matrix (a00, a11, a22, a01, a02, a12): c = a[A] a[B] - a[C] a[D] gives
# c00, c01, c02, c11, c12, c22; _CM lays them out as the (symmetric) adjugate
_CA, _CB, _CC, _CD = (np.array(v) for v in ([1, 4, 3, 0, 3, 0], [2, 5, 5, 2, 4, 1], [5, 3, 4, 4, 0, 3],
                                            [5, 2, 1, 4, 5, 3]))
_CM = np.array([[0, 1, 2], [1, 3, 4], [2, 4, 5]])


def solve_angles(g, x, vis=None, phi0=None, iters: int = 12, prior=None, prior_w=None, tol: float = 5e-5):
    """Per frame (vectorised) Gauss-Newton for the chain angles phi (N,3) given params g ((12,) or (N,12))
    and markers x (N,3,2) (NaN = missing). prior (N,3) rad with weights prior_w (N,) mm/rad: a soft pull
    toward expected angles (from neighbouring frames) that decides what a frame's markers leave open.
    Frames with fewer than 2 visible markers (and no prior) give NaN."""
    x = np.asarray(x, float)
    vis = np.isfinite(x).all(-1) if vis is None else vis
    n = x.shape[0]
    pw = np.zeros(n) if prior is None or prior_w is None else np.where(np.isfinite(prior).all(1), prior_w, 0.0)
    ok = (vis.sum(1) >= 2) | ((vis.sum(1) >= 1) & (pw > 0))
    if phi0 is not None:
        phi = np.array(phi0, float)
    else:
        phi = model_initial_phi(g, np.where(vis[..., None], x, np.nan))
        if prior is not None:
            phi = np.where(np.isfinite(prior), prior, phi)
    phi = np.where(np.isfinite(phi), phi, 0.0)
    idx = np.flatnonzero(ok)
    per_row = np.ndim(g) == 2
    gg = np.asarray(g, float)
    allvis = bool(vis[idx].all())
    # component-major working set (rows m1x .. m3y); it shrinks as frames converge (compacted when a third has)
    X = np.ascontiguousarray(np.nan_to_num(x[idx]).reshape(idx.size, 6).T)
    W = None if allvis else np.ascontiguousarray(np.repeat(vis[idx], 2, axis=1).T.astype(float))
    gc = tuple(np.ascontiguousarray(gg[idx, c]) for c in range(N_PARAMS)) if per_row else tuple(gg)
    pr = None if prior is None else np.ascontiguousarray(np.nan_to_num(prior[idx]).T)
    p2 = pw[idx] ** 2
    ph = np.ascontiguousarray(phi[idx].T)
    for _ in range(iters):
        if idx.size == 0:
            break
        rows, J0, J1, J2 = chain_rows(gc, ph[0], ph[1], ph[2])
        res = rows - X
        if W is not None:
            res, J0, J1, J2 = res * W, J0 * W, J1 * W, J2 * W
        J = np.stack([J0, J1, J2])           # (3, 6, N)
        A = (J[:, None] * J[None, :]).sum(2)     # (3, 3, N): J^T J, summed over the six rows in order
        b = (J * res).sum(1)
        a = A.reshape(9, -1)[[0, 4, 8, 1, 2, 5]]   # a00, a11, a22, a01, a02, a12
        a[:3] += p2 + 1e-9
        if pr is not None:
            b += p2 * (ph - pr)
        # the symmetric 3x3 system by cofactors: c00, c01, c02, c11, c12, c22
        c = a[_CA] * a[_CB] - a[_CC] * a[_CD]
        det = a[0] * c[0] + a[3] * c[1] + a[4] * c[2]
        det = np.where(np.abs(det) > 1e-300, det, 1e-300)
        cm = c[_CM]                                            # (3, 3, N): rows (c00 c01 c02), (c01 c11 c12), ..
        st = (cm[:, 0] * b[0] + cm[:, 1] * b[1] + cm[:, 2] * b[2]) / det
        np.clip(st, -0.5, 0.5, out=st)
        ph = ph - st
        live = np.abs(st).max(0) > tol
        if live.mean() < 0.67:
            phi[idx] = ph.T
            idx = idx[live]
            ph, X = ph[:, live], X[:, live]
            W = None if W is None else W[:, live]
            gc = tuple(v[live] for v in gc) if per_row else gc
            pr = None if pr is None else pr[:, live]
            p2 = p2[live]
    phi[idx] = ph.T
    phi[~ok] = np.nan
    return phi


class PlanarJointFit:
    """Two joint centres of a digit in its flexion plane (the paper's planar method, Eq. 2, Fig. 3a): the
    fingers' PIP and DIP (markers PIPk, DIPk, TIPk, base = MCP centre) or the thumb's MCP and IP (MCP1,
    IP1, TIP1, base = CMC centre).

    The centres lie at depths D below the markers over the joints and the segments are L_prox, L_mid long;
    unlike the paper's model a marker over a joint may turn by a fraction b of the joint angle (skin rolls
    over a bending joint) and sit a little off the joint (a, along the bone). The ten parameters
    (L_prox, L_mid, a1, D_1, b1, a2, D_2, b2, a3, h3) and the per-frame angles are fitted together,
    weighted least squares of the marker positions, weights = inverse relative frequency of the joint-1 +
    joint-2 angle (so pauses do not bias it), bounded: depths 2-20 mm, lengths 50-150 % of anthropometric,
    b in [0, 1]. The bundle runs on at most `max_frames` frames drawn in proportion to those weights
    (`balanced_subset`, so its cost does not grow with the trial), by Levenberg-Marquardt with analytic
    Jacobians and the frames' angle blocks eliminated (Schur complement); every frame's angles are then
    solved with the final parameters. Learned (set by every `fit`, also when too few frames: then the
    starting parameters, NaN axis, ref and SDs): params_ (12,), params_sd_ (12,) bootstrap SDs (NaN without
    a bootstrap), axis_ (3,) flexion axis, ref_ (3,) in-plane reference direction, lengths_ dict, quality_.
    """

    PARAMS = ("L_prox", "L_mid", "a_1", "D_1", "b_1", "a_2", "D_2", "b_2", "a_3", "h_3", "s_1", "s_2")

    def __init__(self, l_init=(45.0, 26.0, 22.0), d_init=(9.0, 7.0, 6.0), weighted: bool = True,
                 depth_bounds=(2.0, 20.0), length_bounds=(0.5, 1.5), min_rom_deg: float = 30.0,
                 min_frames: int = 30, max_frames: int = 150, n_boot: int = 1, seed: int = 0,
                 roll: float | None = 0.5, along: float | None = 0.0):
        self.roll, self.along = roll, along
        self.l_init, self.d_init, self.weighted = tuple(map(float, l_init)), tuple(map(float, d_init)), weighted
        self.depth_bounds, self.length_bounds = depth_bounds, length_bounds
        self.min_rom_deg, self.min_frames, self.max_frames = min_rom_deg, min_frames, max_frames
        self.n_boot, self.seed = n_boot, seed

    # -- plane
    @staticmethod
    def fit_axis(base, m1, m2, m3, hint=None):
        """Flexion axis (3,): normal of the plane of all points (positive rotation = flexion), oriented along
        `hint`, else so that m1 lies dorsal (right) of base->m3 in the most extended frame."""
        pts = np.concatenate([m1, m2, m3])
        pts = pts[np.isfinite(pts).all(1)]
        allp = np.vstack([pts, base[None]])
        _, _, vt = np.linalg.svd(allp - allp.mean(0), full_matrices=False)
        a = vt[2]
        if hint is not None:
            return a if a @ np.asarray(hint, float) >= 0 else -a
        ext = np.nanargmax(np.linalg.norm(m3 - base, axis=1))
        s = np.cross(m3[ext] - base, m1[ext] - base) @ a
        return a if s < 0 else -a

    @staticmethod
    def basis(axis, ref):
        """Plane basis per frame: e1 (N,3) = ref projected normal to axis, e2 = axis x e1 (palmar)."""
        a = normalise(np.asarray(axis, float))
        ref = np.asarray(ref, float)
        e1 = normalise(ref - a * (ref * a).sum(-1, keepdims=True))
        return e1, np.cross(a, e1)

    @classmethod
    def to_plane(cls, base, markers, axis, ref):
        """markers (N,3,3) hand frame -> (N,3,2) plane coordinates relative to base."""
        e1, e2 = cls.basis(axis, ref)
        e1 = np.broadcast_to(e1, markers.shape[:1] + (3,))[:, None]
        e2 = np.broadcast_to(e2, markers.shape[:1] + (3,))[:, None]
        d = markers - base
        return np.stack([(d * e1).sum(-1), (d * e2).sum(-1)], -1)

    def _bounds(self):
        lb, (dl, dh) = self.length_bounds, self.depth_bounds
        l1, l2, l3 = self.l_init
        lo = np.array([lb[0] * l1, lb[0] * l2, -8.0, dl, 0.0, -8.0, dl, 0.0, 0.2 * l3, dl, -4.0, -4.0])
        hi = np.array([lb[1] * l1, lb[1] * l2, 8.0, dh, 1.0, 8.0, dh, 1.0, 1.5 * l3, dh, 4.0, 4.0])
        for fixed, idx in ((self.roll, (4, 7)), (self.along, (2, 5))):
            if fixed is not None:
                lo[list(idx)] = fixed - 1e-4
                hi[list(idx)] = fixed + 1e-4
        return lo, hi

    def _fit_bundle(self, x, w, g0, phi0, xs=None, static_weight=0.2, max_iter: int = 60):
        """Bundle fit of the 12 parameters and the frames' angles (Levenberg-Marquardt, analytic Jacobians,
        the frames' 3x3 blocks eliminated by the Schur complement; bounds by projection). xs (3,2): the static
        markers, whose chain is straight (joint angles 0), which fixes where on each segment a marker sits
        (the angle gauge). Returns g (12,), phi (N,3), residuals (N,3,2)."""
        n = x.shape[0]
        vis = np.isfinite(x).all(-1)
        xf = np.where(vis[..., None], x, 0.0).reshape(n, 6)
        sw = np.repeat(np.sqrt(w / w.mean())[:, None] * vis, 2, axis=1)          # (n, 6)
        has_s = xs is not None and np.isfinite(xs).all()
        ss = np.sqrt(static_weight * n) if has_s else 0.0
        xs = np.nan_to_num(np.zeros((3, 2)) if xs is None else np.asarray(xs, float)).reshape(6)
        lo, hi = self._bounds()
        free = np.flatnonzero(hi - lo > 1e-3)
        g = np.clip(np.asarray(g0, float), lo, hi)
        ps = float(np.arctan2(xs[1], xs[0])) if has_s else 0.0
        phi = np.array(phi0, float)
        phi[~np.isfinite(phi)] = 0.0

        def evaluate(g, ps, phi, jac):
            m, jp, jg, _, _ = chain_jacobian(g, phi, params=jac)
            r = (m.reshape(n, 6) - xf) * sw
            cost = float((r ** 2).sum())
            ms, jps, jgs, _, _ = chain_jacobian(g, np.array([[ps, 0.0, 0.0]]), params=jac)
            rs = (ms.reshape(6) - xs) * ss
            cost += float((rs ** 2).sum())
            if not jac:
                return cost, None
            return cost, (r, jp * sw[..., None], jg[:, :, free] * sw[..., None], rs,
                          jps[0, :, 0] * ss, jgs[0][:, free] * ss)

        cost, parts = evaluate(g, ps, phi, True)
        mu = 1e-3
        npf = free.size
        for _ in range(max_iter):
            r, jp, jg, rs, jps, jgs = parts
            a = np.einsum("nri,nrj->nij", jp, jp)
            b = np.einsum("nri,nrj->nij", jp, jg)                    # (n, 3, P)
            gp = np.einsum("nri,nr->ni", jp, r)
            # global unknowns: the free parameters and the static pose's proximal angle
            jgl = np.column_stack([jgs, jps]) if has_s else np.column_stack([jgs, np.zeros(6)])
            u = np.einsum("nri,nrj->ij", jg, jg)
            ug = np.zeros((npf + 1, npf + 1))
            ug[:npf, :npf] = u
            ug += jgl.T @ jgl
            gg = np.concatenate([np.einsum("nri,nr->i", jg, r), np.zeros(1)]) + jgl.T @ rs
            if not has_s:
                ug[npf, npf] = 1.0
            # parameters on a bound whose gradient pushes outward stay there this step
            at_lo = (g[free] <= lo[free] + 1e-9) & (gg[:npf] > 0)
            at_hi = (g[free] >= hi[free] - 1e-9) & (gg[:npf] < 0)
            act = np.concatenate([at_lo | at_hi, [False]])
            improved = False
            for _ in range(8):
                ad = a + mu * (np.einsum("nii->ni", a)[..., None] * np.eye(3) + 1e-9 * np.eye(3))
                ainv = np.linalg.inv(ad)
                bt = np.concatenate([b, np.zeros((n, 3, 1))], axis=2)      # (n, 3, P+1)
                aib = np.einsum("nij,njk->nik", ainv, bt)
                s = ug + mu * np.diag(np.diag(ug)) - np.einsum("nji,njk->ik", bt, aib)
                rhs = gg - np.einsum("nji,nj->i", bt, np.einsum("nij,nj->ni", ainv, gp))
                s[act] = 0.0
                s[:, act] = 0.0
                s[act, act] = 1.0
                rhs[act] = 0.0
                try:
                    dgl = -np.linalg.solve(s, rhs)
                except np.linalg.LinAlgError:
                    mu *= 10.0
                    continue
                dphi = -(np.einsum("nij,nj->ni", ainv, gp) + np.einsum("nij,j->ni", aib, dgl))
                g_new = g.copy()
                g_new[free] = np.clip(g[free] + dgl[:npf], lo[free], hi[free])
                ps_new = ps + dgl[npf] if has_s else ps
                phi_new = phi + np.clip(dphi, -0.5, 0.5)
                c_new, _ = evaluate(g_new, ps_new, phi_new, False)
                if c_new < cost:
                    improved = True
                    break
                mu *= 4.0
            if not improved:
                break
            rel = (cost - c_new) / max(cost, 1e-12)
            g, ps, phi = g_new, ps_new, phi_new
            cost, parts = evaluate(g, ps, phi, True)
            mu = max(mu / 3.0, 1e-9)
            if rel < 1e-10:
                break
        m, _, _, _, _ = chain_jacobian(g, phi, params=False)
        return g, phi, (m - np.where(vis[..., None], x, 0.0)) * vis[..., None]

    def fit(self, base, m1, m2, m3, axis=None, axis_hint=None, ref=None, weights=None,
            static=None) -> "PlanarJointFit":
        """base (3,) hand frame; m1, m2, m3 (N,3) hand frame (NaN = missing); axis (3,) or None (fitted);
        static: (3,3) the three markers in the static trial (hand frame), the straight digit."""
        base = np.asarray(base, float)
        mk = np.stack([np.asarray(m, float) for m in (m1, m2, m3)], axis=1)
        vis = np.isfinite(mk).all(-1)
        good = vis.sum(1) == 3
        lo, hi = self._bounds()
        self.params_ = np.clip(np.array([self.l_init[0], self.l_init[1], 0.0, self.d_init[0], 0.5, 0.0,
                                         self.d_init[1], 0.5, self.l_init[2] - 6.0, self.d_init[2], 0.0, 0.0]),
                               lo + 1e-6, hi - 1e-6)
        self.axis_ = np.full(3, np.nan)
        self.ref_ = np.full(3, np.nan)
        self.params_sd_ = np.full(N_PARAMS, np.nan)         # not fitted: NaN (set again below)
        self.lengths_ = {}
        n = int(good.sum())
        self.quality_ = judge(np.nan, np.nan, 0.0, n, self.min_rom_deg, self.min_frames)     # not fitted (yet)
        if n < 10 or not np.isfinite(base).all():
            return self
        mk = mk[good]
        if axis is None:
            self.axis_ = self.fit_axis(base, mk[:, 0], mk[:, 1], mk[:, 2], axis_hint)
            ax = self.axis_
        else:
            ax = np.asarray(axis, float)
            if ax.ndim == 2:
                ax = ax[good]
                self.axis_ = normalise(np.nanmean(ax, axis=0))
            else:
                self.axis_ = normalise(ax)
        self.ref_ = normalise(np.nanmedian(mk[:, 0], 0) - base) if ref is None else normalise(np.asarray(ref, float))
        x = self.to_plane(base, mk, ax, self.ref_)
        phi0 = _initial_phi(x)
        ang = phi0[:, 1] + phi0[:, 2]
        w = (np.asarray(weights, float)[good] if weights is not None else
             inverse_frequency_weights(ang) if self.weighted else np.ones(n))
        # a posture-balanced subset of frames keeps the bundle small (and its cost independent of the trial's
        # length): frames drawn in proportion to their weights, each then counting as often as it was drawn
        rng = np.random.default_rng(self.seed)
        sel, wsel = balanced_subset(w, self.max_frames)
        xs = None if static is None else self.to_plane(base, np.asarray(static, float)[None], self.axis_, self.ref_)[0]
        if xs is not None and not np.isfinite(xs).all():
            xs = None
        g, phi_sel, r = self._fit_bundle(x[sel], wsel, self.params_, phi0[sel], xs)
        # refine the frame angles of every frame with the final parameters
        phi = solve_angles(g, x, phi0=phi0)
        _, _, p1, p2, p3 = chain_points(g, phi)
        res = np.linalg.norm(np.stack([p1, p2, p3], 1) - x, axis=-1)
        rms = float(np.sqrt((w[:, None] * res ** 2).sum() / (3 * w.sum())))
        j1, j2, *_ = chain_points(g, phi)
        boots, gboots = [], []
        for _ in range(self.n_boot):
            k = rng.choice(sel.size, sel.size, replace=True)
            gb, _, _ = self._fit_bundle(x[sel[k]], wsel[k], g, phi_sel[k], xs, max_iter=20)
            b1, b2, *_ = chain_points(gb, solve_angles(gb, x, phi0=phi))
            boots.append(((b1 - j1) ** 2).sum(1).mean() + ((b2 - j2) ** 2).sum(1).mean())
            gboots.append(gb)
        spread = float(np.sqrt(np.mean(boots))) if boots else np.nan
        self.params_sd_ = (np.sqrt(((np.array(gboots) - g) ** 2).mean(0)) if gboots else np.full(g.size, np.nan))
        self.params_ = g
        self.lengths_ = {"proximal_mm": float(g[0]), "proximal_sd_mm": float(self.params_sd_[0]),
                         "middle_mm": float(g[1]), "middle_sd_mm": float(self.params_sd_[1]),
                         "tip_marker_along_mm": float(g[8]), "tip_marker_along_sd_mm": float(self.params_sd_[8])}
        rom = float(np.rad2deg(np.nanmax(phi[:, 1] + phi[:, 2]) - np.nanmin(phi[:, 1] + phi[:, 2])))
        self.quality_ = judge(rms, spread, rom, n, self.min_rom_deg, self.min_frames)
        return self

    def predict(self, base, m1, m2, m3, axis=None, ref=None):
        """Per frame: joint centres j1, j2 (N,3) hand frame and angles phi (N,3) rad (proximal segment angle
        in the plane, joint-1 and joint-2 flexion). axis (3,) or (N,3), default the fitted one."""
        axis = self.axis_ if axis is None else axis
        ref = self.ref_ if ref is None else ref
        base = np.asarray(base, float)
        mk = np.stack([np.asarray(m, float) for m in (m1, m2, m3)], axis=1)
        x = self.to_plane(base, mk, axis, ref)
        phi = solve_angles(self.params_, x)
        j1, j2, *_ = chain_points(self.params_, np.nan_to_num(phi))
        e1, e2 = self.basis(axis, ref)
        up = lambda j: base + j[:, :1] * e1 + j[:, 1:] * e2
        bad = ~np.isfinite(phi).all(1)
        c1, c2 = up(j1), up(j2)
        c1[bad] = np.nan
        c2[bad] = np.nan
        return c1, c2, phi

    def to_dict(self):
        return {"type": "PlanarJointFit", "version": FORMAT_VERSION,
                "params_mm": dict(zip(self.PARAMS, map(float, self.params_))), "axis": as_list(self.axis_),
                "ref": as_list(self.ref_), "lengths": self.lengths_, "quality": self.quality_.to_dict(),
                "params_sd_mm": [None if not np.isfinite(v) else float(v) for v in self.params_sd_]}

    @classmethod
    def from_dict(cls, d):
        obj = cls()
        obj.params_ = np.array([d["params_mm"][k] for k in cls.PARAMS], float)
        obj.axis_ = np.array(d["axis"], float)
        obj.ref_ = np.array(d["ref"], float)
        obj.lengths_ = dict(d.get("lengths", {}))
        obj.quality_ = FitQuality.from_dict(d["quality"])
        sd = d.get("params_sd_mm") or [None] * N_PARAMS      # a dict written before it was saved: not known
        obj.params_sd_ = np.array([np.nan if v is None else v for v in sd], float)
        return obj
