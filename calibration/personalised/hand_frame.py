"""The hand (dorsum) frame of `docs/design.md` from the static trial, and its pose in every frame.

`DorsumFrame.fit(static, hand_length_mm)` builds the frame from the static markers rigid with the dorsum;
`poses(markers)` gives lab->hand rotations R (N,3,3) and translations t (N,3) (p_hand = R p_lab + t) by a
stacked Kabsch fit of the visible rigid markers (NaN where fewer than 3). Right hands only: mirror left
hands first.

With CAP, MCP2, MCP3 and MCP5 the frame is that of `docs/angles.md` (n normal to CAP, MCP2, MCP5). Otherwise any
three or more non-collinear markers rigid with the dorsum (CAP, MCP2-MCP5, a `dorsum:` cluster of the
label map) carry it, and its axes come from what the static pose shows: n the normal of the rigid markers'
plane, x distal (CAP -> MCP3, else from the rigid markers toward the fingers' markers), y radial (from the
little-finger side toward the index), the origin from MCP3, else the middle finger's PIP marker, else CAP,
less anthropometric distances. `used_` says which markers did what.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handcal.core.errors import InputError
from handcal.devices.markers import MarkerData, rigid_labels
from handcal.hand_model.geometry import kabsch, normalise
from handcal.hand_model.marker_labels import DORSUM_LABELS, THUMB_LABELS

FORMAT_VERSION = 1
MCP3_AXIAL = 0.446          # Buchholz: middle MCP centre at 0.446*HL along x from the wrist point
MIDDLE_PROXIMAL = 0.266     # Buchholz: middle proximal phalanx 0.266*HL
CAP_AXIAL = 0.14            # the capitate marker about 0.14*HL distal of the wrist point
PIP_MARKER_DEPTH = 9.0      # design.md default marker heights above the bone (mm)
CAP_MARKER_DEPTH = 12.0
MIN_OFF_LINE_MM = 8.0       # the rigid markers must stand this far (RMS) from their best line (an MCP row: 3-6 mm)


def to_hand(points, r, t) -> np.ndarray:
    """points (N, ..., 3) lab mm -> hand frame, with R (N,3,3), t (N,3) from `poses`."""
    pts = np.asarray(points, float)
    shape = pts.shape
    flat = pts.reshape(shape[0], -1, 3)
    out = np.einsum("nij,nkj->nki", r, flat) + t[:, None, :]
    return out.reshape(shape)


@dataclass
class DorsumFrame:
    """Hand frame fitted on the static trial.

    template_ (5,3) static dorsum markers (CAP, MCP2..MCP5) in the hand frame, mm (NaN if never seen);
    hand_length_mm, marker_depth_mm; lab_rotation_, lab_origin_: the static pose (hand axes in the lab).
    """

    template_: np.ndarray
    hand_length_mm: float
    marker_depth_mm: float = 11.0
    labels: tuple = DORSUM_LABELS
    used_: dict | None = None       # {"tracking": labels, "normal": ..., "distal": ..., "radial": ..., "origin": ...}

    def describe(self) -> str:
        """One line: which markers carry the frame and which gave its axes."""
        u = self.used_ or {"tracking": list(self.labels), "axes": "CAP, MCP2, MCP3, MCP5 (docs/angles.md)"}
        if "axes" in u:
            return f"hand frame from {', '.join(u['tracking'])}; axes from {u['axes']}"
        return (f"hand frame from {', '.join(u['tracking'])}; palm normal from {u['normal']}, distal from "
                f"{u['distal']}, radial from {u['radial']}, origin from {u['origin']}")

    @classmethod
    def fit(cls, static: MarkerData, hand_length_mm: float, marker_depth_mm: float = 11.0,
            iterations: int = 3) -> "DorsumFrame":
        """static: MarkerData of the static trial (right hand). CAP, MCP2, MCP3, MCP5 give the frame of
        docs/angles.md; without them any three or more non-collinear markers rigid with the dorsum do (module doc).

        The hand may move in the lab during the static trial: the dorsum shape is the median of the frames
        aligned onto each other (a few rounds of Procrustes), not a median of lab positions."""
        pts = np.stack([static.get(lab) for lab in DORSUM_LABELS], axis=1)
        vis = np.isfinite(pts).all(axis=2)
        need = {"CAP": 0, "MCP2": 1, "MCP3": 2, "MCP5": 4}
        full = np.flatnonzero(vis[:, list(need.values())].all(axis=1) & (vis.sum(axis=1) >= 4))
        if full.size == 0:
            return cls._fit_general(static, hand_length_mm, marker_depth_mm, iterations)
        shape = _procrustes_shape(pts, full, iterations)
        cap, mcp2, mcp3, mcp5 = shape[0], shape[1], shape[2], shape[4]
        n = normalise(np.cross(mcp5 - cap, mcp2 - cap))
        x = mcp3 - cap
        x = normalise(x - n * np.dot(x, n))
        y = np.cross(n, x)
        rot = np.stack([x, y, n])                    # rows: hand axes in shape coordinates
        centre3 = mcp3 - marker_depth_mm * n
        origin = centre3 - MCP3_AXIAL * hand_length_mm * x
        template = (shape - origin) @ rot.T
        return cls(template, float(hand_length_mm), float(marker_depth_mm))

    @classmethod
    def _fit_general(cls, static: MarkerData, hand_length_mm: float, marker_depth_mm: float,
                     iterations: int) -> "DorsumFrame":
        where = static.source or "static trial"
        rigid_all = rigid_labels(static.labels)
        pts_all = np.stack([static.get(lab) for lab in rigid_all], axis=1) if rigid_all else np.zeros((static.n_frames, 0, 3))
        seen = np.isfinite(pts_all).all(axis=2).any(axis=0) if rigid_all else np.zeros(0, bool)
        rigid = tuple(lab for lab, s in zip(rigid_all, seen) if s)
        never = [lab for lab, s in zip(rigid_all, seen) if not s]
        absent = [lab for lab in DORSUM_LABELS if not static.has(lab)]
        if len(rigid) < 3:
            from handcal.devices.labels import LabelsProblem, file_labels

            raise LabelsProblem(where, absent, file_labels(static),
                                "the hand frame needs three markers rigid with the dorsum: CAP, MCP2-MCP5 or a "
                                "dorsum cluster named in the label map", never_seen=never)
        pts = np.stack([static.get(lab) for lab in rigid], axis=1)
        vis = np.isfinite(pts).all(axis=2)
        full = np.flatnonzero(vis.all(axis=1))
        if full.size == 0:
            raise InputError(where, f"no frame shows {', '.join(rigid)} together (the hand frame needs one)")
        shape = _procrustes_shape(pts, full, iterations)
        centred = shape - shape.mean(axis=0)
        sv = np.linalg.svd(centred, compute_uv=False)
        off_line = float(np.sqrt((sv[1:] ** 2).sum() / len(rigid)))
        if off_line < MIN_OFF_LINE_MM:
            why = "; ".join(x for x in (f"{', '.join(absent)} not in the file" if absent else "",
                                        f"{', '.join(never)} never seen" if never else "") if x)
            raise InputError(where, f"hand frame: {', '.join(rigid)} lie nearly on a line ({off_line:.1f} mm RMS "
                                    f"off it); it needs a marker rigid with the dorsum off that line, such as CAP "
                                    f"or a dorsum cluster named in the label map{' (' + why + ')' if why else ''}")
        # the static markers of the digits in the shape's coordinates
        r, t = kabsch(shape, pts)
        others = [lab for lab in static.labels if lab not in rigid]
        opts = to_hand(np.stack([static.get(lab) for lab in others], axis=1), r, t) if others else None
        sp = {lab: shape[i] for i, lab in enumerate(rigid)}
        if opts is not None:
            ok = np.isfinite(opts).all(axis=2)
            for j, lab in enumerate(others):
                if ok[:, j].any():
                    sp[lab] = np.nanmedian(opts[ok[:, j], j], axis=0)
        used = {"tracking": list(rigid)}
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        n = vt[2]
        used["normal"] = "the plane of " + ", ".join(rigid)
        centroid = shape.mean(axis=0)
        if "CAP" in sp and "MCP3" in sp:
            x, used["distal"] = sp["MCP3"] - sp["CAP"], "CAP -> MCP3"
        else:
            row = next(([sp[f"{j}{d}"] for d in "2345" if f"{j}{d}" in sp] for j in ("PIP", "DIP", "TIP", "MCP")
                        if sum(f"{j}{d}" in sp for d in "2345") >= 1), None)
            if row is None:
                raise InputError(where, "hand frame: no finger marker in the static trial shows which way is "
                                        "distal (expected MCP3 with CAP, or a PIP, DIP or TIP marker)")
            base = sp.get("CAP", centroid)
            x = np.mean(row, axis=0) - base
            which = next(j for j in ("PIP", "DIP", "TIP", "MCP") if any(f"{j}{d}" in sp for d in "2345"))
            used["distal"] = f"{'CAP' if 'CAP' in sp else 'the rigid markers'} -> the {which} markers"
        x = normalise(x - n * np.dot(x, n))
        radial = None
        for j in ("MCP", "PIP", "DIP", "TIP"):
            have = [d for d in "2345" if f"{j}{d}" in sp]
            if len(have) >= 2:
                radial = sp[f"{j}{have[0]}"] - sp[f"{j}{have[-1]}"]
                used["radial"] = f"{j}{have[-1]} -> {j}{have[0]}"
                break
        if radial is None:
            thumb = next((lab for lab in THUMB_LABELS if lab in sp), None)
            if thumb is None:
                raise InputError(where, "hand frame: the static trial shows no two fingers' markers and no thumb "
                                        "marker, so which side is radial is unknown")
            radial, used["radial"] = sp[thumb] - centroid, f"the rigid markers -> {thumb}"
        y = np.cross(n, x)
        if np.dot(y, radial) < 0:
            n = -n
            y = -y
        rot = np.stack([x, y, n])
        hl = float(hand_length_mm)
        if "MCP3" in sp:
            origin = sp["MCP3"] - marker_depth_mm * n - MCP3_AXIAL * hl * x
            used["origin"] = "MCP3 (Buchholz 0.446 HL)"
        elif "PIP3" in sp:
            origin = sp["PIP3"] - PIP_MARKER_DEPTH * n - (MCP3_AXIAL + MIDDLE_PROXIMAL) * hl * x
            used["origin"] = "PIP3 less an anthropometric proximal phalanx"
        elif "CAP" in sp:
            origin = sp["CAP"] - CAP_MARKER_DEPTH * n - CAP_AXIAL * hl * x
            used["origin"] = "CAP (0.14 HL from the wrist)"
        else:
            origin = centroid - marker_depth_mm * n
            used["origin"] = "the rigid markers' centroid"
        template = (shape - origin) @ rot.T
        return cls(template, hl, float(marker_depth_mm), rigid, used)

    def static_points(self, static: MarkerData, labels) -> np.ndarray:
        """(len(labels), 3) median hand-frame position of each label over the static trial (NaN if never seen)."""
        pts = self.markers_in_hand(static, labels)
        out = np.full((len(labels), 3), np.nan)
        seen = np.isfinite(pts).all(axis=2).any(axis=0)
        if seen.any():
            out[seen] = np.nanmedian(pts[:, seen], axis=0)
        return out

    def poses(self, markers: MarkerData):
        """R (N,3,3), t (N,3) lab->hand per frame from the visible dorsum markers; NaN with fewer than 3."""
        pts = np.stack([markers.get(lab) for lab in self.labels], axis=1)
        return kabsch(self.template_, pts)

    def markers_in_hand(self, markers: MarkerData, labels=None) -> np.ndarray:
        """(N, len(labels), 3) the markers in the hand frame (NaN where the pose or the marker is missing)."""
        labels = markers.labels if labels is None else labels
        r, t = self.poses(markers)
        pts = np.stack([markers.get(lab) for lab in labels], axis=1)
        return to_hand(pts, r, t)

    def to_dict(self) -> dict:
        return {"format": "handcal-dorsum-frame", "version": FORMAT_VERSION,
                "hand_length_mm": self.hand_length_mm, "marker_depth_mm": self.marker_depth_mm,
                "labels": list(self.labels), **({"used": self.used_} if self.used_ else {}),
                "template_mm": [[None if not np.isfinite(v) else float(v) for v in row] for row in self.template_]}

    @classmethod
    def from_dict(cls, d: dict) -> "DorsumFrame":
        if d.get("version") != FORMAT_VERSION:
            raise InputError("dorsum frame", f"version {d.get('version')!r} (expected {FORMAT_VERSION})")
        tpl = np.array([[np.nan if v is None else v for v in row] for row in d["template_mm"]], float)
        return cls(tpl, float(d["hand_length_mm"]), float(d["marker_depth_mm"]), tuple(d["labels"]),
                   d.get("used"))


def _procrustes_shape(pts: np.ndarray, full: np.ndarray, iterations: int) -> np.ndarray:
    """(n,3) median shape of the rigid markers pts (N,n,3) over frames aligned onto each other, starting from
    the middle one of the frames `full` (NaN rows for markers never seen)."""
    shape = pts[full[full.size // 2]].copy()
    for _ in range(max(1, iterations)):
        r, t = kabsch(shape, pts)
        aligned = to_hand(pts, r, t)
        seen = np.isfinite(aligned).all(axis=2).any(axis=0)
        new = np.full((pts.shape[1], 3), np.nan)
        new[seen] = np.nanmedian(aligned[:, seen], axis=0)
        keep = np.isfinite(new).all(axis=1)
        shape = np.where(keep[:, None], new, shape)
    return shape
