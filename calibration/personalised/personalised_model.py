"""The personalised hand model as a record, and how it is built from fitted centres and the static markers.

`PersonalisedModel` (what `handcal.calibration.personalised.personalise.personalise` returns, versioned JSON), `build_model`
(the personalised `HandModel` and the paper's Table-2 lengths from a `CentreSet` and the static markers),
`default_planar` (an unfitted PIP/DIP fit from anthropometric lengths) and the marker depths they assume.
Imported by `personalise`, `chain_angles` (joint-centre data) and `live_angles`; imports none of them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from handcal.calibration.cor.planar import PlanarJointFit
from handcal.calibration.cor.fit_quality import FitQuality
from handcal.calibration.personalised.hand_frame import DorsumFrame
from handcal.calibration.personalised.joint_centres import CentreSet, digit_tracks
from handcal.core.errors import InputError
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.geometry import normalise
from handcal.hand_model.marker_labels import FINGER_LABELS, THUMB_LABELS

FORMAT_VERSION = 1
FINGER_DEPTHS = (9.0, 7.0, 6.0)        # design.md default marker heights PIP, DIP, TIP
THUMB_DEPTHS = (10.0, 8.0, 7.0)        # MCP1, IP1, TIP1
MCP_MARKER_DEPTH = 11.0
NAIL_MARGIN_MM = {"finger": 6.0, "thumb": 7.0}   # nail marker to fingertip along the bone (assumed)
IK_FINGER_LIMITS_DEG = {"mcp": (-20.0, 95.0), "pip": (-15.0, 110.0), "dip": (-15.0, 100.0)}

@dataclass
class PersonalisedModel:
    """model: hand_model.HandModel; centres: CentreSet (hand frame); frame: DorsumFrame of the static trial;
    quality {quantity: FitQuality}; provenance {quantity: str}; notes (skipped steps, plain words);
    lengths_table {digit: {segment: {"cor": (mean, sd) | None, "markers": mm | None, "anthropometric": mm}}}
    (the paper's Table 2 columns I, II, III)."""

    model: object
    centres: CentreSet
    frame: DorsumFrame
    quality: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)
    notes: tuple = ()
    lengths_table: dict = field(default_factory=dict)
    coupling: dict = field(default_factory=dict)          # {finger: handcal.calibration.personalised.coupling_fit.CouplingFit}
    coupling_held: dict = field(default_factory=dict)     # {finger: CouplingFit of pip_dip_fe}: the IK of those
    coupling_points: dict = field(default_factory=dict)   # {finger: (pip deg, dip deg, source)}: what was fitted
    reference_zero: dict | None = None                     # handcal.calibration.angles.reference.static_reference (not saved)
    reference_tables: dict = field(default_factory=dict)   # {trial name: reference AngleTable} (not saved)

    def to_dict(self) -> dict:
        return {"format": "handcal-personalised-model", "version": FORMAT_VERSION,
                "model": self.model.to_dict(), "centres": self.centres.to_dict(), "frame": self.frame.to_dict(),
                "quality": {k: q.to_dict() for k, q in self.quality.items()},
                "provenance": dict(self.provenance), "notes": list(self.notes), "lengths_table": self.lengths_table,
                "dip_coupling": {f: c.to_dict() for f, c in self.coupling.items()},
                "dip_coupling_pip_dip_fe": {f: c.to_dict() for f, c in self.coupling_held.items()}}

    @classmethod
    def from_dict(cls, d: dict) -> "PersonalisedModel":
        from handcal.hand_model import HandModel

        if d.get("version") != FORMAT_VERSION:
            raise InputError("personalised model", f"version {d.get('version')!r} (expected {FORMAT_VERSION})")
        from handcal.calibration.personalised.coupling_fit import CouplingFit

        return cls(HandModel.from_dict(d["model"]), CentreSet.from_dict(d["centres"]),
                   DorsumFrame.from_dict(d["frame"]),
                   {k: FitQuality.from_dict(q) for k, q in d.get("quality", {}).items()},
                   dict(d.get("provenance", {})), tuple(d.get("notes", ())), d.get("lengths_table", {}),
                   {f: CouplingFit.from_dict(c) for f, c in d.get("dip_coupling", {}).items()},
                   {f: CouplingFit.from_dict(c) for f, c in d.get("dip_coupling_pip_dip_fe", {}).items()})


def default_planar(lengths, depths, axis) -> PlanarJointFit:
    fit = PlanarJointFit(l_init=lengths, d_init=depths)
    fit.params_ = np.array([lengths[0], lengths[1], 0.0, depths[0], 0.5, 0.0, depths[1], 0.5,
                            lengths[2] - NAIL_MARGIN_MM["finger"], depths[2], 0.0, 0.0])
    fit.axis_ = normalise(np.asarray(axis, float))
    fit.ref_ = np.array([1.0, 0.0, 0.0])
    fit.params_sd_ = np.full(12, np.nan)
    fit.lengths_ = {}
    fit.quality_ = FitQuality(np.nan, np.nan, 0.0, 0, False, "not fitted (anthropometric)")
    return fit


