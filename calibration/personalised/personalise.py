"""The personalised hand model: centres of rotation from the calibration trials, marker offsets from the
static trial, anthropometry for whatever could not be measured (each quantity says where it came from).

    personalise(source, hand_length_mm=None, palm_width_mm=None, side=None) -> PersonalisedModel

`source`: a `Session` (its non-validation trials are loaded) or {kind: MarkerData | [MarkerData, ...]}.
Kinds used: static (required), mcp_fe (MCP centres), abad (where on its flexion axis each MCP centre lies,
for fingers that spread at least 10 deg; else the static MCP marker decides), pip_dip_fe joined with flexion
(PIP/DIP centres, phalanx lengths: `CHAIN_KINDS`), thumb_circumduction and abad (CMC centre), thumb_mcp_ip_fe (thumb MCP/IP centres and lengths);
static, mcp_fe, pip_dip_fe, abad and flexion together: the finger planes (MCP centres' sideways position,
the markers' lateral offsets, `joint_centres.fit_finger_plane`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from handcal.calibration.cor.invariant_point import InvariantPointFit
from handcal.calibration.cor.planar import PlanarJointFit
from handcal.calibration.cor.sphere import SphereFit, takes_as_markers
from handcal.calibration.personalised.coupling_fit import fit_finger, fitted_on
from handcal.calibration.personalised.hand_frame import DorsumFrame, to_hand
from handcal.calibration.personalised.joint_centres import CentreSet, finger_axis, fit_finger_plane, lateral_offsets
from handcal.calibration.personalised.personalised_model import (FINGER_DEPTHS, IK_FINGER_LIMITS_DEG, MCP_MARKER_DEPTH, THUMB_DEPTHS,
                                           PersonalisedModel, build_model, default_planar)
from handcal.core.progress import check_cancel
from handcal.core.errors import InputError
from handcal.devices.markers import MarkerData
from handcal.core.trial_kinds import (CHAIN_KINDS, COUPLING_KINDS, COUPLING_SOURCES, EXTENDED_KINDS, FINGER_REST_KINDS,
                                      FIT_KINDS, PLANE_KINDS, ZERO_KINDS)
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.geometry import normalise
from handcal.hand_model.marker_labels import FINGER_LABELS, THUMB_LABELS



def _concat(items) -> MarkerData | None:
    items = [m for m in (items if isinstance(items, (list, tuple)) else [items]) if m is not None]
    if not items:
        return None
    if len(items) == 1:
        return items[0]
    labels = items[0].labels
    pts = np.concatenate([np.stack([m.get(lab) for lab in labels], 1) for m in items])
    return MarkerData(labels, pts, items[0].rate_hz, source="+".join(m.source for m in items))


def _names(items) -> str:
    items = items if isinstance(items, (list, tuple)) else [items]
    return ", ".join(m.source or "?" for m in items if m is not None)


def _load(source, hand_length_mm, palm_width_mm, side, markers=None):
    """-> ({kind: MarkerData}, {kind: 'trial names'}, hl, pw, side, per_trial (`_per_trial`)). markers: see personalise."""
    from handcal.core.records import Session

    if isinstance(source, Session):
        from handcal.devices.files.session_io import load_trial_markers

        sub = source.subject
        hl = sub.hand_length_mm if hand_length_mm is None else hand_length_mm
        pw = sub.palm_width_mm if palm_width_mm is None else palm_width_mm
        side = sub.side if side is None else side
        data, names, trial_names = {}, {}, {}
        for kind in FIT_KINDS:
            trials = [t for t in source.of_kind(kind, validation=False) if t.markers]
            if not trials:
                continue
            data[kind] = [markers[t.name] if markers is not None and t.name in markers else
                          load_trial_markers(source, t) for t in trials]
            names[kind] = ", ".join(t.name for t in trials)
            trial_names[kind] = [t.name for t in trials]
        if "static" not in data:
            raise InputError(f"{source.path / 'session.json' if source.path else 'session.json'}: trials",
                             "no trial of kind 'static' with markers (expected one, for the hand frame and the zero pose)")
    else:
        data = {k: v for k, v in dict(source).items()}
        names = {k: _names(v) for k, v in data.items()}
        trial_names = {}
        hl, pw, side = hand_length_mm, palm_width_mm, side or "right"
        if hl is None or pw is None:
            raise ValueError("personalise: hand_length_mm and palm_width_mm are needed without a Session")
        if data.get("static") is None:
            raise InputError("session.json: trials", "no trial of kind 'static' (expected one, for the hand frame)")
    merged = {k: _concat(v) for k, v in data.items()}
    if side == "left":
        merged = {k: (m.mirrored() if m is not None else None) for k, m in merged.items()}
    return merged, names, float(hl), float(pw), side, _per_trial(data, trial_names, side)


def _per_trial(data, trial_names, side) -> dict:
    """{kind: [(trial name, MarkerData right-hand)]} of the kinds the coupling fit reads (COUPLING_KINDS) and
    of those its zero reads (FINGER_REST_KINDS)."""
    out = {}
    for kind in dict.fromkeys(COUPLING_KINDS + FINGER_REST_KINDS):
        items = data.get(kind)
        items = [m for m in (items if isinstance(items, (list, tuple)) else [items]) if m is not None]
        given = trial_names.get(kind, [])
        out[kind] = [(given[i] if i < len(given) else (m.source.rsplit(".", 1)[0] or f"{kind} {i + 1}"),
                      m.mirrored() if side == "left" else m) for i, m in enumerate(items)]
    return out


def _hand_points(frame: DorsumFrame, markers: MarkerData, labels) -> dict:
    r, t = frame.poses(markers)
    pts = to_hand(np.stack([markers.get(lab) for lab in labels], 1), r, t)
    return {lab: pts[:, i] for i, lab in enumerate(labels)}


def personalise(source, hand_length_mm=None, palm_width_mm=None, side=None, progress=None,
                cancel=None, markers_are: str | None = None, *, markers=None) -> PersonalisedModel:
    """Fit every centre of rotation the trials allow and build the personalised HandModel (see module doc).
    markers_are "joint_centres" (default: the session's tracker.markers_are, else skin): the points are the
    joint centres themselves (`handcal.calibration.angles.chain_angles.personalise_joint_centres`).
    markers: with a Session, optional {trial name: MarkerData} already read, used instead of the files.

    The steps, in order (each a function below, filling one `_Fitting`): `_fitting` (hand frame, static
    markers, anthropometric start), `_mcp_centres` (mcp_fe, abad), `_finger_planes` (static lateral offsets,
    then every plane trial), `_pip_dip_centres` (pip_dip_fe), `_cmc_centre` (thumb_circumduction),
    `_thumb_mcp_ip_centres` (thumb_mcp_ip_fe), `_personalised_model` (the model, its coupling and marker reach)."""
    say = progress or (lambda f, m: None)
    data, names, hl, pw, side, per_trial = _load(source, hand_length_mm, palm_width_mm, side, markers)
    if markers_are is None:
        from handcal.core.records import Session

        stated = source.tracker.markers_are if isinstance(source, Session) else None   # a {kind: markers} dict states none
        markers_are = stated or "skin"
    if markers_are == "joint_centres":
        from handcal.calibration.angles.chain_angles import personalise_joint_centres

        return _with_coupling(personalise_joint_centres(data, names, hl, pw, side), per_trial, "joint_centres")

    def stop():
        check_cancel(cancel)

    fitting = _fitting(data, names, hl, pw)
    say(0.05, "MCP centres")
    _mcp_centres(fitting, data)
    stop()
    _finger_planes(fitting, data)
    say(0.3, "PIP and DIP centres")
    _pip_dip_centres(fitting, data, stop)
    say(0.6, "thumb CMC centre")
    _cmc_centre(fitting, data)
    stop()
    say(0.75, "thumb MCP and IP centres")
    _thumb_mcp_ip_centres(fitting, data)
    stop()
    pers = _personalised_model(fitting, per_trial, say)
    say(1.0, "done")
    if side == "left":
        pers.model = pers.model.with_side("left")
    return pers


@dataclass
class _Fitting:
    """What `personalise`'s steps fill, right-hand hand frame (mm): model, the anthropometric HandModel (the
    start, and what stays where a trial is missing); frame, the static trial's DorsumFrame; st_hand {label:
    (3,)} the static markers' median positions; names {kind: 'trial names'} (for provenance); centres, the
    CentreSet being fitted; quality {quantity: FitQuality}; prov {quantity: where it came from}; notes
    [skipped or uncertain steps, plain words]."""
    model: object
    frame: DorsumFrame
    st_hand: dict
    names: dict
    centres: CentreSet
    quality: dict = field(default_factory=dict)
    prov: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    def src(self, *kinds: str) -> str:
        """Provenance of a quantity fitted to the trials of `kinds`."""
        return f"centre-of-rotation ({', '.join(self.names.get(k, k) for k in kinds)})"


_ALL_LABELS = tuple(lab for f in FINGERS for lab in FINGER_LABELS[f]) + THUMB_LABELS


def _fitting(data: dict, names: dict, hl: float, pw: float) -> _Fitting:
    """The start: the anthropometric right hand of hand length hl and palm width pw (mm), the static trial's
    hand frame and median markers in it, anthropometric MCP centres."""
    from handcal.hand_model import HandModel

    model = HandModel.anthropometric(hl, pw, "right")
    static = data["static"]
    frame = DorsumFrame.fit(static, hl, MCP_MARKER_DEPTH)
    st_hand = dict(zip(_ALL_LABELS, frame.static_points(static, _ALL_LABELS)))
    fitting = _Fitting(model, frame, st_hand, names, CentreSet(mcp={f: model.fingers[f].mcp.copy() for f in FINGERS}))
    for f in FINGERS:
        fitting.prov[f"{f}.mcp"] = "anthropometric"
    return fitting


def _mcp_centres(fitting: _Fitting, data: dict) -> None:
    """Each finger's MCP centre (3,) mm from the mcp_fe trial (`InvariantPointFit` of its PIP, DIP, TIP
    markers, each at a distance that may drift slowly over the take, prior 11 mm below the static MCP
    marker), placed along its flexion axis by the abad trial where there is one; kept anthropometric where the fit saw fewer than 10 frames."""
    centres, prov, notes = fitting.centres, fitting.prov, fitting.notes
    mcp_trial = data.get("mcp_fe")
    if mcp_trial is None:
        notes.append("skipped MCP centres: no mcp_fe trial; anthropometric MCP centres used")
        return
    pts = _hand_points(fitting.frame, mcp_trial, _ALL_LABELS)
    # the ab-ad trial (extended fingers turning about the dorsal axis) shows where along the flexion axis
    # the centre lies, which flexion alone leaves to the prior
    abad_trial = data.get("abad")
    more = _hand_points(fitting.frame, abad_trial, _ALL_LABELS) if abad_trial is not None else None
    for f in FINGERS:
        mcp_l, pip_l, dip_l, tip_l = FINGER_LABELS[f]
        prior = fitting.st_hand[mcp_l] - MCP_MARKER_DEPTH * np.array([0.0, 0.0, 1.0])
        if not np.isfinite(prior).all():
            prior = fitting.model.fingers[f].mcp
        # the markers' distances from the centre may drift over the take, as the skin under them does
        fit = InvariantPointFit().fit(pts[pip_l], pts[dip_l], pts[tip_l], prior, time_s=mcp_trial.time_s)
        if more is not None and fit.refine_along(more[pip_l], more[dip_l], more[tip_l], (0.0, 1.0, 0.0)):
            prov[f"{f}.mcp_lateral"] = fitting.src("abad")
        fitting.quality[f"{f}.mcp"] = fit.quality_
        if np.isfinite(fit.centre_).all() and fit.quality_.n_frames >= 10:
            centres.mcp[f] = fit.centre_
            prov[f"{f}.mcp"] = fitting.src("mcp_fe")
            if not fit.quality_.ok:
                notes.append(f"{f} MCP centre is uncertain: {fit.quality_.reason}")
        else:
            notes.append(f"skipped {f} MCP centre: its markers were not seen in mcp_fe; anthropometric used")


def _finger_planes(fitting: _Fitting, data: dict) -> None:
    """Each finger's lateral marker offsets (3,) mm (PIP, DIP, TIP) from the static markers, then the finger
    planes over every plane trial (static, mcp_fe, pip_dip_fe, abad, flexion): where across the hand each MCP
    centre lies and the markers' lateral offsets from the plane (the static pose alone cannot tell them from
    the plane's azimuth; `fit_finger_plane`)."""
    centres, st_hand = fitting.centres, fitting.st_hand
    for f in FINGERS:
        st3 = np.stack([st_hand[lab] for lab in FINGER_LABELS[f][1:]])
        centres.lateral[f] = lateral_offsets(centres.mcp[f], st3) if np.isfinite(st3).all() else np.zeros(3)
    plane_kinds = [k for k in PLANE_KINDS if data.get(k) is not None]
    plane_pts = [_hand_points(fitting.frame, data[k], _ALL_LABELS) for k in plane_kinds]
    for f in FINGERS:
        m = np.concatenate([np.stack([p[lab] for lab in FINGER_LABELS[f][1:]], 1) for p in plane_pts])
        base, lat = fit_finger_plane(centres.mcp[f], centres.lateral[f], m)
        moved = not (np.allclose(base, centres.mcp[f]) and np.allclose(lat, centres.lateral[f]))
        if np.isfinite(base).all() and np.isfinite(lat).all() and moved:
            centres.mcp[f], centres.lateral[f] = base, lat
            fitting.prov[f"{f}.mcp_lateral"] = \
                f"finger planes ({', '.join(fitting.names.get(k, k) for k in plane_kinds)})"


