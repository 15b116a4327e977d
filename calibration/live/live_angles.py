"""Joint angles for the live plots, from the geometry the session has so far (degrees, spec columns).

Full marker set: the reference method (`handcal.calibration.angles.reference`, `joint_centres`) applied frame by frame, on
the hand frame and zero pose of the static take and the finger planes and centres of rotation of whichever
calibration takes are already recorded (until `mcp_fe` is in, each MCP centre lies under its static MCP
marker; until `pip_dip_fe` is, each finger's chain is measured on the static pose, `_chains_on_static`).
The PIP/DIP zero is averaged with the recorded `mcp_fe`/`abad` takes, the MCP f-e zero with the takes that leave
the fingers resting (a closing static, the thumb's takes), as offline. The thumb's MCP and IP are
the bends of its marker chain relative to the static pose until its joints and base are fitted, then the
planar chain's. Reduced set (`handcal.hand_model.marker_labels.REDUCED_LABELS`): each DIP marker on the model
zeroed on the static take, PIP per elbow branch as the offline IK's per-frame posterior (skin-aware marker,
a prior peak at the static pose: `_ik_block`); DIP from PIP by the personalised model's coupling when it has
one (the paper's values otherwise); thumb CMC from the CMC -> MCP1 marker direction.

    geometry = LiveGeometry.from_session(session_or_folder, marker_set=None, partial=None)   # slow: a worker
    est = LiveAngleEstimator.from_session(session_or_folder, subject=None, marker_set=None)
    est = LiveAngleEstimator(hl, pw, side, static=None, marker_set=None, geometry=None, coupling=None)
    est.update(points (k, n_labels, 3) mm, labels, times_s=None) -> (k, len(ANGLE_COLUMNS)) degrees, NaN = not seen/not shown
    est.untrusted                                   # {column: plain words}: why an angle is not shown
    est.redraw(points, labels)                      # frames seen before, on the current geometry (a new zero)
    est.begin_take() / take_markers() / take_angles() / end_take()     # the take in progress
    est.set_geometry(geometry)                      # swap a geometry computed elsewhere (thread-safe)
    geometry.zero_text, est.description             # plain words: the zero, what the angles rest on
    live_trial_angles(session, trial, block=LIVE_BLOCK_FRAMES, geometry=None, why=None)  (`--method live`)

A frame with all of a digit's markers is solved from them alone; one with a marker missing is pulled toward
the digit's last complete frame (at most 0.2 s back, `handcal.devices.gapfill.DEFAULT_MAX_GAP_S`), the reduced set's elbow branch is the last
decided one (by the marker's reach, or the direction it moved through its farthest reach): all causal and carried across blocks, so a take fed in blocks of any size gives the same
angles (to the solver's tolerance) as the live plot. Windows are in seconds, counted in frames at the
tracker's rate as measured from the frames' times (`update(..., times_s)`; 60 Hz without them). Before any static take there is no zero: nothing is
drawn until the hand is held still for ZERO_S, whose pose is then the provisional zero (the reduced set:
only with the fingers straight, `_bent_fingers`; NaN and the reason in `untrusted` otherwise). An angle the
markers cannot give within TRUST_SD_DEG (or the thumb's base before its centre is measured) is NaN, the
reason in `untrusted` (docs/wizard.md, "Live angles: zero and trust"). Left hands are mirrored first.
"""
from __future__ import annotations

import functools
import logging
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from handcal.calibration.personalised.hand_frame import DorsumFrame
from handcal.calibration.angles.methods import MARKER_SETS
from handcal.core.options import check_choice
from handcal.core.errors import InputError
from handcal.devices.gapfill import DEFAULT_MAX_GAP_S
from handcal.devices.markers import MarkerData
from handcal.hand_model.angles import ANGLE_COLUMNS, RELATIVE_ABAD, finger_columns
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.geometry import cross, kabsch
from handcal.hand_model.marker_labels import DIP_LABELS, DORSUM_LABELS, FINGER_CHAIN, FINGER_LABELS, THUMB_CHAIN

log = logging.getLogger(__name__)

LIVE_BLOCK_FRAMES = 4          # the live plots update the angles at 15 Hz: ~4 frames of a 60 Hz tracker
_FULL_ONLY = tuple(lab for f in FINGERS for lab in (FINGER_CHAIN[f][0], FINGER_CHAIN[f][2]))
LIVE_ITERATIONS = 12           # Gauss-Newton steps per frame, as offline (a straight finger converges slowly: 6 left
#                                the little DIP of a flat hand 0.8 deg off its converged value, 4 left 1.8 deg)
TOUCH_TOL_MM = 0.2             # reduced set: the marker this near its farthest reach: the elbow twins meet
SKIN_SD_MM = 0.6               # a marker's error on the skin, per coordinate (soft tissue: ~0.5 mm drift + noise)
EXT_TOL_MM = SKIN_SD_MM        # reduced set: nearer than the extended finger reaches by this (a skin SD): flexed twin
PASS_WINDOW_S = 0.3            # reduced set, the twin zone's direction cue (`_reach_passage`): its look-back
PASS_BEYOND_MM = 0.5           # ... the marker came beyond the model's farthest reach by this (a straight finger's skin
#                                play at its farthest reach does not: 0 or 0.5 mm short of it turned noisy knuckle takes
#                                to the flexed twin; tuned on 10:160 11:200, neither the decision nor the held-out subjects)
PASS_BACK_MM = 2.0             # ... unbending: within this of the farthest reach
PASS_DROP_MM = 1.0             # ... and has come nearer by this since (0.5: a straight finger's skin play did)
PASS_TURN_DEG = 3.0            # ... turning about the MCP centre by this, palmward (on) or dorsally (back)
LIVE_SPIKE_WEIGHT = 0.5        # reduced set: the PIP prior's weight on the static (straight) pose (offline: EM per take)
TRUST_SD_DEG = 4.0             # an angle whose SD from that error is above this is not shown (NaN, said why)
HIDDEN_DORSUM_WEIGHT = 0.1     # a hidden dorsum marker's stand-in in the hand frame fit (see _dorsum_pose)
DEFAULT_RATE_HZ = 60.0         # the frame rate until it is measured (or without the frames' times)
RATE_INTERVALS = 20            # ... measured as the median frame interval of the first this many, then held
RATE_RANGE_HZ = (10.0, 2000.0)  # ... a measured rate outside this is taken for broken times (60 Hz kept, said)
REDRAW_WINDOW_S = 10.0         # the live plot's window, drawn again on a new zero
ZERO_S = 0.5                   # before any static take: held still this long makes a provisional zero
ZERO_STILL_MM = 1.0            # ... still: every finger's MCP-to-nail marker distance varies less than this (SD)
# reduced set: the provisional zero is the model's straight finger, so the still pose must hold every finger straight
# out of the palm: its DIP marker, seen from the MCP centre, within STRAIGHT_FLEX_DEG of the palm's plane (a flat
# static pose on the simulator: -11..0 deg; a cylinder grasp 46-75, a fist 93-126) and at least STRAIGHT_REACH_FRAC
# of a straight finger of the hand's size away (static 0.86-1.20 of it; a fist 0.60-0.94)
STRAIGHT_FLEX_DEG = 30.0
STRAIGHT_REACH_FRAC = 0.75
_COL = {c: i for i, c in enumerate(ANGLE_COLUMNS)}


def _frames(seconds: float, rate_hz: float) -> int:
    """The number of frames (>= 1) that span `seconds` at `rate_hz`."""
    return max(1, int(round(seconds * rate_hz)))
# reduced set: what the live plot cannot tell yet (docs/wizard.md, "Said under the plot, not flagged per frame: the reduced set's twin zone")
TWIN_ZONE_WORDS = ("Reduced marker set: with one marker per finger, a finger starting to bend from straight can read "
                   "straight in its middle joint (PIP) and then jump; the angles computed after the take resolve it.")


def _as_session(source):
    from handcal.core.records import Session
    from handcal.devices.files.session_io import load_session

    return source if isinstance(source, Session) else load_session(Path(source))


def marker_set_of(session) -> str:
    """'reference' or 'ik': the wizard's choice in session.json (extra.wizard.marker_set), else 'reference'
    when the static take has every finger's PIP and TIP marker, 'ik' otherwise."""
    wiz = session.extra.get("wizard") if isinstance(session.extra, Mapping) else None
    if isinstance(wiz, Mapping) and wiz.get("marker_set") in MARKER_SETS:
        return str(wiz["marker_set"])
    statics = [t for t in session.of_kind("static") if t.markers]
    if statics:
        from handcal.devices.files.session_io import load_trial_markers

        return "reference" if _has_full_set(load_trial_markers(session, statics[0])) else "ik"
    return "reference"


_STATIC_CACHE: dict = {}
_STATIC_LOCK = threading.Lock()


def _has_full_set(markers: MarkerData) -> bool:
    return all(markers.has(lab) and np.isfinite(markers.get(lab)).all(1).any() for lab in _FULL_ONLY)


