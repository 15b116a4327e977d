"""When the markers are the joint centres (`tracker.markers_are: joint_centres`, e.g. a tracker's hand-model
export): no marker depth, roll or slide, and the reference angles are the chain's own geometry.

    personalise_joint_centres(data, names, hl, pw, side) -> PersonalisedModel   centres = the points, lengths
                                                                             = median distances between them
    chain_raw(pts, static_pts, modes) -> {column: (N,) rad}                absolute angles of `docs/angles.md`
    chain_static(static, personalised, modes) -> {column: rad}             the static pose's (medians)
    chain_trial(markers, personalised, static, modes) -> AngleTable

Fingers: u1 = PIP - MCP, u2 = DIP - PIP, u3 = TIP - DIP (hand frame, MCP at its static place: it moves with
the dorsum); the flexion axis a = (-sin psi, cos psi, 0) of the finger's plane (azimuth psi, from the
points, `joint_centres.finger_axis`); MCP ab-ad = psi, MCP f-e = the in-plane elevation of u1, PIP and DIP
the in-plane angles u1 -> u2 and u2 -> u3 about a (+ flexion). Thumb: u = MCP1 - CMC1 (CMC1 at its
static place), v = IP1 - MCP1, d = TIP1 - IP1; CMC angles by `reference.thumb_cmc_angles`, MCP and IP the
angles u -> v, v -> d about the thumb's hinge axis (the normal of its chain, `joint_centres.thumb_axis`).
All relative to the static pose, as every angle.
"""
from __future__ import annotations

import numpy as np

from handcal.calibration.cor.planar import PlanarJointFit
from handcal.calibration.cor.fit_quality import FitQuality
from handcal.calibration.personalised.hand_frame import DorsumFrame
from handcal.calibration.personalised.joint_centres import CentreSet, finger_axis, lateral_offsets, thumb_axis
from handcal.calibration.personalised.personalised_model import IK_FINGER_LIMITS_DEG, PersonalisedModel, build_model
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.geometry import normalise
from handcal.hand_model.marker_labels import DIGIT_LABELS, FINGER_LABELS, THUMB_LABELS

Z = np.array([0.0, 0.0, 1.0])
STATIC_BENT_DEG = 2.0      # a static PIP/DIP flexion above this widens the IK's extension limits (noise below)
THUMB_PRIOR_MM2 = 20.0     # the chain's own normal wins once it bends a few degrees (joint centres: no skin noise)


def _in_plane(a, b, axis):
    """(N,) rad: the angle from a to b (N,3) about `axis` (N,3), both projected normal to it."""
    ax = normalise(axis)
    pa = a - ax * (a * ax).sum(-1, keepdims=True)
    pb = b - ax * (b * ax).sum(-1, keepdims=True)
    return np.arctan2((np.cross(pa, pb) * ax).sum(-1), (pa * pb).sum(-1))


def _seen_or(points, fallback) -> np.ndarray:
    """(N,3) points where finite, else the fixed `fallback` (3,)."""
    fb = np.broadcast_to(np.asarray(fallback, float), (1, 3))
    if points is None:
        return fb
    return np.where(np.isfinite(points).all(axis=1, keepdims=True), points, fb)


def _hinge(a, b, ref) -> np.ndarray:
    """(N,3) the normal of segments a, b (N,3) oriented along ref (N,3), pulled toward ref by THUMB_PRIOR_MM2
    (it wins only where the joint is nearly straight and the normal undefined)."""
    n = np.cross(a, b)
    n = np.where((n * ref).sum(-1, keepdims=True) < 0, -n, n)
    return normalise(n + THUMB_PRIOR_MM2 * normalise(ref))


def static_hinge(c, m, i, t) -> np.ndarray:
    """(3,) the thumb's static hinge axis: its chain's normal where bent, oriented with z x u0; z x u0 where
    the static thumb is nearly straight."""
    u0, v0, d0 = normalise(m - c), i - m, t - i
    guess = normalise(np.cross(Z, u0))
    nrm = np.cross(m - c, v0) + np.cross(v0, d0)
    if not np.isfinite(nrm).all() or np.linalg.norm(nrm) < 0.05 * np.linalg.norm(m - c) * np.linalg.norm(v0):
        return guess
    nrm = normalise(nrm)
    return nrm if nrm @ guess >= 0 else -nrm