def _pip_dip_centres(fitting: _Fitting, data: dict, stop) -> None:
    """Each finger's PIP/DIP fit (`PlanarJointFit`: phalanx lengths mm, marker depths, the flexion axis) from
    the pip_dip_fe trial joined with the other CHAIN_KINDS takes the session has (flexion), about the
    MCP centre found so far; `stop()` (cancel) after each finger. A finger without a fit (no pip_dip_fe trial,
    fewer than 10 frames) gets a default planar model (anthropometric lengths, default depths)."""
    centres, st_hand, prov, notes = fitting.centres, fitting.st_hand, fitting.prov, fitting.notes
    kinds = [k for k in CHAIN_KINDS if data.get(k) is not None] if data.get(CHAIN_KINDS[0]) is not None else []
    pd_trial = _concat([data[k] for k in kinds]) if kinds else None
    pd_pts = _hand_points(fitting.frame, pd_trial, _ALL_LABELS) if pd_trial is not None else None
    source = fitting.src(*kinds)
    if pd_trial is None:
        notes.append("skipped PIP/DIP centres: no pip_dip_fe trial; anthropometric phalanx lengths used")
    for f in FINGERS:
        if pd_pts is None:
            break
        _, pip_l, dip_l, tip_l = FINGER_LABELS[f]
        base = centres.mcp[f]
        m1, m2, m3 = pd_pts[pip_l], pd_pts[dip_l], pd_pts[tip_l]
        g = fitting.model.fingers[f]
        fit = PlanarJointFit(l_init=g.lengths, d_init=FINGER_DEPTHS)
        st3 = np.stack([st_hand[pip_l], st_hand[dip_l], st_hand[tip_l]])
        lat = centres.lateral.get(f)
        fit.fit(base, m1, m2, m3, axis=finger_axis(base, m1, m2, m3, lat), ref=np.array([1.0, 0.0, 0.0]),
                static=st3 if np.isfinite(st3).all() else None)
        fitting.quality[f"{f}.pip_dip"] = fit.quality_
        if fit.quality_.n_frames >= 10 and np.isfinite(fit.params_).all():
            centres.finger_fits[f] = fit
            prov[f"{f}.pip_dip"] = source
            if not fit.quality_.ok:
                notes.append(f"{f} PIP/DIP centres are uncertain: {fit.quality_.reason}")
        else:
            notes.append(f"skipped {f} PIP/DIP centres: its markers were not seen in {', '.join(kinds)}")
        stop()
    for f in FINGERS:
        if f not in centres.finger_fits:
            centres.finger_fits[f] = default_planar(fitting.model.fingers[f].lengths, FINGER_DEPTHS, (0.0, 1.0, 0.0))
            prov.setdefault(f"{f}.pip_dip", "anthropometric")