@dataclass(frozen=True)
class LiveGeometry:
    """What the live angles rest on (hand frame mm, rad).

    marker_set 'reference' | 'ik'; frame: the static take's DorsumFrame (None until a hand frame is known);
    centres: handcal.calibration.personalised.joint_centres.CentreSet; zero {column: rad}: the static pose's absolute reference
    angles (`reference.static_reference`; the fingers' zero in the reduced set is the model's q = 0, zeroed
    on the static take), plus '_thumb_bends0' (2,) rad and '_thumb_dir0' (3,) for the thumb; model:
    hand_model.HandModel (reduced set; right-handed); trials: the takes it was built from; description:
    plain words for the operator."""

    marker_set: str
    frame: DorsumFrame | None
    centres: object | None = None
    zero: Mapping = field(default_factory=dict)
    model: object | None = None
    trials: tuple = ()
    description: str = ""
    provisional: bool = False
    zero_from: tuple = ()
    cmc_measured: bool = False
    thumb_joints_measured: bool = False
    thumb_planar_ok: bool = False      # the take in progress holds the thumb's base still: its chain may be used

    @property
    def has_static(self) -> bool:
        return bool(self.trials)

    @property
    def zero_text(self) -> str:
        """Plain words: what the angles are measured from (the zero), for the live view."""
        if not self.has_static:
            held = "held still, fingers straight," if self.marker_set == "ik" else "held still"
            return (f"No zero yet: the angles appear once the hand has been {held} for half a second "
                    "(they are measured from that pose until the static pose is recorded).")
        if self.provisional:
            return (f"Zero: {self.trials[0]} (provisional: the static pose replaces it once it is "
                    "recorded).")
        from handcal.calibration.vocabulary import join_names, take_name

        first, *extra = self.zero_from or self.trials[:1]
        which = "" if first == "static" else f" ({take_name(first, short=True)})"    # a redo: "Static pose, take 2"
        also = (f", finger joints averaged with {join_names(f'“{take_name(x, short=True)}”' for x in extra)}"
                if extra else "")                       # the takes as the step list names them
        return f"Zero: the static pose{which}{also}."

    @classmethod
    def from_session(cls, source, marker_set: str | None = None, personalised=None,
                     zero: str = "averaged", partial=None) -> "LiveGeometry | None":
        """From the takes recorded so far in a session (a Session or its folder): its first static take and
        every non-validation calibration take (centres of rotation, finger planes, PIP/DIP zero). Without a
        static take: the default geometry (hand frame from the first frame seen). zero 'averaged': the
        reference method's zero (PIP/DIP averaged with the recorded mcp_fe/abad takes, MCP f-e with the takes that
        leave the fingers resting, `FINGER_REST_KINDS`), 'static': the static
        take's alone. personalised: a PersonalisedModel of the same takes, if already made. Slow
        (personalise): 0.15-0.4 s with the static take alone, 1-2 s with every take; call it in a worker.
        partial: (kind, MarkerData as recorded) of a take in progress, used as if it were recorded; None is
        returned if the centres it fits do not pass their quality check yet (too little of the movement)."""
        from handcal.core.trial_kinds import EXTENDED_KINDS, FINGER_REST_KINDS
        from handcal.calibration.personalised.personalise import personalise
        from handcal.devices.files.session_io import load_trial_markers

        session = _as_session(source)
        given = {}
        if partial is not None:
            from dataclasses import replace as _replace

            from handcal.core.records import Trial

            kind, m = partial
            tr = Trial(IN_PROGRESS, kind, IN_PROGRESS + ".c3d")
            session = _replace(session, trials=tuple(session.trials) + (tr,))
            given = {IN_PROGRESS: m}
        load = (lambda sess, t: given[t.name] if t.name in given else load_trial_markers(sess, t))
        marker_set = marker_set or marker_set_of(session)
        check_choice(marker_set, MARKER_SETS, what="marker_set ")
        statics = [t for t in session.of_kind("static") if t.markers]
        sub = session.subject
        if not statics:
            return cls.default(sub.hand_length_mm, sub.palm_width_mm, marker_set)
        pers = personalised if personalised is not None else personalise(session, markers=given or None)
        if partial is not None and not _partial_fits_ok(pers, partial[0]):
            return None
        used = tuple(t.name for t in session.trials if t.markers and not t.validation)
        side = sub.side
        mirror = (lambda m: m.mirrored()) if side == "left" else (lambda m: m)
        static = mirror(load(session, statics[0]))
        if marker_set == "reference":
            from handcal.calibration.angles.reference import static_reference

            pers = _mcp_under_markers(pers, static)
            ext_trials = [] if zero == "static" else [
                t for t in session.trials if t.markers and t.kind in EXTENDED_KINDS and not t.validation
                and t.name != IN_PROGRESS]                # the zero changes only when a take is saved
            rest_trials = [] if zero == "static" else [
                t for t in session.trials if t.markers and t.kind in FINGER_REST_KINDS and not t.validation
                and t.name not in (IN_PROGRESS, statics[0].name)]
            ext = [mirror(load(session, t)) for t in ext_trials]
            rest = [mirror(load(session, t)) for t in rest_trials]
            z = _with_thumb_zero(static_reference(static, pers, ext, rest=rest), pers, static)
            return cls("reference", pers.frame, pers.centres, z, None, used, _describe(pers, used),
                       zero_from=(statics[0].name,) + tuple(t.name for t in ext_trials + rest_trials),
                       cmc_measured=str(pers.provenance.get("thumb.cmc", "")).startswith("centre"),
                       thumb_joints_measured=str(pers.provenance.get("thumb.mcp_ip", "")).startswith("centre"),
                       thumb_planar_ok=partial is not None and partial[0] == "thumb_mcp_ip_fe")
        model = _zero_model_on_static(_right(pers.model), pers.frame, static)
        return cls("ik", pers.frame, pers.centres, _with_thumb_zero({}, pers, static), model, used,
                   _describe(pers, used), zero_from=(statics[0].name,))

    @classmethod
    def from_static(cls, static: MarkerData, hand_length_mm: float, palm_width_mm: float, side: str = "right",
                    marker_set: str = "reference") -> "LiveGeometry":
        """From a static take alone (MarkerData as recorded; mirrored here for a left hand). The last few
        are kept (keyed by the take's content), so re-entering a page does not personalise again."""
        key = (static.source, static.n_frames, float(np.nansum(static.points)), tuple(static.labels),
               float(hand_length_mm), float(palm_width_mm), side, marker_set)
        with _STATIC_LOCK:
            hit = _STATIC_CACHE.get(key)
        if hit is not None:
            return hit
        geometry = cls._from_static(static, hand_length_mm, palm_width_mm, side, marker_set)
        with _STATIC_LOCK:
            _STATIC_CACHE[key] = geometry
            while len(_STATIC_CACHE) > 4:
                _STATIC_CACHE.pop(next(iter(_STATIC_CACHE)))
        return geometry

    @classmethod
    def _from_static(cls, static, hand_length_mm, palm_width_mm, side, marker_set) -> "LiveGeometry":
        from handcal.calibration.personalised.personalise import personalise

        st = static.mirrored() if side == "left" else static
        pers = personalise({"static": st}, hand_length_mm, palm_width_mm, "right")
        name = (static.source or "static").rsplit("/", 1)[-1].split(".")[0]
        if marker_set == "ik":
            model = _zero_model_on_static(pers.model, pers.frame, st)
            return cls("ik", pers.frame, pers.centres, _with_thumb_zero({}, pers, st), model, (name,),
                       _describe(pers, (name,)))
        from handcal.calibration.angles.reference import static_reference

        pers = _mcp_under_markers(pers, st)
        return cls("reference", pers.frame, pers.centres, _with_thumb_zero(static_reference(st, pers), pers, st),
                   None, (name,), _describe(pers, (name,)))

    @classmethod
    def default(cls, hand_length_mm: float, palm_width_mm: float, marker_set: str = "reference",
                frame: DorsumFrame | None = None) -> "LiveGeometry":
        """Before any static take: anthropometric model, default marker depths, absolute finger angles, thumb
        CMC NaN; the hand frame is fitted on the first frame that shows the dorsum (`frame` None until then)."""
        from handcal.hand_model import HandModel

        from handcal.calibration.personalised.joint_centres import CentreSet
        from handcal.calibration.personalised.personalised_model import FINGER_DEPTHS, THUMB_DEPTHS, default_planar

        model = HandModel.anthropometric(hand_length_mm, palm_width_mm, "right")
        th = model.thumb
        centres = CentreSet(
            mcp={f: model.fingers[f].mcp.copy() for f in FINGERS},
            finger_fits={f: default_planar(model.fingers[f].lengths, FINGER_DEPTHS, (0.0, 1.0, 0.0))
                         for f in FINGERS},
            cmc=th.cmc.copy(), thumb_fit=default_planar(th.lengths, THUMB_DEPTHS,
                                                         np.cross(th.u0, [0.0, 0.0, -1.0])),
            thumb_dir_static=th.u0.copy(), lateral={f: np.zeros(3) for f in FINGERS})
        zero = {c: 0.0 for c in ANGLE_COLUMNS}
        zero["_thumb_u0"] = np.full(3, np.nan)
        zero["_thumb_bends0"] = np.full(2, np.nan)
        zero["_thumb_dir0"] = np.full(3, np.nan)
        text = "Joint centres from hand size until the movements are recorded."
        return cls(marker_set, frame, centres, zero, model, (), text)

    def with_frame(self, frame: DorsumFrame) -> "LiveGeometry":
        from dataclasses import replace

        return replace(self, frame=frame)

    def with_coupling(self, coupling) -> "LiveGeometry":
        """The same geometry with the reduced set's DIP inferred through `coupling` {finger: DipCoupling or a
        ratio c} (none given: unchanged)."""
        if self.model is None or not coupling:
            return self
        from dataclasses import replace

        from handcal.hand_model import DipCoupling

        model = self.model
        for f, c in dict(coupling).items():
            curve = c if isinstance(c, DipCoupling) else DipCoupling.proportional(float(c))
            model = model.with_finger(f, provenance="session", coupling=curve.ratio, coupling_curve=curve)
        return replace(self, model=model)


IN_PROGRESS = "the take in progress"
REFIT_KINDS = {"mcp_fe": ("mcp",), "pip_dip_fe": ("pip_dip",), "thumb_circumduction": ("thumb.cmc",),
               "thumb_mcp_ip_fe": ("thumb.mcp_ip",)}     # takes whose own centres the live angles refit as they go
REFIT_EVERY_S = 4.0            # ... every this many seconds of the take (a slow cycle of its movement)
REFIT_LATENCY_S = 1.0          # --method live: the refit's geometry swapped in this long after its data end


def _partial_fits_ok(pers, kind) -> bool:
    """The centres a take in progress of `kind` fits passed their quality check (each finger's or the thumb's)."""
    keys = []
    for k in REFIT_KINDS.get(kind, ()):
        keys += [k] if k.startswith("thumb") else [f"{f}.{k}" for f in FINGERS]
    q = [pers.quality.get(k) for k in keys]
    return bool(q) and all(x is not None and x.ok for x in q)


def _right(model):
    return model if model.side == "right" else model.with_side("right")


def _mcp_under_markers(pers, static):
    """The personalised model with each MCP centre that is still anthropometric (no mcp_fe take yet) put
    under its static MCP marker, at the default marker depth (the InvariantPointFit's own prior), and that
    finger's static lateral marker offsets measured again from it."""
    from dataclasses import replace

    from handcal.calibration.personalised.joint_centres import lateral_offsets
    from handcal.hand_model.marker_labels import FINGER_LABELS
    from handcal.calibration.personalised.personalised_model import MCP_MARKER_DEPTH

    todo = [f for f in FINGERS if pers.provenance.get(f"{f}.mcp") == "anthropometric"]
    if not todo:
        return _chains_on_static(pers, static)
    labels = tuple(lab for f in todo for lab in FINGER_LABELS[f])
    st = dict(zip(labels, pers.frame.static_points(static, labels)))
    c = pers.centres
    mcp, lateral = dict(c.mcp), dict(c.lateral)
    for f in todo:
        m = st[FINGER_LABELS[f][0]]
        chain = np.stack([st[lab] for lab in FINGER_LABELS[f][1:]])
        if np.isfinite(m).all() and np.isfinite(chain).all():
            mcp[f] = m - MCP_MARKER_DEPTH * np.array([0.0, 0.0, 1.0])
            lateral[f] = lateral_offsets(mcp[f], chain)
    return _chains_on_static(replace(pers, centres=replace(c, mcp=mcp, lateral=lateral)), static)


