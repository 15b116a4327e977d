"""The simulator's own forward kinematics (written from `docs/angles.md`, not hand_model's).

Joint-angle vector q (frames, 21) in radians, `DOF_NAMES` order:
  per finger (index, middle, ring, little): abad (azimuth about n, + radial), mcp (elevation, + flexion),
  pip, dip (inter-segment, + flexion); thumb: cmc_fe a, cmc_abad b (+ adduction), opposition r
  (internal), mcp m, ip i.
All relative to the zero (static) pose, so the spec angles are exactly the scripted values:
`spec_angles(q)` gives them in degrees, `ANGLE_COLUMNS` order.
Fingers: segment frames F1 = R_z(yaw0 + abad) R_y(elev0 + mcp), F2 = F1 R_y(pip0 + pip), F3 = F2 R_y(dip0 + dip).
Thumb: R_met = R(e_fe, a) R(e_ab, b) R(u0, r); metacarpal frame R_met M0, proximal = that R_y(mcp0 + m),
distal = that R_y(ip0 + i) (M0 columns: u0, w0 the MCP/IP hinge, dorsal).
"""
from __future__ import annotations

import numpy as np

from handcal.devices.simulator.rotations import apply, matrix_to_rotvec, partial_rotation, rot_axis, rot_y, rot_z
from handcal.hand_model.angles import ANGLE_COLUMNS
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.marker_labels import SPEC_LABELS

FINGER_DOFS = ("abad", "mcp", "pip", "dip")
THUMB_DOFS = ("cmc_fe", "cmc_abad", "opposition", "mcp", "ip")
DOF_NAMES = tuple(f"{f}_{d}" for f in FINGERS for d in FINGER_DOFS) + tuple(f"thumb_{d}" for d in THUMB_DOFS)
N_DOF = len(DOF_NAMES)
THUMB0 = 4 * len(FINGERS)


def dof(name: str) -> int:
    return DOF_NAMES.index(name)


def spec_angles(q) -> np.ndarray:
    """q (N, 21) rad -> (N, len(ANGLE_COLUMNS)) degrees, columns `ANGLE_COLUMNS`."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    deg = np.degrees(q)
    cols = {}
    for i, f in enumerate(FINGERS):
        for j, name in enumerate(("mcp_abad", "mcp_fe", "pip_fe", "dip_fe")):
            cols[f"{f}_{name}"] = deg[:, 4 * i + j]
    cols["thumb_cmc_fe"] = deg[:, THUMB0]
    cols["thumb_cmc_abad"] = deg[:, THUMB0 + 1]
    cols["thumb_mcp_fe"] = deg[:, THUMB0 + 3]
    cols["thumb_ip_fe"] = deg[:, THUMB0 + 4]
    cols["index_middle_abad"] = cols["index_mcp_abad"] - cols["middle_mcp_abad"]
    cols["middle_ring_abad"] = cols["middle_mcp_abad"] - cols["ring_mcp_abad"]
    cols["ring_little_abad"] = cols["ring_mcp_abad"] - cols["little_mcp_abad"]
    return np.stack([cols[c] for c in ANGLE_COLUMNS], axis=1)


def _chain(origin, lengths, frames, N):
    """Joint centres (N, 4, 3) mm: `origin` (3,), then each segment's length along its frame's x (N,3,3)."""
    centres = [np.broadcast_to(origin, (N, 3))]
    for L, F in zip(lengths, frames):
        centres.append(centres[-1] + L * F[:, :, 0])
    return np.stack(centres, axis=1)


def _frames(subject, q):
    """Segment frames and joint centres (hand frame). Returns {digit: (frames (3 x (N,3,3)), centres (N,4,3),
    angles)}; angles: fingers (mcp, pip, dip) flexion (N,) rad incl. the rest pose, thumb (R_met (N,3,3), mcp, ip)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    N = q.shape[0]
    out = {}
    for i, f in enumerate(FINGERS):
        g = subject.fingers[f]
        a, m, p, d = (q[:, 4 * i + j] for j in range(4))
        F1 = rot_z(g["yaw0"] + a) @ rot_y(g["elev0"] + m)
        F2 = F1 @ rot_y(g["pip0"] + p)
        F3 = F2 @ rot_y(g["dip0"] + d)
        out[f] = ((F1, F2, F3), _chain(g["mcp"], g["lengths"], (F1, F2, F3), N),
                  (g["elev0"] + m, g["pip0"] + p, g["dip0"] + d))
    t = subject.thumb
    a, b, r, m, ip = (q[:, THUMB0 + j] for j in range(5))
    R_met = rot_axis(t["e_fe"], a) @ rot_axis(t["e_ab"], b) @ rot_axis(t["u0"], r)
    Fm = R_met @ t["M0"]
    Fp = Fm @ rot_y(t["mcp0"] + m)
    Fd = Fp @ rot_y(t["ip0"] + ip)
    out["thumb"] = ((Fm, Fp, Fd), _chain(t["cmc"], t["lengths"], (Fm, Fp, Fd), N),
                    (R_met, t["mcp0"] + m, t["ip0"] + ip))
    return out


