"""Joint angles for the live plots: finger IK of the DIP markers with the anthropometric model, in the hand
frame of the static trial (or of the first frame that shows the whole dorsum); the thumb by a cheap
approximation (CMC angles from the CMC -> MCP1 marker direction, MCP and IP from the marker chain's bends,
relative to the first pose seen or the static), since the full thumb IK is too slow for a live plot.
Under a millisecond for 10 frames.

    est = LiveAngleEstimator(hand_length_mm, palm_width_mm, side, static=None, coupling=None)
    est.update(points (k, n_labels, 3) mm, labels) -> (k, len(ANGLE_COLUMNS)) degrees (NaN = not seen)

DIP comes from PIP through the subject's DIP-PIP coupling once the session has been processed (`coupling`:
{finger: hand_model.DipCoupling or a ratio c}, see `fitted_coupling`), else the paper's c.
"""
from __future__ import annotations

import numpy as np

from calibration.hand_frame import DorsumFrame, kabsch
from devices.markers import DORSUM_LABELS, MarkerData
from hand_model.angles import ANGLE_COLUMNS, FINGERS

DIP = {"index": "DIP2", "middle": "DIP3", "ring": "DIP4", "little": "DIP5"}
THUMB = ("MCP1", "IP1", "TIP1")
NEEDED = DORSUM_LABELS + tuple(DIP.values()) + THUMB


def _bend(a, b):
    """(k,) rad unsigned angle between successive segment vectors a, b (k,3)."""
    na = np.linalg.norm(a, axis=1)
    nb = np.linalg.norm(b, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.arccos(np.clip((a * b).sum(1) / (na * nb), -1.0, 1.0))


class LiveAngleEstimator:
    """Stateful: keeps the hand frame (from `static` or the first complete frame) and the label lookup."""

    columns = ANGLE_COLUMNS

    def __init__(self, hand_length_mm: float, palm_width_mm: float, side: str = "right",
                 static: MarkerData | None = None, *, coupling=None):
        from hand_model import DipCoupling, HandModel

        self.side = side
        self.hand_length_mm = float(hand_length_mm)
        self.model = HandModel.anthropometric(hand_length_mm, palm_width_mm, "right")
        for f, c in dict(coupling or {}).items():
            curve = c if isinstance(c, DipCoupling) else DipCoupling.proportional(float(c))
            self.model = self.model.with_finger(f, provenance="session", coupling=curve.ratio, coupling_curve=curve)
        self.frame = None
        if static is not None:
            st = static.mirrored() if side == "left" else static
            self.frame = DorsumFrame.fit(st, hand_length_mm)
            self._static = st
        self._labels = None
        self._idx = None
        self._thumb_zero = None
        if static is not None:
            pts = self.frame.static_points(self._static, THUMB)
            self._thumb(pts[None, 0], pts[None, 1], pts[None, 2])
        col = {c: i for i, c in enumerate(ANGLE_COLUMNS)}
        self._fcols = {f: [col[f"{f}_{d}"] for d in ("mcp_abad", "mcp_fe", "pip_fe", "dip_fe")] for f in FINGERS}
        self._tcols = [col[c] for c in ("thumb_cmc_fe", "thumb_cmc_abad", "thumb_mcp_fe", "thumb_ip_fe")]
        self._rel = [(col[f"{a}_{b}_abad"], col[f"{a}_mcp_abad"], col[f"{b}_mcp_abad"])
                     for a, b in zip(FINGERS[:-1], FINGERS[1:])]

    def _lookup(self, labels):
        labels = tuple(labels)
        if labels != self._labels:
            up = {lab.upper(): i for i, lab in enumerate(labels)}
            self._idx = np.array([up.get(lab, -1) for lab in NEEDED])
            self._labels = labels
        return self._idx

    def _take(self, points, idx):
        k = points.shape[0]
        out = np.full((k, len(NEEDED), 3), np.nan)
        ok = idx >= 0
        out[:, ok] = points[:, idx[ok]]
        if self.side == "left":
            out[..., 0] *= -1.0
        return out

    def _thumb(self, m1, m2, m3):
        """(k, 4) rad: cmc_fe, cmc_abad, mcp_fe, ip_fe (approximate, see the module doc)."""
        from calibration.reference import thumb_cmc_angles

        c = self.model.thumb.cmc
        u = m1 - c
        b1 = _bend(u, m2 - m1)
        b2 = _bend(m2 - m1, m3 - m2)
        if self._thumb_zero is None:
            ok = np.flatnonzero(np.isfinite(u).all(1) & np.isfinite(b1) & np.isfinite(b2))
            if ok.size == 0:
                return np.full((u.shape[0], 4), np.nan)
            k = ok[0]
            self._thumb_zero = (u[k] / np.linalg.norm(u[k]), b1[k], b2[k])
        u0, z1, z2 = self._thumb_zero
        a, b = thumb_cmc_angles(u, u0, c, self.model.fingers["ring"].mcp)
        return np.stack([a, b, b1 - z1, b2 - z2], axis=1)

    def update(self, points, labels) -> np.ndarray:
        """(k, C) degrees for a block of k frames; NaN until a hand frame is known or where markers are missing."""
        from hand_model import finger_ik

        pts = np.asarray(points, float)
        if pts.ndim == 2:
            pts = pts[None]
        sel = self._take(pts, self._lookup(labels))
        out = np.full((pts.shape[0], len(ANGLE_COLUMNS)), np.nan)
        nd = len(DORSUM_LABELS)
        if self.frame is None:
            full = np.flatnonzero(np.isfinite(sel[:, :nd]).all(axis=(1, 2)))
            if full.size == 0:
                return out
            first = MarkerData(DORSUM_LABELS, sel[full[:1], :nd], 100.0)
            self.frame = DorsumFrame.fit(first, self.hand_length_mm)
        r, t = kabsch(self.frame.template_, sel[:, :nd])
        hand = np.einsum("kij,knj->kni", r, sel[:, nd:]) + t[:, None, :]
        for i, f in enumerate(FINGERS):
            out[:, self._fcols[f]] = finger_ik(self.model, f, hand[:, i]).q
        out[:, self._tcols] = self._thumb(hand[:, 4], hand[:, 5], hand[:, 6])
        np.rad2deg(out, out=out)
        for c, a, b in self._rel:
            out[:, c] = out[:, a] - out[:, b]
        return out


def fitted_coupling(personalised) -> dict:
    """{finger: hand_model.DipCoupling} of a personalised model (calibration.personalise), for `coupling`."""
    model = getattr(personalised, "model", None)
    return {f: g.dip_coupling for f, g in model.fingers.items()} if model is not None else {}
