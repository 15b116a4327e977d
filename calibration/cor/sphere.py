"""Sphere fits: the thumb CMC centre from markers on the thumb during circumduction (`SphereFit`: Chang &
Pollard's constrained least squares, Eq. 4, with Gamage & Lasenby's closed form as fallback and cross-check;
frames that lie far off the fitted spheres left out and the fit redone). `takes_as_markers` pools several
takes, each marker of each take on a sphere of its own radius. `gl_normal`/`gamage_lasenby` are also the
invariant point's solver."""
from __future__ import annotations

import numpy as np

from handcal.calibration.cor.fit_quality import FORMAT_VERSION, FitQuality, as_list, judge
from handcal.calibration.cor.weights import weighted_mean, inverse_frequency_weights
from handcal.hand_model.geometry import normalise


RADIUS_DRIFT_PERIOD_S = 8.0   # the shortest period a marker's radius may drift with (`radius_drift_basis`)
RADIUS_DRIFT_MAX_DEGREE = 12


def radius_drift_basis(time_s, period_s: float = RADIUS_DRIFT_PERIOD_S,
                       max_degree: int = RADIUS_DRIFT_MAX_DEGREE) -> np.ndarray:
    """(N, K) Legendre polynomials in time (s, (N,)) over the take, of the degree that follows a drift of
    period `period_s` or slower: 2 x duration / period_s (at most max_degree; 0, a constant, for a take
    shorter than half the period). The skin under a marker drifts over the bone by about a millimetre within
    seconds to minutes (`docs/error-budget.md`), slower than the calibration movements cycle (about 4.5 s):
    a radius that may follow such a basis takes the drift and leaves the movement to the centre."""
    t = np.asarray(time_s, float)
    span = float(np.nanmax(t) - np.nanmin(t)) if t.size else 0.0
    deg = int(min(max_degree, max(0, np.floor(2.0 * span / period_s))))
    tau = 2.0 * (t - np.nanmin(t)) / span - 1.0 if span > 0 else np.zeros_like(t)
    return np.polynomial.legendre.legvander(tau, deg)


def gl_normal(points, w=None, basis=None):
    """The Gamage-Lasenby normal equations A c = b (A (3,3), b (3,)) of points (N, P, 3), NaN dropped per
    marker, weights (N,): each marker keeps its own radius. basis (N, K), e.g. `radius_drift_basis`: each
    marker's squared radius may vary over the frames as a combination of its columns (a slow skin drift
    along the bone) instead of staying constant; still linear (the radius terms are projected out)."""
    pts = np.asarray(points, float)
    n = pts.shape[0]
    w = np.ones(n) if w is None else np.asarray(w, float)
    a = np.zeros((3, 3))
    b = np.zeros(3)
    for p in range(pts.shape[1]):
        v = pts[:, p]
        ok = np.isfinite(v).all(axis=1) & (w > 0)
        k = 1 if basis is None else basis.shape[1]
        if ok.sum() < 3 + k:
            continue
        vv, ww = v[ok], w[ok]
        s2 = (vv ** 2).sum(axis=1)
        if basis is None:
            vbar = weighted_mean(vv, ww)
            a += 2 * (weighted_mean(vv[:, :, None] * vv[:, None, :], ww) - np.outer(vbar, vbar))
            b += weighted_mean(s2[:, None] * vv, ww) - weighted_mean(s2, ww) * vbar
            continue
        # the weighted residuals of v and |v|^2 once the basis is regressed out of them
        bb, sw = basis[ok], np.sqrt(ww)[:, None]
        x = np.column_stack([vv, s2])
        coef = np.linalg.lstsq(bb * sw, x * sw, rcond=None)[0]
        r = x - bb @ coef
        a += 2 * np.einsum("n,ni,nj->ij", ww, r[:, :3], r[:, :3]) / ww.sum()
        b += np.einsum("n,n,ni->i", ww, r[:, 3], r[:, :3]) / ww.sum()
    return a, b


