"""Joint angles by inverse kinematics of the personalised model (the paper's section 2.4): the DIP markers
(and MCP1, IP1, TIP1 for the thumb) in the hand frame, relative to static.

    ik_static(static_markers, personalised, thumb_method="refined") -> {"finger": {f: (4,)}, "thumb": (5,), "noise_mm": {f: mm}} rad
    ik_trial(markers, personalised, static, finger_method="robust", thumb_method="refined", kind=None) -> AngleTable

Fingers, finger_method "robust" (default): `handcal.calibration.angles.ik_robust.estimate_finger` (skin-aware marker
model, posterior PIP per elbow branch, branch by a two-state MAP over the series, ab-ad precision);
"closed": hand_model.finger_ik with the rigid marker and the residual-based branch rule (the former
method). Thumb, thumb_method "refined" (default): hand_model.thumb_ik refined by least squares of MCP1, IP1,
TIP1 with the skin-aware marker model (roll/slide of the personalised thumb MCP/IP fit, `thumb_marker_model`);
"closed": the closed form alone with the markers fixed to the phalanges (the former method).
"""
from __future__ import annotations

import numpy as np

from handcal.calibration.angles.angle_table import AngleTable
from handcal.calibration.angles.reference import filled_fractions, hand_points
from handcal.core.options import check_choice
from handcal.hand_model.angles import ANGLE_COLUMNS
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.marker_labels import DIP_LABELS, THUMB_CHAIN



def _right(model):
    """Markers are mirrored into a right hand before any of this: solve with a right-hand model."""
    return model if model.side == "right" else model.with_side("right")


FINGER_METHODS = ("robust", "closed")
THUMB_METHODS = ("refined", "closed")
DEFAULT_ROLL, DEFAULT_SLIDE = 0.5, 0.0     # DIP marker roll (fraction of DIP) and slide (mm/rad) without a fit


def marker_model(personalised, finger: str) -> tuple[float, float]:
    """(roll, slide) of the finger's DIP marker: the personalised PIP/DIP fit's b_2 and s_2 (cor.planar.PlanarJointFit
    models the marker the same way), else (0.5, 0)."""
    return centres_marker_model(personalised.centres, finger)


def centres_marker_model(centres, finger: str) -> tuple[float, float]:
    """`marker_model` from a CentreSet (None: no fit, the defaults)."""
    fit = centres.finger_fits.get(finger) if centres is not None else None      # PlanarJointFit | None
    params = None if fit is None else fit.params_
    if params is not None and np.isfinite(params[[7, 11]]).all():
        return float(params[7]), float(params[11])
    return DEFAULT_ROLL, DEFAULT_SLIDE


# refinement steps from the closed-form start: on a simulated session the median frame is within 0.01 deg
# of convergence, 1 % of frames (near-straight thumb, flat cost along the opposition) within ~1-4 deg;
# more steps do not change the error against the truth (measured 3, 5, 10) and cost ~20 ms each
THUMB_ITERATIONS = 3


def thumb_marker_model(personalised) -> tuple[tuple[float, float], tuple[float, float]]:
    """((roll MCP1, roll IP1), (slide MCP1, slide IP1)) of the thumb's joint markers: the personalised thumb
    MCP/IP fit's b_1, b_2 and s_1, s_2 (cor.planar.PlanarJointFit models the markers the same way: turned by
    b x the joint angle from the proximal segment, slid by s mm per rad), else (0.5, 0.5), (0, 0)."""
    fit = personalised.centres.thumb_fit                    # PlanarJointFit | None
    p = None if fit is None else fit.params_
    if p is not None and np.isfinite(p[[4, 7, 10, 11]]).all():
        return (float(p[4]), float(p[7])), (float(p[10]), float(p[11]))
    return (DEFAULT_ROLL, DEFAULT_ROLL), (DEFAULT_SLIDE, DEFAULT_SLIDE)


def model_for_kind(personalised, kind: str | None = None):
    """The right-hand model the finger IK of a trial of `kind` uses: with the MCP held (`pip_dip_fe`) the DIP-PIP
    coupling fitted to those trials (`personalised.coupling_held`), else the model's (free flexion)."""
    model = _right(personalised.model)
    if kind == "pip_dip_fe":
        for f, fit in personalised.coupling_held.items():
            model = model.with_finger(f, provenance=fit.provenance_, coupling=fit.curve_.ratio,
                                      coupling_curve=fit.curve_)
    return model


