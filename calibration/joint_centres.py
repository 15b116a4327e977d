"""Joint centres of every frame of a trial from the fitted centres of rotation (hand frame, mm, rad).

`CentreSet` holds what the calibration trials taught (MCP centres, the planar fits of PIP/DIP and of the
thumb's MCP/IP, the CMC centre); `digit_tracks(centres, points)` places the joint centres of each digit
in every frame from its markers (already in the hand frame). Digits without their markers give NaN.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from calibration.cor import PlanarJointFit, _unit
from hand_model.angles import FINGERS

FORMAT_VERSION = 1
DIGIT_NUMBER = {"index": "2", "middle": "3", "ring": "4", "little": "5"}
FINGER_LABELS = {f: (f"MCP{d}", f"PIP{d}", f"DIP{d}", f"TIP{d}") for f, d in DIGIT_NUMBER.items()}
THUMB_LABELS = ("CMC1", "MCP1", "IP1", "TIP1")
Z = np.array([0.0, 0.0, 1.0])
THUMB_PLANE_PRIOR_MM2 = 150.0      # |m x m| below which the thumb's own plane yields to the static hinge axis


def finger_axis(base, m1, m2, m3, lateral=None, ref_azimuth: float = 0.0) -> np.ndarray:
    """(N,3) the finger's flexion axis: lateral, in the palm plane (the model's MCP flexion axis is
    R_z(abad) y), normal to the vertical plane through the MCP centre that best holds the markers, each at
    its static lateral offset `lateral` (3,) mm from that plane (0 when None). Markers far from the MCP
    centre in the palm plane count most (weights |p|^2); a marker projecting behind the MCP centre (curled
    finger) is read as such (fingers point within 90 deg of `ref_azimuth`, rad, about z from x).
    NaN where no marker is seen."""
    pts = np.stack([m1, m2, m3], axis=1) - base
    p = pts[..., :2]
    r = np.hypot(p[..., 0], p[..., 1])
    lat = np.zeros(3) if lateral is None else np.nan_to_num(np.asarray(lateral, float))
    with np.errstate(invalid="ignore", divide="ignore"):
        th = np.arctan2(p[..., 1], p[..., 0])
        asn = np.arcsin(np.clip(lat / r, -1, 1))
    # a marker of a curled finger can project behind the MCP centre: then it lies at theta = psi + pi
    fwd = th - asn
    bwd = th - np.pi + asn
    psi = np.where(np.cos(fwd - ref_azimuth) >= np.cos(bwd - ref_azimuth), fwd, bwd)
    w = np.where(np.isfinite(psi), r ** 2, 0.0)
    psi = np.nan_to_num(psi)
    ang = np.arctan2((w * np.sin(psi)).sum(1), (w * np.cos(psi)).sum(1))
    ax = np.stack([-np.sin(ang), np.cos(ang), np.zeros_like(ang)], axis=1)
    ax[w.sum(1) <= 0] = np.nan
    return ax


def lateral_offsets(base, static3) -> np.ndarray:
    """(3,) mm: static lateral offsets of a finger's three markers from its best vertical plane."""
    s = np.asarray(static3, float)[None]
    ax = finger_axis(base, s[:, 0], s[:, 1], s[:, 2])[0]
    return (s[0] - base) @ ax


