"""A simple solid hand for the 3-D view: a cylinder per segment, a sphere per joint, an extruded palm.

Every solid is closed and wound counter-clockwise seen from outside (outward normals, positive
signed volume), for right and left hands (a left hand is mirrored in y and its faces re-ordered).
Unit primitives, the face list and the per-vertex normals of the unit solids are built once per
model; a pose only transforms vertices and normals (numpy), so an update costs well under a
millisecond. Flat parts (cylinder caps, palm faces) have their own vertices so that per-vertex
normals shade them flat while the sides shade round. `hand_mesh_arrays` needs numpy only;
`hand_mesh` wraps the result in a trimesh.Trimesh (trimesh imported lazily).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from handcal.hand_model.digits import FINGERS
from handcal.hand_model.fk import finger_fk, thumb_fk

N_AROUND = 12
FINGER_RADIUS_COEF = {"index": 0.090, "middle": 0.095, "ring": 0.088, "little": 0.075}  # x palm width
THUMB_RADIUS_COEF = 0.105
TAPER = (1.0, 0.9, 0.8)            # proximal, middle, distal radius factors
JOINT_TAPER = (1.0, 1.0, 0.9, 0.8)  # MCP, PIP, DIP, TIP sphere: the larger adjacent segment's radius ...
JOINT_BULGE = 1.06                 # ... times this, so the sphere covers the cylinder ends (no z-fighting)
PALM_THICKNESS_COEF = 0.26         # x palm width, centred on z = 0
_DIGITS = tuple(FINGERS) + ("thumb",)


@lru_cache(maxsize=1)
def _unit_cylinder():
    """(V,3), (F,3), normals (V,3): radius 1 about x, x from 0 to 1, closed by two caps.

    Vertices: side ring at x=0 (N), side ring at x=1 (N), cap rings at x=0 and x=1 (N each, same
    positions as the side rings, axial normals), the two cap centres."""
    n = N_AROUND
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.column_stack([np.zeros(n), np.cos(t), np.sin(t)])
    end = ring + [1.0, 0, 0]
    v = np.vstack([ring, end, ring, end, [[0.0, 0, 0], [1.0, 0, 0]]])
    radial = ring.copy()
    nrm = np.vstack([radial, radial, np.tile([-1.0, 0, 0], (n, 1)), np.tile([1.0, 0, 0], (n, 1)),
                     [[-1.0, 0, 0], [1.0, 0, 0]]])
    k = np.arange(n)
    k1 = (k + 1) % n
    side = np.vstack([np.column_stack([k, k1, k + n]), np.column_stack([k1, k1 + n, k + n])])
    c0, c1 = 4 * n, 4 * n + 1
    caps = np.vstack([np.column_stack([np.full(n, c0), 2 * n + k1, 2 * n + k]),
                      np.column_stack([np.full(n, c1), 3 * n + k, 3 * n + k1])])
    return v, np.vstack([side, caps]).astype(np.int64), nrm


@lru_cache(maxsize=1)
def _unit_sphere(n_lat: int = 8):
    """(V,3), (F,3), normals (V,3): a UV sphere of radius 1 (poles on x), outward-wound."""
    lat = np.linspace(0, np.pi, n_lat + 1)[1:-1]
    lon = np.linspace(0, 2 * np.pi, N_AROUND, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    v = np.column_stack([np.cos(la).ravel(), (np.sin(la) * np.cos(lo)).ravel(), (np.sin(la) * np.sin(lo)).ravel()])
    v = np.vstack([[[1.0, 0, 0]], v, [[-1.0, 0, 0]]])
    faces = []
    k = np.arange(N_AROUND)
    k1 = (k + 1) % N_AROUND
    faces.append(np.column_stack([np.zeros(N_AROUND, int), 1 + k, 1 + k1]))
    for r in range(n_lat - 2):
        a, b = 1 + r * N_AROUND, 1 + (r + 1) * N_AROUND
        faces += [np.column_stack([a + k, b + k, a + k1]), np.column_stack([a + k1, b + k, b + k1])]
    last, bottom = 1 + (n_lat - 2) * N_AROUND, len(v) - 1
    faces.append(np.column_stack([np.full(N_AROUND, bottom), last + k1, last + k]))
    return v, np.vstack(faces).astype(np.int64), v.copy()


def _convex_hull_2d(p):
    """Indices of the 2-D convex hull, counter-clockwise (monotone chain; a handful of points)."""
    order = np.lexsort((p[:, 1], p[:, 0]))

    def turn(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def half(idx):
        h = []
        for i in idx:
            while len(h) >= 2 and turn(p[h[-2]], p[h[-1]], p[i]) <= 0:
                h.pop()
            h.append(i)
        return h

    lower, upper = half(order), half(order[::-1])
    return np.array(lower[:-1] + upper[:-1])


@lru_cache(maxsize=16)
def _palm(model):
    """(V,3), (F,3), normals (V,3) of the palm (right-hand frame): the counter-clockwise outline of W,
    CMC and the MCP centres, extruded. Bottom, top and each side quad have their own vertices."""
    hb = model.palm_width_mm
    pts = [model.fingers[f].mcp[:2] for f in FINGERS] + [model.thumb.cmc[:2],
                                                         [0.0, 0.30 * hb], [0.0, -0.35 * hb]]
    pts = np.asarray(pts, float)
    hull = pts[_convex_hull_2d(pts)]
    n = len(hull)
    half_t = 0.5 * PALM_THICKNESS_COEF * hb
    k = np.arange(n)
    k1 = (k + 1) % n
    lo, hi = np.column_stack([hull, np.full(n, -half_t)]), np.column_stack([hull, np.full(n, half_t)])
    quads = np.stack([lo, lo[k1], hi[k1], hi], axis=1).reshape(-1, 3)       # per edge: b_k, b_k1, t_k1, t_k
    v = np.vstack([lo, hi, quads])
    edge = hull[k1] - hull
    out = np.column_stack([edge[:, 1], -edge[:, 0], np.zeros(n)])            # right of a CCW edge: outward
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    nrm = np.vstack([np.tile([0.0, 0, -1], (n, 1)), np.tile([0.0, 0, 1], (n, 1)), np.repeat(out, 4, axis=0)])
    bottom = np.column_stack([np.zeros(n - 2, int), k[2:], k[1:-1]])
    top = np.column_stack([np.full(n - 2, n), n + k[1:-1], n + k[2:]])
    s = 2 * n + 4 * k
    side = np.vstack([np.column_stack([s, s + 1, s + 3]), np.column_stack([s + 1, s + 2, s + 3])])
    return v, np.vstack([bottom, top, side]).astype(np.int64), nrm


def _segments(model, finger_q, thumb_q):
    """Segment frames R (S,3,3), origins (S,3), lengths (S,), radii (S,); joint centres (J,3), radii (J,)."""
    hb = model.palm_width_mm
    Rs, Os, Ls, rs, J, jr = [], [], [], [], [], []
    bulge = JOINT_BULGE * np.array(JOINT_TAPER)
    for f in FINGERS:
        q = np.zeros(4) if finger_q is None or f not in finger_q else np.asarray(finger_q[f], float)
        joints, R = finger_fk(model, f, q.reshape(1, 4))
        r0 = FINGER_RADIUS_COEF[f] * hb
        Rs.append(R[0])
        Os.append(joints[0, :3])
        Ls.append(model.fingers[f].lengths)
        rs.append(r0 * np.array(TAPER))
        J.append(joints[0])
        jr.append(r0 * bulge)
    q = np.zeros(5) if thumb_q is None else np.asarray(thumb_q, float)
    joints, R = thumb_fk(model, q.reshape(1, 5))
    r0 = THUMB_RADIUS_COEF * hb
    Rs.append(R[0])
    Os.append(joints[0, :3])
    Ls.append(model.thumb.lengths)
    rs.append(r0 * np.array(TAPER))
    J.append(joints[0])
    jr.append(r0 * bulge)
    return (np.concatenate(Rs), np.concatenate(Os), np.concatenate(Ls), np.concatenate(rs),
            np.concatenate(J), np.concatenate(jr))


@lru_cache(maxsize=16)
def _static(model):
    """Per model: palm vertices and normals (mirrored for a left hand, faces re-ordered), the whole
    face list (fixed topology) and the solids' (name, face start, face stop, vertex start, vertex stop)."""
    cv, cf, _ = _unit_cylinder()
    sv, sf, _ = _unit_sphere()
    pv, pf, pn = _palm(model)
    if model.mirror != 1.0:                     # a reflection flips the winding: re-order each face
        pv, pn, pf = pv * [1.0, -1.0, 1.0], pn * [1.0, -1.0, 1.0], pf[:, ::-1]
    names = ([f"{d} segment {i}" for d in _DIGITS for i in range(3)]
             + [f"{d} joint {i}" for d in _DIGITS for i in range(4)] + ["palm"])
    parts = [(cv, cf)] * (3 * len(_DIGITS)) + [(sv, sf)] * (4 * len(_DIGITS)) + [(pv, pf)]
    faces, solids, vbase, fbase = [], [], 0, 0
    for name, (v, f) in zip(names, parts):
        faces.append(f + vbase)
        solids.append((name, fbase, fbase + len(f), vbase, vbase + len(v)))
        vbase += len(v)
        fbase += len(f)
    F = np.vstack(faces)
    for a in (pv, pn, F):
        a.setflags(write=False)
    return pv, pn, F, tuple(solids)


