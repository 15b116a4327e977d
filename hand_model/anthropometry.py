"""Buchholz, Armstrong & Goldstein (1992) scaling from hand length HL and palm width HB (mm).

Coefficients from `docs/references.md`. Positions are in the hand frame of a RIGHT hand
(origin W at the distal wrist crease on metacarpal 3, x distal, y radial, z dorsal), millimetres.
"""
from __future__ import annotations

import numpy as np

from handcal.hand_model.digits import FINGERS

# segment lengths as fractions of HL: (proximal, middle, distal); thumb: (metacarpal, proximal, distal)
LENGTH_COEF = {
    "thumb": (0.251, 0.196, 0.158),
    "index": (0.245, 0.143, 0.097),
    "middle": (0.266, 0.170, 0.108),
    "ring": (0.244, 0.165, 0.107),
    "little": (0.204, 0.117, 0.093),
}
# wrist -> CMC/MCP distance as a fraction of HL (first column of the table; informative only,
# the joint centres below are what the model uses)
WRIST_TO_BASE_COEF = {"thumb": 0.118, "index": 0.463, "middle": 0.446, "ring": 0.421, "little": 0.414}
# joint centres: (axial x HL along x, radio-ulnar x HB along y), radial positive (right hand)
CENTRE_COEF = {
    "thumb": (0.073, 0.196),
    "index": (0.447, 0.251),
    "middle": (0.446, 0.0),
    "ring": (0.409, -0.206),
    "little": (0.368, -0.402),
}

THUMB_U0_ANGLE_DEG = 50.0
"""Static thumb metacarpal direction: in the palm plane, this many degrees from x toward +y."""

DEFAULT_DIP_MARKER_HEIGHT_MM = 7.0
THUMB_MCP1_OFFSET = (3.0, 0.0, 10.0)   # on the proximal phalanx, segment frame, mm
THUMB_IP1_OFFSET = (2.0, 0.0, 8.0)     # on the distal phalanx
THUMB_TIP1_BACK_MM, THUMB_TIP1_HEIGHT_MM = 6.0, 7.0   # TIP1 at (Ldist - 6, 0, 7) on the distal phalanx


def segment_lengths(digit: str, hand_length_mm: float) -> np.ndarray:
    """(3,) mm: the digit's three segment lengths (thumb: metacarpal, proximal, distal)."""
    return np.asarray(LENGTH_COEF[digit], float) * float(hand_length_mm)


def joint_centre(digit: str, hand_length_mm: float, palm_width_mm: float) -> np.ndarray:
    """(3,) mm: MCP centre (fingers) or CMC centre (thumb) in the right-hand frame, z = 0."""
    ax, ru = CENTRE_COEF[digit]
    return np.array([ax * float(hand_length_mm), ru * float(palm_width_mm), 0.0])


def default_thumb_axes(angle_deg: float = THUMB_U0_ANGLE_DEG) -> tuple[np.ndarray, np.ndarray]:
    """(u0, w0): static metacarpal direction in the palm plane and w0 = unit(z x u0).

    With w0 = z x u0, R(w0, +m) turns u0 toward -z (the palm), like finger flexion.
    """
    t = np.deg2rad(angle_deg)
    u0 = np.array([np.cos(t), np.sin(t), 0.0])
    w0 = np.cross([0.0, 0.0, 1.0], u0)
    return u0, w0 / np.linalg.norm(w0)


def default_dip_marker_offset(l2: float, height_mm: float = DEFAULT_DIP_MARKER_HEIGHT_MM) -> np.ndarray:
    """(3,) mm: DIP marker in the middle-phalanx frame, above the DIP centre."""
    return np.array([float(l2), 0.0, float(height_mm)])


def default_thumb_marker_offsets(l_dist: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(MCP1 on proximal, IP1 on distal, TIP1 on distal) offsets, mm, segment frames."""
    return (np.array(THUMB_MCP1_OFFSET, float), np.array(THUMB_IP1_OFFSET, float),
            np.array([float(l_dist) - THUMB_TIP1_BACK_MM, 0.0, THUMB_TIP1_HEIGHT_MM]))


__all__ = ["FINGERS", "LENGTH_COEF", "CENTRE_COEF", "WRIST_TO_BASE_COEF", "THUMB_U0_ANGLE_DEG",
           "segment_lengths", "joint_centre", "default_thumb_axes", "default_dip_marker_offset",
           "default_thumb_marker_offsets"]
