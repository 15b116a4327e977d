"""The result record of the closed-form inverse kinematics."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LIMIT_TOL_RAD = 1e-9   # beyond a limit by more than this -> clamped and flagged
REACH_TOL_MM = 1e-9    # beyond the reachable distance by more than this -> clamped and flagged


@dataclass(frozen=True, eq=False)
class IKResult:
    """q (N, n_dof) rad; clamped (N,) bool: target unreachable or a limit was applied (the pose returned is
    the nearest reachable one, clamped to the limits); residual_mm (N,): distance between the model's
    marker(s) at q and the input (thumb: RMS over MCP1, IP1, TIP1). NaN input -> NaN q, clamped False."""
    q: np.ndarray
    clamped: np.ndarray
    residual_mm: np.ndarray


def clamp_to(x, lo, hi, tol=LIMIT_TOL_RAD):
    """(clipped x, flag where x was out of [lo, hi] by more than tol). NaN stays NaN, flag False."""
    with np.errstate(invalid="ignore"):
        flag = (x < lo - tol) | (x > hi + tol)
    return np.clip(x, lo, hi), flag
