"""What a calibration session leaves for a later re-donning (`docs/redon.md`): the calibration file's
`redon_anchors` block.

    poses:  {kind: {"trials": [...], "angles_deg": {angle: median}, "spread_deg": {angle: IQR/1.35},
                    "raw": {sensor: median counts}, "object_mm": mm or null}}       static, fist, grasp_cylinder
    reach:  {kind: {"trials": [...], "angles_deg": {angle: [p2, p98]}, "raw": {sensor: [p2, p98]}}}
            flexion, abad, thumb_circumduction: how far the subject's movements reached, in angles and counts

Angles are the reference (marker-measured) angles of the session, medians over the middle 60 % of each held
take (the subject settles at the start and lets go at the end); several takes of a kind are pooled.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from handcal.core.trial_kinds import HELD_KINDS

POSE_KINDS = ("static",) + HELD_KINDS
REACH_KINDS = ("flexion", "abad", "thumb_circumduction")
REACH_PERCENTILES = (2.0, 98.0)
HELD_MIDDLE = (0.2, 0.8)        # the share of a held take that is read


def _middle(x: np.ndarray) -> np.ndarray:
    n = x.shape[0]
    a, b = int(n * HELD_MIDDLE[0]), max(int(n * HELD_MIDDLE[1]), int(n * HELD_MIDDLE[0]) + 1)
    return x[a:b]


def _robust_sd(v: np.ndarray) -> float:
    v = v[np.isfinite(v)]
    if v.size < 5:
        return float("nan")
    q1, q3 = np.percentile(v, [25, 75])
    return float((q3 - q1) / 1.349)


def _med(v):
    v = np.asarray(v, float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else None


def redon_anchors(session, gloves: Mapping, tables: Mapping, sensor_angles: Mapping[str, str]) -> dict | None:
    """The `redon_anchors` block of a calibration session, or None when it has no static take with glove and markers.

    gloves: trial name -> GloveData (broken sensors left out); tables: trial name -> reference AngleTable;
    sensor_angles: calibrated sensor -> its angle (the calibration's `sensors[s].angle`)."""
    poses, reach = {}, {}
    fit = [t for t in session.trials if not t.validation and t.name in gloves and t.name in tables]
    for kind in POSE_KINDS:
        takes = [t for t in fit if t.kind == kind]
        if not takes:
            continue
        raw = {s: np.concatenate([_middle(gloves[t.name].column(s)) for t in takes])
               for s in sensor_angles if all(s in gloves[t.name].sensors for t in takes)}
        ang = {a: np.concatenate([_middle(tables[t.name].column(a)) for t in takes])
               for a in sensor_angles.values() if all(a in tables[t.name].columns for t in takes)}
        angles = {a: _med(v) for a, v in ang.items()}
        if not any(v is not None for v in angles.values()):
            continue
        poses[kind] = {"trials": [t.name for t in takes],
                       "angles_deg": {a: v for a, v in angles.items() if v is not None},
                       "spread_deg": {a: s for a, v in ang.items() if np.isfinite(s := _robust_sd(v))},
                       "raw": {s: m for s, v in raw.items() if (m := _med(v)) is not None},
                       "object_mm": next((t.object_mm for t in takes if t.object_mm is not None), None)}
    if "static" not in poses:
        return None
    for kind in REACH_KINDS:
        takes = [t for t in fit if t.kind == kind]
        if not takes:
            continue
        out = {"trials": [t.name for t in takes], "angles_deg": {}, "raw": {}}
        for s, a in sensor_angles.items():
            if all(s in gloves[t.name].sensors for t in takes):
                v = np.concatenate([gloves[t.name].column(s) for t in takes])
                v = v[np.isfinite(v)]
                if v.size >= 10:
                    out["raw"][s] = [float(x) for x in np.percentile(v, REACH_PERCENTILES)]
            if all(a in tables[t.name].columns for t in takes):
                v = np.concatenate([tables[t.name].column(a) for t in takes])
                v = v[np.isfinite(v)]
                if v.size >= 10:
                    out["angles_deg"][a] = [float(x) for x in np.percentile(v, REACH_PERCENTILES)]
        reach[kind] = out
    return {"poses": poses, "reach": reach}