CMC_TAKES = ("thumb_circumduction", "abad")    # the takes in which the straight thumb turns about its CMC
# one direction histogram over two takes of different shapes weights up the circumduction's rare directions
# and their drift: unweighted, the pooled centre was closer to the truth on 7 of 10 simulated sessions
# (1.34 against 1.59 mm RMS; five subjects x two levels)
CMC_WEIGHTED = False


def _cmc_centre(fitting: _Fitting, data: dict) -> None:
    """The thumb's CMC centre (3,) mm: a sphere fit (`SphereFit`) to the thumb markers of the
    thumb_circumduction trial pooled with those of the abad trial (CMC_TAKES; each take's markers their own
    radii, `takes_as_markers`), else anthropometric.

    The circumduction alone circles the straight thumb on a cone of 20-25 deg: a centre moved along the cone's
    axis changes every marker's distance by nearly the same amount, which a marker's own radius absorbs, so
    the markers' slow skin drift sets the centre 0.3-4 mm off, mostly along the metacarpal (and the CMC
    angles' gain some 5-10 % off; `docs/error-budget.md`, "The thumb, traced"). The abad take swings the
    same straight thumb 40-48 deg in the plane that holds the metacarpal: its arc's curvature fixes the
    distance along it. Measured (five subjects x two levels): 2.66 -> 1.34 mm RMS from the true centre, worse
    on 3 of the 10 sessions (0.66 -> 1.77, 1.42 -> 1.71, 0.32 -> 0.50 mm)."""
    centres, notes = fitting.centres, fitting.notes
    centres.cmc = fitting.model.thumb.cmc.copy()
    fitting.prov["thumb.cmc"] = "anthropometric"
    if data.get(CMC_TAKES[0]) is None:
        notes.append("skipped thumb CMC centre: no thumb_circumduction trial; anthropometric CMC used")
        return
    kinds = [k for k in CMC_TAKES if data.get(k) is not None]
    takes = []
    for kind in kinds:
        pts = _hand_points(fitting.frame, data[kind], THUMB_LABELS)
        takes.append(np.stack([pts[lab] for lab in THUMB_LABELS], 1))
    sf = SphereFit(weighted=CMC_WEIGHTED).fit(takes_as_markers(takes))
    fitting.quality["thumb.cmc"] = sf.quality_
    if np.isfinite(sf.centre_).all():
        centres.cmc = sf.centre_
        fitting.prov["thumb.cmc"] = "centre-of-rotation (" + ", ".join(fitting.names.get(k, k) for k in kinds) + ")"
        if not sf.quality_.ok:
            notes.append(f"thumb CMC centre is uncertain: {sf.quality_.reason}")
    else:
        notes.append("skipped thumb CMC centre: thumb markers not seen in thumb_circumduction")


