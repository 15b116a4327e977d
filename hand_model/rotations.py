"""Vectorised rotation helpers (right-handed, radians). Shapes: angles (N,), vectors (N,3), matrices (N,3,3)."""
from __future__ import annotations

import numpy as np

from handcal.hand_model.geometry import cross, dot


def axis_angle(axis, angle) -> np.ndarray:
    """(N,3,3) rotation about a fixed unit axis (3,) (or per-frame axes (N,3)) by angle (N,) (Rodrigues)."""
    angle = np.asarray(angle, float)
    k = np.broadcast_to(np.asarray(axis, float), angle.shape + (3,))
    c, s = np.cos(angle)[..., None, None], np.sin(angle)[..., None, None]
    K = np.zeros(angle.shape + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = k[..., 2], -k[..., 1], k[..., 0]
    kk = k[..., :, None] * k[..., None, :]
    return c * np.eye(3) + s * K + (1.0 - c) * kk


def matmul(A, B) -> np.ndarray:
    """(..., 3, 3) A @ B for stacks of 3x3 matrices without per-matrix BLAS calls."""
    return np.einsum("...ik,...kj->...ij", A, B)


def rot_y(t) -> np.ndarray:
    """(N,3,3) R_y(t): x -> (cos t, 0, -sin t) (positive = flexion toward -z)."""
    t = np.asarray(t, float)
    c, s = np.cos(t), np.sin(t)
    R = np.zeros(t.shape + (3, 3))
    R[..., 0, 0], R[..., 0, 2], R[..., 1, 1], R[..., 2, 0], R[..., 2, 2] = c, s, 1.0, -s, c
    return R


def zy_frames(a, t) -> np.ndarray:
    """(N,3,3) R_z(a) R_y(t), columns x' = (ca ct, sa ct, -st), y' = (-sa, ca, 0), z' = (ca st, sa st, ct)."""
    a, t = np.broadcast_arrays(np.asarray(a, float), np.asarray(t, float))
    ca, sa, ct, st = np.cos(a), np.sin(a), np.cos(t), np.sin(t)
    R = np.empty(a.shape + (3, 3))
    R[..., 0, 0], R[..., 1, 0], R[..., 2, 0] = ca * ct, sa * ct, -st
    R[..., 0, 1], R[..., 1, 1], R[..., 2, 1] = -sa, ca, 0.0
    R[..., 0, 2], R[..., 1, 2], R[..., 2, 2] = ca * st, sa * st, ct
    return R


def rotate_about(axis, v, angle) -> np.ndarray:
    """(N,3): v (N,3) rotated about unit axis (3,) or (N,3) by angle (N,) (Rodrigues, general v)."""
    k = np.asarray(axis, float)
    v = np.asarray(v, float)
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    kv = dot(v, k)[:, None]
    return v * c + cross(k, v) * s + k * (kv * (1.0 - c))


def signed_angle(a, b, axis) -> np.ndarray:
    """(N,) angle that turns the component of a perpendicular to axis onto that of b, about axis."""
    return np.arctan2(dot(cross(a, b), axis), dot(a, b) - dot(a, axis) * dot(b, axis))


def mirror_y(p, sign: float) -> np.ndarray:
    """Positions (..., 3) with y multiplied by sign (no copy for sign +1)."""
    if sign == 1.0:
        return p
    p = np.array(p, float, copy=True)
    p[..., 1] *= sign
    return p


def mirror_rot(R, sign: float) -> np.ndarray:
    """M R M with M = diag(1, sign, 1): the mirrored (still proper) rotation."""
    if sign == 1.0:
        return R
    R = np.array(R, float, copy=True)
    R[..., 1, :] *= -1.0
    R[..., :, 1] *= -1.0
    return R
