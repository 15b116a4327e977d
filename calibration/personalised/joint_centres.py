"""Joint centres of every frame of a trial from the fitted centres of rotation (hand frame, mm, rad).

`CentreSet` holds what the calibration trials taught (MCP centres, the planar fits of PIP/DIP and of the
thumb's MCP/IP, the CMC centre); `digit_tracks(centres, points)` places the joint centres of each digit
in every frame from its markers (already in the hand frame). Digits without their markers give NaN.
Occlusion: a frame that lost markers is solved from the markers it still has, pulled toward the angles
interpolated from the complete frames around it (weight falling with the distance), so the chain cannot
jump onto its other branch; a frame with one marker or none is estimated only inside a gap of at most
MAX_GAP_FRAMES. Such frames are flagged `estimated` (they count as filled in the AngleTable).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from handcal.calibration.cor.planar import PlanarJointFit
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.geometry import normalise
from handcal.hand_model.marker_labels import FINGER_LABELS, THUMB_LABELS

FORMAT_VERSION = 1
Z = np.array([0.0, 0.0, 1.0])
THUMB_PLANE_PRIOR_MM2 = 150.0      # |m x m| below which the thumb's own plane yields to the static hinge axis


def finger_axis(base, m1, m2, m3, lateral=None, ref_azimuth: float = 0.0) -> np.ndarray:
    """(N,3) the finger's flexion axis: lateral, in the palm plane (the model's MCP flexion axis is
    R_z(abad) y), normal to the vertical plane through the MCP centre that best holds the markers, each at
    its static lateral offset `lateral` (3,) mm from that plane (0 when None). Markers far from the MCP
    centre in the palm plane count most (weights |p|^2); a marker projecting behind the MCP centre (curled
    finger) is read as such (fingers point within 90 deg of `ref_azimuth`, rad, about z from x).
    NaN where no marker is seen."""
    psi, w = azimuth_terms(base, np.stack([m1, m2, m3], axis=1), lateral, ref_azimuth)
    ang = np.arctan2((w * np.sin(psi)).sum(1), (w * np.cos(psi)).sum(1))
    ax = np.stack([-np.sin(ang), np.cos(ang), np.zeros_like(ang)], axis=1)
    ax[w.sum(1) <= 0] = np.nan
    return ax


def lateral_offsets(base, static3) -> np.ndarray:
    """(3,) mm: static lateral offsets of a finger's three markers from its best vertical plane."""
    s = np.asarray(static3, float)[None]
    ax = finger_axis(base, s[:, 0], s[:, 1], s[:, 2])[0]
    return (s[0] - base) @ ax


PLANE_FIT_ITERS = 5
PLANE_FIT_REG = 1e-3        # Tikhonov pull (x frames, mm^-2) toward the starting centre and offsets
PLANE_FIT_MIN_FRAMES = 30