def _chains_on_static(pers, static):
    """The personalised model with each finger's PIP/DIP chain that is still anthropometric (no pip_dip_fe
    take yet) measured on the static pose instead: the segment lengths and the DIP and nail markers' places
    on their segments such that the chain, at its default PIP marker depth, passes exactly through the
    static markers with PIP and DIP straight (the static pose is the zero pose).

    Why: with anthropometric lengths the chain cannot pass through a straight finger's three markers; a
    bent chain (PIP one way, DIP the other) fits them better, and which way it bends flips with noise,
    so the live PIP/DIP read 10-40 degrees off and jump by tens of degrees between frames (worst at deep
    MCP flexion, where the solve starts far from the static pose). Measured on the static markers, the
    straight chain fits them exactly and the solution stays on its branch."""
    from dataclasses import replace

    from handcal.calibration.cor.planar import PlanarJointFit
    from handcal.hand_model.marker_labels import FINGER_LABELS
    from handcal.calibration.personalised.joint_centres import finger_axis

    todo = [f for f in FINGERS if not str(pers.provenance.get(f"{f}.pip_dip", "")).startswith("centre")]
    labels = tuple(lab for f in todo for lab in FINGER_LABELS[f][1:])
    st = dict(zip(labels, pers.frame.static_points(static, labels))) if labels else {}
    c = pers.centres
    fits = dict(c.finger_fits)
    for f in todo:
        chain = np.stack([st[lab] for lab in FINGER_LABELS[f][1:]])
        base = np.asarray(c.mcp[f], float)
        old = fits.get(f)
        if old is None or not (np.isfinite(chain).all() and np.isfinite(base).all()):
            continue
        ax = finger_axis(base, chain[None, 0], chain[None, 1], chain[None, 2], c.lateral.get(f))[0]
        x = PlanarJointFit.to_plane(base, chain[None], ax, np.array([1.0, 0.0, 0.0]))[0]     # (3, 2)
        new = _straight_chain(old, x)
        if new is not None:
            fits[f] = new
    c = replace(c, finger_fits=fits)
    if not str(pers.provenance.get("thumb.mcp_ip", "")).startswith("centre") and c.thumb_fit is not None \
            and c.thumb_dir_static is not None:
        mt = pers.frame.static_points(static, THUMB_CHAIN)
        if np.isfinite(mt).all():
            new = _straight_chain(c.thumb_fit, _thumb_plane(c, mt[None])[0][0])
            if new is not None:
                c = replace(c, thumb_fit=new)
    return replace(pers, centres=c)


def _straight_chain(old, x):
    """A PlanarJointFit like `old` whose chain passes exactly through the static markers x (3, 2) (plane
    coordinates from the base centre) with both joints straight, at old's depth of the first marker; None
    if the markers do not allow it."""
    from handcal.calibration.cor.planar import PlanarJointFit

    g = np.array(old.params_, float)
    h1 = g[3]
    r1 = float(np.hypot(*x[0]))
    if not r1 > h1 + 1.0:
        return None
    l1 = np.sqrt(r1 * r1 - h1 * h1)
    p0 = np.arctan2(x[0, 1], x[0, 0]) + np.arctan2(h1, l1)
    u, n = np.array([np.cos(p0), np.sin(p0)]), np.array([np.sin(p0), -np.cos(p0)])
    j1 = l1 * u
    l2, h2 = float((x[1] - j1) @ u), float((x[1] - j1) @ n)
    j2 = j1 + l2 * u
    a3, h3 = float((x[2] - j2) @ u), float((x[2] - j2) @ n)
    if not (l2 > 5.0 and a3 > 2.0):
        return None
    new = PlanarJointFit(l_init=(l1, l2, a3 + 6.0), d_init=(h1, h2, h3))
    new.params_ = np.array([l1, l2, 0.0, h1, g[4], 0.0, h2, g[7], a3, h3, 0.0, 0.0])
    new.axis_, new.ref_ = old.axis_, old.ref_
    new.params_sd_, new.lengths_, new.quality_ = old.params_sd_, old.lengths_, old.quality_
    return new


def _describe(pers, used) -> str:
    """Plain words: what the live angles rest on."""
    prov = pers.provenance
    measured = []
    for key, what in (("mcp", "knuckle (MCP) centres"), ("pip_dip", "finger joint (PIP, DIP) centres")):
        n = sum(1 for f in FINGERS if str(prov.get(f"{f}.{key}", "")).startswith("centre"))
        if n:
            measured.append(what if n == len(FINGERS) else f"{what} of {n} fingers")
    if str(prov.get("thumb.cmc", "")).startswith("centre"):
        measured.append("thumb base (CMC) centre")
    if str(prov.get("thumb.mcp_ip", "")).startswith("centre"):
        measured.append("thumb joint (MCP, IP) centres")
    rest = "; measured so far: " + ", ".join(measured) if measured else \
        "; joint centres from hand size until their movements are recorded"
    done = [u for u in used if u != IN_PROGRESS]
    n = len(done)
    also = " and this one as it goes" if len(done) < len(used) else ""
    return f"Joints from {n} take{'s' if n != 1 else ''} so far{also}{rest}."


# ---------------------------------------------------------------------------------------- reduced set (IK)
def _zero_model_on_static(model, frame: DorsumFrame, static: MarkerData):
    """The model with each finger's base rotation and DIP-marker offset measured on the static take where
    the personalised model could not (its provenance is not 'static markers'): the MCP centre under the
    static MCP marker at the default marker depth if it is still anthropometric, the finger straight from
    it toward the static DIP marker, passing the marker's default height below it, so that q = 0 puts the
    marker exactly where the static take saw it (the model's zero is the static pose)."""
    from handcal.calibration.personalised.personalised_model import MCP_MARKER_DEPTH

    labels = tuple(DIP_LABELS.values()) + tuple(FINGER_LABELS[f][0] for f in FINGERS)
    pts = dict(zip(labels, frame.static_points(static, labels)))
    for f in FINGERS:
        g = model.fingers[f]
        m = pts[DIP_LABELS[f]]
        if str(g.provenance.get("dip_marker_offset", "")) == "static markers" or not np.isfinite(m).all():
            continue
        mcp = g.mcp
        mk = pts[FINGER_LABELS[f][0]]
        if str(g.provenance.get("mcp", "")) == "anthropometric" and np.isfinite(mk).all():
            mcp = mk - MCP_MARKER_DEPTH * np.array([0.0, 0.0, 1.0])
        d = m - mcp
        reach = np.linalg.norm(d)
        h = float(g.dip_marker_offset[2])
        if reach <= abs(h) + 1.0:
            continue
        up = d / reach
        lat = np.cross([0.0, 0.0, 1.0], up)
        lat /= np.linalg.norm(lat)
        dorsal = np.cross(up, lat)
        tilt = np.arcsin(h / reach)              # the bone line runs below the marker line by h at the marker
        x = np.cos(tilt) * up - np.sin(tilt) * dorsal
        z = np.cross(x, lat)
        rot = np.column_stack([x, lat, z])
        local = rot.T @ d
        offset = np.array([local[0] - g.lengths[0], local[1], local[2]])
        model = model.with_finger(f, provenance="static markers (live)", mcp=mcp, base_rotation=rot,
                                  dip_marker_offset=offset)
    return model


def _thumb_bends(cmc, m1, m2, m3):
    """(k, 2) rad: the bends of the thumb's marker chain CMC centre -> MCP1 -> IP1 -> TIP1 at MCP1 and IP1."""
    def bend(a, b):
        na, nb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.arccos(np.clip((a * b).sum(1) / (na * nb), -1.0, 1.0))
    u = m1 - cmc
    return np.stack([bend(u, m2 - m1), bend(m2 - m1, m3 - m2)], axis=1)


def _with_thumb_zero(zero: dict, pers, static) -> dict:
    """zero plus the thumb's static chain bends ('_thumb_bends0' (2,)) and static CMC -> MCP1 marker
    direction ('_thumb_dir0' (3,)), the zero of the live thumb MCP/IP angles (and of the reduced set's CMC)."""
    pts = pers.frame.static_points(static, THUMB_CHAIN)
    cmc = np.asarray(pers.centres.cmc, float)
    z = dict(zero)
    z["_thumb_bends0"] = _thumb_bends(cmc, pts[None, 0], pts[None, 1], pts[None, 2])[0]
    d = pts[0] - cmc
    z["_thumb_dir0"] = d / np.linalg.norm(d) if np.isfinite(d).all() else np.full(3, np.nan)
    return z


def _thumb_chain_angles(g, hand_thumb, out, sd_out=None) -> None:
    """Thumb MCP and IP flexion (degrees into out) as the marker chain's bends relative to the static pose:
    on the simulator these follow the truth better live (2-3 deg) than the planar chain of a thumb whose
    MCP/IP centres are not fitted yet, and they need no fit."""
    b = _thumb_bends(np.asarray(g.centres.cmc, float), hand_thumb[:, 0], hand_thumb[:, 1], hand_thumb[:, 2])
    b0 = np.asarray(g.zero.get("_thumb_bends0", np.full(2, np.nan)), float)
    out[:, _COL["thumb_mcp_fe"]] = np.rad2deg(b[:, 0] - b0[0])
    out[:, _COL["thumb_ip_fe"]] = np.rad2deg(b[:, 1] - b0[1])
    if sd_out is not None:
        # a bend between two marker segments of lengths la, lb: each end's error turns them by SKIN_SD_MM / l
        segs = [np.asarray(g.centres.cmc, float) - hand_thumb[:, 0], hand_thumb[:, 1] - hand_thumb[:, 0],
                hand_thumb[:, 2] - hand_thumb[:, 1]]
        inv = [1.0 / np.linalg.norm(v, axis=1) for v in segs]
        for col, (a, c) in (("thumb_mcp_fe", (0, 1)), ("thumb_ip_fe", (1, 2))):
            sd_out[:, _COL[col]] = np.rad2deg(SKIN_SD_MM * np.sqrt(2.0 * (inv[a] ** 2 + inv[c] ** 2)))