def _swing(a, b):
    """(N,3,3) the smallest rotations taking unit a (3,) onto unit b (N,3)."""
    v = np.cross(a, b)
    c = b @ a
    vx = np.zeros(b.shape[:1] + (3, 3))
    vx[:, 0, 1], vx[:, 0, 2], vx[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    vx[:, 1, 0], vx[:, 2, 0], vx[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    k = 1.0 / np.maximum(1.0 + c, 1e-9)
    return np.eye(3) + vx + np.einsum("nij,njk->nik", vx, vx) * k[:, None, None]


def thumb_axis(base, m1, m2, m3, axis_static, dir_static) -> np.ndarray:
    """(N,3) the thumb's MCP/IP hinge axis: the normal of its own marker chain where it is bent, pulled
    toward the static hinge axis swung with the thumb (where the chain is straight the plane is undefined)."""
    a = _unit(np.asarray(axis_static, float))
    d = _unit(m1 - base)
    w_ref = np.einsum("nij,j->ni", _swing(_unit(np.asarray(dir_static, float)), d), a)
    nrm = np.cross(m2 - m1, m3 - m2) + np.cross(m1 - base, m3 - base) * 0.5
    nrm = np.where((nrm * w_ref).sum(-1, keepdims=True) < 0, -nrm, nrm)
    return _unit(nrm + THUMB_PLANE_PRIOR_MM2 * w_ref)


@dataclass
class DigitTrack:
    """centres (N,3,3): base (finger MCP / thumb CMC), joint 1 (PIP / thumb MCP), joint 2 (DIP / IP);
    phi (N,3) rad: in-plane angle of the proximal segment, joint-1 and joint-2 flexion; axis (N,3)
    flexion axis; distal (N,3) unit direction of the distal phalanx; inputs: the labels used."""
    centres: np.ndarray
    phi: np.ndarray
    axis: np.ndarray
    distal: np.ndarray
    inputs: tuple


@dataclass
class CentreSet:
    """What the calibration trials taught, hand frame mm: mcp {finger: (3,)}, finger_fits {finger:
    PlanarJointFit | None}, cmc (3,) or None, thumb_fit PlanarJointFit | None, thumb_dir_static (3,) unit
    static direction CMC centre -> MCP1 marker; lateral {finger: (3,)} static lateral marker offsets (mm)."""
    mcp: dict
    finger_fits: dict = field(default_factory=dict)
    cmc: np.ndarray | None = None
    thumb_fit: PlanarJointFit | None = None
    thumb_dir_static: np.ndarray | None = None
    lateral: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        tolist = lambda v: None if v is None else np.asarray(v, float).tolist()
        return {"format": "handcal-centre-set", "version": FORMAT_VERSION,
                "mcp_mm": {f: tolist(c) for f, c in self.mcp.items()},
                "finger_fits": {f: (None if p is None else p.to_dict()) for f, p in self.finger_fits.items()},
                "cmc_mm": tolist(self.cmc), "thumb_fit": None if self.thumb_fit is None else self.thumb_fit.to_dict(),
                "thumb_dir_static": tolist(self.thumb_dir_static),
                "lateral_mm": {f: tolist(v) for f, v in self.lateral.items()}}

    @classmethod
    def from_dict(cls, d: dict) -> "CentreSet":
        arr = lambda v: None if v is None else np.asarray(v, float)
        return cls({f: arr(c) for f, c in d["mcp_mm"].items()},
                   {f: (None if p is None else PlanarJointFit.from_dict(p)) for f, p in d["finger_fits"].items()},
                   arr(d.get("cmc_mm")), None if d.get("thumb_fit") is None else PlanarJointFit.from_dict(d["thumb_fit"]),
                   arr(d.get("thumb_dir_static")), {f: arr(v) for f, v in d.get("lateral_mm", {}).items()})


def digit_tracks(centres: CentreSet, points: dict, n_frames: int) -> dict:
    """{digit: DigitTrack} from `points` {label: (N,3) hand frame}. A digit whose fit or markers are
    missing gets all-NaN arrays."""
    nan3 = np.full((n_frames, 3), np.nan)
    get = lambda lab: points.get(lab, nan3)
    out = {}
    for f in FINGERS:
        labs = FINGER_LABELS[f][1:]
        fit = centres.finger_fits.get(f)
        base = centres.mcp.get(f)
        if fit is None or base is None:
            out[f] = DigitTrack(np.full((n_frames, 3, 3), np.nan), nan3.copy(), nan3.copy(), nan3.copy(), labs)
            continue
        m1, m2, m3 = (get(lab) for lab in labs)
        axis = finger_axis(base, m1, m2, m3, centres.lateral.get(f))
        ref = np.array([1.0, 0.0, 0.0])
        j1, j2, phi = fit.predict(base, m1, m2, m3, axis=axis, ref=ref)
        out[f] = _track(base, j1, j2, phi, axis, ref, labs)
    labs = THUMB_LABELS[1:]
    fit = centres.thumb_fit
    if fit is None or centres.cmc is None:
        out["thumb"] = DigitTrack(np.full((n_frames, 3, 3), np.nan), nan3.copy(), nan3.copy(), nan3.copy(), labs)
    else:
        m1, m2, m3 = (get(lab) for lab in labs)
        axis = thumb_axis(centres.cmc, m1, m2, m3, fit.axis_, centres.thumb_dir_static)
        ref = _unit(m1 - centres.cmc)
        j1, j2, phi = fit.predict(centres.cmc, m1, m2, m3, axis=axis, ref=ref)
        out["thumb"] = _track(centres.cmc, j1, j2, phi, axis, ref, labs)
    return out


def _track(base, j1, j2, phi, axis, ref, labs):
    e1, e2 = PlanarJointFit.basis(axis, ref)
    tot = phi.sum(axis=1)[:, None]
    distal = np.cos(tot) * e1 + np.sin(tot) * e2
    b = np.broadcast_to(base, j1.shape)
    cen = np.stack([b, j1, j2], axis=1).copy()
    cen[~np.isfinite(phi).all(1)] = np.nan
    return DigitTrack(cen, phi, np.broadcast_to(axis, j1.shape).copy(), distal, labs)