def gamage_lasenby(points, w=None, prior=None, reg: float = 1e-3, weak_ratio: float = 0.05,
                   basis=None) -> np.ndarray:
    """Closed-form sphere centre (3,) of P markers: points (N, P, 3), NaN dropped per marker, weights (N,).
    prior (3,): decides what the motion leaves undetermined: when the weakest direction of A has less
    than `weak_ratio` of the strongest (a hinge), the centre's component along it is the prior's; otherwise
    a small Tikhonov pull (reg x trace) toward it. basis (N, K): the radii may drift (`gl_normal`)."""
    a, b = gl_normal(points, w, basis)
    if prior is not None:
        prior = np.asarray(prior, float)
        ev, vec = np.linalg.eigh(a)
        if ev[0] < weak_ratio * ev[-1]:
            # a hinge: the centre's position along the axis is not observed; keep the prior's there
            v = vec[:, 1:]
            beta = np.linalg.solve(v.T @ a @ v, v.T @ (b - a @ prior))
            return prior + v @ beta
        lam = reg * np.trace(a)
        return np.linalg.solve(a + lam * np.eye(3), b + lam * prior)
    return np.linalg.lstsq(a, b, rcond=None)[0]


def _generalised_eig(s: np.ndarray, c: np.ndarray):
    """Eigenpairs of S u = lambda C u. With S invertible (noisy data) via numpy's eig of S^-1 C
    (mu = 1/lambda; lambda = inf where mu = 0), which keeps scipy.linalg's 0.25 s import off the path."""
    try:
        mu, vec = np.linalg.eig(np.linalg.solve(s, c))
    except np.linalg.LinAlgError:
        import scipy.linalg

        return scipy.linalg.eig(s, c)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.where(np.abs(mu) > 1e-12 * max(1.0, np.abs(mu).max()), 1.0 / mu, np.inf)
    return lam.astype(complex), vec


def chang_pollard(points, w=None):
    """Chang & Pollard (2007) constrained least squares: centre (3,), radii (P,) or None if degenerate.

    Each marker k: a|x|^2 + b.x + c_k = 0, constraint P|b|^2 - 4 a sum c_k = 1, S u = lambda C u,
    keep real positive lambda with the least cost. Data normalised (mean 0, rms 1) first.
    """
    pts = np.asarray(points, float)
    n, p_count, _ = pts.shape
    w = np.ones(n) if w is None else np.asarray(w, float)
    ok = np.isfinite(pts).all(axis=2) & (w[:, None] > 0)
    used = [p for p in range(p_count) if ok[:, p].sum() >= 4]
    if not used:
        return None, None
    allp = pts[:, used][ok[:, used]]
    mu = allp.mean(axis=0)
    scale = np.sqrt(((allp - mu) ** 2).sum(axis=1).mean()) or 1.0
    rows, rw = [], []
    m = len(used)
    for j, p in enumerate(used):
        x = (pts[ok[:, p], p] - mu) / scale
        r = np.zeros((x.shape[0], 4 + m))
        r[:, 0] = (x ** 2).sum(axis=1)
        r[:, 1:4] = x
        r[:, 4 + j] = 1.0
        rows.append(r)
        rw.append(w[ok[:, p]])
    d = np.concatenate(rows)
    ww = np.concatenate(rw)
    s = d.T @ (d * ww[:, None]) / ww.sum()
    c = np.zeros((4 + m, 4 + m))
    c[1:4, 1:4] = m * np.eye(3)
    c[0, 4:] = c[4:, 0] = -2.0
    lam, vec = _generalised_eig(s, c)
    best, best_cost = None, np.inf
    for k in range(lam.size):
        lk = lam[k]
        if not np.isfinite(lk) or abs(lk.imag) > 1e-9 * max(1.0, abs(lk.real)) or lk.real <= 0:
            continue
        u = np.real(vec[:, k])
        norm = u @ c @ u
        if norm <= 0:
            continue
        u = u / np.sqrt(norm)
        cost = u @ s @ u
        if abs(u[0]) > 1e-12 and cost < best_cost:
            best, best_cost = u, cost
    if best is None:
        return None, None
    a, b, ck = best[0], best[1:4], best[4:]
    centre_n = -b / (2 * a)
    r2 = (centre_n ** 2).sum() - ck / a
    radii = np.full(p_count, np.nan)
    radii[used] = np.sqrt(np.maximum(r2, 0)) * scale
    return centre_n * scale + mu, radii


