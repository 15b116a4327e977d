"""Forward kinematics, vectorised over N frames. Positions mm in the hand frame, angles rad.

Fingers: q = (abad, mcp, pip, dip); thumb: q = (cmc_fe a, cmc_abad b, opposition r, mcp m, ip i).
For a left hand every position has its hand-frame y negated and every rotation R becomes M R M,
M = diag(1, -1, 1); offsets are always given in the right-hand (model) convention.
"""
from __future__ import annotations

import numpy as np

from handcal.core.options import check_choice
from handcal.hand_model.angles import RELATIVE_ABAD, THUMB_COLUMNS, finger_columns
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.geometry import apply, cross
from handcal.hand_model.rotations import axis_angle, matmul, mirror_rot, mirror_y, rot_y, rotate_about, zy_frames


def _q(q, n, name) -> np.ndarray:
    q = np.asarray(q, float)
    if q.ndim == 1 and q.shape[0] == n:
        q = q[None, :]
    if q.ndim != 2 or q.shape[1] != n:
        raise ValueError(f"{name}: expected joint angles of shape (N, {n}) rad, got {q.shape}")
    return q


def _finger_frames(g, q):
    """Right-hand frame segment rotations (N,3,3,3) [proximal, middle, distal]."""
    a, m, p, d = q.T
    t = np.stack([m, m + p, m + p + d], axis=1)                 # (N,3)
    local = zy_frames(a[:, None], t)                            # (N,3,3,3)
    if np.array_equal(g.base_rotation, np.eye(3)):
        return local
    return np.einsum("ij,nkjl->nkil", g.base_rotation, local)


def finger_fk(model, finger: str, q):
    """joints (N,4,3) [MCP, PIP, DIP, TIP] mm and segment rotations (N,3,3,3) [proximal, middle, distal]."""
    g = model.fingers[finger]
    q = _q(q, 4, "finger q")
    R = _finger_frames(g, q)
    steps = R[:, :, :, 0] * g.lengths[None, :, None]             # (N,3,3) bone vectors
    joints = np.empty((q.shape[0], 4, 3))
    joints[:, 0] = g.mcp
    joints[:, 1:] = g.mcp + np.cumsum(steps, axis=1)
    return mirror_y(joints, model.mirror), mirror_rot(R, model.mirror)


def finger_point(model, finger: str, q, segment: int, offset):
    """(N,3) mm: the point at `offset` (3,) in the frame of segment 0/1/2 (proximal/middle/distal)."""
    if segment not in (0, 1, 2):
        raise ValueError(f"segment: expected 0, 1 or 2, got {segment!r}")
    g = model.fingers[finger]
    q = _q(q, 4, "finger q")
    R = _finger_frames(g, q)
    origin = g.mcp + np.sum(R[:, :segment, :, 0] * g.lengths[None, :segment, None], axis=1)
    p = origin + np.einsum("nij,j->ni", R[:, segment], np.asarray(offset, float))
    return mirror_y(p, model.mirror)


def dip_marker_local(g, d, roll=0.0, slide=0.0):
    """The DIP marker in the middle-phalanx frame (along (N,), dorsal (N,)) mm, for the DIP angle d (N,) rad.

    Rigid (roll = slide = 0): the fixed offset `dip_marker_offset` (along L2 + dx, height h). Skin-aware:
    the marker sits at (dx + slide * d, h) from the DIP centre in the middle-phalanx frame turned by
    roll * d about the DIP axis (it rolls with a fraction of the DIP angle and slides along the bone),
    so at d = 0 both models put it at `dip_marker_offset`. The lateral offset dy is unchanged."""
    o = g.dip_marker_offset
    if roll == 0.0 and slide == 0.0:
        d = np.asarray(d, float)
        return np.full(d.shape, o[0]), np.full(d.shape, o[2])
    L2 = g.lengths[1]
    u = (o[0] - L2) + slide * d
    t = roll * d
    ct, st = np.cos(t), np.sin(t)
    return L2 + u * ct + o[2] * st, o[2] * ct - u * st