def _thumb_mcp_ip_centres(fitting: _Fitting, data: dict) -> None:
    """The thumb's static direction (unit (3,), CMC centre -> static MCP1 marker, else the model's) and its
    MCP/IP fit (`PlanarJointFit` about the CMC centre: lengths mm, depths, axis) from the thumb_mcp_ip_fe
    trial; without one (or fewer than 10 frames) a default planar model whose axis is across the static
    direction."""
    centres, st_hand, prov, notes = fitting.centres, fitting.st_hand, fitting.prov, fitting.notes
    tl = fitting.model.thumb.lengths
    st_t = np.stack([st_hand[lab] for lab in THUMB_LABELS[1:]])
    if np.isfinite(st_t[0]).all():
        centres.thumb_dir_static = normalise(st_t[0] - centres.cmc)
    else:
        centres.thumb_dir_static = fitting.model.thumb.u0.copy()
    tfe = data.get("thumb_mcp_ip_fe")
    tfit = None
    if tfe is None:
        notes.append("skipped thumb MCP/IP centres: no thumb_mcp_ip_fe trial; anthropometric thumb lengths used")
    else:
        pts = _hand_points(fitting.frame, tfe, THUMB_LABELS)
        tfit = PlanarJointFit(l_init=tl, d_init=THUMB_DEPTHS).fit(
            centres.cmc, pts["MCP1"], pts["IP1"], pts["TIP1"], static=st_t if np.isfinite(st_t).all() else None)
        fitting.quality["thumb.mcp_ip"] = tfit.quality_
        if tfit.quality_.n_frames >= 10 and np.isfinite(tfit.params_).all() and np.isfinite(tfit.axis_).all():
            prov["thumb.mcp_ip"] = fitting.src("thumb_mcp_ip_fe")
            if not tfit.quality_.ok:
                notes.append(f"thumb MCP/IP centres are uncertain: {tfit.quality_.reason}")
        else:
            notes.append("skipped thumb MCP/IP centres: thumb markers not seen in thumb_mcp_ip_fe")
            tfit = None
    if tfit is None:
        w_guess = normalise(np.cross(centres.thumb_dir_static, -np.array([0.0, 0.0, 1.0])))
        tfit = default_planar(tl, THUMB_DEPTHS, w_guess)
        prov.setdefault("thumb.mcp_ip", "anthropometric")
    centres.thumb_fit = tfit