def fit_finger_plane(base, lateral, m, iters: int = PLANE_FIT_ITERS, reg: float = PLANE_FIT_REG):
    """(base (3,), lateral (3,)): the MCP centre moved along the hand's y, and the three markers' lateral
    offsets from the finger plane, that best keep every frame's markers m (N,3,3) (hand frame) at constant
    offsets from a vertical plane through the centre (each frame its own azimuth, eliminated; Gauss-Newton
    on the lateral residuals, the quantity `finger_axis` minimises). Frames whose markers lie at other
    proportions of distance from the centre (flexed, spread) separate a lateral offset from the centre's
    position and from the azimuth; what they leave open stays at the start (weak pull `reg`), notably a
    sideways shift of the centre together with every offset (nearly the same planes unless the azimuth spans
    a wide range). Only frames with all three markers count; with fewer than PLANE_FIT_MIN_FRAMES the start
    is returned."""
    c = np.array(base, float)
    d = np.zeros(3) if lateral is None else np.nan_to_num(np.array(lateral, float))
    m = np.asarray(m, float)
    m = m[np.isfinite(m).all(axis=(1, 2))]
    n = m.shape[0]
    if n < PLANE_FIT_MIN_FRAMES or not np.isfinite(c).all():
        return c, d
    c0, d0 = c.copy(), d.copy()
    for _ in range(iters):
        psi = finger_azimuth(c, m[:, 0], m[:, 1], m[:, 2], d)
        u = np.stack([np.cos(psi), np.sin(psi)], 1)
        v = np.stack([-np.sin(psi), np.cos(psi)], 1)
        p = m[..., :2] - c[:2]
        r = (p * u[:, None]).sum(-1)                       # (n,3) distance along the plane
        e = (p * v[:, None]).sum(-1) - d                    # (n,3) lateral residual
        # unknowns (c_y, d_1, d_2, d_3): de/dc_y = -v_y, de/dd_k = -1; the frame's azimuth (de/dpsi = -r) is
        # eliminated by projecting onto the complement of r
        jac = np.zeros((n, 3, 4))
        jac[:, :, 0] = -v[:, None, 1]
        jac[:, :, 1:] = -np.eye(3)
        proj = np.eye(3)[None] - r[:, :, None] * r[:, None, :] / (r ** 2).sum(1)[:, None, None]
        jtp = np.matmul(jac.transpose(0, 2, 1), proj)                                  # (n,4,3)
        a = np.matmul(jtp, jac).sum(0) + reg * n * np.eye(4)
        b = np.matmul(jtp, e[:, :, None]).sum(0)[:, 0]
        b[0] += reg * n * (c[1] - c0[1])
        b[1:] += reg * n * (d - d0)
        step = -np.linalg.solve(a, b)
        c[1] += step[0]
        d = d + step[1:]
        if np.abs(step).max() < 1e-4:
            break
    return c, d