# ----------------------------------------------------------------------------------------- the estimator
class LiveAngleEstimator:
    """Stateful live angles: the geometry (swapped whole by `set_geometry`), the label lookup, and for the
    reduced set the last decided elbow branch of each finger.

    What the live plot reads (handcal.app.live_plots.page.JointPlots), set from construction on: `columns`,
    `geometry` (a new object whenever the zero changes), `untrusted` {column: plain words} of the angles not
    shown ({} until one is judged), `update` and `redraw`."""

    columns = ANGLE_COLUMNS

    def __init__(self, hand_length_mm: float, palm_width_mm: float, side: str = "right",
                 static: MarkerData | None = None, marker_set: str | None = None,
                 geometry: LiveGeometry | None = None, *, coupling=None):
        """marker_set None: 'reference' if the static take (or, without one, the first block of markers)
        has every finger's PIP and TIP marker, else 'ik'. coupling {finger: hand_model.DipCoupling or a ratio}:
        the DIP-PIP coupling the reduced set infers DIP through (`fitted_coupling` of a processed session),
        in place of the geometry's."""
        check_choice(marker_set, MARKER_SETS, what="marker_set ", optional=True)
        self._auto = marker_set is None and geometry is None and static is None
        if marker_set is None:
            marker_set = "reference" if static is None or _has_full_set(static) else "ik"
        self.side = side
        self.hand_length_mm = float(hand_length_mm)
        self.palm_width_mm = float(palm_width_mm)
        self.marker_set = marker_set if geometry is None else geometry.marker_set
        if geometry is None:
            geometry = (LiveGeometry.from_static(static, hand_length_mm, palm_width_mm, side, marker_set)
                        if static is not None else
                        LiveGeometry.default(hand_length_mm, palm_width_mm, marker_set))
        self._coupling = dict(coupling or {})
        self._geometry = geometry.with_coupling(self._coupling)
        self._lock = threading.Lock()
        self._labels = None
        self._idx = None
        self._branch = {}                                # reduced set: last decided branch (True = upper)
        self._carry = {}                                 # full set: per digit, last complete frame's angles
        self._cache = {}                                 # the geometry's stacked finger arrays
        self._carry_for = None                           # the geometry (its centres) the carry belongs to
        self._still = None                               # before a static take: the last frames seen (zero search)
        self.untrusted: dict = {}                        # {column: why it is not shown} (see _judge)
        self._judged: set = set()
        self._dorsum_seen = None                         # the dorsum markers in the hand frame, last complete frame
        self._dorsum_lab = None                          # ... and in the lab
        self._in_take = None                             # (labels, [blocks]) of the take in progress (begin_take)
        self._take_out = []                              # ... and the angles given for them
        self._take_geo = None
        self.last_sd = None                              # (k, C) degrees: the last block's angle SDs (reference set)
        self.rate_hz_ = DEFAULT_RATE_HZ                  # the tracker's frame rate (Hz), measured from the times
        self._rate_t = np.zeros(0)                       # ... the first frames' times while measuring, None once held
        self._rate_for = None                            # ... the stream's labels it was measured on

    @classmethod
    def from_session(cls, source, subject=None, marker_set: str | None = None) -> "LiveAngleEstimator":
        """From a session (Session or folder) as recorded so far; `subject` (handcal.core.records.Subject)
        overrides the session's. Slow like `LiveGeometry.from_session`."""
        session = _as_session(source)
        sub = subject or session.subject
        geometry = LiveGeometry.from_session(session, marker_set)
        return cls(sub.hand_length_mm, sub.palm_width_mm, sub.side, geometry=geometry)

    @property
    def geometry(self) -> LiveGeometry:
        return self._geometry

    @property
    def description(self) -> str:
        """Plain words for the operator: what the angles rest on (and, reduced set, `TWIN_ZONE_WORDS`)."""
        g = self._geometry
        return g.description + (" " + TWIN_ZONE_WORDS if g.marker_set == "ik" else "")

    def set_geometry(self, geometry: LiveGeometry) -> None:
        """Use another geometry from the next update on (one attribute swap: safe from another thread); the
        coupling given at construction stays."""
        geometry = geometry.with_coupling(self._coupling)
        self._geometry = geometry
        self.marker_set = geometry.marker_set

    def update_geometry(self, source, marker_set: str | None = None) -> LiveGeometry:
        """Recompute the geometry from the session's takes so far (slow: call it in a worker after each
        take) and swap it in; returns it."""
        geometry = LiveGeometry.from_session(source, marker_set or self.marker_set)
        self.set_geometry(geometry)
        return geometry

    # ------------------------------------------------------------------ per block
    def _lookup(self, labels, need):
        key = (tuple(labels), need)
        if key != self._labels:
            up = {lab.upper(): i for i, lab in enumerate(key[0])}
            self._idx = np.array([up.get(lab, -1) for lab in need])
            self._labels = key
        return self._idx

    def _take(self, points, labels, need):
        idx = self._lookup(labels, need)
        k = points.shape[0]
        out = np.full((k, len(need), 3), np.nan)
        ok = idx >= 0
        out[:, ok] = points[:, idx[ok]]
        if self.side == "left":
            out[..., 0] *= -1.0
        return out

    def update(self, points, labels, times_s=None) -> np.ndarray:
        """(k, C) degrees for a block of k frames (points (k, n, 3) mm in the lab, labels (n,), times_s (k,) s
        or None). The frame rate the windows (ZERO_S, PASS_WINDOW_S, the gap carry) are counted in is measured
        from the times: the median interval of the first RATE_INTERVALS, then held (measured again when the
        stream's labels change); DEFAULT_RATE_HZ until then or without times. The block is split where the
        rate is measured, so a take fed in blocks of any size gives the same angles."""
        pts = np.asarray(points, float)
        if pts.ndim == 2:
            pts = pts[None]
        if times_s is None:
            return self._update_block(pts, labels)
        t = np.asarray(times_s, float).reshape(-1)
        if t.shape[0] != pts.shape[0]:
            raise InputError(f"live angles: {t.shape[0]} frame times for {pts.shape[0]} frames")
        labs = tuple(str(lab).upper() for lab in labels)
        if labs != self._rate_for:                       # a new stream: its rate measured anew
            self._rate_for, self._rate_t = labs, np.zeros(0)
        if self._rate_t is None:
            return self._update_block(pts, labels)
        need = RATE_INTERVALS + 1 - self._rate_t.shape[0]
        if t.shape[0] < need:
            self._rate_t = np.concatenate([self._rate_t, t])
            return self._update_block(pts, labels)
        head = self._update_block(pts[:need], labels)
        self._measure_rate(np.concatenate([self._rate_t, t[:need]]))
        if t.shape[0] == need:
            return head
        return np.concatenate([head, self._update_block(pts[need:], labels)])

    def _measure_rate(self, t) -> None:
        """Hold the frame rate of the times t (RATE_INTERVALS + 1,) s: 1 / their median positive interval."""
        dt = np.diff(t)
        dt = dt[np.isfinite(dt) & (dt > 0)]
        self._rate_t = None
        rate = 1.0 / float(np.median(dt)) if dt.size >= RATE_INTERVALS // 2 else np.nan
        if not RATE_RANGE_HZ[0] <= rate <= RATE_RANGE_HZ[1]:
            log.warning("live angles: the frames' times give no frame rate (%s Hz); counting %g Hz", rate,
                        self.rate_hz_)
            return
        self.rate_hz_ = rate

    def _update_block(self, pts, labels) -> np.ndarray:
        out = self._update(pts, labels)
        if self._in_take is not None and out.shape[0]:
            self._take_out.append(out.copy())
            if self._geometry is not self._take_geo:         # a new zero or new centres: the plot's window anew
                self._take_geo = self._geometry
                labs, blocks = self._in_take
                pts = np.concatenate(blocks)
                done = np.concatenate(self._take_out)
                n = min(done.shape[0], pts.shape[0], _frames(REDRAW_WINDOW_S, self.rate_hz_))
                if n:
                    done[-n:] = self.redraw(pts[-n:], labs)
                self._take_out = [done]
        return out

    def _update(self, pts, labels) -> np.ndarray:
        if self._auto:                    # no static and no marker set given: the stream's labels decide
            self._auto = False
            up = {str(lab).upper() for lab in labels}
            if not set(_FULL_ONLY) <= up and self._geometry.marker_set == "reference":
                self.set_geometry(LiveGeometry.default(self.hand_length_mm, self.palm_width_mm, "ik"))
        g = self._geometry
        out = np.full((pts.shape[0], len(ANGLE_COLUMNS)), np.nan)
        if pts.shape[0] == 0:
            return out
        take = self._in_take
        if take is not None:
            labs = tuple(str(lab) for lab in labels)
            blocks = take[1] if take[0] in (None, labs) else []     # the stream's labels changed: start again
            blocks.append(pts.copy())
            self._in_take = (labs, blocks)
        if not g.has_static:
            # no zero yet: the angles are relative to a pose, and none is known; wait for the hand to be held
            # still (the static take's pose), measure from it until the static take replaces it
            g = self._provisional_zero(g, pts, labels)
            if g is None:
                return out
        # the markers the hand frame was fitted on: CAP, MCP2-MCP5, or the three or more rigid ones a static
        # take without some of them had (DorsumFrame._fit_general)
        dorsum_labels = tuple(g.frame.labels) if g.frame is not None else DORSUM_LABELS
        need = dorsum_labels + (_REF_LABELS if g.marker_set == "reference" else _IK_LABELS)
        sel = self._take(pts, labels, need)
        nd = len(dorsum_labels)
        if g.frame is None:
            g = self._first_frame(g, sel[:, :nd])
            if g is None:
                return out
        if self._carry_for is not g.centres:               # a new geometry: nothing carried over
            self._carry, self._carry_for = {}, g.centres
            self.untrusted, self._judged = {}, set()
            self._branch = {}
        r, t = self._dorsum_pose(g, sel[:, :nd])
        hand = np.einsum("kij,knj->kni", r, sel[:, nd:]) + t[:, None, :]
        if g.marker_set == "reference":
            sd = np.zeros_like(out)
            self._gap_frames = np.zeros(out.shape, bool)
            _reference_block(g, hand, out, self._carry, self._cache, sd, self._gap_frames, self.rate_hz_)
            self.last_sd = sd
            self._judge(g, out, sd)
        else:
            _ik_block(g, hand, out, self._branch, self.rate_hz_)
        return out

    def _judge(self, g, out, sd) -> None:
        """Each angle is judged once per geometry, when its markers are first seen: NaN from then on if its
        SD from the skin markers' error (`_chain_sd`) at the static pose (its chain straight, every marker
        seen: the same posture whatever the take does; the thumb's marker-chain bends on the first frame) is
        above TRUST_SD_DEG, or (thumb base) while the CMC centre is only the hand-size guess; the reason in
        `untrusted` {column: plain words}. A finger's ab-ad follows its own azimuth and is not judged here."""
        from handcal.calibration.vocabulary import angle_name

        at_static = self._static_sd(g)
        fin = np.isfinite(out) & np.isfinite(sd)
        for j in np.flatnonzero(fin.any(0)):
            col = ANGLE_COLUMNS[j]
            if col in self._judged:
                continue
            self._judged.add(col)
            v = float(at_static[j]) if np.isfinite(at_static[j]) else float(sd[np.flatnonzero(fin[:, j])[0], j])
            if col.startswith("thumb_cmc") and not g.cmc_measured:
                self.untrusted[col] = (f"{angle_name(col)}: not shown until the thumb circle take has measured "
                                       "the thumb's base (its centre from hand size alone is off by 5-20 degrees)")
            elif v > TRUST_SD_DEG:
                self.untrusted[col] = (f"{angle_name(col)}: not shown, its markers cannot give it within "
                                       f"{TRUST_SD_DEG:.0f} degrees (about {v:.0f} degrees: they are too close "
                                       "together for a skin marker's millimetre of play)")
        # a frame solved across a marker's gap whose angle the markers left and the pull toward the last
        # complete frame cannot hold within TRUST_SD_DEG: a break in the line, not a guess
        gap = np.isfinite(out) & ~(sd <= TRUST_SD_DEG) & self._gap_frames
        out[gap] = np.nan
        if self.untrusted:
            cols = [_COL[c] for c in self.untrusted]
            out[:, cols] = np.nan
        _relative(out)

    def _static_sd(self, g) -> np.ndarray:
        """(C,) degrees: each chain angle's SD (`_chain_sd`) at the static pose of geometry g (NaN where the
        chain does not give the column); cached per geometry."""
        hit = self._cache.get(("static_sd", id(g)))
        if hit is not None:
            return hit
        from handcal.calibration.cor.planar import N_PARAMS

        c = g.centres
        fa = _finger_arrays(g)
        gg = np.concatenate([fa["params"], np.asarray(c.thumb_fit.params_, float)[None, :N_PARAMS]])
        p0 = np.array([g.zero.get(f"{f}_mcp_fe", 0.0) for f in FINGERS] + [0.0])
        phi = np.column_stack([np.nan_to_num(p0), np.zeros(5), np.zeros(5)])
        sd = np.rad2deg(_chain_sd(gg, np.zeros((5, 3, 2)), phi, np.zeros(5)))
        out = np.full(len(ANGLE_COLUMNS), np.nan)
        for i in range(4):
            out[fa["out"][i][1:]] = sd[i]
        if g.thumb_joints_measured and (g.cmc_measured or g.thumb_planar_ok):      # the planar chain's
            out[_COL["thumb_mcp_fe"]], out[_COL["thumb_ip_fe"]] = sd[4, 1], sd[4, 2]
        out[_COL["thumb_cmc_fe"]] = out[_COL["thumb_cmc_abad"]] = sd[4, 0]
        self._cache[("static_sd", id(g))] = out
        return out

    def begin_take(self) -> None:
        """Keep every frame from now on and the angles given for it (the take in progress, for
        `take_markers` and `take_angles`) until `end_take`. A provisional zero (no static take yet) is
        dropped: the take's own first still half second is the zero (the static take's pose)."""
        if self._geometry.provisional:
            g = self._geometry
            self.set_geometry(LiveGeometry.default(self.hand_length_mm, self.palm_width_mm, g.marker_set))
            self._still = None
        self._in_take = (None, [])
        self._take_out = []
        self._take_geo = self._geometry

    def end_take(self) -> None:
        self._in_take = None
        self._take_out = []

    def take_angles(self) -> np.ndarray | None:
        """(n, C) degrees: the angles of the take so far as the live plot shows them (each new geometry's
        window drawn again on it, as `redraw` does for the plot); None if not in a take."""
        if self._in_take is None:
            return None
        return np.concatenate(self._take_out) if self._take_out else np.zeros((0, len(ANGLE_COLUMNS)))

    def take_markers(self, rate_hz: float | None = None) -> MarkerData | None:
        """The frames seen since `begin_take` (MarkerData as given, lab mm; rate_hz None: the measured
        `rate_hz_`), None if none or not in a take."""
        take = self._in_take
        if take is None or not take[1]:
            return None
        return MarkerData(take[0], np.concatenate(take[1]), rate_hz or self.rate_hz_, source=IN_PROGRESS)

    def _dorsum_pose(self, g, dorsum):
        """Hand-frame pose (R (k,3,3), t (k,3): hand = R lab + t) of each frame from its dorsum markers. A frame
        with all of them is fitted to the static template; one with some hidden (at least three seen) to
        where the markers it sees sat in the hand frame in the last complete frame (carried across blocks):
        the dorsum's skin moves a few tenths of a millimetre with the knuckles, so fitting a subset to the
        static template would move the frame, and every finger angle with it, by several degrees each time a
        dorsum marker hides or comes back."""
        from handcal.hand_model.geometry import kabsch_weighted

        r, t = kabsch(g.frame.template_, dorsum)
        vis = np.isfinite(dorsum).all(-1)
        full = vis.all(1)
        part = ~full & (vis.sum(1) >= 3)
        if not part.any() and not full.any():
            return r, t
        seen = np.einsum("kij,knj->kni", r, np.nan_to_num(dorsum)) + t[:, None, :]      # hand-frame positions
        k = dorsum.shape[0]
        pos = np.where(full, np.arange(k), -1)
        last = np.maximum.accumulate(pos)
        if part.any():
            prev, prev_lab = self._dorsum_seen, self._dorsum_lab
            if prev is not None and prev.shape != dorsum.shape[1:]:    # carried from a frame on other markers
                prev = prev_lab = None
            tmpl = np.where(last[:, None, None] >= 0, seen[np.maximum(last, 0)],
                            prev if prev is not None else g.frame.template_)
            i = np.flatnonzero(part)
            ref = dorsum[i]
            w = vis[i].astype(float)
            lab0 = np.where(last[i, None, None] >= 0, dorsum[np.maximum(last[i], 0)],
                            prev_lab if prev_lab is not None else np.nan)
            if np.isfinite(lab0).all():
                # the four MCP markers alone lie nearly on a line: the roll about it would follow their noise.
                # A hidden marker stands in, lightly weighted, where it was in the last complete frame moved
                # with the markers seen, which fixes that roll and little else
                shift = (np.nanmean(np.where(vis[i, :, None], ref - lab0, np.nan), axis=1))[:, None, :]
                ref = np.where(vis[i, :, None], ref, lab0 + shift)
                w = np.where(vis[i], 1.0, HIDDEN_DORSUM_WEIGHT)
            rr, tt = kabsch_weighted(np.nan_to_num(ref), tmpl[i], w)
            r[i], t[i] = rr, tt
        if full.any():
            j = np.flatnonzero(full)[-1]
            self._dorsum_seen, self._dorsum_lab = seen[j].copy(), dorsum[j].copy()
        return r, t

    def redraw(self, points, labels) -> np.ndarray:
        """(k, C) degrees: frames seen before (points (k, n, 3) lab mm) on the current geometry, as `update`
        gives them but by a separate estimator (this one's state is left as it is): the live plot's window
        drawn again when the zero changes, so that no line steps where it changed."""
        g = self._geometry
        other = LiveAngleEstimator(self.hand_length_mm, self.palm_width_mm, self.side, geometry=g)
        other._coupling = self._coupling
        other.rate_hz_, other._rate_t = self.rate_hz_, None          # this one's rate, held
        out = other.update(np.asarray(points, float), labels)
        if self.untrusted:
            out[:, [_COL[c] for c in self.untrusted]] = np.nan
            _relative(out)
        return out

    def _provisional_zero(self, g, pts, labels):
        """Before any static take: the geometry of a provisional static pose once the last ZERO_S of frames
        (at the measured rate) that show the whole marker set were held still (swapped in, as set_geometry would); None until then."""
        need = DORSUM_LABELS + (_REF_LABELS if g.marker_set == "reference" else _IK_LABELS)
        up = tuple(str(lab).upper() for lab in labels)
        if not set(need) <= set(up):
            return None
        idx = [up.index(lab) for lab in need]
        full = np.isfinite(pts[:, idx]).all(axis=(1, 2))
        keep = self._still is not None and self._still[0] == up
        buf = np.concatenate([self._still[1], pts[full]]) if keep else pts[full]
        n_zero = _frames(ZERO_S, self.rate_hz_)
        self._still = (up, buf[-n_zero:])
        frames = self._still[1]
        if frames.shape[0] < n_zero:
            return None
        nd = len(DORSUM_LABELS)
        chain = 3 if g.marker_set == "reference" else 1
        sel = frames[:, idx]
        mcp = sel[:, 1:nd]                                                # MCP2..MCP5
        nail = sel[:, nd:nd + 4 * chain].reshape(-1, 4, chain, 3)[:, :, -1]
        if np.linalg.norm(nail - mcp, axis=-1).std(axis=0).max() > ZERO_STILL_MM:
            return None
        m = MarkerData(tuple(labels), frames.copy(), self.rate_hz_, source="provisional zero")
        if g.marker_set == "ik":
            bent = _bent_fingers(m.mirrored() if self.side == "left" else m, self.hand_length_mm,
                                 self.palm_width_mm)
            if bent:                      # the model's straight finger would be this bent one: no zero from it
                self.untrusted = _bent_words(bent)
                return None
            self.untrusted = {}
        geo = LiveGeometry.from_static(m, self.hand_length_mm, self.palm_width_mm, self.side, g.marker_set)
        from dataclasses import replace

        where = ("the hand as held still at the start of this recording" if self._in_take is not None else
                 "the hand as last held still for half a second")
        geo = replace(geo, provisional=True, trials=(where,),
                      description="Joint centres from hand size until the movements are recorded.")
        geo = geo.with_coupling(self._coupling)
        with self._lock:
            if self._geometry is g:                       # not replaced meanwhile by set_geometry
                self._geometry = geo
                self.marker_set = geo.marker_set
            self._still = None
            return self._geometry

    def _first_frame(self, g, dorsum):
        full = np.flatnonzero(np.isfinite(dorsum).all(axis=(1, 2)))
        if full.size == 0:
            return None
        frame = DorsumFrame.fit(MarkerData(DORSUM_LABELS, dorsum[full[:1]], 100.0), self.hand_length_mm)
        with self._lock:
            if self._geometry is g:                       # not replaced meanwhile by set_geometry
                self._geometry = g.with_frame(frame)
            return self._geometry if self._geometry.frame is not None else g.with_frame(frame)