def ik_raw(markers, personalised, finger_method: str = "robust", static: dict | None = None,
           thumb_method: str = "refined", *, kind: str | None = None) -> dict:
    """{"finger": {f: (N,4)}, "thumb": (N,5)} rad, absolute model angles (NaN where markers are missing).
    static: ik_static's result (the priors' centres and the static marker noise), optional; kind: the trial's
    kind (its DIP-PIP coupling, `model_for_kind`)."""
    from handcal.hand_model import finger_ik, thumb_ik

    check_choice(finger_method, FINGER_METHODS, what="finger_method ")
    check_choice(thumb_method, THUMB_METHODS, what="thumb_method ")
    model = model_for_kind(personalised, kind)
    pts = hand_points(markers, personalised.frame, tuple(DIP_LABELS.values()) + THUMB_CHAIN)
    if finger_method == "closed":
        fq = {f: _finger_q(finger_ik, model, f, pts[DIP_LABELS[f]]) for f in FINGERS}
    else:
        from handcal.calibration.angles.ik_robust import estimate_fingers

        mm = {f: marker_model(personalised, f) for f in FINGERS}
        zeros = (static or {}).get("finger", {})
        if personalised.provenance.get("markers_are") == "joint_centres":
            zeros = straight_finger_centres(model, mm, zeros)
        est = estimate_fingers(model, {f: pts[DIP_LABELS[f]] for f in FINGERS}, mm, zeros,
                               (static or {}).get("noise_mm", {}), rate_hz=float(markers.rate_hz))
        fq = {f: est[f][0] for f in FINGERS}
    thumb_pts = tuple(pts[lab] for lab in THUMB_CHAIN)
    if thumb_method == "closed":
        tq = thumb_ik(model, *thumb_pts).q
    else:
        roll, slide = thumb_marker_model(personalised)
        tq = thumb_ik(model, *thumb_pts, roll=roll, slide=slide, iterations=THUMB_ITERATIONS).q
    return {"finger": fq, "thumb": tq}


def straight_finger_centres(model, marker_models: dict, zeros: dict) -> dict:
    """Joint centres: the finger IK's priors centred on the straight finger where the static pose is bent.
    The PIP prior's peak stands for the extended finger; on skin markers that is the static pose (the
    protocol's flat hand), but a hand-model export's static may hold the fingers bent, and then the peak
    at the static pose pulls every open-hand frame toward it. On joint centres the straight chain is where
    the DIP point is farthest from the MCP centre (`ReachCurve.p_star`, exact there): the peak moves there
    when it lies more than STATIC_BENT_DEG below the static pose. zeros {finger: (4,) rad} -> the same with
    the PIP entry moved."""
    from handcal.calibration.angles.chain_angles import STATIC_BENT_DEG
    from handcal.calibration.angles.ik_robust import cached_reach_curve

    out = {}
    for f, (roll, slide) in marker_models.items():
        z = np.array(zeros.get(f, np.zeros(4)), float)
        p_star = cached_reach_curve(model, f, roll, slide).p_star
        if p_star < -np.deg2rad(STATIC_BENT_DEG):
            z[2] = p_star
        out[f] = z
    return out


def _nearest_decided(decided: np.ndarray) -> np.ndarray:
    """(N,) index of the nearest frame (in time) where `decided` is True; -1 if there is none."""
    n = decided.size
    idx = np.arange(n)
    prev = np.where(decided, idx, -1)
    prev = np.maximum.accumulate(prev)
    nxt = np.where(decided, idx, n)
    nxt = np.minimum.accumulate(nxt[::-1])[::-1]
    d_prev = np.where(prev >= 0, idx - prev, np.iinfo(np.int64).max)
    d_next = np.where(nxt < n, nxt - idx, np.iinfo(np.int64).max)
    out = np.where(d_prev <= d_next, prev, nxt)
    out[(prev < 0) & (nxt >= n)] = -1
    return out


