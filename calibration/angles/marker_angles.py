"""Marker-chain angles: a quick, model-free approximation for the wizard's quality gate.

Angles between the lines joining surface markers (MCP→PIP→DIP→TIP; CMC1→MCP1→IP1→TIP1) in the hand
frame, relative to the static trial. They are biased by the markers' height above the bones (a few
degrees) but have no inverse-kinematics ambiguity, so they tell reliably whether a joint moved or stayed
still during a take. Not for calibration: the reference method and IK are.
"""
from __future__ import annotations

import numpy as np

from handcal.calibration.angles.angle_table import AngleTable
from handcal.calibration.personalised.hand_frame import DorsumFrame
from handcal.devices.markers import MarkerData
from handcal.hand_model.angles import ANGLE_COLUMNS
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.geometry import normalise
from handcal.hand_model.marker_labels import DIGIT_LABELS, FINGER_LABELS, THUMB_LABELS



def _between(a, b):
    """(N,) degrees between direction arrays a, b (N,3)."""
    c = np.einsum("ij,ij->i", normalise(a), normalise(b))
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def _chain(pts: dict, labels) -> list:
    return [pts[labels[k + 1]] - pts[labels[k]] for k in range(len(labels) - 1)]


def marker_chain_angles(static: MarkerData, markers: MarkerData, hand_length_mm: float = 190.0) -> AngleTable:
    """AngleTable (degrees, spec columns) of `markers` from marker lines, zeroed on `static` (right hands)."""
    frame = DorsumFrame.fit(static, hand_length_mm)
    labels = list(DIGIT_LABELS)

    def hand_points(m):
        pts = frame.markers_in_hand(m, labels)
        return {lab: pts[:, i] for i, lab in enumerate(labels)}

    cur, ref = hand_points(markers), hand_points(static)
    ref = {k: np.nanmedian(v, axis=0)[None] for k, v in ref.items()}
    out = {c: np.full(markers.n_frames, np.nan) for c in ANGLE_COLUMNS}
    for f in FINGERS:
        labs = list(FINGER_LABELS[f])
        seg, seg0 = _chain(cur, labs), [np.broadcast_to(s, cur[labs[0]].shape) for s in _chain(ref, labs)]
        p, p0 = seg[0], seg0[0]
        out[f"{f}_mcp_abad"] = np.degrees(np.arctan2(p[:, 1], p[:, 0]) - np.arctan2(p0[:, 1], p0[:, 0]))
        out[f"{f}_mcp_fe"] = np.degrees(np.arctan2(-p[:, 2], np.hypot(p[:, 0], p[:, 1]))
                                        - np.arctan2(-p0[:, 2], np.hypot(p0[:, 0], p0[:, 1])))
        out[f"{f}_pip_fe"] = _between(seg[0], seg[1]) - _between(seg0[0], seg0[1])
        out[f"{f}_dip_fe"] = _between(seg[1], seg[2]) - _between(seg0[1], seg0[2])
    seg = _chain(cur, THUMB_LABELS)
    seg0 = [np.broadcast_to(s, cur["CMC1"].shape) for s in _chain(ref, THUMB_LABELS)]
    u, u0 = normalise(seg[0]), normalise(seg0[0])
    # metacarpal swing split into toward-the-palm (flexion) and toward-the-index (adduction) parts
    out["thumb_cmc_fe"] = np.degrees(np.arcsin(np.clip(-(u[:, 2] - u0[:, 2]), -1, 1)))
    lateral = normalise(np.cross(np.array([0.0, 0.0, 1.0]), u0))     # in-plane, perpendicular to u0
    out["thumb_cmc_abad"] = np.degrees(np.arcsin(np.clip(-np.einsum("ij,ij->i", u - u0, lateral), -1, 1)))
    out["thumb_mcp_fe"] = _between(seg[0], seg[1]) - _between(seg0[0], seg0[1])
    out["thumb_ip_fe"] = _between(seg[1], seg[2]) - _between(seg0[1], seg0[2])
    for a, b in zip(FINGERS[:-1], FINGERS[1:]):
        out[f"{a}_{b}_abad"] = out[f"{a}_mcp_abad"] - out[f"{b}_mcp_abad"]
    values = np.column_stack([out[c] for c in ANGLE_COLUMNS])
    filled = np.zeros(len(ANGLE_COLUMNS))
    return AngleTable(markers.time_s, ANGLE_COLUMNS, values, filled)