def _personalised_model(fitting: _Fitting, per_trial: dict, say) -> PersonalisedModel:
    """The right-hand PersonalisedModel from the fitted centres: `build_model` (centres, lengths, static marker
    offsets), the IK's finger limits (IK_FINGER_LIMITS_DEG), the DIP-PIP coupling (`_with_coupling`) and the DIP
    markers' averaged reach (`_with_averaged_marker_reach`)."""
    from handcal.hand_model import JointLimits

    say(0.9, "personalised model")
    model, mprov, lengths_table = build_model(fitting.model, fitting.centres, fitting.st_hand, fitting.prov)
    # angles are relative to the static pose, which may itself be slightly flexed: let the IK reach a little
    # hyperextension instead of clamping at 0 and jumping to the other elbow branch
    model = model.with_limits(JointLimits.from_degrees(finger=IK_FINGER_LIMITS_DEG))
    fitting.prov.update(mprov)
    say(0.95, "DIP-PIP coupling")
    pers = PersonalisedModel(model, fitting.centres, fitting.frame, fitting.quality, fitting.prov,
                             tuple(fitting.notes), lengths_table)
    pers = _with_coupling(pers, per_trial)
    return _with_averaged_marker_reach(pers, per_trial)


def _with_averaged_marker_reach(pers: "PersonalisedModel", per_trial: dict) -> "PersonalisedModel":
    """Each DIP marker's static offset moved along the line from the MCP centre so that its distance from the
    centre is the mean of the per-trial medians over the static, mcp_fe and abad trials (PIP and DIP extended:
    the distance does not depend on the MCP or ab-ad angle), not the static trial's alone: the marker drifts
    by about half a millimetre between trials, and near extension the one-marker IK reads PIP from that
    distance (as the reference method averages its PIP/DIP zero over the same trials)."""
    from handcal.hand_model.marker_labels import DIP_LABELS
    from handcal.calibration.angles.reference import hand_points

    trials = [m for k in ZERO_KINDS for _, m in per_trial.get(k, [])]
    if len(trials) < 2:
        return pers
    model = pers.model
    meds = {f: [] for f in FINGERS}
    for m in trials:
        pts = hand_points(m, pers.frame, tuple(DIP_LABELS.values()))
        for f in FINGERS:
            r = np.linalg.norm(pts[DIP_LABELS[f]] - model.fingers[f].mcp, axis=1)
            r = r[np.isfinite(r)]
            if r.size >= 30:
                meds[f].append(float(np.median(r)))
    for f in FINGERS:
        g = model.fingers[f]
        if len(meds[f]) < 2 or not str(pers.provenance.get(f"{f}.dip_marker_offset", "")).startswith("static markers"):
            continue
        B, L1 = g.base_rotation, g.lengths[0]
        v = B @ (np.array([L1, 0.0, 0.0]) + g.dip_marker_offset)       # MCP centre -> marker at q = 0
        moved = v * (float(np.mean(meds[f])) / float(np.linalg.norm(v)))
        model = model.with_finger(f, provenance="static markers, distance averaged over static, mcp_fe, abad",
                                  dip_marker_offset=B.T @ moved - np.array([L1, 0.0, 0.0]))
        pers.provenance[f"{f}.dip_marker_offset"] = "static markers, distance averaged over static, mcp_fe, abad"
    pers.model = model
    return pers