def joint_centres(subject, q) -> dict:
    """q (N, 21) -> {digit: (N, 4, 3)} true joint centres in the hand frame (mm):
    fingers MCP, PIP, DIP, TIP; thumb CMC, MCP, IP, TIP."""
    return {k: v[1] for k, v in _frames(subject, q).items()}


def _marker_frame(subject, fr, mk, N):
    """(frame (N, 3, 3), origin (N, 3), theta (N,) or None) of one non-dorsum marker: its offset (along, lateral,
    height) and the soft-tissue drift are in `frame` about `origin`; theta the angle of the joint it slides with."""
    frames, centres_d, angles = fr[mk.digit]
    if mk.kind == "nail":
        return frames[2], centres_d[:, 2], None
    # a marker over a joint: rolls with beta x the joint angle (and slides along the bone by slide x theta)
    if mk.digit == "thumb" and mk.joint == "cmc":
        R_met = angles[0]
        theta = np.linalg.norm(matrix_to_rotvec(R_met), axis=-1)
        return partial_rotation(R_met, np.full(N, mk.beta)) @ subject.thumb["M0"], centres_d[:, 0], theta
    j = {"mcp": 1, "ip": 2}[mk.joint] if mk.digit == "thumb" else {"pip": 1, "dip": 2}[mk.joint]
    theta = np.asarray(angles[j], dtype=float) * np.ones(N)
    return frames[j - 1] @ rot_y(mk.beta * theta), centres_d[:, j], theta


def marker_frames(subject, q) -> np.ndarray:
    """q (N, 21) rad -> (N, 21, 3, 3) each marker's local frame in the hand frame (columns: its axes), `SPEC_LABELS`
    order: the frame its soft-tissue drift is drawn in. Nail markers: the distal segment's (x along the bone);
    markers over a joint: the proximal segment's rolled by the marker's roll fraction x the joint angle (the
    skin over the joint); dorsum markers (over the metacarpals): the hand frame (identity)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    N = q.shape[0]
    fr = _frames(subject, q)
    out = np.broadcast_to(np.eye(3), (N, len(SPEC_LABELS), 3, 3)).copy()
    for k, lab in enumerate(SPEC_LABELS):
        mk = subject.markers[lab]
        if mk.kind != "dorsum":
            out[:, k] = _marker_frame(subject, fr, mk, N)[0]
    return out


def markers_hand(subject, q, t_abs=None) -> np.ndarray:
    """True marker positions in the hand frame (N, 21, 3) mm, `SPEC_LABELS` order.

    t_abs (N,) s on the session's clock drives the slow soft-tissue drift (None: no drift), in each marker's
    local frame (`marker_frames`).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    N = q.shape[0]
    fr = _frames(subject, q)
    drift = np.zeros((N, len(SPEC_LABELS), 3)) if t_abs is None else subject.drift(t_abs)
    out = np.empty((N, len(SPEC_LABELS), 3))
    mcp_flex = np.stack([fr[f][2][0] - subject.fingers[f]["elev0"] for f in FINGERS], axis=1)
    for k, lab in enumerate(SPEC_LABELS):
        mk = subject.markers[lab]
        dr = drift[:, k]
        if mk.kind == "dorsum":
            if lab == "CAP":
                bend = np.mean(np.sin(np.clip(mcp_flex, 0, None)), axis=1)
            else:
                bend = np.sin(np.clip(mcp_flex[:, int(lab[-1]) - 2], 0, None))
            out[:, k] = np.asarray(mk.static) + dr
            out[:, k, 0] += mk.slide * bend
            continue
        F, origin, theta = _marker_frame(subject, fr, mk, N)
        along = mk.along + dr[:, 0] if theta is None else mk.along + mk.slide * theta + dr[:, 0]
        off = np.stack([along, mk.lateral + dr[:, 1], mk.height + dr[:, 2]], axis=1)
        out[:, k] = origin + apply(F, off)
    return out


def to_lab(points_hand, R, p) -> np.ndarray:
    """Hand-frame points (N, ..., 3) -> lab: R (N, 3, 3) @ point + p (N, 3)."""
    pts = np.asarray(points_hand, dtype=float)
    extra = pts.ndim - 2
    Rb = R.reshape(R.shape[:1] + (1,) * extra + (3, 3))
    pb = p.reshape(p.shape[:1] + (1,) * extra + (3,))
    return np.einsum("n...ij,n...j->n...i", Rb, pts) + pb


def mirror_lab(points) -> np.ndarray:
    """Lab x -> -x (how a left hand is produced from the right-hand simulation)."""
    out = np.array(points, dtype=float, copy=True)
    out[..., 0] *= -1.0
    return out
