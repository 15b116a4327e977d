"""The subject's personalised hand model as an OpenSim 4.x model (`.osim` XML), written without OpenSim.

    spec = osim_spec(hand_model, static_positions, name)     # bodies, joints, coordinates, markers (metres)
    text = osim_xml(spec)                                     # the .osim file's text

The model: the hand (dorsum and metacarpals, one rigid body) on a 6-coordinate joint to the ground
(`hand_rx`, `hand_ry`, `hand_rz`: body-fixed rotations about the ground's x, y, z, rad; `hand_tx`…`hand_tz`:
m), one body per phalanx (`<finger>_proximal`, `_middle`, `_distal`; `thumb_metacarpal`, `thumb_proximal`,
`thumb_distal`), each joint at the fitted centre of rotation with the axes of handcal's kinematic model
(`handcal.hand_model.fk`), its coordinates named as in `docs/angles.md` (radians) plus `thumb_cmc_opposition` (the
metacarpal's axial rotation, which handcal's thumb IK solves and the angle files leave out). Every body frame
is parallel to the hand frame in the static pose, with its origin at the joint centre at its base, so at all
coordinates zero the model is in the static pose and every marker sits where this subject's marker sat in
the static trial (`static_markers` of the calibration file). A left hand is the right-hand model mirrored
(y -> -y, each rotation axis k -> -M k), so its coordinates read with the same signs (`docs/angles.md`).
Masses and inertias are placeholders (a cylinder of each bone's length): the model is for kinematics.
"""
from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import escape

import numpy as np

from handcal.hand_model.digits import FINGERS
from handcal.hand_model.fk import finger_fk, thumb_fk
from handcal.hand_model.marker_labels import DORSUM_LABELS, FINGER_LABELS, THUMB_LABELS

MM = 1e-3
HAND_COORDINATES = ("hand_rx", "hand_ry", "hand_rz", "hand_tx", "hand_ty", "hand_tz")
OPPOSITION = "thumb_cmc_opposition"
SEGMENTS = {**{f: (f"{f}_proximal", f"{f}_middle", f"{f}_distal") for f in FINGERS},
            "thumb": ("thumb_metacarpal", "thumb_proximal", "thumb_distal")}
# the body each marker is fixed to (a marker over a joint: the segment distal to the joint; a nail: the distal)
MARKER_BODY = {**{lab: "hand" for lab in DORSUM_LABELS},
               **{FINGER_LABELS[f][j]: SEGMENTS[f][j - 1] for f in FINGERS for j in (1, 2, 3)},
               "CMC1": "thumb_metacarpal", "MCP1": "thumb_proximal", "IP1": "thumb_distal", "TIP1": "thumb_distal"}
# a marker over a hinge -> the body whose origin is that hinge's centre (its skin turns with that hinge)
SKIN_JOINT = {**{FINGER_LABELS[f][1]: SEGMENTS[f][1] for f in FINGERS},
              **{FINGER_LABELS[f][2]: SEGMENTS[f][2] for f in FINGERS},
              "MCP1": "thumb_proximal", "IP1": "thumb_distal"}
_DENSITY = 1100.0                    # kg/m^3, for the placeholder masses
_RADIUS_M = {"finger": 0.008, "thumb": 0.010}
HAND_MASS_KG = 0.4


@dataclass(frozen=True)
class Coordinate:
    """One generalised coordinate: name, range (low, high) (rad, or m for translations), rotational?"""

    name: str
    low: float
    high: float
    rotational: bool = True


@dataclass(frozen=True)
class BodyJoint:
    """A body and the joint to its parent: the joint centre (3,) m in the parent body's frame, the three
    rotation axes (3, 3) rows (unit, independent) with the coordinate each turns (None: fixed at 0), the
    translation coordinates (the hand's joint, and a marker's skin), the coordinates the joint owns, mass kg,
    mass centre (3,) m, inertia (Ixx, Iyy, Izz) kg m^2."""

    body: str
    parent: str
    joint: str
    centre: np.ndarray
    axes: np.ndarray
    rotations: tuple
    translations: tuple
    coordinates: tuple
    mass: float
    mass_center: np.ndarray
    inertia: tuple
    rot_scale: tuple = (1.0, 1.0, 1.0)         # rotation k = rot_scale[k] x its coordinate
    trans_axes: np.ndarray | None = None       # (3,3) rows, the translation axes (None: x, y, z)
    trans_scale: tuple = (1.0, 1.0, 1.0)       # translation k = trans_scale[k] x its coordinate (m per unit)