def finger_marker_right(g, a, m, p, d=None, roll=0.0, slide=0.0):
    """(N,3) DIP marker position, right-hand frame; depends on abad, mcp, pip (and, unless rigid, dip)."""
    o = g.dip_marker_offset
    if roll == 0.0 and slide == 0.0:
        ox, oz = o[0], o[2]
    else:
        ox, oz = dip_marker_local(g, d, roll, slide)
    ca, sa = np.cos(a), np.sin(a)
    c1, s1, c2, s2 = np.cos(m), np.sin(m), np.cos(m + p), np.sin(m + p)
    rho = g.lengths[0] * c1 + ox * c2 + oz * s2                 # along the rotated x_f (in-plane)
    zz = -g.lengths[0] * s1 - ox * s2 + oz * c2                  # along z_f
    local = np.empty(rho.shape + (3,))
    local[:, 0], local[:, 1], local[:, 2] = ca * rho - sa * o[1], sa * rho + ca * o[1], zz
    if not np.array_equal(g.base_rotation, np.eye(3)):
        local = apply(g.base_rotation, local)
    return g.mcp + local


def finger_marker(model, finger: str, q, roll: float = 0.0, slide: float = 0.0):
    """(N,3) mm: position of the DIP marker. Default (roll = slide = 0): fixed to the middle phalanx at
    dip_marker_offset. roll (fraction of the DIP angle q[:, 3]) and slide (mm per rad of DIP): the
    skin-aware marker of `dip_marker_local` (the marker rolls and slides over the DIP joint)."""
    q = _q(q, 4, "finger q")
    return mirror_y(finger_marker_right(model.fingers[finger], q[:, 0], q[:, 1], q[:, 2], q[:, 3],
                                         float(roll), float(slide)), model.mirror)


def _thumb_frames_right(model, q):
    """Right-hand segment frames (N,3,3,3) [metacarpal, proximal, distal] (columns x bone, y hinge, z dorsal)."""
    th = model.thumb
    e_fe, e_ab = model.thumb_axes
    a, b, r, m, i = q.T
    R_met = matmul(matmul(axis_angle(e_fe, a), axis_angle(e_ab, b)), axis_angle(th.u0, r))
    F_met = matmul(R_met, th.base_frame)
    # R(w0, t) B0 = B0 R_y(t) because w0 is the y column of B0
    F = np.stack([F_met, matmul(F_met, rot_y(m)), matmul(F_met, rot_y(m + i))], axis=1)
    return F


def _thumb_joints_right(model, F):
    th = model.thumb
    steps = F[:, :, :, 0] * th.lengths[None, :, None]
    joints = np.empty((F.shape[0], 4, 3))
    joints[:, 0] = th.cmc
    joints[:, 1:] = th.cmc + np.cumsum(steps, axis=1)
    return joints


def thumb_fk(model, q):
    """joints (N,4,3) [CMC, MCP, IP, TIP] mm and rotations (N,3,3,3) [metacarpal, proximal, distal]."""
    q = _q(q, 5, "thumb q")
    F = _thumb_frames_right(model, q)
    return mirror_y(_thumb_joints_right(model, F), model.mirror), mirror_rot(F, model.mirror)