def takes_as_markers(takes) -> np.ndarray:
    """(sum N_t, sum P_t, 3): the takes (each (N_t, P_t, 3)) one after the other, each take's markers columns
    of their own (NaN in the other takes' frames), so a sphere fit gives each marker of each take its own
    radius: a thumb held straight in two takes turns rigidly about the same centre in both, but its skin
    markers' distances from it differ between takes by their drift."""
    takes = [np.asarray(t, float) for t in takes]
    out = np.full((sum(t.shape[0] for t in takes), sum(t.shape[1] for t in takes), 3), np.nan)
    i = j = 0
    for t in takes:
        out[i:i + t.shape[0], j:j + t.shape[1]] = t
        i, j = i + t.shape[0], j + t.shape[1]
    return out


def direction_angles(points, centre) -> np.ndarray:
    """(N, 2) rad: azimuth/elevation of the mean-marker direction from `centre` about its mean direction."""
    v = normalise(np.nanmean(points, axis=1) - centre)
    mean = normalise(np.nanmean(v, axis=0))
    a = normalise(np.cross(mean, [0.0, 0.0, 1.0] if abs(mean[2]) < 0.9 else [1.0, 0.0, 0.0]))
    b = np.cross(mean, a)
    return np.stack([np.arctan2(v @ a, v @ mean), np.arctan2(v @ b, v @ mean)], axis=1)


OUTLIER_ROUNDS = 5      # a fit pulled toward its outliers shows them only partly: leave out and refit, a few times


