"""Synthetic data with known centres for the centre-of-rotation tests (0.1 mm noise): a body circling a
centre (thumb CMC), a finger chain with known PIP and DIP centres."""
import numpy as np


def rot(axis, ang):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    a = np.asarray(ang, float)[..., None, None]
    return np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * (k @ k)


def cone_points(centre, offsets, n=800, noise=0.1, seed=0, pause=None):
    """Markers fixed on a body turning about `centre` (circumduction: two angles)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, n)
    a, b = 0.5 * np.sin(t), 0.4 * np.cos(t)
    if pause is not None:
        a = np.concatenate([a, np.full(pause, a[0])])
        b = np.concatenate([b, np.full(pause, b[0])])
    r = rot([0, 0, 1], a) @ rot([0, 1, 0], b)
    pts = centre + np.einsum("nij,pj->npi", r, np.asarray(offsets, float))
    return pts + rng.normal(0, noise, pts.shape)


OFFS = np.array([[30.0, 5.0, 10.0], [45.0, -3.0, 8.0], [60.0, 2.0, 7.0], [12.0, 0.0, 12.0]])


C0 = np.array([15.0, 40.0, -8.0])


def roty(t):
    c, s = np.cos(t), np.sin(t)
    z, o = np.zeros_like(t), np.ones_like(t)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


MCP = np.array([90.0, 20.0, 0.0])


L = (45.0, 26.0, 22.0)


def finger(mcp_deg, pip_deg, dip_deg, noise=0.1, seed=0, roll=0.5, h=(9.0, 7.0, 6.0)):
    """Markers PIP, DIP (over the joints, turning with `roll` x the joint angle), TIP (on the nail) and the
    true PIP, DIP centres, hand frame (y lateral, z dorsal)."""
    rng = np.random.default_rng(seed)
    m, p, d = (np.deg2rad(np.asarray(v, float)) for v in (mcp_deg, pip_deg, dip_deg))
    r0, r1, r2 = roty(m), roty(m + p), roty(m + p + d)
    ex = np.array([1.0, 0, 0])
    pip = MCP + r0 @ (L[0] * ex)
    dip = pip + r1 @ (L[1] * ex)
    mp = pip + roty(m + roll * p) @ np.array([0, 0, h[0]])
    md = dip + roty(m + p + roll * d) @ np.array([0, 0, h[1]])
    mt = dip + r2 @ np.array([L[2] - 6.0, 0, h[2]])
    nz = lambda x: x + rng.normal(0, noise, x.shape)
    return nz(mp), nz(md), nz(mt), pip, dip


def pip_dip_data(n=700, seed=0, pause=0):
    t = np.linspace(0, 1, n)
    pip = 50 * (1 - np.cos(2 * np.pi * 2 * t))
    dip = 0.6 * pip + 8 * np.sin(2 * np.pi * 5 * t)
    mcp = 25 + 2 * np.sin(2 * np.pi * 0.7 * t)
    if pause:
        pip, dip, mcp = (np.r_[v, np.full(pause, v[n // 4])] for v in (pip, dip, mcp))
    return finger(mcp, pip, dip, seed=seed)
