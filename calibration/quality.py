"""Was a calibration trial good enough? Range of motion, marker gaps, protocol kept; plain-words advice.

    check_trial(kind, markers, angles=None) -> QualityReport(ok, messages, figures)

`angles` is the trial's AngleTable (reference or IK, degrees); without it only the marker gaps are judged.
Each failure message starts with "Redo" and says why, in words for a clinician.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from devices.markers import DORSUM_LABELS
from hand_model.angles import FINGERS

DIGIT = {"index": "2", "middle": "3", "ring": "4", "little": "5"}
THUMB = ("CMC1", "MCP1", "IP1", "TIP1")
FINGER_SET = tuple(f"{j}{d}" for d in DIGIT.values() for j in ("MCP", "PIP", "DIP", "TIP"))
MAX_MISSING_PCT = 20.0

# kind: (labels needed, [(columns, min range deg, what)], [(columns, max range deg, what must stay still)])
RULES = {
    "static": (DORSUM_LABELS + FINGER_SET + THUMB, [], []),
    "mcp_fe": (DORSUM_LABELS + FINGER_SET,
               [(tuple(f"{f}_mcp_fe" for f in FINGERS), 50.0, "bend the knuckles (MCP joints)")],
               [(tuple(f"{f}_pip_fe" for f in FINGERS), 15.0, "the middle finger joints (PIP) must stay straight")]),
    "pip_dip_fe": (DORSUM_LABELS + FINGER_SET,
                   [(tuple(f"{f}_pip_fe" for f in FINGERS), 50.0, "bend the middle finger joints (PIP)")],
                   [(tuple(f"{f}_mcp_fe" for f in FINGERS), 15.0, "the knuckles (MCP joints) must stay still")]),
    "thumb_mcp_ip_fe": (DORSUM_LABELS + THUMB,
                        [(("thumb_mcp_fe",), 30.0, "bend the thumb's middle joint (MCP)"),
                         (("thumb_ip_fe",), 30.0, "bend the thumb's tip joint (IP)")],
                        [(("thumb_cmc_fe", "thumb_cmc_abad"), 10.0, "the base of the thumb (CMC) must stay still")]),
    "thumb_circumduction": (DORSUM_LABELS + THUMB,
                            [(("thumb_cmc_fe",), 20.0, "circle the thumb from its base (CMC flexion)"),
                             (("thumb_cmc_abad",), 15.0, "circle the thumb from its base (CMC ab-adduction)")],
                            [(("thumb_mcp_fe", "thumb_ip_fe"), 15.0, "the thumb's middle and tip joints must stay still")]),
    "abad": (DORSUM_LABELS + FINGER_SET + THUMB,
             [(tuple(f"{f}_mcp_abad" for f in ("index", "little")), 10.0, "spread the fingers apart")], []),
    "flexion": (DORSUM_LABELS + FINGER_SET + THUMB,
                [(tuple(f"{f}_pip_fe" for f in FINGERS), 50.0, "open and close the hand fully")], []),
}


@dataclass(frozen=True)
class QualityReport:
    """ok: nothing to redo; messages: plain-words findings (failures start with 'Redo'); figures: numbers
    ({"missing_pct": {label: %}, "range_deg": {column: deg}, ...})."""
    ok: bool
    messages: tuple = ()
    figures: dict = field(default_factory=dict)


def _range(values) -> float:
    v = values[np.isfinite(values)]
    if v.size < 5:
        return np.nan
    lo, hi = np.percentile(v, [2, 98])          # robust to a few wild frames
    return float(hi - lo)


def _active_frames(angles, moving_cols) -> np.ndarray:
    """(N,) frames of the working phase: where the movement's joints are beyond a quarter of their range
    (a joint asked to stay still is judged there, not while the hand settles into the start posture)."""
    cols = [c for c in moving_cols if c in angles.columns]
    if not cols:
        return np.ones(angles.n_frames, bool)
    v = np.stack([angles.column(c) for c in cols], 1)
    with np.errstate(invalid="ignore"):
        lo, hi = np.nanpercentile(v, 2, axis=0), np.nanpercentile(v, 98, axis=0)
        act = ((v - lo) > 0.25 * (hi - lo)).any(axis=1)
    return act if act.sum() >= 10 else np.ones(angles.n_frames, bool)


def check_trial(kind: str, markers, angles=None) -> QualityReport:
    """Judge one trial of `kind` (a TRIAL_KINDS name) from its markers and (optionally) its angles."""
    if kind not in RULES:
        raise ValueError(f"kind {kind!r} (expected one of {', '.join(RULES)})")
    needed, ranges, still = RULES[kind]
    msgs, fails = [], []
    missing = {}
    for lab in needed:
        pts = markers.get(lab)
        missing[lab] = 100.0 * float((~np.isfinite(pts).all(axis=1)).mean()) if markers.n_frames else 100.0
    absent = [lab for lab, p in missing.items() if p >= 100.0]
    gappy = [lab for lab, p in missing.items() if MAX_MISSING_PCT < p < 100.0]
    if absent:
        fails.append(f"Redo: marker(s) {', '.join(absent)} were never seen; check they are on the hand and "
                     "visible to the cameras.")
    if gappy:
        fails.append("Redo: marker(s) " + ", ".join(f"{lab} ({missing[lab]:.0f}% missing)" for lab in gappy)
                     + " were hidden too often; turn the hand so the cameras see them.")
    figures = {"missing_pct": missing, "n_frames": int(markers.n_frames)}
    rng = {}
    if angles is not None:
        for cols, target, what in ranges:
            got = {c: _range(angles.column(c)) for c in cols if c in angles.columns}
            rng.update(got)
            short = [c for c, r in got.items() if np.isfinite(r) and r < target]
            if short:
                fails.append(f"Redo: {what} further; " + ", ".join(f"{c.replace('_', ' ')} moved {got[c]:.0f} deg"
                                                                    for c in short)
                             + f" (at least {target:.0f} deg is needed to find the joint centres).")
        moving = [c for cols, _, _ in ranges for c in cols]
        for cols, limit, what in still:
            got = {}
            for c in cols:
                if c in angles.columns:
                    same = [m for m in moving if m.split("_")[0] == c.split("_")[0]] or moving
                    got[c] = _range(angles.column(c)[_active_frames(angles, same)])
            rng.update(got)
            moved = [c for c, r in got.items() if np.isfinite(r) and r > limit]
            if moved:
                fails.append(f"Redo: {what} during this movement, but "
                             + ", ".join(f"{c.replace('_', ' ')} moved {got[c]:.0f} deg" for c in moved)
                             + f" (at most {limit:.0f} deg); that would spoil the joint centres.")
        figures["range_deg"] = rng
    else:
        msgs.append("Angles not available: only the marker gaps were checked.")
    if not fails:
        msgs.insert(0, f"{kind}: good.")
    return QualityReport(not fails, tuple(fails + msgs), figures)
