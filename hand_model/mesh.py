"""A simple solid hand for the 3-D view: a cylinder per segment, a sphere per joint, an extruded palm.

Unit primitives and the face list are built once; a pose only transforms vertices (numpy), so an
update costs well under a millisecond. `hand_mesh_arrays` needs numpy only; `hand_mesh` wraps the
result in a trimesh.Trimesh (trimesh imported lazily).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from .angles import FINGERS
from .fk import finger_fk, thumb_fk

N_AROUND = 12
FINGER_RADIUS_COEF = {"index": 0.090, "middle": 0.095, "ring": 0.088, "little": 0.075}  # x palm width
THUMB_RADIUS_COEF = 0.105
TAPER = (1.0, 0.9, 0.8)            # proximal, middle, distal radius factors
PALM_THICKNESS_COEF = 0.26         # x palm width, centred on z = 0


@lru_cache(maxsize=1)
def _unit_cylinder():
    """(V,3), (F,3): radius 1 about x, x from 0 to 1, closed by two caps."""
    t = np.linspace(0, 2 * np.pi, N_AROUND, endpoint=False)
    ring = np.column_stack([np.zeros(N_AROUND), np.cos(t), np.sin(t)])
    v = np.vstack([ring, ring + [1.0, 0, 0], [[0.0, 0, 0], [1.0, 0, 0]]])
    k = np.arange(N_AROUND)
    k1 = (k + 1) % N_AROUND
    side = np.vstack([np.column_stack([k, k1, k + N_AROUND]), np.column_stack([k1, k1 + N_AROUND, k + N_AROUND])])
    c0, c1 = 2 * N_AROUND, 2 * N_AROUND + 1
    caps = np.vstack([np.column_stack([np.full(N_AROUND, c0), k1, k]),
                      np.column_stack([np.full(N_AROUND, c1), k + N_AROUND, k1 + N_AROUND])])
    return v, np.vstack([side, caps]).astype(np.int64)


@lru_cache(maxsize=1)
def _unit_sphere(n_lat: int = 6):
    """(V,3), (F,3): a UV sphere of radius 1."""
    lat = np.linspace(0, np.pi, n_lat + 1)[1:-1]
    lon = np.linspace(0, 2 * np.pi, N_AROUND, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    v = np.column_stack([np.cos(la).ravel(), (np.sin(la) * np.cos(lo)).ravel(), (np.sin(la) * np.sin(lo)).ravel()])
    v = np.vstack([[[1.0, 0, 0]], v, [[-1.0, 0, 0]]])
    faces = []
    k = np.arange(N_AROUND)
    k1 = (k + 1) % N_AROUND
    faces.append(np.column_stack([np.zeros(N_AROUND, int), 1 + k1, 1 + k]))
    for r in range(n_lat - 2):
        a, b = 1 + r * N_AROUND, 1 + (r + 1) * N_AROUND
        faces += [np.column_stack([a + k, a + k1, b + k]), np.column_stack([a + k1, b + k1, b + k])]
    last, bottom = 1 + (n_lat - 2) * N_AROUND, len(v) - 1
    faces.append(np.column_stack([np.full(N_AROUND, bottom), last + k, last + k1]))
    return v, np.vstack(faces).astype(np.int64)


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
    """(V,3), (F,3) of the palm (right-hand frame): the outline of W, CMC and the MCP centres, extruded."""
    hb = model.palm_width_mm
    pts = [model.fingers[f].mcp[:2] for f in FINGERS] + [model.thumb.cmc[:2],
                                                         [0.0, 0.30 * hb], [0.0, -0.35 * hb]]
    pts = np.asarray(pts, float)
    hull = pts[_convex_hull_2d(pts)]
    n = len(hull)
    half_t = 0.5 * PALM_THICKNESS_COEF * hb
    v = np.vstack([np.column_stack([hull, np.full(n, -half_t)]), np.column_stack([hull, np.full(n, half_t)])])
    k = np.arange(n)
    k1 = (k + 1) % n
    bottom = np.column_stack([np.zeros(n - 2, int), k[2:], k[1:-1]])
    top = np.column_stack([np.full(n - 2, n), n + k[1:-1], n + k[2:]])
    side = np.vstack([np.column_stack([k, k1, n + k]), np.column_stack([k1, n + k1, n + k])])
    return v, np.vstack([bottom, top, side]).astype(np.int64)


def _segments(model, finger_q, thumb_q):
    """Segment frames R (S,3,3), origins (S,3), lengths (S,), radii (S,); joint centres (J,3), radii (J,)."""
    hb = model.palm_width_mm
    Rs, Os, Ls, rs, J, jr = [], [], [], [], [], []
    for f in FINGERS:
        q = np.zeros(4) if finger_q is None or f not in finger_q else np.asarray(finger_q[f], float)
        joints, R = finger_fk(model, f, q.reshape(1, 4))
        r0 = FINGER_RADIUS_COEF[f] * hb
        Rs.append(R[0]); Os.append(joints[0, :3]); Ls.append(model.fingers[f].lengths)
        rs.append(r0 * np.array(TAPER)); J.append(joints[0]); jr.append(r0 * np.array(TAPER + (TAPER[-1],)))
    q = np.zeros(5) if thumb_q is None else np.asarray(thumb_q, float)
    joints, R = thumb_fk(model, q.reshape(1, 5))
    r0 = THUMB_RADIUS_COEF * hb
    Rs.append(R[0]); Os.append(joints[0, :3]); Ls.append(model.thumb.lengths)
    rs.append(r0 * np.array(TAPER)); J.append(joints[0]); jr.append(r0 * np.array(TAPER + (TAPER[-1],)))
    return (np.concatenate(Rs), np.concatenate(Os), np.concatenate(Ls), np.concatenate(rs),
            np.concatenate(J), np.concatenate(jr))


@lru_cache(maxsize=16)
def _static(model):
    """Per model: palm vertices (mirrored for a left hand) and the whole face list (fixed topology)."""
    cv, cf = _unit_cylinder()
    sv, sf = _unit_sphere()
    pv, pf = _palm(model)
    if model.mirror != 1.0:
        pv, pf = pv * np.array([1.0, -1.0, 1.0]), pf[:, ::-1]
    n_seg, n_joint = 3 * (len(FINGERS) + 1), 4 * (len(FINGERS) + 1)
    faces, base = [], 0
    for _ in range(n_seg):
        faces.append(cf + base)
        base += len(cv)
    for _ in range(n_joint):
        faces.append(sf + base)
        base += len(sv)
    faces.append(pf + base)
    return pv, np.vstack(faces)


def hand_mesh_arrays(model, finger_q: dict | None = None, thumb_q=None):
    """(vertices (V,3) mm in the hand frame, faces (F,3) int) for one pose: finger_q finger -> (4,) rad
    (missing fingers straight), thumb_q (5,) rad or None (static)."""
    R, O, L, r, J, jr = _segments(model, finger_q, thumb_q)
    cv, _ = _unit_cylinder()
    sv, _ = _unit_sphere()
    scaled = cv[None, :, :] * np.column_stack([L, r, r])[:, None, :]           # (S,Vc,3)
    seg_v = np.einsum("sij,svj->svi", R, scaled) + O[:, None, :]               # R, O already mirrored
    joint_v = sv[None, :, :] * jr[:, None, None] + J[:, None, :]
    pv, F = _static(model)
    return np.vstack([seg_v.reshape(-1, 3), joint_v.reshape(-1, 3), pv]), F


def hand_mesh(model, finger_q: dict | None = None, thumb_q=None):
    """trimesh.Trimesh of `hand_mesh_arrays` (trimesh imported here, lazily)."""
    import trimesh

    V, F = hand_mesh_arrays(model, finger_q, thumb_q)
    return trimesh.Trimesh(vertices=V, faces=F, process=False)