@dataclass(frozen=True)
class OsimMarker:
    name: str
    body: str
    location: np.ndarray           # (3,) m in the body's frame


@dataclass(frozen=True)
class OsimSpec:
    """name, bodies (parents first), markers, defaults {coordinate: value} (rad / m), notes (plain words),
    couplers: each skin coordinate follows its joint's coordinate (OpenSim CoordinateCouplerConstraint)."""

    name: str
    bodies: tuple
    markers: tuple
    defaults: dict
    notes: tuple = ()
    couplers: tuple = ()   # (dependent, independent[, (x (K,), y (K,)) rad]): dependent = y(independent), default = it

    @property
    def coordinate_names(self) -> tuple:
        return tuple(c.name for b in self.bodies for c in b.coordinates)


def _complete(axes) -> np.ndarray:
    """(3,3): the given unit axes (rows) followed by unit vectors that make the three independent."""
    rows = [np.asarray(a, float) / np.linalg.norm(a) for a in axes]
    for e in np.eye(3):
        if len(rows) == 3:
            break
        cand = e - sum((e @ r) * r for r in rows)
        if np.linalg.norm(cand) > 0.3:
            rows.append(cand / np.linalg.norm(cand))
    return np.array(rows)


def _segment_mass(length_m: float, kind: str) -> tuple[float, tuple]:
    r = _RADIUS_M[kind]
    m = _DENSITY * np.pi * r * r * length_m
    i = m * (3 * r * r + length_m * length_m) / 12.0
    return float(m), (float(i), float(i), float(i))


def _rot_coords(names_ranges) -> tuple:
    return tuple(Coordinate(n, float(lo), float(hi)) for n, (lo, hi) in names_ranges)