def _with_coupling(pers: "PersonalisedModel", per_trial: dict, markers_are: str = "skin") -> "PersonalisedModel":
    """The DIP-PIP coupling of every finger fitted to the reference angles of the flexion trials (else
    pip_dip_fe, else the paper's; `handcal.calibration.personalised.coupling_fit`; on joint centres the chain's angles), written into
    the model, provenance and notes."""
    static = per_trial["static"][0][1] if per_trial.get("static") else None
    sources = {k: per_trial.get(k, []) for k in COUPLING_SOURCES}
    if static is None:
        sources = {}
    ext = [item for k in EXTENDED_KINDS for item in per_trial.get(k, [])]
    rest = [m for k in FINGER_REST_KINDS for _, m in per_trial.get(k, [])[1 if k == "static" else 0:]]
    fits, held, points = session_coupling(pers, static, ext, sources, markers_are, rest)
    model, notes = pers.model, list(pers.notes)
    for f, fit in fits.items():
        model = model.with_finger(f, provenance=fit.provenance_, coupling=fit.curve_.ratio, coupling_curve=fit.curve_)
        pers.provenance[f"{f}.coupling"] = fit.provenance_
        notes += list(fit.notes_)
    pers.model, pers.notes = model, tuple(notes)
    pers.coupling, pers.coupling_held, pers.coupling_points = fits, held, points
    return pers