def _swing(a, b):
    """(N,3,3) the smallest rotations taking unit a (3,) onto unit b (N,3)."""
    v = np.cross(a, b)
    c = b @ a
    vx = np.zeros(b.shape[:1] + (3, 3))
    vx[:, 0, 1], vx[:, 0, 2], vx[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    vx[:, 1, 0], vx[:, 2, 0], vx[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    k = 1.0 / np.maximum(1.0 + c, 1e-9)
    return np.eye(3) + vx + np.einsum("nij,njk->nik", vx, vx) * k[:, None, None]


def thumb_axis(base, m1, m2, m3, axis_static, dir_static, prior_mm2: float = THUMB_PLANE_PRIOR_MM2) -> np.ndarray:
    """(N,3) the thumb's MCP/IP hinge axis: the normal of its own marker chain where it is bent, pulled
    toward the static hinge axis swung with the thumb (where the chain is straight the plane is undefined);
    prior_mm2 sets how bent the chain must be before its own normal wins."""
    a = normalise(np.asarray(axis_static, float))
    d = normalise(m1 - base)
    w_ref = np.einsum("nij,j->ni", _swing(normalise(np.asarray(dir_static, float)), d), a)
    nrm = np.cross(m2 - m1, m3 - m2) + np.cross(m1 - base, m3 - base) * 0.5
    nrm = np.where((nrm * w_ref).sum(-1, keepdims=True) < 0, -nrm, nrm)
    return normalise(nrm + prior_mm2 * w_ref)


MAX_GAP_FRAMES = 12          # a frame with < 2 markers is estimated only inside a gap this short (0.2 s at 60 Hz)
PRIOR_SD_RAD = (0.02, 0.6)   # sd of a chain angle interpolated across a gap: a rad + b rad/s x (time to the nearest full frame)
AZIMUTH_PRIOR_SD_RAD = (0.005, 0.18)   # ... of a finger's flexion-plane azimuth, likewise (rad, rad/s)
MARKER_SD_MM = 0.5
DEFAULT_RATE_HZ = 60.0       # the frame rate a gap's frames are counted at when none is given


def gap_prior_weight(dist_frames, rate_hz: float = DEFAULT_RATE_HZ, sd=PRIOR_SD_RAD) -> np.ndarray:
    """Weight (mm/rad, shape of dist_frames) of the prior on an angle interpolated across a gap, at
    dist_frames frames (array) from the nearest full frame at rate_hz Hz: MARKER_SD_MM / (a + b t), its sd
    a + b t growing with the time t = dist_frames / rate_hz s (sd = (a rad, b rad/s)), so a gap is bridged
    alike whatever the tracker's rate."""
    return MARKER_SD_MM / (sd[0] + sd[1] / float(rate_hz) * np.asarray(dist_frames, float))


def _gap_info(valid):
    """For each frame: (dist (N,) frames to the nearest valid frame, interior (N,) bool: valid frames on both
    sides, gap (N,) length of the invalid run the frame lies in (0 for valid frames))."""
    n = valid.size
    idx = np.arange(n)
    vi = np.flatnonzero(valid)
    if vi.size == 0:
        return np.full(n, np.inf), np.zeros(n, bool), np.full(n, n)
    prev = np.maximum.accumulate(np.where(valid, idx, -1))
    nxt = np.minimum.accumulate(np.where(valid, idx, n)[::-1])[::-1]
    has_p, has_n = prev >= 0, nxt < n
    dist = np.minimum(np.where(has_p, idx - prev, np.inf), np.where(has_n, nxt - idx, np.inf))
    gap = np.where(valid, 0, np.where(has_p & has_n, nxt - prev - 1, n))
    return dist, has_p & has_n, gap


def _interp(values, valid):
    """values (N,k) linearly interpolated (and held at the ends) from the valid frames; NaN if none."""
    out = np.full(values.shape, np.nan)
    vi = np.flatnonzero(valid)
    if vi.size == 0:
        return out
    t = np.arange(values.shape[0])
    for c in range(values.shape[1]):
        out[:, c] = np.interp(t, vi, values[vi, c])
    return out


def azimuth_terms(base, m, lateral, ref_azimuth=0.0):
    """Per marker: the azimuth psi (N,3) of the finger plane it implies and its weight (N,3) (|p|^2, 0 if
    missing), see `finger_axis`."""
    p = (m - base)[..., :2]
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
    return np.nan_to_num(psi), w


def finger_azimuth(base, m1, m2, m3, lateral=None, ref_azimuth: float = 0.0,
                   max_gap_frames: int = MAX_GAP_FRAMES, rate_hz: float = DEFAULT_RATE_HZ) -> np.ndarray:
    """(N,) rad the azimuth psi of the finger's flexion plane (its axis is (-sin psi, cos psi, 0)), from the
    markers (see `finger_axis`); where markers are missing, pulled toward psi interpolated from the frames
    that show all three (`gap_prior_weight` at rate_hz Hz; a gap of <= max_gap_frames without any marker is
    interpolated); NaN otherwise."""
    m = np.stack([m1, m2, m3], axis=1)
    psi, w = azimuth_terms(base, m, lateral, ref_azimuth)
    sx, cx = (w * np.sin(psi)).sum(1), (w * np.cos(psi)).sum(1)
    full = (w > 0).all(1)
    ang = np.arctan2(sx, cx)
    if full.all() or not full.any():
        ang[w.sum(1) <= 0] = np.nan
        return ang
    dist, interior, gap = _gap_info(full)
    pri = _interp(np.column_stack([np.cos(ang), np.sin(ang)]), full)
    wp = np.where(full, 0.0, gap_prior_weight(dist, rate_hz, AZIMUTH_PRIOR_SD_RAD) ** 2)
    ang2 = np.arctan2(sx + wp * pri[:, 1], cx + wp * pri[:, 0])
    none = w.sum(1) <= 0
    ang2[none & ~(interior & (gap <= max_gap_frames))] = np.nan
    return np.where(full, ang, ang2)


def _vec_interp(v, valid):
    """(N,3) unit vectors: v where valid, else interpolated from the valid frames and re-normalised."""
    return np.where(valid[:, None], v, normalise(_interp(v, valid)))


@dataclass
class DigitTrack:
    """centres (N,3,3): base (finger MCP / thumb CMC), joint 1 (PIP / thumb MCP), joint 2 (DIP / IP);
    phi (N,3) rad: in-plane angle of the proximal segment, joint-1 and joint-2 flexion; axis (N,3)
    flexion axis; distal (N,3) unit direction of the distal phalanx; inputs: the labels used;
    estimated (N,) bool: frames whose markers were incomplete (angles carried across the gap)."""
    centres: np.ndarray
    phi: np.ndarray
    axis: np.ndarray
    distal: np.ndarray
    inputs: tuple
    estimated: np.ndarray | None = None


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


def digit_inputs(centres: CentreSet, points: dict, n_frames: int, max_gap_frames: int = MAX_GAP_FRAMES,
                 rate_hz: float = DEFAULT_RATE_HZ):
    """{digit: (base, m (N,3,3), axis (N,3), ref (N,3) or (3,), fit)} for the digits that can be tracked
    (rate_hz: the frames' rate, Hz, for the gaps' priors)."""
    nan3 = np.full((n_frames, 3), np.nan)
    get = lambda lab: np.asarray(points.get(lab, nan3), float)
    out = {}
    for f in FINGERS:
        fit, base = centres.finger_fits.get(f), centres.mcp.get(f)
        if fit is None or base is None:
            continue
        m = np.stack([get(lab) for lab in FINGER_LABELS[f][1:]], axis=1)
        psi = finger_azimuth(base, m[:, 0], m[:, 1], m[:, 2], centres.lateral.get(f),
                             max_gap_frames=max_gap_frames, rate_hz=rate_hz)
        axis = np.stack([-np.sin(psi), np.cos(psi), np.zeros_like(psi)], axis=1)
        out[f] = (np.asarray(base, float), m, axis, np.array([1.0, 0.0, 0.0]), fit)
    fit = centres.thumb_fit
    if fit is not None and centres.cmc is not None:
        base = np.asarray(centres.cmc, float)
        m = np.stack([get(lab) for lab in THUMB_LABELS[1:]], axis=1)
        full = np.isfinite(m).all(axis=(1, 2))
        axis = thumb_axis(base, m[:, 0], m[:, 1], m[:, 2], fit.axis_, centres.thumb_dir_static)
        ref = normalise(m[:, 0] - base)
        has1 = np.isfinite(ref).all(1)
        if full.any():
            axis = _vec_interp(axis, full)
            ref = _vec_interp(ref, has1)
        elif centres.thumb_dir_static is not None:
            # no complete frame: the static hinge axis swung with the thumb
            d = normalise(m[:, 0] - base)
            axis = np.einsum("nij,j->ni", _swing(normalise(np.asarray(centres.thumb_dir_static, float)), d),
                             normalise(np.asarray(fit.axis_, float)))
        out["thumb"] = (base, m, axis, ref, fit)
    return out


def digit_tracks(centres: CentreSet, points: dict, n_frames: int, max_gap_frames: int = MAX_GAP_FRAMES,
                 rate_hz: float = DEFAULT_RATE_HZ) -> dict:
    """{digit: DigitTrack} from `points` {label: (N,3) hand frame} of frames at rate_hz Hz. A digit whose fit
    or markers are missing gets all-NaN arrays. All digits are solved together (one vectorised Gauss-Newton);
    a frame with markers missing is pulled toward the angles interpolated from the nearest complete frames
    (`gap_prior_weight`: the pull weakening with the time to them), so a lost marker cannot flip the chain
    onto its other branch; frames with fewer than two markers are estimated only inside short gaps
    (max_gap_frames)."""
    from handcal.calibration.cor.planar import N_PARAMS, solve_angles

    nan3 = np.full((n_frames, 3), np.nan)
    inputs = digit_inputs(centres, points, n_frames, max_gap_frames, rate_hz)
    names = list(inputs)
    xs, gs, full_l = [], [], []
    for d in names:
        base, m, axis, ref, fit = inputs[d]
        x = PlanarJointFit.to_plane(base, m, axis, ref)
        xs.append(x)
        gs.append(np.broadcast_to(fit.params_, (n_frames, N_PARAMS)))
        full_l.append(np.isfinite(x).all(axis=(1, 2)))
    out = {}
    if names:
        x = np.concatenate(xs)
        g = np.concatenate(gs)
        full = np.concatenate(full_l)
        phi = np.full((x.shape[0], 3), np.nan)
        fi = np.flatnonzero(full)
        phi[fi] = solve_angles(g[fi], x[fi])
        # frames with missing markers: the prior from the complete frames around them
        prior = np.full_like(phi, np.nan)
        pw = np.zeros(x.shape[0])
        allow = np.zeros(x.shape[0], bool)
        nvis = np.isfinite(x).all(-1).sum(1)
        for k in range(len(names)):
            sl = slice(k * n_frames, (k + 1) * n_frames)
            ok = full[sl] & np.isfinite(phi[sl]).all(1)
            if not ok.any():
                allow[sl] = nvis[sl] >= 2
                continue
            dist, interior, gap = _gap_info(ok)
            prior[sl] = _interp(phi[sl], ok)
            pw[sl] = gap_prior_weight(dist, rate_hz)
            short = interior & (gap <= max_gap_frames)
            allow[sl] = (nvis[sl] >= 2) | ((nvis[sl] == 1) & short)
            # no marker at all: the interpolated angles, inside a short gap only
            none = (nvis[sl] == 0) & short & np.isfinite(prior[sl]).all(1)
            phi[sl][none] = prior[sl][none]
        pi = np.flatnonzero(~full & allow)
        if pi.size:
            phi[pi] = solve_angles(g[pi], x[pi], prior=prior[pi], prior_w=pw[pi])
        for k, d in enumerate(names):
            sl = slice(k * n_frames, (k + 1) * n_frames)
            base, m, axis, ref, fit = inputs[d]
            labs = FINGER_LABELS[d][1:] if d != "thumb" else THUMB_LABELS[1:]
            ph = phi[sl]
            out[d] = digit_track(base, fit.params_, ph, axis, ref, labs, ~full[sl] & np.isfinite(ph).all(1))
    for d in tuple(FINGERS) + ("thumb",):
        if d not in out:
            labs = FINGER_LABELS[d][1:] if d != "thumb" else THUMB_LABELS[1:]
            out[d] = DigitTrack(np.full((n_frames, 3, 3), np.nan), nan3.copy(), nan3.copy(), nan3.copy(), labs,
                                np.zeros(n_frames, bool))
    return out


def _joints(g, phi):
    """Joint centres j1, j2 (N,2) of the planar chain (see handcal.calibration.cor.planar.chain_points)."""
    p0, q1 = phi[:, 0], phi[:, 0] + phi[:, 1]
    j1 = g[0] * np.stack([np.cos(p0), np.sin(p0)], 1)
    return j1, j1 + g[1] * np.stack([np.cos(q1), np.sin(q1)], 1)


def digit_track(base, g, phi, axis, ref, labs, estimated):
    j1, j2 = _joints(g, np.nan_to_num(phi))
    e1, e2 = PlanarJointFit.basis(axis, ref)
    up = lambda j: base + j[:, :1] * e1 + j[:, 1:] * e2
    tot = phi.sum(axis=1)[:, None]
    distal = np.cos(tot) * e1 + np.sin(tot) * e2
    cen = np.stack([np.broadcast_to(base, j1.shape[:1] + (3,)), up(j1), up(j2)], axis=1)
    bad = ~np.isfinite(phi).all(1) | ~np.isfinite(cen).all(axis=(1, 2))
    cen[bad] = np.nan
    phi = phi.copy()
    phi[bad] = np.nan
    return DigitTrack(cen, phi, np.broadcast_to(axis, j1.shape[:1] + (3,)).copy(), distal, labs, estimated & ~bad)