def osim_spec(model, static_positions: dict, name: str, hand_pose=None, static_centres=None,
              skin: dict | None = None, dip_coupled: bool = True) -> OsimSpec:
    """model: hand_model.HandModel (mm, rad; right-hand convention with `side`); static_positions {label:
    (3,) mm or None} in the model's hand frame, right-hand convention (the calibration's `static_markers`);
    hand_pose: None or (R (3,3), t (3,) mm) of the hand frame in the lab, the hand joint's default pose;
    static_centres: None or {digit: (4,3) mm} the joint centres (base, joint 1, joint 2, tip) in the static
    pose, right-hand convention: the joints are put there (else where the model's straight chain has them);
    skin: None or {label: (roll, slide mm/rad)} for markers over a hinge (PIPk, DIPk, MCP1, IP1): the marker
    sits on a massless skin body that turns with roll x the joint's angle about the joint's axis and slides
    slide x the angle along the bone before the joint (the marker model of the personalised fit,
    `handcal.calibration.cor.planar`); other markers are rigid on their segment (`MARKER_BODY`);
    dip_coupled: each finger's DIP follows its PIP by the model's DIP(PIP) coupling (`FingerGeometry.dip`,
    sampled every degree over the PIP range and 20 deg beyond), as handcal's IK has it."""
    M = np.diag([1.0, model.mirror, 1.0])
    axis = (lambda k: np.asarray(k, float)) if model.mirror == 1.0 else (lambda k: -(M @ np.asarray(k, float)))
    lim_f, lim_t = model.limits.finger, model.limits.thumb
    bodies, origin = [], {"hand": np.zeros(3)}          # body -> its origin in the hand frame at zero (mm)
    hinge = {}                                          # body -> (parent, coordinate, axis, range) of its hinge
    dorsum = [static_positions.get(lab) for lab in DORSUM_LABELS]
    seen = [np.asarray(p, float) for p in dorsum if p is not None]
    hand_com = (M @ np.mean(seen, axis=0)) * MM if seen else np.zeros(3)
    big = 10.0
    bodies.append(BodyJoint("hand", "ground", "hand_free", np.zeros(3), np.eye(3),
                            HAND_COORDINATES[:3], HAND_COORDINATES[3:],
                            tuple(Coordinate(n, -np.pi, np.pi) for n in HAND_COORDINATES[:3])
                            + tuple(Coordinate(n, -big, big, False) for n in HAND_COORDINATES[3:]),
                            HAND_MASS_KG, hand_com, (HAND_MASS_KG * 0.09 ** 2 / 10,) * 3))
    zero4, zero5 = np.zeros((1, 4)), np.zeros((1, 5))

    def add_chain(specs, joints, kind):
        """One body and joint per (body, parent, joint, axes, coordinates, ranges) of a digit's chain;
        joints (4, 3) mm: its joint centres and tip in the hand frame at zero."""
        for k, (body, parent, joint, ax, coords, ranges) in enumerate(specs):
            origin[body] = joints[k]
            if k:
                hinge[body] = (parent, coords[0], axis(ax[0]), ranges[0][1])
            length = float(np.linalg.norm(joints[k + 1] - joints[k])) * MM
            mass, inertia = _segment_mass(length, kind)
            bodies.append(BodyJoint(body, parent, joint, (joints[k] - origin[parent]) * MM,
                                    _complete([axis(a) for a in ax]), coords + (None,) * (3 - len(coords)), (),
                                    _rot_coords(ranges), mass, 0.5 * (joints[k + 1] - joints[k]) * MM, inertia))

    for f in FINGERS:
        g = model.fingers[f]
        joints = _centres(static_centres, f, M, finger_fk(model, f, zero4)[0][0])   # MCP, PIP, DIP, TIP, mm
        B = g.base_rotation
        prox, mid, dist = SEGMENTS[f]
        specs = (
            (prox, "hand", f"{f}_mcp", [B[:, 2], B[:, 1]], (f"{f}_mcp_abad", f"{f}_mcp_fe"),
             ((f"{f}_mcp_abad", lim_f[0]), (f"{f}_mcp_fe", lim_f[1]))),
            (mid, prox, f"{f}_pip", [B[:, 1]], (f"{f}_pip_fe",), ((f"{f}_pip_fe", lim_f[2]),)),
            (dist, mid, f"{f}_dip", [B[:, 1]], (f"{f}_dip_fe",), ((f"{f}_dip_fe", lim_f[3]),)),
        )
        add_chain(specs, joints, "finger")
    th = model.thumb
    e_fe, e_ab = model.thumb_axes
    joints = _centres(static_centres, "thumb", M, thumb_fk(model, zero5)[0][0])     # CMC, MCP, IP, TIP
    met, prox, dist = SEGMENTS["thumb"]
    specs = (
        (met, "hand", "thumb_cmc", [e_fe, e_ab, th.u0], ("thumb_cmc_fe", "thumb_cmc_abad", OPPOSITION),
         (("thumb_cmc_fe", lim_t[0]), ("thumb_cmc_abad", lim_t[1]), (OPPOSITION, lim_t[2]))),
        (prox, met, "thumb_mcp", [th.w0], ("thumb_mcp_fe",), (("thumb_mcp_fe", lim_t[3]),)),
        (dist, prox, "thumb_ip", [th.w0], ("thumb_ip_fe",), (("thumb_ip_fe", lim_t[4]),)),
    )
    add_chain(specs, joints, "thumb")
    markers, notes, couplers = [], [], []
    for lab in ("CAP",) + tuple(FINGER_LABELS[f][j] for f in FINGERS for j in range(4)) + THUMB_LABELS:
        p = static_positions.get(lab)
        if p is None:
            notes.append(f"marker {lab}: not seen in the static trial: left out of the model")
            continue
        where = M @ np.asarray(p, float)
        if skin and lab in skin and lab in SKIN_JOINT:
            roll, slide = (float(v) for v in skin[lab])
            child = SKIN_JOINT[lab]
            parent, coord, ax, (lo, hi) = hinge[child]
            bone = origin[child] - origin[parent]
            body, dep = f"{lab}_skin", f"{lab.lower()}_skin"
            bodies.append(BodyJoint(body, parent, f"{lab}_skin_joint", bone * MM, _complete([ax]), (dep, None, None),
                                    (dep, None, None), (Coordinate(dep, float(lo), float(hi)),), 1e-4, np.zeros(3),
                                    (1e-9,) * 3, rot_scale=(roll, 1.0, 1.0), trans_axes=_complete([bone]),
                                    trans_scale=(slide * MM, 1.0, 1.0)))
            couplers.append((dep, coord))
            markers.append(OsimMarker(lab, body, (where - origin[child]) * MM))
            continue
        body = MARKER_BODY[lab]
        markers.append(OsimMarker(lab, body, (where - origin[body]) * MM))
    if dip_coupled:
        lo, hi = np.rad2deg(lim_f[2])
        pip = np.deg2rad(np.arange(np.floor(lo) - 20.0, np.ceil(hi) + 20.5, 1.0))
        for f in FINGERS:
            couplers.append((f"{f}_dip_fe", f"{f}_pip_fe", (pip, model.fingers[f].dip(pip))))
    defaults = {c.name: 0.0 for b in bodies for c in b.coordinates}
    if hand_pose is not None:
        R, t = hand_pose
        defaults.update(zip(HAND_COORDINATES, (*xyz_angles(R), *(np.asarray(t, float) * MM))))
    return OsimSpec(name, tuple(bodies), tuple(markers), defaults, tuple(notes), tuple(couplers))


