"""The finger MCP centre as the point invariant to the extended finger's motion in the hand frame (Eq. 3,
SCoRE-like): `InvariantPointFit`, and `finger_frames` (the extended finger's frame per frame)."""
from __future__ import annotations

import numpy as np

from handcal.calibration.cor.fit_quality import FORMAT_VERSION, FitQuality, as_list, judge
from handcal.calibration.cor.sphere import gamage_lasenby, gl_normal, radius_drift_basis
from handcal.calibration.cor.weights import weighted_mean, inverse_frequency_weights
from handcal.hand_model.geometry import normalise


def finger_frames(pip, dip, tip, normal=(0.0, 0.0, 1.0)):
    """Frames of the extended finger from its markers (each (N,3), hand frame): R (N,3,3) columns
    (x distal, y lateral in the palm plane, z), origin (N,3) = mean of the markers. NaN if one is missing.
    The roll about the finger is taken from the palm normal (the model's fingers do not roll)."""
    x = normalise(tip - pip)
    y = normalise(np.cross(np.asarray(normal, float), x))
    z = np.cross(x, y)
    r = np.stack([x, y, z], axis=2)
    origin = (pip + dip + tip) / 3.0
    return r, origin


class InvariantPointFit:
    """Finger MCP centre: the point invariant to the extended finger's motion in the hand frame (Eq. 3).

    fit(pip, dip, tip (N,3) hand frame, prior (3,) hand frame), weighted by the inverse frequency of the
    finger's elevation angle. method "sphere" (default): the point keeping each finger marker at a constant
    distance (Gamage-Lasenby closed form, only distances, so insensitive to how the finger frame's roll is
    guessed); method "score": a point fixed in the hand frame and in the finger's frame (SCoRE),
    min sum_k w_k |R_k c_f + t_k - c_d|^2. Both add a small pull toward `prior` (the static MCP marker
    11 mm deep), which only decides the position along a pure hinge axis.
    Learned (set by every `fit`, NaN centres with too few frames): centre_ (3,) hand frame, centre_finger_
    (3,) finger frame (score only), quality_, refined_ (True once `refine_along` moved the centre).
    """

    def __init__(self, weighted: bool = True, min_rom_deg: float = 30.0, min_frames: int = 30,
                 reg: float = 1e-3, n_boot: int = 10, seed: int = 0, method: str = "sphere"):
        self.weighted, self.min_rom_deg, self.min_frames = weighted, min_rom_deg, min_frames
        self.reg, self.n_boot, self.seed, self.method = reg, n_boot, seed, method

    @staticmethod
    def _solve(r, t, w, prior, reg):
        sw = w.sum()
        lam = reg * sw
        a = np.zeros((6, 6))
        b = np.zeros(6)
        a[:3, :3] = (sw + lam) * np.eye(3)
        a[3:, 3:] = (sw + lam) * np.eye(3)
        rt_sum = np.einsum("n,nji->ij", w, r)          # sum w R^T
        a[:3, 3:] = -rt_sum
        a[3:, :3] = -rt_sum.T
        cf0 = np.einsum("nji,nj->i", r * w[:, None, None], prior - t) / sw
        b[:3] = -np.einsum("nji,nj->i", r * w[:, None, None], t) + lam * cf0
        b[3:] = (w[:, None] * t).sum(0) + lam * prior
        u = np.linalg.solve(a, b)
        return u[:3], u[3:]

    def fit(self, pip, dip, tip, prior, weights=None, time_s=None) -> "InvariantPointFit":
        """time_s (N,) s, the frames' times: with it (method "sphere") each marker's distance from the centre
        may drift slowly over the take (`sphere.radius_drift_basis`), as the skin under it does; without it
        the distances are constant."""
        r, t = finger_frames(pip, dip, tip)
        good = np.isfinite(r).all(axis=(1, 2)) & np.isfinite(t).all(axis=1)
        r, t = r[good], t[good]
        n = int(good.sum())
        # not fitted (NaN): what a fit that returns early, or raises, leaves
        self.centre_, self.centre_finger_ = np.full(3, np.nan), np.full(3, np.nan)
        self.quality_ = judge(np.nan, np.nan, 0.0, n, self.min_rom_deg, self.min_frames)
        self.refined_ = False
        prior = np.asarray(prior, float)
        elev = np.arctan2(-r[:, 2, 0], r[:, 0, 0])       # flexion of the finger's long axis
        if weights is not None:
            w = np.asarray(weights, float)[good]
        else:
            w = inverse_frequency_weights(elev) if self.weighted else np.ones(n)
        if n < 3:
            return self
        basis = None if time_s is None else radius_drift_basis(np.asarray(time_s, float)[good])
        try:
            self._fit_centre(pip, dip, tip, r, t, w, good, n, prior, elev, basis)
        except np.linalg.LinAlgError:       # the finger only translated: no point is invariant to its motion
            self.centre_, self.centre_finger_ = np.full(3, np.nan), np.full(3, np.nan)
            rom = float(np.rad2deg(np.ptp(elev))) if n else 0.0
            self.quality_ = judge(np.nan, np.nan, rom, n, self.min_rom_deg, self.min_frames)
        return self

    def _fit_centre(self, pip, dip, tip, r, t, w, good, n, prior, elev, basis=None) -> None:
        """The fit proper (sets centre_, centre_finger_, quality_); np.linalg.LinAlgError where it is singular."""
        rng = np.random.default_rng(self.seed)
        if self.method == "score":
            self.centre_finger_, self.centre_ = self._solve(r, t, w, prior, self.reg)
            res = np.einsum("nij,j->ni", r, self.centre_finger_) + t - self.centre_
            rms = float(np.sqrt((w * (res ** 2).sum(1)).sum() / w.sum()))
            boots = [self._solve(r[k], t[k], w[k], prior, self.reg)[1]
                     for k in (rng.integers(0, n, n) for _ in range(self.n_boot))]
        else:
            pts = np.stack([pip, dip, tip], axis=1)[good]
            self.centre_ = gamage_lasenby(pts, w, prior, self.reg, basis=basis)
            self.centre_finger_ = np.full(3, np.nan)
            dist = np.linalg.norm(pts - self.centre_, axis=2)
            seen = np.isfinite(dist)
            mean = np.array([weighted_mean(dist[seen[:, p], p], w[seen[:, p]]) if seen[:, p].any() else np.nan
                             for p in range(dist.shape[1])])
            dev = np.where(seen, dist - mean[None], 0.0)
            rms = float(np.sqrt((w[:, None] * dev ** 2).sum() / (3 * w.sum())))
            boots = [gamage_lasenby(pts[k], w[k], prior, self.reg, basis=None if basis is None else basis[k])
                     for k in (rng.integers(0, n, n) for _ in range(self.n_boot))]
        spread = float(np.sqrt(((np.array(boots) - self.centre_) ** 2).sum(1).mean()))
        rom = float(np.rad2deg(np.ptp(elev)))
        self.quality_ = judge(rms, spread, rom, n, self.min_rom_deg, self.min_frames)

    def refine_along(self, pip, dip, tip, axis, min_rom_deg: float = 10.0) -> bool:
        """Move the fitted centre along `axis` (3,) (the flexion axis, which flexion leaves unobserved) to
        where the markers of a second movement, turning about another axis (ab-ad of the extended finger),
        keep constant distances from it (Gamage-Lasenby restricted to that line, each marker its own radius).
        Kept only when that movement spans at least `min_rom_deg` (azimuth, 2nd-98th percentile). Returns True
        if moved."""
        r, _ = finger_frames(pip, dip, tip)
        good = np.isfinite(r).all(axis=(1, 2))
        if good.sum() < self.min_frames or not np.isfinite(self.centre_).all():
            return False
        azim = np.arctan2(r[good, 1, 0], r[good, 0, 0])
        if np.rad2deg(np.subtract(*np.percentile(azim, [98, 2]))) < min_rom_deg:
            return False
        w = inverse_frequency_weights(azim) if self.weighted else np.ones(azim.size)
        a, b = gl_normal(np.stack([pip, dip, tip], axis=1)[good], w)
        e = normalise(np.asarray(axis, float))
        den = e @ a @ e
        if not den > 0:
            return False
        self.centre_ = self.centre_ + e * (e @ (b - a @ self.centre_)) / den
        self.refined_ = True
        return True

    def predict(self, n_frames: int) -> np.ndarray:
        return np.broadcast_to(self.centre_, (n_frames, 3)).copy()

    def to_dict(self):
        return {"type": "InvariantPointFit", "version": FORMAT_VERSION, "method": self.method,
                "centre_mm": as_list(self.centre_),
                "centre_finger_mm": as_list(self.centre_finger_), "quality": self.quality_.to_dict(),
                "refined": bool(self.refined_)}

    @classmethod
    def from_dict(cls, d):
        obj = cls(method=d.get("method", "sphere"))
        obj.centre_ = np.array(d["centre_mm"], float)
        obj.centre_finger_ = np.array(d["centre_finger_mm"], float)
        obj.quality_ = FitQuality.from_dict(d["quality"])
        obj.refined_ = bool(d.get("refined", False))
        return obj