_REF_LABELS = tuple(lab for f in FINGERS for lab in FINGER_CHAIN[f]) + THUMB_CHAIN


def _bent_fingers(still: MarkerData, hand_length_mm: float, palm_width_mm: float) -> dict:
    """Reduced set, a pose held still before any static take (MarkerData, right-handed): {finger: (flexion deg,
    reach share)} of the fingers it does not hold straight out of the palm: the DIP marker seen from the MCP
    centre (under the MCP marker at the default marker depth) more than STRAIGHT_FLEX_DEG out of the palm's
    plane, or nearer than STRAIGHT_REACH_FRAC of the straight finger of an anthropometric hand of that size
    (`HandModel.anthropometric`); a finger whose markers are not seen is not judged."""
    from handcal.calibration.personalised.personalised_model import MCP_MARKER_DEPTH

    still = MarkerData(still.labels, np.nanmedian(still.points, axis=0)[None], still.rate_hz)   # held still: one frame
    frame = DorsumFrame.fit(still.subset(DORSUM_LABELS), hand_length_mm)
    reach = _straight_reach_mm(float(hand_length_mm), float(palm_width_mm))
    pts = frame.static_points(still, tuple(DIP_LABELS[f] for f in FINGERS) + tuple(FINGER_LABELS[f][0] for f in FINGERS))
    out = {}
    for i, f in enumerate(FINGERS):
        d = pts[i] - (pts[4 + i] - MCP_MARKER_DEPTH * np.array([0.0, 0.0, 1.0]))
        if not np.isfinite(d).all():
            continue
        flex = float(np.rad2deg(np.arctan2(-d[2], d[0])))      # hand frame: x distal, z dorsal
        share = float(np.linalg.norm(d)) / reach[f]
        if abs(flex) > STRAIGHT_FLEX_DEG or share < STRAIGHT_REACH_FRAC:
            out[f] = (flex, share)
    return out