def mesh_solids(model):
    """The closed solids of `hand_mesh_arrays`' output: tuple of (name, face start, face stop,
    vertex start, vertex stop); names like "index segment 0", "thumb joint 3", "palm"."""
    return _static(model)[3]


def hand_mesh_normals(model, finger_q: dict | None = None, thumb_q=None):
    """(vertices (V,3) mm, faces (F,3) int, unit outward vertex normals (V,3)) for one pose, as
    `hand_mesh_arrays`; the normals are exact for the unit solids (round sides, flat caps and palm)."""
    R, O, L, r, J, jr = _segments(model, finger_q, thumb_q)
    cv, _, cn = _unit_cylinder()
    sv, _, sn = _unit_sphere()
    scaled = cv[None, :, :] * np.column_stack([L, r, r])[:, None, :]           # (S,Vc,3)
    seg_v = np.einsum("sij,svj->svi", R, scaled) + O[:, None, :]               # R, O already mirrored
    seg_n = np.einsum("sij,vj->svi", R, cn)       # radial / axial normals survive the (L, r, r) scaling
    joint_v = sv[None, :, :] * jr[:, None, None] + J[:, None, :]
    pv, pn, F, _ = _static(model)
    V = np.vstack([seg_v.reshape(-1, 3), joint_v.reshape(-1, 3), pv])
    N = np.vstack([seg_n.reshape(-1, 3), np.broadcast_to(sn, (len(jr),) + sn.shape).reshape(-1, 3), pn])
    return V, F, N


def hand_mesh_arrays(model, finger_q: dict | None = None, thumb_q=None):
    """(vertices (V,3) mm in the hand frame, faces (F,3) int) for one pose: finger_q finger -> (4,) rad
    (missing fingers straight), thumb_q (5,) rad or None (static)."""
    V, F, _ = hand_mesh_normals(model, finger_q, thumb_q)
    return V, F


def hand_mesh(model, finger_q: dict | None = None, thumb_q=None):
    """trimesh.Trimesh of `hand_mesh_arrays` with coincident vertices merged (each solid watertight);
    trimesh imported here, lazily."""
    import trimesh

    V, F = hand_mesh_arrays(model, finger_q, thumb_q)
    tm = trimesh.Trimesh(vertices=V, faces=F, process=False)
    tm.merge_vertices(merge_tex=True, merge_norm=True)
    return tm