class SphereFit:
    """Thumb CMC centre from markers on the thumb (points (N, P, 3) in the hand frame) during circumduction.

    Learned: centre_ (3,) mm, radii_ (P,) mm, method_ ("chang_pollard" | "gamage_lasenby"), quality_.
    Cross-check: if Chang & Pollard fails or lies > `max_disagreement_mm` from Gamage-Lasenby while having
    the larger residual, the closed form is kept.
    Outliers: a frame whose worst marker lies further from its sphere than `outlier_k` robust deviations
    (1.4826 MAD) above the frames' median, and at least `outlier_floor_mm`, is left out and the fit redone, up
    to OUTLIER_ROUNDS times (n_outliers_ frames in all; e.g. a frame whose hand pose rests on three nearly
    collinear dorsum markers puts the thumb 10-20 mm off, and a few such frames at rare directions, weighted
    up, move the centre by centimetres).
    """

    def __init__(self, weighted: bool = True, min_rom_deg: float = 20.0, min_frames: int = 30,
                 n_boot: int = 8, max_disagreement_mm: float = 5.0, seed: int = 0, outlier_k: float = 5.0,
                 outlier_floor_mm: float = 5.0):
        self.weighted, self.min_rom_deg, self.min_frames = weighted, min_rom_deg, min_frames
        self.n_boot, self.max_disagreement_mm, self.seed = n_boot, max_disagreement_mm, seed
        self.outlier_k, self.outlier_floor_mm = outlier_k, outlier_floor_mm

    @staticmethod
    def _residual(points, centre, radii, w):
        d = np.linalg.norm(points - centre, axis=2) - radii[None]
        ok = np.isfinite(d)
        wm = (w[:, None] * ok)
        return float(np.sqrt((wm * np.where(ok, d, 0) ** 2).sum() / max(wm.sum(), 1e-12)))

    def _solve(self, pts, w):
        c_cp, r_cp = chang_pollard(pts, w)
        c_gl = gamage_lasenby(pts, w)
        r_gl = np.array([np.sqrt(weighted_mean(((pts[:, p] - c_gl) ** 2).sum(1)[np.isfinite(pts[:, p, 0])],
                                        w[np.isfinite(pts[:, p, 0])])) if np.isfinite(pts[:, p, 0]).sum() else np.nan
                         for p in range(pts.shape[1])])
        if c_cp is None:
            return c_gl, r_gl, "gamage_lasenby"
        if np.linalg.norm(c_cp - c_gl) > self.max_disagreement_mm:
            if self._residual(pts, c_cp, r_cp, w) > self._residual(pts, c_gl, r_gl, w):
                return c_gl, r_gl, "gamage_lasenby"
        return c_cp, r_cp, "chang_pollard"

    def _outliers(self, pts, centre, radii) -> np.ndarray:
        """(N,) bool: frames whose worst marker lies off its sphere by more than the limit (class doc)."""
        d = np.abs(np.linalg.norm(pts - centre, axis=2) - radii[None])
        worst = np.max(np.where(np.isfinite(d), d, -1.0), axis=1)
        seen = worst >= 0
        if not seen.any() or not np.isfinite(centre).all():
            return np.zeros(worst.shape, bool)
        med = np.median(worst[seen])
        lim = max(self.outlier_floor_mm, med + self.outlier_k * 1.4826 * np.median(np.abs(worst[seen] - med)))
        return worst > lim

    def _weights(self, pts, weights):
        ang = direction_angles(pts, gamage_lasenby(pts))
        if weights is not None:
            return np.asarray(weights, float), ang
        return (inverse_frequency_weights(ang) if self.weighted else np.ones(pts.shape[0])), ang

    def fit(self, points, weights=None) -> "SphereFit":
        pts = np.asarray(points, float)
        good = np.isfinite(pts).all(axis=2).sum(axis=1) >= 1
        pts = pts[good]
        weights = None if weights is None else np.asarray(weights, float)[good]
        n = pts.shape[0]
        # not fitted (NaN, "none"): what a fit that returns early, or raises, leaves
        self.centre_, self.radii_, self.method_ = np.full(3, np.nan), np.full(pts.shape[1], np.nan), "none"
        self.n_outliers_ = 0
        self.quality_ = judge(np.nan, np.nan, 0.0, n, self.min_rom_deg, self.min_frames)
        if n < 5:
            return self
        for _ in range(OUTLIER_ROUNDS):
            # the outliers judged against an unweighted fit: weighted up at their rare directions they could
            # pull the fit onto themselves
            pilot = self._solve(pts, np.ones(n))
            out = self._outliers(pts, pilot[0], pilot[1])
            if not out.any() or (~out).sum() < 5:
                break
            self.n_outliers_ += int(out.sum())
            pts, n = pts[~out], int((~out).sum())
            weights = None if weights is None else weights[~out]
        w, ang = self._weights(pts, weights)
        self.centre_, self.radii_, self.method_ = self._solve(pts, w)
        rms = self._residual(pts, self.centre_, self.radii_, w)
        rom = float(np.rad2deg(np.linalg.norm(np.nanmax(ang, 0) - np.nanmin(ang, 0))))
        rng = np.random.default_rng(self.seed)
        boots = []
        for _ in range(self.n_boot):
            k = rng.integers(0, n, n)
            boots.append(self._solve(pts[k], w[k])[0])
        spread = float(np.sqrt(((np.array(boots) - self.centre_) ** 2).sum(1).mean())) if boots else np.nan
        self.quality_ = judge(rms, spread, rom, n, self.min_rom_deg, self.min_frames)
        return self

    def predict(self, n_frames: int) -> np.ndarray:
        """(n_frames, 3) the (fixed) centre in the hand frame."""
        return np.broadcast_to(self.centre_, (n_frames, 3)).copy()

    def to_dict(self):
        return {"type": "SphereFit", "version": FORMAT_VERSION, "centre_mm": as_list(self.centre_),
                "radii_mm": as_list(self.radii_), "method": self.method_, "quality": self.quality_.to_dict(),
                "n_outliers": self.n_outliers_}

    @classmethod
    def from_dict(cls, d):
        obj = cls()
        obj.centre_ = np.array(d["centre_mm"], float)
        obj.radii_ = np.array(d["radii_mm"], float)
        obj.method_ = d["method"]
        obj.quality_ = FitQuality.from_dict(d["quality"])
        obj.n_outliers_ = int(d.get("n_outliers", 0))
        return obj