def session_coupling(personalised, static, extended=(), sources=None, markers_are: str = "skin", rest=()
                     ) -> tuple[dict, dict, dict]:
    """({finger: CouplingFit}, {finger: CouplingFit of pip_dip_fe alone (MCP held), where there is one},
    {finger: (pip_deg, dip_deg, source)} the points of the first) from the reference
    angles (`handcal.calibration.angles.reference`; on joint centres the chain's geometry, `handcal.calibration.angles.chain_angles`) of
    the trials in `sources` {"flexion" | "pip_dip_fe": [(name, MarkerData)]} (right-hand MarkerData), zeroed
    as `trial_angles` zeroes them (static plus the extended trials `extended` [(name, MarkerData)], mcp_fe
    and abad, which also score every curve at PIP's zero; the fingers' MCP f-e also over `rest` [MarkerData], the
    takes of FINGER_REST_KINDS besides the static), on the digits the static trial shows
    (`handcal.calibration.angles.determinacy.digit_modes`).
    On skin markers the zero and the tables are left on `personalised` (`reference_zero`,
    `reference_tables` {name: AngleTable}) so that `trial_angles` does not compute them again."""
    from handcal.calibration.angles.determinacy import digit_modes
    from handcal.calibration.checks.plausibility import without_flagged

    sources = {k: v for k, v in dict(sources or {}).items() if v}
    data = {}
    personalised.reference_tables = {}
    ext_tabs = []
    if sources:
        modes = digit_modes(static, markers_are)
        if markers_are == "joint_centres":
            from handcal.calibration.angles.chain_angles import chain_static, chain_trial

            zero = chain_static(static, personalised, modes)
            angles_of = lambda m: chain_trial(m, personalised, zero, modes)
        else:
            from handcal.calibration.angles.reference import reference_trial, static_reference

            zero = static_reference(static, personalised, [m for _, m in extended], modes, rest)
            personalised.reference_zero = zero
            angles_of = lambda m: reference_trial(m, personalised, zero, modes)
        for src, trials in sources.items():
            tabs = [(name, angles_of(m)) for name, m in trials]
            data[src] = [(name, without_flagged(t)[0]) for name, t in tabs]     # no fit sees a flagged sample
            if markers_are != "joint_centres":
                personalised.reference_tables.update(dict(tabs))
        ext_tabs = [(name, angles_of(m)) for name, m in extended]
        if markers_are != "joint_centres":
            personalised.reference_tables.update(dict(ext_tabs))
        ext_tabs = [(name, without_flagged(t)[0]) for name, t in ext_tabs]
    fits, held, points = {}, {}, {}
    rate = next((float(m.rate_hz) for trials in sources.values() for _, m in trials), None)   # fitted on changes
    for f in FINGERS:
        by = {}
        for src, tabs in data.items():
            by[src] = ([t.column(f"{f}_pip_fe") for _, t in tabs], [t.column(f"{f}_dip_fe") for _, t in tabs],
                       [n for n, _ in tabs])
        anchor = ((np.concatenate([t.column(f"{f}_pip_fe") for _, t in ext_tabs]),
                   np.concatenate([t.column(f"{f}_dip_fe") for _, t in ext_tabs])) if ext_tabs else None)
        fit = fit_finger(f, by, anchor, rate)
        fits[f] = fit
        if "pip_dip_fe" in by:
            h = fit if fitted_on(fit.provenance_) == "pip_dip_fe" else \
                fit_finger(f, {"pip_dip_fe": by["pip_dip_fe"]}, anchor, rate)
            if h.provenance_ != "paper":
                held[f] = h
        if fit.provenance_ != "paper":
            src = "flexion" if fitted_on(fit.provenance_) == "flexion" else "pip_dip_fe"
            x = np.concatenate(by[src][0])
            y = np.concatenate(by[src][1])
            points[f] = (x, y, src)
    return fits, held, points