def _frame_of(x, lateral):
    """Segment frame columns (x, y lateral, z = x cross y) from a bone direction and the flexion axis."""
    x = normalise(x)
    y = normalise(lateral - x * (lateral @ x))
    return np.column_stack([x, y, np.cross(x, y)])


def build_model(model, centres: CentreSet, st_hand: dict, prov):
    """Personalised HandModel from the centres and the static markers, and the Table-2 lengths."""
    mprov, table = {}, {}
    tracks = digit_tracks(centres, {k: v[None] for k, v in st_hand.items()}, 1)
    for f in FINGERS:
        g = model.fingers[f]
        fit = centres.finger_fits[f]
        mcp_l, pip_l, dip_l, tip_l = FINGER_LABELS[f]
        fitted = prov.get(f"{f}.pip_dip", "").startswith("centre")
        L = np.array(g.lengths, float)
        if fitted:
            L = np.array([fit.params_[0], fit.params_[1], fit.params_[8] + NAIL_MARGIN_MM["finger"]])
        fields = {"lengths": L}
        if prov.get(f"{f}.mcp", "").startswith("centre"):
            fields["mcp"] = centres.mcp[f]
        tr = tracks[f]
        c = tr.centres[0]
        if np.isfinite(c).all():
            lateral = tr.axis[0]
            base_rot = _frame_of(c[1] - c[0], lateral)
            fields["base_rotation"] = base_rot
            dm = st_hand[dip_l]
            if np.isfinite(dm).all():
                # expressed in the static PROXIMAL frame, so that the model at q = 0 puts the marker exactly
                # where the static trial saw it: the model's zero pose is the static pose
                fields["dip_marker_offset"] = base_rot.T @ (dm - c[1])
                mprov[f"{f}.dip_marker_offset"] = "static markers"
        model = model.with_finger(f, provenance=prov.get(f"{f}.pip_dip", "anthropometric"), **fields)
        st = [st_hand[lab] for lab in FINGER_LABELS[f]]
        seg = lambda a, b: float(np.linalg.norm(b - a)) if np.isfinite(a).all() and np.isfinite(b).all() else None
        sd = fit.params_sd_
        table[f] = {
            "proximal": {"cor": [float(L[0]), float(sd[0])] if fitted else None, "markers": seg(st[0], st[1]),
                         "anthropometric": float(g.lengths[0])},
            "middle": {"cor": [float(L[1]), float(sd[1])] if fitted else None, "markers": seg(st[1], st[2]),
                       "anthropometric": float(g.lengths[1])},
            "distal": {"cor": [float(L[2]), float(sd[8])] if fitted else None, "markers": seg(st[2], st[3]),
                       "anthropometric": float(g.lengths[2])},
        }
    # thumb
    th = model.thumb
    tfit = centres.thumb_fit
    fitted = prov.get("thumb.mcp_ip", "").startswith("centre")
    L = np.array(th.lengths, float)
    if fitted:
        L = np.array([tfit.params_[0], tfit.params_[1], tfit.params_[8] + NAIL_MARGIN_MM["thumb"]])
    fields = {"lengths": L}
    if prov.get("thumb.cmc", "").startswith("centre"):
        fields["cmc"] = centres.cmc
    tr = tracks["thumb"]
    c = tr.centres[0]
    if np.isfinite(c).all():
        u0 = normalise(c[1] - c[0])
        w0 = normalise(tr.axis[0] - u0 * (tr.axis[0] @ u0))
        fields["u0"], fields["w0"] = u0, w0
        # offsets in the frames the model has at q = 0 (a straight thumb along u0), so that the model's
        # zero pose puts every thumb marker where the static trial saw it
        b0 = np.column_stack([u0, w0, np.cross(u0, w0)])
        ip0 = c[1] + L[1] * u0
        for lab, key, fr, org in (("MCP1", "mcp1_offset", b0, c[1]), ("IP1", "ip1_offset", b0, ip0),
                                  ("TIP1", "tip1_offset", b0, ip0)):
            if np.isfinite(st_hand[lab]).all():
                fields[key] = fr.T @ (st_hand[lab] - org)
                mprov[f"thumb.{key}"] = "static markers"
    model = model.with_thumb(provenance=prov.get("thumb.mcp_ip", "anthropometric"), **fields)
    st = [st_hand[lab] for lab in THUMB_LABELS]
    seg = lambda a, b: float(np.linalg.norm(b - a)) if np.isfinite(a).all() and np.isfinite(b).all() else None
    sd = tfit.params_sd_
    table["thumb"] = {
        "metacarpal": {"cor": [float(L[0]), float(sd[0])] if fitted else None, "markers": seg(st[0], st[1]),
                       "anthropometric": float(th.lengths[0])},
        "proximal": {"cor": [float(L[1]), float(sd[1])] if fitted else None, "markers": seg(st[1], st[2]),
                     "anthropometric": float(th.lengths[1])},
        "distal": {"cor": [float(L[2]), float(sd[8])] if fitted else None, "markers": seg(st[2], st[3]),
                   "anthropometric": float(th.lengths[2])},
    }
    return model, mprov, table