def _finger_q(finger_ik, model, finger, marker, tol_mm: float = 0.5):
    """Finger IK with the elbow branch chosen here. One DIP marker cannot tell PIP = p from PIP = 2 delta - p
    (delta: the marker's elevation above the middle phalanx) unless a joint limit rules one out: then the
    branch that reaches the marker (residual smaller by > tol_mm) is taken; in the ambiguous frames the
    branch of the nearest decided frame in time, and the lower (less flexed) one when none is decided."""
    up = finger_ik(model, finger, marker, branch="upper")
    lo = finger_ik(model, finger, marker, branch="lower")
    ru, rl = (np.nan_to_num(r.residual_mm, nan=np.inf) for r in (up, lo))
    dec_up = ru + tol_mm < rl
    dec_lo = rl + tol_mm < ru
    near = _nearest_decided(dec_up | dec_lo)
    use_up = np.where(dec_up | dec_lo, dec_up, np.where(near >= 0, dec_up[np.maximum(near, 0)], False))
    return np.where(use_up[:, None], up.q, lo.q)


def ik_static(static_markers, personalised, thumb_method: str = "refined") -> dict:
    """The zero of every IK angle. Where the personalised model took its marker offsets from the static
    trial, its q = 0 IS the static pose (the offsets are measured so), and the zero is 0: the IK of a
    straight finger is ambiguous (PIP p or 2 delta - p) and would only add noise. Elsewhere (anthropometric
    offsets) the zero is the median IK angle over the static trial."""
    raw = ik_raw(static_markers, personalised, finger_method="closed", thumb_method=thumb_method)
    med = lambda q: np.array([np.nanmedian(c) if np.isfinite(c).any() else 0.0 for c in q.T])
    prov = personalised.provenance
    finger = {f: (np.zeros(4) if str(prov.get(f"{f}.dip_marker_offset", "")).startswith("static markers") else med(q))
              for f, q in raw["finger"].items()}
    thumb_static = all(prov.get(f"thumb.{k}") == "static markers" for k in ("mcp1_offset", "ip1_offset", "tip1_offset"))
    return {"finger": finger, "thumb": np.zeros(5) if thumb_static else med(raw["thumb"]),
            "noise_mm": _static_noise(static_markers, personalised)}


def _static_noise(static_markers, personalised) -> dict:
    """{finger: mm} frame-to-frame noise of the DIP marker's distance from the MCP centre over the static trial
    (robust SD of the first differences / sqrt 2: tracker noise and tremor, not the slow drift; the estimator
    adds it to the skin-drift sigma)."""
    model = _right(personalised.model)
    pts = hand_points(static_markers, personalised.frame, tuple(DIP_LABELS.values()))
    out = {}
    for f in FINGERS:
        r = np.linalg.norm(pts[DIP_LABELS[f]] - model.fingers[f].mcp, axis=1)
        d = np.diff(r)
        d = d[np.isfinite(d)]
        out[f] = float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2)) if d.size > 2 else 0.0
    return out


def ik_trial(markers, personalised, static: dict, finger_method: str = "robust",
             thumb_method: str = "refined", *, kind: str | None = None) -> AngleTable:
    """AngleTable (degrees) of one trial by IK, relative to the static angles `static` (from ik_static);
    kind: the trial's kind (`model_for_kind`)."""
    from handcal.hand_model import to_spec_columns

    raw = ik_raw(markers, personalised, finger_method, static, thumb_method, kind=kind)
    fq = {f: q - static["finger"][f] for f, q in raw["finger"].items()}
    tq = raw["thumb"] - static["thumb"]
    cols = to_spec_columns(fq, tq)
    n = markers.n_frames
    values = np.stack([np.asarray(cols.get(c, np.full(n, np.nan)), float) for c in ANGLE_COLUMNS], 1)
    ff = filled_fractions(_ik_inputs_view(markers), ANGLE_COLUMNS, np.isfinite(values))
    return AngleTable(markers.time_s, ANGLE_COLUMNS, values, ff)


def _ik_inputs_view(markers):
    """The filled fraction of an IK column rests on its DIP marker (thumb: MCP1, IP1, TIP1): keep only those."""
    from handcal.devices.markers import MarkerData

    keep = [lab for lab in tuple(DIP_LABELS.values()) + THUMB_CHAIN if markers.has(lab)]
    return markers.subset(keep) if keep else MarkerData((), np.zeros((markers.n_frames, 0, 3)), markers.rate_hz)


__all__ = ["ik_raw", "ik_static", "ik_trial", "marker_model", "thumb_marker_model", "FINGER_METHODS",
           "THUMB_METHODS"]
