"""How much the skin and the tracker disturb the markers: a level for the whole session.

    SkinMotion(level, seed)          level 'nominal' (what the simulator always did: 0.1 mm noise, the
                                     subject's own small slide and drift) or 'noisy'
    .noise_mm                        the tracker's noise this session, mm (SD per coordinate)
    .apply(points_hand, q, t_abs, subject)   (N, 21, 3) hand-frame markers with the level's extra skin motion
    .drift_hand(subject, q, t_abs)   (N, 21, 3) the level's drift in the hand frame, mm (None at 'nominal')

'noisy', drawn per session over what real recordings span:
- tracker noise 0.1-0.3 mm;
- each marker over a joint slides across it with that joint's angle, systematically: along the distal
  segment (toward the next marker of its chain), 0.5-1.5 mm at 90 deg of flexion, drawn per marker
  (nail markers sit on the nail and do not slide; the dorsum's MCP markers slide with their MCP joint);
- every marker drifts slowly (0.01-0.12 Hz) and independently, 0.5-1.5 mm RMS (3-D), drawn per marker
  (the dorsum markers a third of that: the skin over the metacarpals moves less). The drift is drawn in the
  marker's own frame, as the subject's (`kinematics.marker_frames`): skin drifts over the bone beneath it, so
  a finger or thumb marker's drift turns with its segment (nail markers: the distal segment's frame; markers
  over a joint: the proximal segment's rolled by the marker's roll fraction x the joint angle); the dorsum
  markers sit over the metacarpals, whose frame is the hand's. (Until 2026-12-24 every marker's drift was
  added in the hand frame: the same size, but fixed to the hand's axes while the finger flexed.)
These come on top of the subject's own (`subject.py`: roll, slide and drift). Drawn from a generator of
their own, so a noisy take is the same movement, occlusion and glove as the nominal one.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handcal.devices.simulator.signals import SmoothNoise
from handcal.devices.simulator.tracker_model import NOISE_MM
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.marker_labels import DORSUM_LABELS, FINGER_LABELS, SPEC_LABELS, THUMB_LABELS


@dataclass(frozen=True)
class SkinLevel:
    noise_mm: tuple[float, float]
    slide_mm: tuple[float, float]      # at 90 deg of the joint's flexion
    drift_mm: tuple[float, float]      # RMS, 3-D


LEVELS = {"nominal": SkinLevel((NOISE_MM, NOISE_MM), (0.0, 0.0), (0.0, 0.0)),
          "noisy": SkinLevel((0.1, 0.3), (0.5, 1.5), (0.5, 1.5))}


def _joints():
    """[(label index, DOF index in q or None, index of the marker it slides toward or None)]."""
    from handcal.devices.simulator.kinematics import THUMB0

    idx = {lab: i for i, lab in enumerate(SPEC_LABELS)}
    out = []
    for i, f in enumerate(FINGERS):
        mcp, pip, dip, tip = FINGER_LABELS[f]
        out += [(idx[mcp], 4 * i + 1, idx[pip]), (idx[pip], 4 * i + 2, idx[dip]), (idx[dip], 4 * i + 3, idx[tip])]
    cmc, mcp1, ip1, tip1 = THUMB_LABELS
    out += [(idx[cmc], THUMB0, idx[mcp1]), (idx[mcp1], THUMB0 + 3, idx[ip1]), (idx[ip1], THUMB0 + 4, idx[tip1])]
    return out


class SkinMotion:
    """The session's skin and tracker disturbance at one level (see the module doc)."""

    def __init__(self, level: str = "nominal", seed: int = 0):
        if level not in LEVELS:
            raise ValueError(f"skin level {level!r} (expected {' or '.join(LEVELS)})")
        self.level = level
        lv = LEVELS[level]
        rng = np.random.default_rng([int(seed), 5501])
        n = len(SPEC_LABELS)
        self.noise_mm = float(rng.uniform(*lv.noise_mm))
        self.joints = _joints()
        self.slide_mm = rng.uniform(*lv.slide_mm, size=len(self.joints))
        rms = rng.uniform(*lv.drift_mm, size=n)
        rms = np.where(np.isin(np.array(SPEC_LABELS), DORSUM_LABELS), rms / 3.0, rms)
        self.drift_rms_mm = rms
        self.drift = SmoothNoise(rng, (n, 3), np.repeat(rms[:, None] / np.sqrt(3.0), 3, axis=1), 0.01, 0.12) \
            if lv.drift_mm[1] > 0 else None

    @property
    def moves(self) -> bool:
        return self.drift is not None or bool(np.any(self.slide_mm))

    def drift_hand(self, subject, q, t_abs) -> np.ndarray | None:
        """The level's slow drift of every marker in the hand frame, (N, 21, 3) mm (None when it has none):
        drawn in each marker's frame (`kinematics.marker_frames` of the `subject`'s pose q (N, 21) rad), turned
        into the hand frame, so its size per frame is what was drawn and it moves with the marker's segment."""
        if self.drift is None:
            return None
        from handcal.devices.simulator.kinematics import marker_frames

        local = self.drift(t_abs)                                     # (N, 21, 3) in each marker's frame
        return np.einsum("nkij,nkj->nki", marker_frames(subject, q), local)

    def apply(self, points_hand, q, t_abs, subject) -> np.ndarray:
        """points (N, 21, 3) hand frame mm, q (N, 21) rad (`kinematics.DOF_NAMES`), t_abs (N,) s on the
        session clock, subject the `VirtualSubject` whose markers they are (its segment frames carry the drift)
        -> the points with the extra slide and drift (a copy; unchanged at 'nominal')."""
        pts = np.array(points_hand, dtype=float, copy=True)
        if not self.moves:
            return pts
        q = np.atleast_2d(np.asarray(q, dtype=float))
        base = np.asarray(points_hand, dtype=float)
        for (k, j, toward), amp in zip(self.joints, self.slide_mm):
            d = base[:, toward] - base[:, k]
            d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
            pts[:, k] += (amp * q[:, j] / (np.pi / 2))[:, None] * d
        if self.drift is not None:
            pts += self.drift_hand(subject, q, t_abs)
        return pts

    def to_json(self) -> dict:
        return {"level": self.level, "noise_mm": self.noise_mm,
                "slide_mm_at_90deg": {SPEC_LABELS[k]: float(a) for (k, _, _), a in zip(self.joints, self.slide_mm)},
                "drift_rms_mm": {lab: float(r) for lab, r in zip(SPEC_LABELS, self.drift_rms_mm)}}
