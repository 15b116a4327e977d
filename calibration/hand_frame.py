"""The hand (dorsum) frame of `docs/design.md` from the static trial, and its pose in every frame.

`DorsumFrame.fit(static, hand_length_mm)` builds the frame from the static dorsum markers; `poses(markers)`
gives lab->hand rotations R (N,3,3) and translations t (N,3) (p_hand = R p_lab + t) by a stacked Kabsch fit
of the visible dorsum markers (NaN where fewer than 3). Right hands only: mirror left hands first.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from devices.errors import InputError
from devices.markers import DORSUM_LABELS, MarkerData

FORMAT_VERSION = 1
MCP3_AXIAL = 0.446          # Buchholz: middle MCP centre at 0.446*HL along x from the wrist point


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n


def kabsch(template: np.ndarray, points: np.ndarray, min_points: int = 3):
    """Rigid fit per frame: R (N,3,3), t (N,3) with points_hand ~ R @ points + t.

    template (n,3) in the target frame, points (N,n,3) in the source frame, NaN = missing. Frames with fewer
    than `min_points` visible points give NaN. Vectorised (stacked SVD).
    """
    pts = np.asarray(points, float)
    n_frames = pts.shape[0]
    vis = np.isfinite(pts).all(axis=2) & np.isfinite(template).all(axis=1)[None, :]
    w = vis.astype(float)
    cnt = w.sum(axis=1)
    ok = cnt >= min_points
    p = np.where(vis[..., None], pts, 0.0)
    q = np.where(vis[..., None], np.nan_to_num(template)[None], 0.0)
    safe = np.maximum(cnt, 1.0)[:, None]
    pc = p.sum(axis=1) / safe
    qc = q.sum(axis=1) / safe
    pd = (p - pc[:, None]) * w[..., None]
    qd = (q - qc[:, None]) * w[..., None]
    h = np.einsum("nki,nkj->nij", pd, qd)          # source x target
    u, _, vt = np.linalg.svd(h)
    det = np.linalg.det(np.einsum("nij,njk->nik", vt.transpose(0, 2, 1), u.transpose(0, 2, 1)))
    d = np.ones((n_frames, 3))
    d[:, 2] = np.sign(det)
    d[d == 0] = 1.0
    r = np.einsum("nji,nj,nkj->nik", vt, d, u)      # V diag(d) U^T
    t = qc - np.einsum("nij,nj->ni", r, pc)
    r[~ok] = np.nan
    t[~ok] = np.nan
    return r, t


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

    @classmethod
    def fit(cls, static: MarkerData, hand_length_mm: float, marker_depth_mm: float = 11.0,
            iterations: int = 3) -> "DorsumFrame":
        """static: MarkerData of the static trial (right hand). Needs CAP, MCP2, MCP3, MCP5.

        The hand may move in the lab during the static trial: the dorsum shape is the median of the frames
        aligned onto each other (a few rounds of Procrustes), not a median of lab positions."""
        pts = np.stack([static.get(lab) for lab in DORSUM_LABELS], axis=1)
        vis = np.isfinite(pts).all(axis=2)
        need = {"CAP": 0, "MCP2": 1, "MCP3": 2, "MCP5": 4}
        missing = [lab for lab, i in need.items() if not vis[:, i].any()]
        if missing:
            raise InputError(static.source or "static trial",
                             f"marker(s) {', '.join(missing)} never visible (expected CAP, MCP2, MCP3, MCP5 "
                             "to define the hand frame)")
        full = np.flatnonzero(vis[:, list(need.values())].all(axis=1) & (vis.sum(axis=1) >= 4))
        if full.size == 0:
            raise InputError(static.source or "static trial",
                             "no frame shows CAP, MCP2, MCP3 and MCP5 together (expected at least one)")
        shape = pts[full[full.size // 2]].copy()
        for _ in range(max(1, iterations)):
            r, t = kabsch(shape, pts)
            aligned = to_hand(pts, r, t)
            seen = np.isfinite(aligned).all(axis=2).any(axis=0)
            new = np.full((len(DORSUM_LABELS), 3), np.nan)
            new[seen] = np.nanmedian(aligned[:, seen], axis=0)
            keep = np.isfinite(new).all(axis=1)
            shape = np.where(keep[:, None], new, shape)
        cap, mcp2, mcp3, mcp5 = shape[0], shape[1], shape[2], shape[4]
        n = _unit(np.cross(mcp5 - cap, mcp2 - cap))
        x = mcp3 - cap
        x = _unit(x - n * np.dot(x, n))
        y = np.cross(n, x)
        rot = np.stack([x, y, n])                    # rows: hand axes in shape coordinates
        centre3 = mcp3 - marker_depth_mm * n
        origin = centre3 - MCP3_AXIAL * hand_length_mm * x
        template = (shape - origin) @ rot.T
        return cls(template, float(hand_length_mm), float(marker_depth_mm))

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
                "labels": list(self.labels),
                "template_mm": [[None if not np.isfinite(v) else float(v) for v in row] for row in self.template_]}

    @classmethod
    def from_dict(cls, d: dict) -> "DorsumFrame":
        if d.get("version") != FORMAT_VERSION:
            raise InputError("dorsum frame", f"version {d.get('version')!r} (expected {FORMAT_VERSION})")
        tpl = np.array([[np.nan if v is None else v for v in row] for row in d["template_mm"]], float)
        return cls(tpl, float(d["hand_length_mm"]), float(d["marker_depth_mm"]), tuple(d["labels"]))