def chain_raw(pts: dict, st: dict, modes: dict, centres: CentreSet) -> dict:
    """{column: (N,) rad} absolute angles from the points in the hand frame (pts {label: (N,3)}), with the
    static points st {label: (3,)} for the bases and axes."""
    from handcal.calibration.angles.reference import thumb_cmc_angles
    from handcal.hand_model.angles import finger_columns

    n = next(iter(pts.values())).shape[0]
    nan = np.full(n, np.nan)
    out = {}
    for f in FINGERS:
        mcp_l, pip_l, dip_l, tip_l = FINGER_LABELS[f]
        abad, mcp, pip, dip = finger_columns(f)
        base0 = np.asarray(centres.mcp[f], float)
        p, d, t = pts[pip_l], pts[dip_l], pts[tip_l]
        if modes.get(f) == "none" or not np.isfinite(base0).all():
            out.update({abad: nan, mcp: nan, pip: nan, dip: nan})
            continue
        # the joint centre itself where it was seen (angles then do not depend on the hand frame), its static
        # place in the hand frame where not
        base = _seen_or(pts.get(mcp_l), base0)
        axis = finger_axis(base0, p - base + base0, d - base + base0, t - base + base0, centres.lateral.get(f))
        e1 = np.cross(axis, Z)
        u1, u2, u3 = p - base, d - p, t - d
        out[abad] = np.where(np.isfinite(u1).all(1), np.arctan2(-axis[:, 0], axis[:, 1]), np.nan)
        out[mcp] = np.arctan2(-(u1 @ Z), (u1 * e1).sum(-1))
        out[pip] = _in_plane(u1, u2, axis)
        out[dip] = _in_plane(u2, u3, axis)
    c0 = np.asarray(centres.cmc, float) if centres.cmc is not None else np.full(3, np.nan)
    c = _seen_or(pts.get("CMC1"), c0)
    m, i, t = pts["MCP1"], pts["IP1"], pts["TIP1"]
    u = m - c
    out["_thumb_u"] = u
    if modes.get("thumb") == "chain" and centres.thumb_fit is not None:
        # each joint's hinge from its own two segments (a filled tip must not tilt the MCP's), the static
        # hinge swung with the thumb where the joint is nearly straight
        w_ref = thumb_axis(c0, c0 + u, c0 + 2 * u, c0 + 3 * u, centres.thumb_fit.axis_, centres.thumb_dir_static,
                           1.0)
        v, dd = i - m, t - i
        out["thumb_mcp_fe"] = _in_plane(u, v, _hinge(u, v, w_ref))
        out["thumb_ip_fe"] = _in_plane(v, dd, _hinge(v, dd, w_ref))
    else:
        out["thumb_mcp_fe"] = out["thumb_ip_fe"] = nan
    u0 = st.get("_thumb_u0")
    if u0 is not None and np.isfinite(u0).all() and modes.get("thumb") != "none":
        out["thumb_cmc_fe"], out["thumb_cmc_abad"] = thumb_cmc_angles(u, u0, c0, centres.mcp["ring"])
    else:
        out["thumb_cmc_fe"] = out["thumb_cmc_abad"] = nan
    return out


def _hand_points(markers, frame) -> dict:
    from handcal.calibration.angles.reference import hand_points

    return hand_points(markers, frame, DIGIT_LABELS)


def chain_static(static, personalised, modes) -> dict:
    """{column: rad} medians of the static trial's absolute angles, plus '_thumb_u0'."""
    pts = _hand_points(static, personalised.frame)
    raw = chain_raw(pts, {}, modes, personalised.centres)
    ref = {k: float(np.nanmedian(v)) if np.isfinite(v).any() else np.nan for k, v in raw.items()
           if not k.startswith("_")}
    u = raw["_thumb_u"]
    ref["_thumb_u0"] = normalise(np.nanmedian(u, axis=0)) if np.isfinite(u).all(1).any() else np.full(3, np.nan)
    return ref


