"""Vectorised rotation helpers of the simulator (its own; nothing from hand_model).

Angles in radians; every function broadcasts over leading axes: angle (...,) -> matrix (..., 3, 3).
"""
from __future__ import annotations

import numpy as np


def unit(v) -> np.ndarray:
    """v (..., 3) scaled to unit length."""
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def rot_axis(axis, angle) -> np.ndarray:
    """Right-handed rotation about a unit axis (..., 3) by angle (...,) -> (..., 3, 3) (Rodrigues)."""
    axis = unit(axis)
    angle = np.asarray(angle, dtype=float)
    axis, angle = np.broadcast_arrays(axis, angle[..., None])
    angle = angle[..., 0]
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    c, s = np.cos(angle), np.sin(angle)
    C = 1.0 - c
    R = np.empty(angle.shape + (3, 3))
    R[..., 0, 0] = c + x * x * C
    R[..., 0, 1] = x * y * C - z * s
    R[..., 0, 2] = x * z * C + y * s
    R[..., 1, 0] = y * x * C + z * s
    R[..., 1, 1] = c + y * y * C
    R[..., 1, 2] = y * z * C - x * s
    R[..., 2, 0] = z * x * C - y * s
    R[..., 2, 1] = z * y * C + x * s
    R[..., 2, 2] = c + z * z * C
    return R


def rot_y(angle) -> np.ndarray:
    """R_y(angle) (..., 3, 3); R_y(+t) x = (cos t, 0, -sin t): positive = flexion toward -z."""
    return rot_axis(np.array([0.0, 1.0, 0.0]), angle)


def rot_z(angle) -> np.ndarray:
    """R_z(angle) (..., 3, 3); positive turns x toward +y (radial)."""
    return rot_axis(np.array([0.0, 0.0, 1.0]), angle)


def rotvec_to_matrix(rv) -> np.ndarray:
    """Rotation vector (..., 3) (axis * angle) -> (..., 3, 3)."""
    rv = np.asarray(rv, dtype=float)
    ang = np.linalg.norm(rv, axis=-1)
    safe = np.where(ang > 1e-12, ang, 1.0)
    axis = rv / safe[..., None]
    axis = np.where((ang > 1e-12)[..., None], axis, np.array([1.0, 0.0, 0.0]))
    return rot_axis(axis, ang)


def matrix_to_rotvec(R) -> np.ndarray:
    """(..., 3, 3) -> rotation vector (..., 3); accurate for angles below ~170 degrees."""
    R = np.asarray(R, dtype=float)
    cos = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    ang = np.arccos(cos)
    w = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    s = np.sin(ang)
    factor = np.where(s > 1e-9, ang / (2.0 * np.where(s > 1e-9, s, 1.0)), 0.5)
    return w * factor[..., None]


def partial_rotation(R, fraction) -> np.ndarray:
    """The rotation R scaled to `fraction` of its angle about the same axis: (..., 3, 3)."""
    return rotvec_to_matrix(matrix_to_rotvec(R) * np.asarray(fraction, dtype=float)[..., None])


def apply(R, v) -> np.ndarray:
    """R (..., 3, 3) applied to v (..., 3) -> (..., 3)."""
    return np.einsum("...ij,...j->...i", R, v)