def _centres(static_centres, digit, M, straight) -> np.ndarray:
    c = None if static_centres is None else static_centres.get(digit)
    if c is None:
        return straight
    c = np.asarray(c, float) @ M.T
    return np.where(np.isfinite(c), c, straight)


def xyz_angles(R) -> tuple[float, float, float]:
    """(a, b, c) rad with R = Rx(a) Ry(b) Rz(c) (body-fixed x-y-z, the hand joint's rotations)."""
    R = np.asarray(R, float)
    b = float(np.arcsin(np.clip(R[0, 2], -1.0, 1.0)))
    return float(np.arctan2(-R[1, 2], R[2, 2])), b, float(np.arctan2(-R[0, 1], R[0, 0]))


def _v(x) -> str:
    return " ".join(f"{float(v):.10g}" for v in np.ravel(x))


def _offset_frame(name: str, parent: str, translation) -> str:
    return (f"<PhysicalOffsetFrame name=\"{name}\"><socket_parent>{parent}</socket_parent>"
            f"<translation>{_v(translation)}</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame>")


def _transform_axis(name: str, coord: str | None, axis, scale: float = 1.0) -> str:
    if coord is None:
        return f"<TransformAxis name=\"{name}\"><coordinates></coordinates><axis>{_v(axis)}</axis></TransformAxis>"
    return (f"<TransformAxis name=\"{name}\"><coordinates>{coord}</coordinates><axis>{_v(axis)}</axis>"
            f"<LinearFunction name=\"function\"><coefficients>{scale:.10g} 0</coefficients></LinearFunction>"
            "</TransformAxis>")


