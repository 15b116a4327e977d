"""Where this subject's markers sat in the static pose, in the hand frame of the personalised model.

    static_markers(session, personalised, markers) -> {"frame": "hand", "units": "mm", "trials": [...],
                                                       "positions": {label: [x, y, z] | None},
                                                       "joint_centres": {digit: [[x, y, z] x 4]},
                                                       "skin": {label: {"roll": r, "slide_mm_per_rad": s}}}

What the calibration file keeps as `static_markers` (the OpenSim export builds its model from it):
- positions: the median over the session's static trials (not validation) of each spec label
  (`docs/markers.md`), a left hand mirrored into a right hand as everything else is (`docs/angles.md`);
  None: never seen;
- joint_centres: each digit's centres (finger MCP, PIP, DIP, tip; thumb CMC, MCP, IP, tip) in the static
  pose, as the personalised fit puts them under those markers (`handcal.calibration.personalised.joint_centres.digit_tracks`);
- skin (skin markers only): for each marker over a hinge (PIPk, DIPk, MCP1, IP1), the fraction of the
  joint's angle it turns with and how far it slides along the bone per radian, as the personalised
  PIP/DIP and thumb MCP/IP fits found them (`handcal.calibration.cor.planar`: b_1, s_1 for the first joint's
  marker, b_2, s_2 for the second's).
"""
from __future__ import annotations

import numpy as np

from handcal.hand_model.marker_labels import SPEC_LABELS


def static_markers(session, personalised, markers) -> dict | None:
    """session: handcal.core.records.Session; personalised: PersonalisedModel (its `frame`); markers {trial: MarkerData}.
    None when the session has no static trial with markers."""
    from handcal.devices.markers import MarkerData

    trials = [t.name for t in session.of_kind("static", validation=False) if t.name in markers]
    if not trials:
        return None
    pts = np.concatenate([np.stack([markers[n].get(lab) for lab in SPEC_LABELS], axis=1) for n in trials])
    static = MarkerData(SPEC_LABELS, pts, markers[trials[0]].rate_hz)
    if session.subject.side == "left":
        static = static.mirrored()
    where = personalised.frame.static_points(static, SPEC_LABELS)
    out = {"frame": "hand", "units": "mm", "trials": trials,
           "positions": {lab: _point(p) for lab, p in zip(SPEC_LABELS, where)}}
    centres = _static_centres(personalised, dict(zip(SPEC_LABELS, where)))
    if centres:
        out["joint_centres"] = centres
    if (session.tracker.markers_are or "skin") == "skin":
        out["skin"] = _skin(personalised)
    return out


def _point(p):
    return [round(float(v), 4) for v in p] if np.isfinite(p).all() else None


def _static_centres(personalised, where: dict) -> dict:
    from handcal.calibration.personalised.joint_centres import digit_tracks
    from handcal.hand_model.digits import FINGERS

    pts = {lab: np.asarray(p, float)[None] for lab, p in where.items()}
    out = {}
    for digit, tr in digit_tracks(personalised.centres, pts, 1).items():
        c = tr.centres[0]
        geom = personalised.model.fingers[digit] if digit in FINGERS else personalised.model.thumb
        tip = c[2] + geom.lengths[2] * tr.distal[0]
        rows = [*c, tip]
        if all(np.isfinite(r).all() for r in rows):
            out[digit] = [_point(r) for r in rows]
    return out


def _skin(personalised) -> dict:
    from handcal.hand_model.digits import FINGERS
    from handcal.hand_model.marker_labels import FINGER_LABELS

    out = {}
    fits = [(personalised.centres.finger_fits.get(f), FINGER_LABELS[f][1:3]) for f in FINGERS]
    fits.append((personalised.centres.thumb_fit, ("MCP1", "IP1")))
    for fit, (first, second) in fits:
        if fit is None:                 # CentreSet: a digit without a PIP/DIP (MCP/IP) fit
            continue
        p = fit.params_
        for lab, roll, slide in ((first, p[4], p[10]), (second, p[7], p[11])):
            if np.isfinite(roll) and np.isfinite(slide):
                out[lab] = {"roll": round(float(roll), 5), "slide_mm_per_rad": round(float(slide), 5)}
    return out