def chain_trial(markers, personalised, static: dict, modes):
    """AngleTable (degrees) of one trial on joint centres (right hand: mirrored already for a left one)."""
    from handcal.calibration.angles.reference import assemble

    pts = _hand_points(markers, personalised.frame)
    raw = chain_raw(pts, static, modes, personalised.centres)
    return assemble(raw, static, markers.time_s, markers)


def _fixed_fit(lengths, axis, ref) -> PlanarJointFit:
    """A PlanarJointFit that says: the 'markers' are the joint centres (no depth, roll, slide); the third
    point is the digit's tip at the end of the distal segment."""
    fit = PlanarJointFit(l_init=lengths, d_init=(0.0, 0.0, 0.0))
    fit.params_ = np.array([lengths[0], lengths[1], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, lengths[2], 0.0, 0.0, 0.0])
    fit.params_sd_ = np.zeros(12)
    fit.axis_ = normalise(np.asarray(axis, float))
    fit.ref_ = np.asarray(ref, float)
    fit.lengths_ = {"proximal_mm": float(lengths[0]), "middle_mm": float(lengths[1]), "distal_mm": float(lengths[2])}
    fit.quality_ = FitQuality(0.0, 0.0, 0.0, 0, True, "joint centres: lengths measured between the points")
    return fit


def static_relative_limits(bent: dict) -> tuple[dict, str]:
    """The IK's finger limits (degrees, relative to the static pose as every angle) for joint centres whose
    static pose is itself bent: bent {"pip": [rad per finger], "dip": [...]} the static PIP and DIP flexion
    measured between the points. The anatomical extension limit lies that much further below the static
    pose, so the lower PIP and DIP limits move down by the largest static flexion (the limits are shared by
    the fingers; never narrowed). Without it the straight finger lies outside the limits, r(PIP) has one
    branch only and every frame more extended than the limit is clipped to it. -> (limits, a note or '')"""
    out = {k: tuple(v) for k, v in IK_FINGER_LIMITS_DEG.items()}
    said = []
    for joint in ("pip", "dip"):
        vals = [v for v in bent.get(joint, ()) if np.isfinite(v)]
        flex = max(0.0, float(np.rad2deg(max(vals)))) if vals else 0.0
        if flex > STATIC_BENT_DEG:
            lo, hi = out[joint]
            out[joint] = (lo - flex, hi)
            said.append(f"{joint.upper()} up to {flex:.0f}°")
    note = ("static pose: the fingers are bent (" + ", ".join(said) + " between the joint centres); the inverse "
            "kinematics allows that much more extension below it") if said else ""
    return out, note


def _median_length(a, b) -> float:
    d = np.linalg.norm(b - a, axis=-1)
    d = d[np.isfinite(d)]
    return float(np.median(d)) if d.size else np.nan


