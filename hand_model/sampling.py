"""Random in-limit poses and personalised models (for tests, benchmarks and simulation). rad, mm."""
from __future__ import annotations

import numpy as np

from handcal.hand_model.digits import FINGERS
from handcal.hand_model.model import HandModel


def random_finger_q(model, finger: str, rng, n: int) -> np.ndarray:
    """(n,4) rad: abad, mcp, pip uniform within the limits, dip = c * pip (the model's coupling)."""
    lim = model.limits.finger
    q = rng.uniform(lim[:, 0], lim[:, 1], size=(n, 4))
    q[:, 3] = np.clip(model.fingers[finger].dip(q[:, 2]), lim[3, 0], lim[3, 1])
    return q


def random_thumb_q(model, rng, n: int, natural: bool = True) -> np.ndarray:
    """(n,5) rad uniform within the limits; natural=True rejects configuration III (mcp < 0 < ip)."""
    lim = model.limits.thumb
    out, have = [], 0
    while have < n:
        q = rng.uniform(lim[:, 0], lim[:, 1], size=(2 * n + 16, 5))
        if natural:
            q = q[~((q[:, 3] < 0) & (q[:, 4] > 0))]
        out.append(q)
        have += len(q)
    return np.concatenate(out)[:n]


def _rot_z_x(az, tilt):
    ca, sa, ct, st = np.cos(az), np.sin(az), np.cos(tilt), np.sin(tilt)
    Rz = np.array([[ca, -sa, 0], [sa, ca, 0], [0, 0, 1.0]])
    Rx = np.array([[1.0, 0, 0], [0, ct, -st], [0, st, ct]])
    return Rz @ Rx


def personalised_model(rng, hand_length_mm: float, palm_width_mm: float, side: str = "right") -> HandModel:
    """An anthropometric model with every personalisable field perturbed the way measurements would:
    joint centres +-3 mm, lengths +-8 %, base frames turned up to 8 deg (about z) / 4 deg (tilt),
    DIP marker (L2 + dx, dy, h) with dx +-3, dy +-1.5, h 4..11 mm; thumb u0/w0 turned, marker offsets varied."""
    m = HandModel.anthropometric(hand_length_mm, palm_width_mm, side)
    for f in FINGERS:
        g = m.fingers[f]
        L = g.lengths * rng.uniform(0.92, 1.08, 3)
        m = m.with_finger(f, mcp=g.mcp + rng.uniform(-3, 3, 3), lengths=L,
                          base_rotation=_rot_z_x(np.deg2rad(rng.uniform(-8, 8)), np.deg2rad(rng.uniform(-4, 4))),
                          dip_marker_offset=[L[1] + rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(4, 11)])
    th = m.thumb
    R = _rot_z_x(np.deg2rad(rng.uniform(-10, 10)), 0.0)
    tw = np.deg2rad(rng.uniform(-10, 10))          # twist of the hinge axis about u0
    u0 = R @ th.u0
    z0 = np.cross(u0, R @ th.w0)
    w0 = np.cos(tw) * (R @ th.w0) + np.sin(tw) * z0
    L = th.lengths * rng.uniform(0.92, 1.08, 3)
    oy = rng.uniform(-1.0, 1.0)                    # equal lateral offsets keep the marker plane parallel
    return m.with_thumb(cmc=th.cmc + rng.uniform(-3, 3, 3), u0=u0, w0=w0, lengths=L,
                        mcp1_offset=[rng.uniform(0, 6), oy, rng.uniform(7, 13)],
                        ip1_offset=[rng.uniform(0, 4), oy, rng.uniform(5, 11)],
                        tip1_offset=[L[2] - rng.uniform(3, 9), oy, rng.uniform(5, 9)])