def coupling_on_tables(trials, tables: dict, personalised, angles: str = "reference angles") -> dict:
    """{finger: CouplingFit} refitted as `session_coupling` fits it, on other angle tables of the same takes.

    trials: [(name, kind)] of the session's non-validation takes; tables: {name: AngleTable} of those takes
    (deg; the COUPLING_SOURCES takes the curve's points, the EXTENDED_KINDS takes its anchor at PIP's zero);
    their flagged samples are left out (`without_flagged`) and the curve is fitted on the changes at the source
    takes' frame rate. A finger whose session coupling is the paper's (nothing measured) keeps it. angles: what
    the tables are, in the fits' provenance ("reference angles of the flexion take")."""
    from handcal.calibration.checks.plausibility import without_flagged

    names = {k: [n for n, kind in trials if kind == k and n in tables] for k in (*COUPLING_SOURCES, *EXTENDED_KINDS)}
    tabs = {n: without_flagged(tables[n])[0] for k in names for n in names[k]}
    dt = [np.median(np.diff(tabs[n].time_s)) for k in COUPLING_SOURCES for n in names[k] if tabs[n].n_frames > 1]
    rate = float(1.0 / np.median(dt)) if dt else None
    ext = [n for k in EXTENDED_KINDS for n in names[k]]
    fits = {}
    for f in FINGERS:
        if not personalised.coupling[f].trials_:
            fits[f] = personalised.coupling[f]
            continue
        col = lambda n, j, f=f: tabs[n].column(f"{f}_{j}_fe")
        by = {k: ([col(n, "pip") for n in names[k]], [col(n, "dip") for n in names[k]], names[k])
              for k in COUPLING_SOURCES if names[k]}
        anchor = (np.concatenate([col(n, "pip") for n in ext]), np.concatenate([col(n, "dip") for n in ext])) \
            if ext else None
        fits[f] = fit_finger(f, by, anchor, rate, angles) if by else personalised.coupling[f]
    return fits