def personalise_joint_centres(data: dict, names: dict, hl: float, pw: float, side: str):
    """PersonalisedModel from joint-centre points: the hand frame (no marker depth), MCP and CMC centres
    the static points, segment lengths the median distances between successive points over every trial."""
    from handcal.hand_model import HandModel, JointLimits

    static = data["static"]
    frame = DorsumFrame.fit(static, hl, 0.0)
    model = HandModel.anthropometric(hl, pw, "right")
    st = dict(zip(DIGIT_LABELS, frame.static_points(static, DIGIT_LABELS)))
    allm = [m for m in data.values() if m is not None]
    pts = {lab: np.concatenate([_hand_points(m, frame)[lab] for m in allm]) for lab in DIGIT_LABELS}
    centres = CentreSet(mcp={})
    prov, notes, quality = {}, [], {}
    src = f"joint centres ({', '.join(names.values())})"
    lengths = {}
    bent = {"pip": [], "dip": []}       # the static pose's own PIP and DIP flexion, rad (exact on joint centres)
    for f in FINGERS:
        mcp_l, pip_l, dip_l, tip_l = FINGER_LABELS[f]
        base = st[mcp_l] if np.isfinite(st[mcp_l]).all() else model.fingers[f].mcp.copy()
        centres.mcp[f] = base
        prov[f"{f}.mcp"] = src if np.isfinite(st[mcp_l]).all() else "anthropometric"
        L = np.array([_median_length(base, pts[pip_l]), _median_length(pts[pip_l], pts[dip_l]),
                      _median_length(pts[dip_l], pts[tip_l])])
        anth = np.asarray(model.fingers[f].lengths, float)
        known = np.isfinite(L)
        L = np.where(known, L, anth)
        lengths[f] = L
        st3 = np.stack([st[pip_l], st[dip_l], st[tip_l]])
        centres.lateral[f] = lateral_offsets(base, st3) if np.isfinite(st3).all() else np.zeros(3)
        axis = finger_axis(base, st3[None, 0], st3[None, 1], st3[None, 2], centres.lateral[f])[0]
        if np.isfinite(axis).all():
            u1, u2, u3 = st3[None, 0] - base, st3[None, 1] - st3[None, 0], st3[None, 2] - st3[None, 1]
            bent["pip"].append(float(_in_plane(u1, u2, axis[None])[0]))
            bent["dip"].append(float(_in_plane(u2, u3, axis[None])[0]))
        centres.finger_fits[f] = _fixed_fit(L, axis if np.isfinite(axis).all() else (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
        prov[f"{f}.pip_dip"] = src if known[:2].all() else "anthropometric"
        if not known.all():
            notes.append(f"{f}: segment lengths not measurable from the points "
                         f"({', '.join(n for n, k in zip(('proximal', 'middle', 'distal'), known) if not k)}); "
                         "anthropometric used")
    c, m, i, t = (st[lab] for lab in THUMB_LABELS)
    centres.cmc = c if np.isfinite(c).all() else model.thumb.cmc.copy()
    prov["thumb.cmc"] = src if np.isfinite(c).all() else "anthropometric"
    tl = np.array([_median_length(centres.cmc, pts["MCP1"]), _median_length(pts["MCP1"], pts["IP1"]),
                   _median_length(pts["IP1"], pts["TIP1"])])
    tknown = np.isfinite(tl)
    tl = np.where(tknown, tl, np.asarray(model.thumb.lengths, float))
    centres.thumb_dir_static = normalise(m - centres.cmc) if np.isfinite(m).all() else model.thumb.u0.copy()
    hinge = static_hinge(centres.cmc, m, i, t) if np.isfinite(np.stack([m, i, t])).all() else \
        normalise(np.cross(Z, centres.thumb_dir_static))
    centres.thumb_fit = _fixed_fit(tl, hinge, centres.thumb_dir_static)
    prov["thumb.mcp_ip"] = src if tknown[:2].all() else "anthropometric"
    model, mprov, table = build_model(model, centres, st, prov)
    for f in FINGERS:
        # the centres are the points (build_model takes only fitted centres): the IK measures from them
        model = model.with_finger(f, provenance=prov[f"{f}.pip_dip"], lengths=lengths[f], mcp=centres.mcp[f])
        for seg, k in (("proximal", 0), ("middle", 1), ("distal", 2)):
            table[f][seg]["cor"] = None
            table[f][seg]["markers"] = float(lengths[f][k])
    model = model.with_thumb(provenance=prov["thumb.mcp_ip"], lengths=tl, cmc=centres.cmc)
    for seg, k in (("metacarpal", 0), ("proximal", 1), ("distal", 2)):
        table["thumb"][seg]["cor"] = None
        table["thumb"][seg]["markers"] = float(tl[k])
    prov.update(mprov)
    prov["markers_are"] = "joint_centres"
    limits, widened = static_relative_limits(bent)
    model = model.with_limits(JointLimits.from_degrees(finger=limits))
    if widened:
        notes.append(widened)
    if side == "left":
        model = model.with_side("left")
    return PersonalisedModel(model, centres, frame, quality, prov, tuple(notes), table)