@functools.lru_cache(maxsize=8)
def _straight_reach_mm(hand_length_mm: float, palm_width_mm: float) -> dict:
    """{finger: mm} from the MCP centre to the DIP marker of the straight finger of an anthropometric hand of
    that size (`HandModel.anthropometric`): built once per hand size, not on every update a bent pose is held."""
    from handcal.hand_model import HandModel

    model = HandModel.anthropometric(hand_length_mm, palm_width_mm, "right")
    fingers = model.fingers
    return {f: float(np.linalg.norm(fingers[f].dip_marker_offset + np.array([fingers[f].lengths[0], 0.0, 0.0])))
            for f in FINGERS}


def _bent_words(bent: dict) -> dict:
    """{column: plain words} of the fingers `_bent_fingers` found bent (no provisional zero from that pose)."""
    from handcal.calibration.vocabulary import angle_name

    out = {}
    for f, (flex, _) in bent.items():
        for col in finger_columns(f):
            out[col] = (f"{angle_name(col)}: not shown yet, the hand was held still with this finger bent (its "
                        f"tip about {flex:.0f} degrees out of the palm's plane); with one marker per finger the "
                        "angles are measured from a pose held with the fingers straight (the static pose)")
    return out
_IK_LABELS = tuple(DIP_LABELS.values()) + THUMB_CHAIN


def _swing_onto(a, b, w):
    """(N,3): w (3,) turned by the smallest rotation taking unit a (3,) onto unit b (N,3) (joint_centres._swing)."""
    v = cross(np.broadcast_to(a, b.shape), b)
    k = 1.0 / np.maximum(1.0 + b @ a, 1e-9)
    vw = cross(v, np.broadcast_to(w, b.shape))
    return w + vw + cross(v, vw) * k[:, None]


