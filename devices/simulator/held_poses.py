"""The virtual subject's own held poses (`fist`, `grasp_cylinder`): what it repeats at every donning.

`held_pose_deg(subject, kind, rng, object_mm=50)` -> (N_DOF,) degrees in `kinematics.DOF_NAMES` order, DIP
left at 0 (the movement script sets it from the subject's coupling). The subject's pose is drawn once per
subject (seeded by the subject's seed, so it is the same at every donning); each repetition adds a scatter of
REPEAT_SD_DEG per joint (clipped at 2.5 sd): a person repeats a held pose within a few degrees.
A cylinder of another diameter than 50 mm closes the hand less (larger) or more (smaller).
"""
from __future__ import annotations

import numpy as np

from handcal.devices.simulator.kinematics import N_DOF, THUMB0
from handcal.hand_model.digits import FINGERS

REPEAT_SD_DEG = 2.0
# the fist's MCP flexion stays below 90 deg (with its scatter): at 90 the proximal phalanx is normal to the palm
# and its ab-ad (`docs/angles.md`) is not defined
CONVERGE_FIST = {"index": -4.0, "middle": 0.0, "ring": 3.0, "little": 6.0}   # fingers close together in a fist


def _subject_pose(subject, kind: str, object_mm: float) -> np.ndarray:
    seed = int(subject.seed) if subject is not None else 0       # VirtualSubject | None
    rng = np.random.default_rng([seed, 1904, 0 if kind == "fist" else 1])
    deg = np.zeros(N_DOF)
    if kind == "fist":
        mcp, pip, thumb = (65.0, 80.0), (95.0, 110.0), ((30.0, 45.0), (35.0, 50.0), (30.0, 45.0), (20.0, 40.0))
        close = 1.0
    elif kind == "grasp_cylinder":
        mcp, pip, thumb = (35.0, 50.0), (45.0, 65.0), ((15.0, 30.0), (10.0, 25.0), (10.0, 25.0), (10.0, 30.0))
        close = float(np.clip(50.0 / max(float(object_mm), 10.0), 0.6, 1.6)) ** 0.7
    else:
        raise ValueError(f"{kind!r} is not a held pose (expected fist or grasp_cylinder)")
    for i, f in enumerate(FINGERS):
        deg[4 * i + 0] = (CONVERGE_FIST[f] if kind == "fist" else 0.5 * CONVERGE_FIST[f]) + rng.normal(0.0, 1.0)
        deg[4 * i + 1] = rng.uniform(*mcp) * close
        deg[4 * i + 2] = rng.uniform(*pip) * close
    a, b, m, ip = (rng.uniform(*r) * close for r in thumb)
    deg[THUMB0], deg[THUMB0 + 1], deg[THUMB0 + 3], deg[THUMB0 + 4] = a, b, m, ip
    return deg


def held_pose_deg(subject, kind: str, rng: np.random.Generator, object_mm: float = 50.0) -> np.ndarray:
    """One repetition of the subject's held pose `kind`: (N_DOF,) deg (DIP 0, opposition 0: set by the script)."""
    deg = _subject_pose(subject, kind, object_mm)
    scatter = np.clip(rng.normal(0.0, REPEAT_SD_DEG, N_DOF), -2.5 * REPEAT_SD_DEG, 2.5 * REPEAT_SD_DEG)
    return deg + scatter
