"""The scaled hand model: per-digit geometry, joint limits, personalisation, JSON (de)serialisation.

All geometry is in the hand frame of a RIGHT hand (docs/design.md), millimetres; angles in radians.
A left hand stores side="left"; its FK mirrors positions (y -> -y) and its IK un-mirrors its input.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Mapping

import numpy as np

from handcal.core.options import check_choice, expected_one_of
from handcal.hand_model import anthropometry as anth
from handcal.hand_model.angles import DIP_COUPLING
from handcal.hand_model.digits import FINGERS
from handcal.core.input_ranges import hand_problems
from handcal.hand_model.coupling import DipCoupling

FORMAT = "handcal-hand-model"
VERSION = 1

FINGER_FIELDS = ("mcp", "base_rotation", "lengths", "coupling", "dip_marker_offset")
THUMB_FIELDS = ("cmc", "u0", "w0", "lengths", "mcp1_offset", "ip1_offset", "tip1_offset")
FINGER_LIMIT_ROWS = ("abad", "mcp", "pip", "dip")
THUMB_LIMIT_ROWS = ("cmc_fe", "cmc_abad", "opposition", "mcp", "ip")
CMC_AXIS_PALMAR_OFFSET_MM = 20.0   # P = ring MCP - 20 mm * z (docs/angles.md, after Kramer)


def _ro(a, shape, name) -> np.ndarray:
    arr = np.array(a, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite numbers, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _unit_direction(v, name) -> np.ndarray:
    v = np.asarray(v, float)
    n = np.linalg.norm(v)
    if not n > 1e-12:
        raise ValueError(f"{name}: expected a non-zero direction")
    return v / n


def _provenance(p, names, default) -> Mapping[str, str]:
    out = {k: default for k in names}
    for k, v in dict(p or {}).items():
        check_choice(k, names, what="provenance: unknown field ")
        out[k] = str(v)
    return MappingProxyType(out)


@dataclass(frozen=True, eq=False)
class FingerGeometry:
    """One finger: MCP centre (3,) mm, base frame columns (x_f, y_f, z_f) (3,3), lengths (L1, L2, L3) mm,
    DIP coupling c (DIP = c PIP), DIP marker offset (3,) mm in the middle-phalanx frame; coupling_curve: the
    fitted DIP(PIP) (`handcal.hand_model.coupling.DipCoupling`, provenance under "coupling"), None = c PIP."""
    mcp: np.ndarray
    base_rotation: np.ndarray
    lengths: np.ndarray
    coupling: float
    dip_marker_offset: np.ndarray
    provenance: Mapping[str, str] = field(default_factory=dict)
    coupling_curve: DipCoupling | None = None

    def __post_init__(self):
        s = object.__setattr__
        if self.coupling_curve is not None and not isinstance(self.coupling_curve, DipCoupling):
            s(self, "coupling_curve", DipCoupling.from_dict(self.coupling_curve))
        s(self, "mcp", _ro(self.mcp, (3,), "mcp"))
        R = _ro(self.base_rotation, (3, 3), "base_rotation")
        if not (np.allclose(R.T @ R, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0):
            raise ValueError("base_rotation: expected a proper rotation matrix (orthonormal, det +1)")
        s(self, "base_rotation", R)
        L = _ro(self.lengths, (3,), "lengths")
        if np.any(L <= 0):
            raise ValueError(f"lengths: expected three positive lengths in mm, got {L.tolist()}")
        s(self, "lengths", L)
        c = float(self.coupling)
        if not (np.isfinite(c) and 0.0 <= c <= 2.0):
            raise ValueError(f"coupling: expected a number in [0, 2], got {self.coupling!r}")
        s(self, "coupling", c)
        s(self, "dip_marker_offset", _ro(self.dip_marker_offset, (3,), "dip_marker_offset"))
        s(self, "provenance", _provenance(self.provenance, FINGER_FIELDS, "default"))

    @property
    def dip_coupling(self) -> DipCoupling:
        """DIP(PIP) of this finger: the fitted curve, else DIP = coupling x PIP."""
        return self.coupling_curve if self.coupling_curve is not None else DipCoupling.proportional(self.coupling)

    def dip(self, pip) -> np.ndarray:
        """DIP (rad) from PIP (rad), any shape (not clipped to the limits)."""
        if self.coupling_curve is None:
            return self.coupling * np.asarray(pip, float)
        return self.coupling_curve(pip)

    def dip_slope(self, pip) -> np.ndarray:
        """dDIP/dPIP at PIP (rad), any shape."""
        if self.coupling_curve is None:
            return np.full(np.shape(pip), self.coupling)
        return self.coupling_curve.slope(pip)

    def to_dict(self) -> dict:
        d = {k: np.asarray(getattr(self, k)).tolist() for k in FINGER_FIELDS}
        d["provenance"] = dict(self.provenance)
        if self.coupling_curve is not None:
            d["coupling_curve"] = self.coupling_curve.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> "FingerGeometry":
        curve = d.get("coupling_curve")
        return cls(**{k: d[k] for k in FINGER_FIELDS}, provenance=d.get("provenance", {}),
                   coupling_curve=None if curve is None else DipCoupling.from_dict(curve))


@dataclass(frozen=True, eq=False)
class ThumbGeometry:
    """The thumb: CMC centre (3,) mm, static metacarpal direction u0, static MCP/IP hinge axis w0 (unit,
    perpendicular to u0), lengths (metacarpal, proximal, distal) mm, marker offsets (3,) mm in the
    segment frames: MCP1 on the proximal phalanx, IP1 and TIP1 on the distal phalanx."""
    cmc: np.ndarray
    u0: np.ndarray
    w0: np.ndarray
    lengths: np.ndarray
    mcp1_offset: np.ndarray
    ip1_offset: np.ndarray
    tip1_offset: np.ndarray
    provenance: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self):
        s = object.__setattr__
        s(self, "cmc", _ro(self.cmc, (3,), "cmc"))
        u0 = _unit_direction(_ro(self.u0, (3,), "u0"), "u0")
        w0 = _unit_direction(_ro(self.w0, (3,), "w0"), "w0")
        if abs(float(u0 @ w0)) > 1e-6:
            raise ValueError("w0: expected a hinge axis perpendicular to u0")
        w0 = _unit_direction(w0 - (w0 @ u0) * u0, "w0")
        s(self, "u0", _ro(u0, (3,), "u0"))
        s(self, "w0", _ro(w0, (3,), "w0"))
        L = _ro(self.lengths, (3,), "lengths")
        if np.any(L <= 0):
            raise ValueError(f"lengths: expected three positive lengths in mm, got {L.tolist()}")
        s(self, "lengths", L)
        for k in ("mcp1_offset", "ip1_offset", "tip1_offset"):
            s(self, k, _ro(getattr(self, k), (3,), k))
        s(self, "provenance", _provenance(self.provenance, THUMB_FIELDS, "default"))

    @property
    def base_frame(self) -> np.ndarray:
        """(3,3) columns (u0, w0, u0 x w0): the static segment frame (x along the bone, z dorsal)."""
        return np.column_stack([self.u0, self.w0, np.cross(self.u0, self.w0)])

    def to_dict(self) -> dict:
        d = {k: np.asarray(getattr(self, k)).tolist() for k in THUMB_FIELDS}
        d["provenance"] = dict(self.provenance)
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> "ThumbGeometry":
        return cls(**{k: d[k] for k in THUMB_FIELDS}, provenance=d.get("provenance", {}))


DEFAULT_FINGER_LIMITS_DEG = {"abad": (-20, 20), "mcp": (-10, 90), "pip": (0, 105), "dip": (-5, 85)}
DEFAULT_THUMB_LIMITS_DEG = {"cmc_fe": (-15, 50), "cmc_abad": (0, 50), "opposition": (-30, 60),
                            "mcp": (-10, 65), "ip": (-15, 80)}


@dataclass(frozen=True, eq=False)
class JointLimits:
    """finger (4,2) rad rows (abad, mcp, pip, dip); thumb (5,2) rad rows (cmc_fe, cmc_abad, opposition,
    mcp, ip); columns (low, high). Shared by all four fingers."""
    finger: np.ndarray
    thumb: np.ndarray

    def __post_init__(self):
        for k, n in (("finger", 4), ("thumb", 5)):
            a = _ro(getattr(self, k), (n, 2), f"limits.{k}")
            if np.any(a[:, 0] > a[:, 1]):
                raise ValueError(f"limits.{k}: expected low <= high in every row")
            object.__setattr__(self, k, a)

    @classmethod
    def from_degrees(cls, finger: Mapping | None = None, thumb: Mapping | None = None) -> "JointLimits":
        f = {**DEFAULT_FINGER_LIMITS_DEG, **dict(finger or {})}
        t = {**DEFAULT_THUMB_LIMITS_DEG, **dict(thumb or {})}
        for given, rows, nm in ((finger, FINGER_LIMIT_ROWS, "finger"), (thumb, THUMB_LIMIT_ROWS, "thumb")):
            bad = set(dict(given or {})) - set(rows)
            if bad:
                raise ValueError(expected_one_of(sorted(bad)[0], rows, f"limits.{nm}: unknown joint "))
        return cls(np.deg2rad([f[k] for k in FINGER_LIMIT_ROWS]), np.deg2rad([t[k] for k in THUMB_LIMIT_ROWS]))

    @classmethod
    def default(cls) -> "JointLimits":
        return cls.from_degrees()

    def to_dict(self) -> dict:
        """Degrees (a file edge)."""
        return {"units": "deg",
                "finger": {k: np.rad2deg(self.finger[j]).tolist() for j, k in enumerate(FINGER_LIMIT_ROWS)},
                "thumb": {k: np.rad2deg(self.thumb[j]).tolist() for j, k in enumerate(THUMB_LIMIT_ROWS)}}

    @classmethod
    def from_dict(cls, d: Mapping) -> "JointLimits":
        if d.get("units", "deg") != "deg":
            raise ValueError(f"limits.units: expected 'deg', got {d.get('units')!r}")
        return cls.from_degrees(d.get("finger"), d.get("thumb"))


def _check_side(side):
    if side not in ("right", "left"):
        raise ValueError(f"side: expected 'right' or 'left', got {side!r}")
    return side


@dataclass(frozen=True, eq=False)
class HandModel:
    """Hand model of one subject: side, anthropometric inputs (mm), four fingers, thumb, joint limits."""
    side: str
    hand_length_mm: float
    palm_width_mm: float
    fingers: Mapping[str, FingerGeometry]
    thumb: ThumbGeometry
    limits: JointLimits = field(default_factory=JointLimits.default)

    def __post_init__(self):
        _check_side(self.side)
        for k in ("hand_length_mm", "palm_width_mm"):
            v = float(getattr(self, k))
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{k}: expected a positive length in mm, got {getattr(self, k)!r}")
            object.__setattr__(self, k, v)
        fingers = dict(self.fingers)
        if set(fingers) != set(FINGERS):
            raise ValueError(f"fingers: expected exactly {', '.join(FINGERS)}, got {', '.join(sorted(fingers))}")
        object.__setattr__(self, "fingers", MappingProxyType({k: fingers[k] for k in FINGERS}))

    # ---- construction -------------------------------------------------------------------------------
    @classmethod
    def anthropometric(cls, hand_length_mm: float, palm_width_mm: float, side: str = "right") -> "HandModel":
        """Buchholz-scaled model from hand length and palm width (mm)."""
        _check_side(side)
        for name, problem in hand_problems(hand_length_mm, palm_width_mm).items():
            raise ValueError(f"{name}: {problem}")                 # the first one (handcal.core.input_ranges)
        HL, HB = float(hand_length_mm), float(palm_width_mm)
        fingers = {}
        for f in FINGERS:
            L = anth.segment_lengths(f, HL)
            fingers[f] = FingerGeometry(
                mcp=anth.joint_centre(f, HL, HB), base_rotation=np.eye(3), lengths=L,
                coupling=DIP_COUPLING[f], dip_marker_offset=anth.default_dip_marker_offset(L[1]),
                provenance={"mcp": "anthropometric", "lengths": "anthropometric", "coupling": "paper"})
        L = anth.segment_lengths("thumb", HL)
        u0, w0 = anth.default_thumb_axes()
        m1, i1, t1 = anth.default_thumb_marker_offsets(L[2])
        thumb = ThumbGeometry(cmc=anth.joint_centre("thumb", HL, HB), u0=u0, w0=w0, lengths=L,
                              mcp1_offset=m1, ip1_offset=i1, tip1_offset=t1,
                              provenance={"cmc": "anthropometric", "lengths": "anthropometric"})
        return cls(side, HL, HB, fingers, thumb, JointLimits.default())

    def with_finger(self, name: str, provenance: str = "measured", **fields) -> "HandModel":
        """A new model with fields of one finger replaced (names of FINGER_FIELDS, or `coupling_curve`), marked
        `provenance`. A `coupling` given without a `coupling_curve` replaces any fitted curve too (DIP = c PIP)."""
        if name not in self.fingers:
            raise ValueError(expected_one_of(name, FINGERS, "finger: unknown finger "))
        bad = set(fields) - set(FINGER_FIELDS) - {"coupling_curve"}
        if bad:
            raise ValueError(expected_one_of(sorted(bad)[0], FINGER_FIELDS, "with_finger: unknown field "))
        if "coupling" in fields and "coupling_curve" not in fields:
            fields["coupling_curve"] = None
        old = self.fingers[name]
        prov = {**old.provenance, **{("coupling" if k == "coupling_curve" else k): provenance for k in fields}}
        new = replace(old, **fields, provenance=prov)
        return replace(self, fingers={**self.fingers, name: new})

    def with_thumb(self, provenance: str = "measured", **fields) -> "HandModel":
        """A new model with thumb fields replaced (names of THUMB_FIELDS), marked `provenance`."""
        bad = set(fields) - set(THUMB_FIELDS)
        if bad:
            raise ValueError(expected_one_of(sorted(bad)[0], THUMB_FIELDS, "with_thumb: unknown field "))
        prov = {**self.thumb.provenance, **{k: provenance for k in fields}}
        return replace(self, thumb=replace(self.thumb, **fields, provenance=prov))

    def with_limits(self, limits: JointLimits) -> "HandModel":
        return replace(self, limits=limits)

    def with_side(self, side: str) -> "HandModel":
        return replace(self, side=_check_side(side))

    # ---- derived ----------------------------------------------------------------------------------
    @property
    def mirror(self) -> float:
        """+1 for a right hand, -1 for a left (multiplies hand-frame y)."""
        return 1.0 if self.side == "right" else -1.0

    @property
    def thumb_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """(e_fe, e_ab), right-hand frame: e_fe = unit(C - P), P = ring MCP - 20 mm z; e_ab = unit(e_fe x u0)."""
        P = self.fingers["ring"].mcp - np.array([0.0, 0.0, CMC_AXIS_PALMAR_OFFSET_MM])
        e_fe = _unit_direction(self.thumb.cmc - P, "thumb CMC f-e axis")
        e_ab = _unit_direction(np.cross(e_fe, self.thumb.u0), "thumb CMC ab-ad axis")
        return e_fe, e_ab

    def flat_provenance(self) -> dict:
        """{"index.lengths": "measured", ..., "thumb.cmc": "anthropometric", ...} for the calibration file."""
        out = {f"{f}.{k}": v for f, g in self.fingers.items() for k, v in g.provenance.items()}
        out.update({f"thumb.{k}": v for k, v in self.thumb.provenance.items()})
        return out

    # ---- JSON ---------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """Plain JSON types; lengths mm, limits degrees."""
        return {"format": FORMAT, "version": VERSION, "side": self.side,
                "hand_length_mm": self.hand_length_mm, "palm_width_mm": self.palm_width_mm,
                "fingers": {k: g.to_dict() for k, g in self.fingers.items()},
                "thumb": self.thumb.to_dict(), "limits": self.limits.to_dict()}

    @classmethod
    def from_dict(cls, d: Mapping) -> "HandModel":
        """Inverse of to_dict. Raises ValueError (one line) on an unknown format/version or bad field."""
        if not isinstance(d, Mapping):
            raise ValueError(f"hand model: expected a JSON object, got {type(d).__name__}")
        if d.get("format") != FORMAT:
            raise ValueError(f"format: expected {FORMAT!r}, got {d.get('format')!r}")
        if d.get("version") != VERSION:
            raise ValueError(f"version: unsupported hand-model version {d.get('version')!r} (expected {VERSION})")
        try:
            fingers = {k: FingerGeometry.from_dict(v) for k, v in dict(d["fingers"]).items()}
            thumb = ThumbGeometry.from_dict(d["thumb"])
            limits = JointLimits.from_dict(d["limits"]) if "limits" in d else JointLimits.default()
            return cls(d["side"], d["hand_length_mm"], d["palm_width_mm"], fingers, thumb, limits)
        except KeyError as e:
            raise ValueError(f"hand model: missing field {e.args[0]!r}") from None
        except TypeError as e:
            raise ValueError(f"hand model: malformed field ({e})") from None


__all__ = ["FingerGeometry", "ThumbGeometry", "JointLimits", "HandModel", "FORMAT", "VERSION",
           "FINGER_FIELDS", "THUMB_FIELDS"]