def _to_plane(base, m, axis, ref):
    """m (N,3,3) hand frame -> (N,3,2) coordinates in the flexion plane (axis (N,3), in-plane reference
    ref (N,3) or (3,)), relative to base ((N,1,3) or (3,)); as cor.planar.PlanarJointFit.to_plane."""
    ref = np.broadcast_to(ref, axis.shape)
    e1 = ref - axis * (ref * axis).sum(1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        e1 = e1 / np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = cross(axis, e1)
    d = m - base
    return np.stack([(d * e1[:, None]).sum(-1), (d * e2[:, None]).sum(-1)], -1)


def _finger_arrays(g: LiveGeometry) -> dict:
    """The geometry's finger quantities stacked for the four fingers (cached per geometry)."""
    c = g.centres
    cols = [finger_columns(f) for f in FINGERS]
    return {"base": np.stack([np.asarray(c.mcp[f], float) for f in FINGERS]),
            "lateral": np.stack([np.nan_to_num(np.asarray(c.lateral.get(f, np.zeros(3)), float)) for f in FINGERS]),
            "params": np.stack([c.finger_fits[f].params_ for f in FINGERS]),
            "zero": np.array([[g.zero.get(col, np.nan) for col in cc] for cc in cols]),
            "out": np.array([[_COL[col] for col in cc] for cc in cols])}


def _reference_block(g: LiveGeometry, hand, out, carry: dict, cache: dict, sd_out=None, gap_out=None,
                     rate_hz: float = DEFAULT_RATE_HZ) -> None:
    """Reference angles of k frames (hand (k, 15, 3): PIP/DIP/TIP of each finger, then MCP1, IP1, TIP1) into
    out (k, C) degrees. A frame with all three markers of a digit is solved from them alone; one with a
    marker missing is pulled toward the angles of the digit's last complete frame (carried across blocks in
    `carry`), as the reference method does across gaps, but only up to DEFAULT_MAX_GAP_S (0.2 s, at rate_hz Hz) after it; NaN
    otherwise (and with no marker at all). Same equations as handcal.calibration.angles.reference / joint_centres, the
    four fingers in one batch."""
    from handcal.calibration.cor.planar import N_PARAMS
    from handcal.calibration.personalised.joint_centres import azimuth_terms
    from handcal.calibration.angles.reference import thumb_cmc_angles

    c = g.centres
    k = hand.shape[0]
    fa = cache.get(id(g))
    if fa is None:
        cache.clear()
        fa = cache[id(g)] = _finger_arrays(g)
    # fingers, finger-major (4k frames): the flexion plane's azimuth from the markers at their static lateral
    # offsets (joint_centres.finger_axis), then the planar chain in it
    m = hand[:, :12].reshape(k, 4, 3, 3).transpose(1, 0, 2, 3).reshape(4 * k, 3, 3)
    base = np.repeat(fa["base"], k, axis=0)
    psi, w = azimuth_terms(base[:, None, :], m, np.repeat(fa["lateral"], k, axis=0))
    ang = np.arctan2((w * np.sin(psi)).sum(1), (w * np.cos(psi)).sum(1))
    ang[w.sum(1) <= 0] = np.nan
    axis = np.stack([-np.sin(ang), np.cos(ang), np.zeros_like(ang)], axis=1)
    xf = _to_plane(base[:, None, :], m, axis, np.array([1.0, 0.0, 0.0]))
    # thumb: its hinge axis from its own chain, the static one swung with it where the chain is incomplete
    mt = hand[:, 12:15]
    fit = c.thumb_fit
    xt, taxis, d = _thumb_plane(c, mt)
    x = np.concatenate([xf, xt])
    gg = np.concatenate([np.repeat(fa["params"], k, axis=0), np.broadcast_to(fit.params_, (k, N_PARAMS))])
    phi, pw = _solve_causal(gg, x, k, carry, _frames(DEFAULT_MAX_GAP_S, rate_hz), rate_hz)
    sd = _chain_sd(gg, x, phi, pw)
    if gap_out is not None:
        gp = (pw > 0).reshape(5, k)
        for i in range(4):
            gap_out[:, fa["out"][i]] = gp[i][:, None]
        for col in ("thumb_cmc_fe", "thumb_cmc_abad", "thumb_mcp_fe", "thumb_ip_fe"):
            gap_out[:, _COL[col]] = gp[4]
    # finger columns: ab-ad = the plane's azimuth, then MCP, PIP, DIP; relative to the static pose
    pf = phi[:4 * k]
    ok = np.isfinite(pf).all(1)
    vals = np.column_stack([ang, pf]).reshape(4, k, 4) - fa["zero"][:, None, :]
    vals[..., 0] = (vals[..., 0] + np.pi) % (2 * np.pi) - np.pi
    vals[~ok.reshape(4, k)] = np.nan
    for i in range(4):
        out[:, fa["out"][i]] = np.rad2deg(vals[i])
    if sd_out is not None:
        sf = np.rad2deg(sd[:4 * k]).reshape(4, k, 3)
        for i in range(4):
            sd_out[:, fa["out"][i][1:]] = sf[i]
        sd_out[:, _COL["thumb_cmc_fe"]] = sd_out[:, _COL["thumb_cmc_abad"]] = np.rad2deg(sd[4 * k:, 0])
    ph = phi[4 * k:]
    okt = np.isfinite(ph).all(1)
    u0 = g.zero.get("_thumb_u0")
    if u0 is not None and np.isfinite(u0).all():
        ref = np.nan_to_num(d)
        e1 = ref - taxis * (ref * taxis).sum(1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            e1 = e1 / np.linalg.norm(e1, axis=1, keepdims=True)
        e2 = cross(taxis, e1)
        u = fit.params_[0] * (np.cos(ph[:, :1]) * e1 + np.sin(ph[:, :1]) * e2)
        a, b = thumb_cmc_angles(u, u0, c.cmc, c.mcp["ring"])
        out[:, _COL["thumb_cmc_fe"]] = np.rad2deg(np.where(okt, a, np.nan))
        out[:, _COL["thumb_cmc_abad"]] = np.rad2deg(np.where(okt, b, np.nan))
    if g.thumb_joints_measured and (g.cmc_measured or g.thumb_planar_ok):
        # thumb MCP and IP once their centres and the chain's base (CMC) are fitted: the planar chain's joint
        # angles relative to the static pose (the marker chain's bends read 10-13 deg off on a small thumb;
        # on a guessed base the chain reads 16 deg off while the thumb circles)
        for j, col in ((1, "thumb_mcp_fe"), (2, "thumb_ip_fe")):
            out[:, _COL[col]] = np.rad2deg(np.where(okt, ph[:, j] - g.zero.get(col, np.nan), np.nan))
            if sd_out is not None:
                sd_out[:, _COL[col]] = np.rad2deg(sd[4 * k:, j])
    else:
        _thumb_chain_angles(g, mt, out, sd_out)
    _relative(out)


def _thumb_plane(c, mt):
    """The thumb's markers mt (N,3,3) (MCP1, IP1, TIP1, hand frame) in its flexion plane: (x (N,3,2), the
    plane's axis (N,3), the in-plane reference d (N,3), CMC centre -> MCP1 marker). The hinge axis
    (joint_centres.thumb_axis): the chain's own normal pulled toward the static axis swung with the thumb."""
    from handcal.hand_model.geometry import normalise
    from handcal.calibration.personalised.joint_centres import THUMB_PLANE_PRIOR_MM2

    tb = np.asarray(c.cmc, float)
    d = normalise(mt[:, 0] - tb)
    swung = _swing_onto(normalise(np.asarray(c.thumb_dir_static, float)), np.nan_to_num(d),
                        normalise(np.asarray(c.thumb_fit.axis_, float)))
    nrm = cross(mt[:, 1] - mt[:, 0], mt[:, 2] - mt[:, 1]) + 0.5 * cross(mt[:, 0] - tb, mt[:, 2] - tb)
    nrm = np.where((nrm * swung).sum(-1, keepdims=True) < 0, -nrm, nrm)
    taxis = normalise(nrm + THUMB_PLANE_PRIOR_MM2 * swung)
    taxis = np.where(np.isfinite(taxis).all(1, keepdims=True), taxis, swung)
    taxis[~np.isfinite(d).all(1)] = np.nan
    return _to_plane(tb, mt, taxis, np.nan_to_num(d)), taxis, d


def _solve_causal(gg, x, k, carry, max_gap_frames: int, rate_hz: float = DEFAULT_RATE_HZ):
    """Chain angles (5k, 3) of the five digits' k frames (stacked digit-major), see `_reference_block`.
    carry {digit index: (angles (3,), frames since)} is read and updated (the last complete frame); a frame
    is pulled toward it up to max_gap_frames after it, the pull weakening with the time since it (frames at
    rate_hz Hz; joint_centres.gap_prior_weight)."""
    from handcal.calibration.cor.planar import solve_angles
    from handcal.calibration.personalised.joint_centres import gap_prior_weight

    vis = np.isfinite(x).all(-1)
    nvis = vis.sum(1)
    full = nvis == 3
    phi = np.full((x.shape[0], 3), np.nan)
    fi = np.flatnonzero(full)
    if fi.size:
        phi[fi] = solve_angles(gg[fi], x[fi], iters=LIVE_ITERATIONS)
    prior = np.full_like(phi, np.nan)
    dist = np.full(x.shape[0], np.inf)
    for d in range(x.shape[0] // k):
        sl = slice(d * k, (d + 1) * k)
        ok = full[sl] & np.isfinite(phi[sl]).all(1)
        start, since = carry.get(d, (np.full(3, np.nan), np.inf))
        pos = np.where(ok, np.arange(k), -1)
        last = np.maximum.accumulate(pos)
        src = np.where(last[:, None] >= 0, phi[sl][np.maximum(last, 0)], start)
        prior[sl] = src
        dist[sl] = np.where(last >= 0, np.arange(k) - last, since + 1 + np.arange(k))
        if ok.any():
            j = np.flatnonzero(ok)[-1]
            carry[d] = (phi[sl][j].copy(), float(k - 1 - j))
        else:
            carry[d] = (start, since + k)
    use = ~full & (nvis >= 1) & (dist <= max_gap_frames) & np.isfinite(prior).all(1)
    pi = np.flatnonzero(use)
    if pi.size:
        pw = gap_prior_weight(dist[pi], rate_hz)
        phi[pi] = solve_angles(gg[pi], x[pi], prior=prior[pi], prior_w=pw, iters=LIVE_ITERATIONS)
    prior_w = np.zeros(x.shape[0])
    if pi.size:
        prior_w[pi] = pw
    return phi, prior_w


def _chain_sd(gg, x, phi, prior_w):
    """(N, 3) rad: the SD of each chain angle (proximal segment, joint 1, joint 2) that a skin-marker error
    of SKIN_SD_MM per coordinate gives, from the chain's Jacobian at the solution (the markers seen, and the
    prior of a frame solved across a gap); inf where the markers seen do not determine an angle."""
    from handcal.calibration.cor.planar import N_PARAMS, chain_rows

    n = x.shape[0]
    out = np.full((n, 3), np.inf)
    ok = np.isfinite(phi).all(1)
    if not ok.any():
        return out
    i = np.flatnonzero(ok)
    gc = tuple(gg[i, c] for c in range(N_PARAMS))
    _, j0, j1, j2 = chain_rows(gc, phi[i, 0], phi[i, 1], phi[i, 2])
    vis = np.repeat(np.isfinite(x[i]).all(-1), 2, axis=1).T.astype(float)       # (6, m)
    J = np.stack([j0, j1, j2]) * vis                                               # (3, 6, m)
    A = np.einsum("arm,brm->mab", J, J) + (prior_w[i] ** 2)[:, None, None] * np.eye(3)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        det = np.linalg.det(A)
        good = np.abs(det) > 1e-9
        cov = np.full_like(A, np.inf)
        cov[good] = np.linalg.inv(A[good])
        out[i] = SKIN_SD_MM * np.sqrt(np.abs(np.einsum("mii->mi", cov)))
    return out


def _shrunk_abad(abad, X, Y, lim):
    """(N,) rad: a finger's azimuth from one marker, shrunk toward the static pose's (0) by its precision, as
    the offline IK does (`ik_robust.estimate_fingers`, FingerPrior's lateral_sd_mm, plane_tilt_sd_deg,
    abad_sd_deg): the marker's lateral error over its horizontal distance X from the MCP axis (small in a
    fist: there a millimetre of skin play turns the raw azimuth by 5-10 degrees). X, Y (N,) mm: the marker
    in the flexion plane (`finger_plane`); lim: the model's finger limits (abad row 0)."""
    from handcal.calibration.angles.ik_robust import FingerPrior

    pr = FingerPrior()
    var_meas = (pr.lateral_sd_mm ** 2 + (np.deg2rad(pr.plane_tilt_sd_deg) * Y) ** 2) / np.maximum(np.abs(X), 1e-3) ** 2
    var_pri = np.deg2rad(pr.abad_sd_deg) ** 2
    return np.clip(abad * var_pri / (var_pri + var_meas), lim[0, 0], lim[0, 1])


def _relative(out) -> None:
    for col, (f1, f2) in zip(RELATIVE_ABAD, zip(FINGERS[:-1], FINGERS[1:])):
        out[:, _COL[col]] = out[:, _COL[f"{f1}_mcp_abad"]] - out[:, _COL[f"{f2}_mcp_abad"]]


def _ik_block(g: LiveGeometry, hand, out, branch: dict, rate_hz: float = DEFAULT_RATE_HZ) -> None:
    """Reduced set: finger angles from each DIP marker alone, relative to the static pose; degrees into out.

    The marker as the skin moves it (it rolls and slides with DIP: the PIP/DIP fit's b_2, s_2, `ik_angles.centres_marker_model`),
    and on each elbow branch PIP as the posterior mean given the marker's reach r from the MCP centre,
    r ~ N(r(PIP), SKIN_SD_MM), under the offline IK's prior (`ik_robust.PipTables`: a peak at the static pose,
    weight LIVE_SPIKE_WEIGHT, over a uniform PIP): a straight finger reads straight, not the PIP of the
    farthest reach (near extension r is stationary in PIP). This is the offline estimator's per-frame step;
    what needs the whole take (the weight's EM, the MCP priors, the MCP-PIP line, the branch chain, the
    smoother) is left out. The elbow branch changes only where the twins meet: a frame whose marker comes
    within TOUCH_TOL_MM of its farthest reach turns it to the lower (extended) one; a frame closer than the
    extended finger's reach by EXT_TOL_MM (the lower branch cannot reach it) to the upper one; so does the
    direction the marker moved through its farthest reach over the last PASS_WINDOW_S (at rate_hz Hz; `_reach_passage`:
    on bending, upper; back unbending, lower); every other frame keeps the last one (carried across blocks). MCP turns the chain at that PIP onto the marker, DIP is
    the model's coupling of PIP, ab-ad the azimuth shrunk by its precision (`_shrunk_abad`)."""
    from handcal.calibration.angles.ik_angles import centres_marker_model
    from handcal.calibration.angles.ik_robust import FingerPrior, cached_reach_curve, pip_tables
    from handcal.hand_model.ik_finger import finger_plane

    model = g.model
    zf = g.zero.get("_finger", {})
    lim = model.limits.finger
    spike_sd = np.deg2rad(FingerPrior().spike_sd_deg)
    for i, f in enumerate(FINGERS):
        m = hand[:, i]
        curve = cached_reach_curve(model, f, *centres_marker_model(g.centres, f))
        tab = pip_tables(curve, SKIN_SD_MM, spike_sd, 0.0)
        abad, X, Y, _ = finger_plane(model, f, m)
        r = np.hypot(X, Y)
        fin = np.isfinite(r)
        parts = tab.lookup_parts(np.where(fin, r, curve.r_max), LIVE_SPIKE_WEIGHT)
        mean = []
        for b in ("lower", "upper"):
            (ms, ls, _), (mb, lb, _) = parts[(b, "spike")], parts[(b, "slab")]
            with np.errstate(invalid="ignore"):
                tot = np.logaddexp(ls, lb)
                ws = np.exp(ls - np.where(np.isfinite(tot), tot, 0.0))
            mean.append(np.where(np.isfinite(tot), ws * ms + (1.0 - ws) * mb, mb))
        with np.errstate(invalid="ignore"):
            to_up = fin & (r < curve.r_ext - EXT_TOL_MM)
        on, back = _reach_passage(curve, r, np.arctan2(Y, X), fin, branch, f, _frames(PASS_WINDOW_S, rate_hz))
        back &= ~to_up
        to_up |= on & ~back
        with np.errstate(invalid="ignore"):
            to_lo = ((fin & (r > curve.r_max - TOUCH_TOL_MM)) | back) & ~to_up
        decided = to_up | to_lo
        idx = np.where(decided, np.arange(m.shape[0]), -1)
        last = np.maximum.accumulate(idx)
        use_up = np.where(last >= 0, to_up[np.maximum(last, 0)], branch.get(f, False))
        if decided.any():
            branch[f] = bool(to_up[np.flatnonzero(decided)[-1]])
        pip = np.clip(np.where(use_up, mean[1], mean[0]), lim[2, 0], lim[2, 1])
        mcp = np.clip(curve.mcp(X, Y, pip), lim[1, 0], lim[1, 1])
        dip = np.clip(model.fingers[f].dip(pip), lim[3, 0], lim[3, 1])
        q = np.column_stack([_shrunk_abad(abad, X, Y, lim), mcp, pip, dip]) - np.asarray(zf.get(f, np.zeros(4)))
        q[~fin] = np.nan
        out[:, [_COL[c] for c in finger_columns(f)]] = np.rad2deg(q)
    from handcal.calibration.angles.reference import thumb_cmc_angles

    c = g.centres
    u0 = np.asarray(g.zero.get("_thumb_dir0", np.full(3, np.nan)), float)
    if np.isfinite(u0).all():
        a, b = thumb_cmc_angles(hand[:, 4] - c.cmc, u0, c.cmc, c.mcp["ring"])
        out[:, _COL["thumb_cmc_fe"]] = np.rad2deg(a)
        out[:, _COL["thumb_cmc_abad"]] = np.rad2deg(b)
    _thumb_chain_angles(g, hand[:, 4:7], out)
    _relative(out)


def _last(a, n: int):
    """The last n values of a (m,), NaN-padded in front when m < n."""
    return np.concatenate([np.full(max(0, n - a.shape[0]), np.nan), a])[a.shape[0] + max(0, n - a.shape[0]) - n:]


def _reach_passage(curve, r, phi, fin, state: dict, f: str, n: int):
    """Reduced set, the direction cue of the twin zone: (on (k,), back (k,)) bool of one finger's k frames.

    on: within the last n frames (PASS_WINDOW_S) the marker came beyond the model's farthest reach by PASS_BEYOND_MM
    (farther than the model reaches at any PIP: the finger is at the twins' meeting), has since come nearer by
    PASS_DROP_MM and turned palmward about the MCP centre by PASS_TURN_DEG (its in-plane angle phi): the
    finger bent on through its farthest reach, onto the flexed twin (the straight twin would have it unbend
    while the knuckle flexes faster). back: the same within PASS_BACK_MM of the farthest reach, turned dorsally
    (unbending through it: the straight twin). r, phi (k,) mm, rad: the marker in the flexion plane; fin (k,):
    seen. state[("reach", f)]: the last n - 1 frames' r and phi, read and updated (causal, the
    same in blocks of any size; a history of another length, from another rate, NaN-padded or cut)."""
    from numpy.lib.stride_tricks import sliding_window_view

    k = r.shape[0]
    hr, hp = state.get(("reach", f), (np.zeros(0), np.zeros(0)))
    hr, hp = _last(hr, n - 1), _last(hp, n - 1)
    rr, pp = np.concatenate([hr, r]), np.concatenate([hp, phi])
    state[("reach", f)] = (rr[-(n - 1):].copy(), pp[-(n - 1):].copy())
    win = sliding_window_view(np.where(np.isfinite(rr), rr, -np.inf), n)            # (k, n): the last is the frame
    j = np.argmax(win, axis=1)                                                      # the farthest frame in it
    far = win[np.arange(k), j]
    turn = phi - sliding_window_view(pp, n)[np.arange(k), j]
    with np.errstate(invalid="ignore"):
        came_back = fin & (r <= far - PASS_DROP_MM)
        on = came_back & (far >= curve.r_max + PASS_BEYOND_MM) & (turn >= np.deg2rad(PASS_TURN_DEG))
        back = came_back & (far >= curve.r_max - PASS_BACK_MM) & (turn <= -np.deg2rad(PASS_TURN_DEG))
    return on, back


# ---------------------------------------------------------------------------------------- offline (CLI)
def live_trial_angles(session, trial, block: int = LIVE_BLOCK_FRAMES, geometry: LiveGeometry | None = None,
                      marker_set: str | None = None, why: dict | None = None, window_s: float = REDRAW_WINDOW_S):
    """AngleTable (degrees) of one take as the live plot shows it: the take's frames fed to a fresh
    estimator in blocks of `block` frames; when its zero changes during the take (the provisional zero of a
    take before any static one) the last `window_s` before the change are redrawn on the new zero, as the
    plot redraws its window (`LiveAngleEstimator.redraw`). geometry: what the estimator rests on (default:
    what the wizard had while recording it, the non-validation takes listed before it in session.json;
    none before the first static take: no zero until the hand is held still). why: filled with {column:
    plain words} of the angles not shown (`LiveAngleEstimator.untrusted`)."""
    from handcal.devices.files.session_io import load_trial_markers

    session = _as_session(session)
    tr = session.trial(trial) if isinstance(trial, str) else trial
    if geometry is None:
        geometry = LiveGeometry.from_session(_session_before(session, tr), marker_set or marker_set_of(session))
    sub = session.subject
    refit = None
    if tr.kind in REFIT_KINDS and not tr.validation:
        before, ms = _session_before(session, tr), geometry.marker_set

        def refit(so_far):
            return LiveGeometry.from_session(before, ms, partial=(tr.kind, so_far))
    return live_angles_of(load_trial_markers(session, tr), sub.hand_length_mm, sub.palm_width_mm, sub.side,
                          geometry, block, why, window_s, refit)


def live_angles_of(m: MarkerData, hand_length_mm: float, palm_width_mm: float, side: str = "right",
                   geometry: LiveGeometry | None = None, block: int = LIVE_BLOCK_FRAMES, why: dict | None = None,
                   window_s: float = REDRAW_WINDOW_S, refit=None):
    """AngleTable (degrees) of a take's markers (as recorded) as the live plot showed them with `geometry`
    (None: no take before it), see `live_trial_angles`. refit(MarkerData so far) -> LiveGeometry | None: the
    wizard's refit of the take's own centres as it goes (`LiveView.tick`): called every REFIT_EVERY_S of
    the take, its geometry swapped in REFIT_LATENCY_S later (the worker's time) and the window redrawn."""
    from handcal.calibration.angles.angle_table import AngleTable

    if geometry is None:
        geometry = LiveGeometry.default(hand_length_mm, palm_width_mm)
    est = LiveAngleEstimator(hand_length_mm, palm_width_mm, side, geometry=geometry)
    step = max(1, int(block))
    values = np.full((m.n_frames, len(ANGLE_COLUMNS)), np.nan)
    t = m.time_s
    due = REFIT_EVERY_S
    pending = []                                         # (time to swap in, geometry)
    for i in range(0, m.n_frames, step):
        before = est.geometry
        if refit is not None and i and t[i - 1] >= due:
            due += REFIT_EVERY_S
            geo = refit(MarkerData(m.labels, m.points[:i], m.rate_hz, source=IN_PROGRESS))
            if geo is not None:
                pending.append((t[i - 1] + REFIT_LATENCY_S, geo))
        if pending and t[i] >= pending[0][0]:
            est.set_geometry(pending.pop(0)[1])
        values[i:i + step] = est.update(m.points[i:i + step], m.labels, t[i:i + step])
        if est.geometry is not before:                  # a new zero: the plot's window drawn again on it
            lo = max(0, int(np.searchsorted(m.time_s, m.time_s[i] - window_s)))
            values[lo:i + step] = est.redraw(m.points[lo:i + step], m.labels)
    if why is not None:
        why.update(est.untrusted)
    return AngleTable(m.time_s, ANGLE_COLUMNS, values, np.zeros(len(ANGLE_COLUMNS)))


def _session_before(session, trial):
    """The session as the wizard had it while recording `trial`: the non-validation takes listed before it."""
    from dataclasses import replace

    names = [t.name for t in session.trials]
    pos = names.index(trial.name)
    return replace(session, trials=tuple(t for t in session.trials[:pos] if not t.validation))


def write_live_angle_tables(session_folder, out_dir, trials=None, block: int = LIVE_BLOCK_FRAMES,
                            progress=None, labels=None, windows=None) -> tuple[list, list]:
    """`handcal angles SESSION --method live`: DIR/<trial>.csv of every take with markers (or the named
    ones) as the wizard's live plot showed it (`live_trial_angles`), written atomically.
    labels, windows: the CLI's overrides of session.json (`handcal.devices.files.session_io.override_session`).
    -> (paths written, warnings in plain words)."""
    from handcal.core.atomic import publish_files
    from handcal.devices.files.session_io import override_session

    session = override_session(_as_session(session_folder), labels, windows)
    names = [t.name for t in session.trials if t.markers]
    if trials:
        for name in trials:
            session.trial(name)                         # InputError for an unknown name
        names = [n for n in names if n in set(trials)]
    say = progress or (lambda f, m: None)
    tables, warnings = {}, []
    for i, name in enumerate(names):
        say(i / max(len(names), 1), f"live angles: {name}")
        tr = session.trial(name)
        geometry = LiveGeometry.from_session(_session_before(session, tr), marker_set_of(session))
        why = {}
        tab = live_trial_angles(session, tr, block=block, geometry=geometry, why=why)
        tables[f"{name}.csv"] = tab
        warnings += [f"{name}: {text}" for text in why.values()]
        empty = [c for j, c in enumerate(tab.columns) if not np.isfinite(tab.values[:, j]).any() and c not in why]
        thumb = [c for c in empty if not geometry.has_static]
        rest = [c for c in empty if c not in thumb]
        if thumb:
            warnings.append(f"{name}: no live angle for {', '.join(thumb)} (no static pose before this take, "
                            "and the hand was not held still for half a second to measure from)")
        if rest:
            warnings.append(f"{name}: no live angle for {', '.join(rest)} (their markers were not seen)")
    say(1.0, "done")
    return publish_files(out_dir, {name: tab.to_csv for name, tab in tables.items()}), warnings


def fitted_coupling(personalised) -> dict:
    """{finger: hand_model.DipCoupling} of a personalised model (handcal.calibration.personalised.personalise), for `coupling`."""
    if personalised is None:                    # PersonalisedModel | None (nothing processed yet)
        return {}
    return {f: g.dip_coupling for f, g in personalised.model.fingers.items()}