def thumb_markers_right(model, q, roll=(1.0, 1.0), slide=(0.0, 0.0), parts: bool = False):
    """Marker positions, right-hand frame, from frame vectors only (no 3x3 matrices: faster).

    roll (MCP1, IP1): fraction of the joint angle (m, i) the marker turns with, relative to the joint's
    proximal segment (1 = fixed to the distal segment, the default); slide (MCP1, IP1) mm per rad along
    the bone. parts=True also returns the frame vectors the thumb IK's Jacobian needs."""
    th = model.thumb
    e_fe, e_ab = model.thumb_axes
    a, b, r, m, i = q.T
    z0 = np.cross(th.u0, th.w0)
    n = q.shape[0]

    def met(v):   # R(e_fe, a) R(e_ab, b) v
        return rotate_about(e_fe, rotate_about(e_ab, v, b), a)

    u = met(np.broadcast_to(th.u0, (n, 3)))
    w = met(th.w0 * np.cos(r)[:, None] + z0 * np.sin(r)[:, None])
    z = cross(u, w)

    def seg(t):   # (x, z) of the segment turned by t about w: x = u cos t - z sin t, z' = z cos t + u sin t
        c, s = np.cos(t)[:, None], np.sin(t)[:, None]
        return u * c - z * s, z * c + u * s

    vx, vz = seg(m)
    dx, dz = seg(m + i)
    L = th.lengths
    mcp = th.cmc + L[0] * u
    ip = mcp + L[1] * vx
    (r1, r2), (s1, s2) = (float(x) for x in roll), (float(x) for x in slide)
    rigid1, rigid2 = r1 == 1.0 and s1 == 0.0, r2 == 1.0 and s2 == 0.0
    x1, z1 = (vx, vz) if rigid1 else seg(r1 * m)
    x2, z2 = (dx, dz) if rigid2 else seg(m + r2 * i)

    def at(o, x, zz, origin, along=None):
        ox = o[0] if along is None else (o[0] + along)[:, None]
        return origin + ox * x + o[1] * w + o[2] * zz

    out = {"MCP1": at(th.mcp1_offset, x1, z1, mcp, None if s1 == 0.0 else s1 * m),
           "IP1": at(th.ip1_offset, x2, z2, ip, None if s2 == 0.0 else s2 * i),
           "TIP1": at(th.tip1_offset, dx, dz, ip)}
    if parts:
        return out, {"u": u, "w": w, "mcp": mcp, "ip": ip, "x1": x1, "x2": x2}
    return out


def thumb_markers(model, q, roll=(1.0, 1.0), slide=(0.0, 0.0)) -> dict:
    """{"MCP1", "IP1", "TIP1"}: (N,3) mm marker positions. Default: MCP1 fixed to the proximal, IP1/TIP1 to
    the distal phalanx. Skin-aware markers over the joints: roll = (MCP1, IP1) fraction of the joint angle
    (m, i) the marker turns with, relative to the joint's proximal segment (metacarpal, proximal phalanx;
    1 = fixed to the distal segment), slide = (MCP1, IP1) mm per rad of that angle along the bone; at q = 0
    every model puts the markers at their offsets. TIP1 (nail) is always fixed to the distal phalanx."""
    q = _q(q, 5, "thumb q")
    return {k: mirror_y(v, model.mirror) for k, v in thumb_markers_right(model, q, roll, slide).items()}


def to_spec_columns(finger_q: dict | None, thumb_q=None) -> dict:
    """Angle columns of docs/angles.md in DEGREES: {column: (N,)} for the fingers given (finger -> (N,4) rad),
    the thumb ((N,5) rad, opposition dropped) if given, and each relative ab-ad whose two fingers are given."""
    out = {}
    finger_q = dict(finger_q or {})
    for f, q in finger_q.items():
        check_choice(f, FINGERS, what="finger: unknown finger ")
        q = np.rad2deg(_q(q, 4, f"{f} q"))
        for j, col in enumerate(finger_columns(f)):
            out[col] = q[:, j]
    if thumb_q is not None:
        q = np.rad2deg(_q(thumb_q, 5, "thumb q"))
        for j, col in zip((0, 1, 3, 4), THUMB_COLUMNS):
            out[col] = q[:, j]
    for col, (f1, f2) in zip(RELATIVE_ABAD, zip(FINGERS[:-1], FINGERS[1:])):
        if f1 in finger_q and f2 in finger_q:
            out[col] = out[f"{f1}_mcp_abad"] - out[f"{f2}_mcp_abad"]
    return out