def _joint_xml(b: BodyJoint, defaults: dict) -> str:
    parent_path = "/ground" if b.parent == "ground" else f"/bodyset/{b.parent}"
    coords = "".join(
        f"<Coordinate name=\"{c.name}\"><default_value>{defaults.get(c.name, 0.0):.10g}</default_value>"
        f"<range>{c.low:.10g} {c.high:.10g}</range><clamped>false</clamped><locked>false</locked></Coordinate>"
        for c in b.coordinates)
    rot = "".join(_transform_axis(f"rotation{k + 1}", b.rotations[k], b.axes[k], b.rot_scale[k]) for k in range(3))
    taxes = np.eye(3) if b.trans_axes is None else b.trans_axes
    trans = "".join(_transform_axis(f"translation{k + 1}", b.translations[k] if b.translations else None, taxes[k],
                                    b.trans_scale[k]) for k in range(3))
    return (f"<CustomJoint name=\"{b.joint}\"><socket_parent_frame>{b.parent}_offset</socket_parent_frame>"
            f"<socket_child_frame>{b.body}_offset</socket_child_frame><coordinates>{coords}</coordinates>"
            f"<frames>{_offset_frame(f'{b.parent}_offset', parent_path, b.centre)}"
            f"{_offset_frame(f'{b.body}_offset', f'/bodyset/{b.body}', np.zeros(3))}</frames>"
            f"<SpatialTransform>{rot}{trans}</SpatialTransform></CustomJoint>")


def _coupler_xml(dependent: str, independent: str, curve=None) -> str:
    if curve is None:
        fn = "<LinearFunction name=\"function\"><coefficients>1 0</coefficients></LinearFunction>"
    else:
        fn = f"<PiecewiseLinearFunction name=\"function\"><x>{_v(curve[0])}</x><y>{_v(curve[1])}</y></PiecewiseLinearFunction>"
    return (f"<CoordinateCouplerConstraint name=\"{dependent}_follows_{independent}\"><isEnforced>true</isEnforced>"
            f"<coupled_coordinates_function>{fn}</coupled_coordinates_function>"
            f"<independent_coordinate_names>{independent}</independent_coordinate_names>"
            f"<dependent_coordinate_name>{dependent}</dependent_coordinate_name></CoordinateCouplerConstraint>")


def osim_xml(spec: OsimSpec, description: str = "") -> str:
    """The .osim text (OpenSim 4 document, lengths in metres) of `spec`."""
    bodies = "".join(f"<Body name=\"{b.body}\"><mass>{b.mass:.10g}</mass><mass_center>{_v(b.mass_center)}"
                     f"</mass_center><inertia>{_v(b.inertia)} 0 0 0</inertia></Body>" for b in spec.bodies)
    joints = "".join(_joint_xml(b, spec.defaults) for b in spec.bodies)
    couplers = "".join(_coupler_xml(*c) for c in spec.couplers)
    markers = "".join(f"<Marker name=\"{m.name}\"><socket_parent_frame>/bodyset/{m.body}</socket_parent_frame>"
                      f"<location>{_v(m.location)}</location><fixed>true</fixed></Marker>" for m in spec.markers)
    name = escape(spec.name, {'"': "&quot;"})
    text = ("<?xml version=\"1.0\" encoding=\"UTF-8\" ?>\n<OpenSimDocument Version=\"40000\">"
            f"<Model name=\"{name}\">"
            f"<credits>{escape(description or 'handcal')}</credits>"
            "<publications>Veber M, Bajd T, Munih M (2007) Assessing joint angles in human hand via optical tracking "
            "device and calibrating instrumented glove. Meccanica 42</publications>"
            "<length_units>meters</length_units><force_units>N</force_units>"
            "<gravity>0 -9.8066499999999994 0</gravity>"
            "<Ground name=\"ground\"></Ground>"
            f"<BodySet name=\"bodyset\"><objects>{bodies}</objects><groups /></BodySet>"
            f"<JointSet name=\"jointset\"><objects>{joints}</objects><groups /></JointSet>"
            f"<ConstraintSet name=\"constraintset\"><objects>{couplers}</objects><groups /></ConstraintSet>"
            f"<MarkerSet name=\"markerset\"><objects>{markers}</objects><groups /></MarkerSet>"
            "</Model></OpenSimDocument>\n")
    return _indent(text)


def _indent(text: str) -> str:
    """The same XML, one element a line, indented (for the reader who opens the file)."""
    import xml.dom.minidom

    return xml.dom.minidom.parseString(text.encode("utf-8")).toprettyxml(indent="\t", encoding="UTF-8").decode("utf-8")
