"""The DIP-PIP coupling of each finger, fitted to the session's reference angles (where the markers see DIP).

One marker per finger (the IK) and the glove (no DIP sensor) both infer DIP from PIP. The paper sets
DIP = c PIP with its published c (Eq. 5, "valid for unconstrained finger movement"); people differ much more
than that, and a PIP/DIP movement with the MCP held differs from a free fist. So, per finger:

    fit = CouplingFit(finger).fit([pip_deg (N_i,), ...], [dip_deg (N_i,), ...], trials=names, source="flexion",
                                  rate_hz=60.0)
    fit.curve_            -> hand_model.DipCoupling (radians), used by the IK, `apply` and the live angles
    fit.predict(pip_deg)  -> DIP (deg)

Candidates (simplest first): "paper" (c of Eq. 5, nothing fitted), "proportional" (DIP = c PIP), "affine"
(DIP = a + b PIP), "monotone" (through the static pose, DIP(0) = 0, its slope piecewise linear through 4 knots
from 0 to the PIP range seen, every slope >= 0: a smooth non-decreasing curve, non-negative least squares). Each is scored by cross-validation over
trials (leave one trial out; one trial: 4 contiguous blocks of it, about one movement cycle each), RMS of the
held-out DIP in degrees; the simplest whose CV RMS is within 3 % + 0.05 deg of the best is chosen. Its
uncertainty: the jackknife SD over the same folds of its parameters and of DIP at PIP 45 and 90 deg.

On a session's trials (`rate_hz` given, as `personalise` does) the curve is fitted to the angles' *changes*
over CHANGE_LAG_S (0.5 s: pairs of frames that far apart within a trial; slopes by least squares on DIP(b) - DIP(a)
against curve(PIP(b)) - curve(PIP(a))), and scored on the held-out changes (the extended trials still one fold
of DIP levels, where PIP rests at its zero). The markers drift slowly over the
bones (0.01-0.12 Hz, a few degrees of DIP over a take), and fitted to the levels that drift reads as coupling
whenever it happens to follow the flexion: at the noisy skin level a finger's c came out 0.1-0.15 off, or the
CV, its scores all drowned in the drift, fell back to the paper's c (`docs/benchmarks.md`, 2026-12-24, "The
coupling fitted on changes"). Over 0.5 s the drift moves DIP by a fraction of a degree while a flexion moves it
by tens. An intercept is a level, which the changes do not see: the candidates are then CHANGE_MODELS.
`cv_rms_deg_` stays the held-out RMS of the DIP itself (levels, with the extended fold): how far the session's
reference DIP lies from the curve, the weight `best_angles` gives the coupling.

Data: the reference angles of the `flexion` trials (free flexion, the paper's condition); only where a finger
has none, of the `pip_dip_fe` trials (MCP held; said in the provenance and a note); with neither, the paper's
c (provenance "paper", and a note). `handcal.calibration.personalised.personalise.session_coupling` does this for a personalised model.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from handcal.core.options import check_choice, expected_one_of
from handcal.core.trial_kinds import COUPLING_SOURCES
from handcal.hand_model.angles import DIP_COUPLING
from handcal.hand_model.coupling import DipCoupling
from handcal.hand_model.digits import FINGERS

FORMAT_VERSION = 1
MODELS = ("paper", "proportional", "affine", "monotone")
N_KNOTS = 4
MIN_FRAMES = 60
MIN_PIP_RANGE_DEG = 30.0
CHOICE_REL_TOL, CHOICE_ABS_TOL_DEG = 0.03, 0.05
SINGLE_TRIAL_BLOCKS = 4
CHANGE_LAG_S = 0.5      # fitted on the angles' changes over this lag (when the frames' rate is known)
CHANGE_MODELS = ("paper", "proportional", "monotone")    # an intercept is not seen in changes


def _takes_text(kind: str, trials) -> str:
    """'the flexion take', 'the flexion take flexion_2', 'the flexion takes f1, f2 and f3': the takes a
    coupling was fitted on, a take named as its kind said once."""
    trials = tuple(trials)
    if not trials or trials == (kind,):
        return f"the {kind} take"
    if len(trials) == 1:
        return f"the {kind} take {trials[0]}"
    return f"the {kind} takes {', '.join(trials[:-1])} and {trials[-1]}"


def fitted_on(provenance: str) -> str | None:
    """The trial kind a CouplingFit's `provenance_` says it was fitted on: "flexion", "pip_dip_fe" (MCP held) or
    None ("paper", nothing fitted). Reads this module's wording, and the one before 2026-12-24
    ("reference angles (flexion: ...)"), behind any prefix (the pipeline's "the mean of the reference and best
    angles ...")."""
    for kind in COUPLING_SOURCES:
        if f"of the {kind} take" in provenance or f"angles ({kind}:" in provenance:
            return kind
    return None


def _basis(t_rad, x) -> np.ndarray:
    """(N, K) DIP (deg) at PIP x (deg) of the monotone curve with a unit slope at knot k, knots t_rad."""
    xr = np.deg2rad(x)
    return np.stack([np.rad2deg(DipCoupling("monotone", t_rad, np.eye(t_rad.size)[k], 0.0)(xr))
                     for k in range(t_rad.size)], 1)


def _deg(curve: DipCoupling, pip_deg) -> np.ndarray:
    return np.rad2deg(curve(np.deg2rad(pip_deg)))


def _fit_model(kind: str, finger: str, x, y, ch=None) -> DipCoupling:
    """One candidate fitted to PIP x (deg) and DIP y (deg); ch: None (fitted to the levels), or the changes
    (PIP at the pair's first frame (M,), at its second (M,), DIP's change (M,)) the slopes are fitted to
    (the affine's intercept, a level, from x and y)."""
    if kind == "paper":
        return DipCoupling.proportional(DIP_COUPLING[finger], "paper")
    if kind == "proportional":
        u, v = (x, y) if ch is None else (ch[1] - ch[0], ch[2])
        c = float(u @ v / max(u @ u, 1e-9))
        return DipCoupling.proportional(float(np.clip(c, 0.0, 3.0)))
    if kind == "affine":
        xm, ym = x.mean(), y.mean()
        if ch is None:
            b = ((x - xm) @ (y - ym)) / max((x - xm) @ (x - xm), 1e-9)
        else:
            u = ch[1] - ch[0]
            b = u @ ch[2] / max(u @ u, 1e-9)
        b = float(np.clip(b, 0.0, 3.0))
        return DipCoupling.affine(np.deg2rad(ym - b * xm), b)
    if kind == "monotone":
        hi = max(float(np.percentile(x, 98.0)), 10.0)
        t = np.deg2rad(np.linspace(0.0, hi, N_KNOTS))
        if ch is None:
            B, v = _basis(t, x), y
        else:
            B, v = _basis(t, ch[1]) - _basis(t, ch[0]), ch[2]
        return DipCoupling("monotone", t, np.clip(_nnls(B, v), 0.0, 3.0), 0.0)
    raise ValueError(expected_one_of(kind, MODELS, "coupling model "))


def _changes(x, y, starts, lag: int):
    """(PIP at a (M,), PIP at b (M,), DIP(b) - DIP(a) (M,)) over every pair of frames `lag` apart within one
    trial (trial i: x[starts[i]:starts[i + 1]]), both angles finite at both."""
    a = np.concatenate([np.arange(s, e - lag) for s, e in zip(starts[:-1], starts[1:]) if e - s > lag] or
                       [np.zeros(0, int)]).astype(int)
    b = a + lag
    ok = np.isfinite(x[a]) & np.isfinite(x[b]) & np.isfinite(y[a]) & np.isfinite(y[b])
    a, b = a[ok], b[ok]
    return x[a], x[b], y[b] - y[a]


def _nnls(B, y) -> np.ndarray:
    """argmin |B s - y| over s >= 0 for a few columns (B (N, K), K <= 6): the least-squares solution on every
    support, the best non-negative one (the optimum is the unconstrained fit on its own support). Numpy only:
    scipy.optimize would cost half a second of import on `process`'s path."""
    k = B.shape[1]
    G, h, yy = B.T @ B, B.T @ y, float(y @ y)
    best, out = np.inf, np.zeros(k)
    for mask in range(1, 2 ** k):
        idx = [j for j in range(k) if mask >> j & 1]
        try:
            sol = np.linalg.solve(G[np.ix_(idx, idx)], h[idx])
        except np.linalg.LinAlgError:
            continue
        if np.all(sol >= 0):
            sse = yy - 2 * h[idx] @ sol + sol @ G[np.ix_(idx, idx)] @ sol
            if sse < best:
                best, out = sse, np.zeros(k)
                out[idx] = sol
    return out


def _change_folds(pips, dips, lag: int):
    """The changes over `lag` frames of every trial ((M,) x3, `_changes`) and their held-out index sets, made
    as `_folds` makes them for the frames: per trial, or 4 contiguous blocks of a single one."""
    raw = [(np.asarray(p, float).ravel(), np.asarray(d, float).ravel()) for p, d in zip(pips, dips)]
    raw = [(p, d) for p, d in raw if (np.isfinite(p) & np.isfinite(d)).any()]
    if len(raw) < 2:
        p, d = raw[0]
        edges = np.linspace(0, p.size, SINGLE_TRIAL_BLOCKS + 1).astype(int)
        raw = [(p[a:b], d[a:b]) for a, b in zip(edges[:-1], edges[1:])]
    parts = [_changes(p, d, np.array([0, p.size]), lag) for p, d in raw]
    starts = np.concatenate([[0], np.cumsum([q[0].size for q in parts])])
    ch = tuple(np.concatenate([q[k] for q in parts]) for k in range(3))
    return ch, [np.arange(a, b) for a, b in zip(starts[:-1], starts[1:])]


def _params(curve: DipCoupling) -> dict:
    """Readable parameters (degrees where they are angles)."""
    if curve.kind in ("paper", "proportional"):
        return {"c": float(curve.slopes[0])}
    if curve.kind == "affine":
        return {"a_deg": float(np.rad2deg(curve.offset)), "b": float(curve.slopes[0])}
    return {"knots_deg": np.rad2deg(curve.knots).tolist(), "slopes": curve.slopes.tolist(),
            "offset_deg": float(np.rad2deg(curve.offset))}


def _folds(sizes) -> tuple[list[np.ndarray], str]:
    """Held-out index sets over the concatenated trials, and how they were made."""
    starts = np.concatenate([[0], np.cumsum(sizes)])
    if len(sizes) >= 2:
        return [np.arange(a, b) for a, b in zip(starts[:-1], starts[1:])], f"leave-one-trial-out ({len(sizes)} trials)"
    n = int(starts[-1])
    edges = np.linspace(0, n, SINGLE_TRIAL_BLOCKS + 1).astype(int)
    return ([np.arange(a, b) for a, b in zip(edges[:-1], edges[1:])],
            f"{SINGLE_TRIAL_BLOCKS} contiguous blocks of one trial")


@dataclass
class CouplingFit:
    """The coupling of one finger (see the module doc). Learned attributes end in `_`:
    model_ (chosen kind), curve_ (DipCoupling), params_ / params_sd_ (readable; jackknife SD), dip_sd_deg_
    {"45": sd, "90": sd} (jackknife SD of DIP at those PIPs), cv_rms_deg_ (the chosen model's, of the held-out
    DIP), candidates_ {kind: CV RMS deg, of the held-out DIP or, fitted on changes, of its changes},
    cv_method_, n_frames_, trials_, pip_range_deg_ (2%, 98% of the PIP seen), provenance_, notes_ (plain words)."""

    finger: str
    models: tuple = MODELS
    model_: str = field(default="paper", init=False)
    curve_: DipCoupling | None = field(default=None, init=False)
    params_: dict = field(default_factory=dict, init=False)
    params_sd_: dict = field(default_factory=dict, init=False)
    dip_sd_deg_: dict = field(default_factory=dict, init=False)
    cv_rms_deg_: float | None = field(default=None, init=False)
    candidates_: dict = field(default_factory=dict, init=False)
    cv_method_: str = field(default="", init=False)
    n_frames_: int = field(default=0, init=False)
    trials_: tuple = field(default=(), init=False)
    pip_range_deg_: tuple | None = field(default=None, init=False)
    provenance_: str = field(default="paper", init=False)
    notes_: tuple = field(default=(), init=False)

    def __post_init__(self):
        check_choice(self.finger, FINGERS, what="finger ")
        bad = [m for m in self.models if m not in MODELS]
        if bad or not self.models:
            raise ValueError(f"models: {bad or '()'} (expected some of {', '.join(MODELS)})")

    # ---- fitting
    @staticmethod
    def usable(pip_deg, dip_deg) -> tuple[np.ndarray, np.ndarray]:
        """The frames where both angles are finite."""
        x, y = np.asarray(pip_deg, float).ravel(), np.asarray(dip_deg, float).ravel()
        ok = np.isfinite(x) & np.isfinite(y)
        return x[ok], y[ok]

    def enough(self, pips, dips) -> str | None:
        """None if these trials can carry a fit, else why not (plain words)."""
        xs = [self.usable(p, d)[0] for p, d in zip(pips, dips)]
        n = sum(x.size for x in xs)
        if n < MIN_FRAMES:
            return f"{n} frames with both PIP and DIP (expected at least {MIN_FRAMES})"
        x = np.concatenate(xs)
        span = float(np.subtract(*np.percentile(x, [98.0, 2.0])))
        if span < MIN_PIP_RANGE_DEG:
            return f"PIP spans only {span:.0f} deg (expected at least {MIN_PIP_RANGE_DEG:.0f})"
        return None

    def fit(self, pips, dips, trials=(), source: str = "flexion", anchor=None,
            rate_hz: float | None = None, angles: str = "reference angles") -> "CouplingFit":
        """pips, dips: per trial (N_i,) reference angles in degrees; trials: their names; source: their kind;
        angles: what the angles are, in the provenance's words ("reference angles of the flexion take");
        anchor: (pip (M,), dip (M,)) reference angles of trials the protocol holds extended (mcp_fe, abad),
        scored as one more held-out fold (a curve must also put DIP where it is when PIP is at its zero);
        rate_hz: the trials' frame rate. Given, each trial is a series of frames and the curve is fitted to the
        angles' *changes* over CHANGE_LAG_S (pairs of frames that far apart within a trial), which the markers'
        slow drift over the bones barely touches, and the candidates are CHANGE_MODELS scored on the held-out
        changes (RMS deg); None: the frames are points, fitted and scored as they are (levels)."""
        why = self.enough(pips, dips)
        if why is not None:
            raise ValueError(f"{self.finger} coupling: {why}")
        pairs = [self.usable(p, d) for p, d in zip(pips, dips)]
        pairs = [(x, y) for x, y in pairs if x.size]
        x = np.concatenate([p[0] for p in pairs])
        y = np.concatenate([p[1] for p in pairs])
        folds, how = _folds([p[0].size for p in pairs])
        ax, ay = self.usable(*anchor) if anchor is not None else (np.zeros(0), np.zeros(0))
        ch, ch_folds, models = None, None, self.models
        if rate_hz is not None:
            lag = max(1, int(round(CHANGE_LAG_S * float(rate_hz))))
            ch, ch_folds = _change_folds(pips, dips, lag)
            models = tuple(m for m in self.models if m in CHANGE_MODELS) or ("proportional",)
            how += f", scored on the DIP's changes over {CHANGE_LAG_S:g} s"
        if ax.size >= 10:
            how += f", and the extended trials ({ax.size} frames) as one more fold"
        cv, cv_levels, fold_fits = {}, {}, {}
        for kind in models:
            mse, mse_lv, fits = [], [], []
            for i, held in enumerate(folds):
                keep = np.ones(x.size, bool)
                keep[held] = False
                if keep.sum() < 10:
                    continue
                if ch is None:
                    c = _fit_model(kind, self.finger, x[keep], y[keep])
                else:
                    ck = np.ones(ch[0].size, bool)
                    ck[ch_folds[i]] = False
                    if ck.sum() < 10 or ch_folds[i].size == 0:
                        continue
                    c = _fit_model(kind, self.finger, x[keep], y[keep], tuple(v[ck] for v in ch))
                    h = ch_folds[i]
                    mse.append(np.mean((ch[2][h] - _deg(c, ch[1][h]) + _deg(c, ch[0][h])) ** 2))
                fits.append(c)
                mse_lv.append(np.mean((y[held] - _deg(c, x[held])) ** 2))
            if ch is None:
                mse = list(mse_lv)
            if ax.size >= 10 and mse:
                c = _fit_model(kind, self.finger, x, y, ch)
                mse.append(np.mean((ay - _deg(c, ax)) ** 2))
                mse_lv.append(mse[-1])
            cv[kind] = float(np.sqrt(np.mean(mse))) if mse else float("nan")
            cv_levels[kind] = float(np.sqrt(np.mean(mse_lv))) if mse_lv else float("nan")
            fold_fits[kind] = fits
        if ch is not None and not any(np.isfinite(v) for v in cv.values()):
            # trials too short for changes over CHANGE_LAG_S in every fold: fit and score the levels instead
            self.fit(pips, dips, trials, source, anchor, rate_hz=None)
            self.cv_method_ += f" (too few frame pairs {CHANGE_LAG_S:g} s apart to score the changes)"
            return self
        best = min(v for v in cv.values() if np.isfinite(v))
        chosen = next(k for k in models if np.isfinite(cv[k]) and
                      cv[k] <= best * (1 + CHOICE_REL_TOL) + CHOICE_ABS_TOL_DEG)
        self.model_ = chosen
        self.curve_ = _fit_model(chosen, self.finger, x, y, ch)
        self.params_ = _params(self.curve_)
        self.params_sd_, self.dip_sd_deg_ = _jackknife(fold_fits[chosen], chosen)
        self.cv_rms_deg_ = cv_levels[chosen]
        self.candidates_ = cv
        self.cv_method_ = how
        self.n_frames_ = int(x.size)
        self.trials_ = tuple(trials)
        self.pip_range_deg_ = tuple(float(v) for v in np.percentile(x, [2.0, 98.0]))
        if source == "flexion":
            self.provenance_ = f"{angles} of {_takes_text(source, trials)}"
            self.notes_ = ()
        else:
            self.provenance_ = f"{angles} of {_takes_text(source, trials)} (MCP held; no free flexion)"
            self.notes_ = (f"{self.finger} DIP-PIP coupling fitted to {source} (MCP held), as no flexion trial "
                           "showed it; free flexion may couple DIP differently",)
        return self

    def fallback(self, why: str) -> "CouplingFit":
        """The paper's c, with provenance "paper" and a note saying why."""
        c = DIP_COUPLING[self.finger]
        self.model_, self.curve_ = "paper", DipCoupling.proportional(c, "paper")
        self.params_, self.params_sd_, self.dip_sd_deg_ = {"c": c}, {}, {}
        self.cv_rms_deg_, self.candidates_, self.cv_method_ = None, {}, ""
        self.n_frames_, self.trials_, self.pip_range_deg_ = 0, (), None
        self.provenance_ = "paper"
        self.notes_ = (f"{self.finger} DIP-PIP coupling not measured ({why}): the paper's c = {c:.2f} used",)
        return self

    def predict(self, pip_deg) -> np.ndarray:
        """DIP (deg) from PIP (deg)."""
        if self.curve_ is None:
            raise RuntimeError("CouplingFit: fit() or fallback() first")
        return np.rad2deg(self.curve_(np.deg2rad(np.asarray(pip_deg, float))))

    # ---- JSON
    def to_dict(self) -> dict:
        nan = lambda v: None if v is None or not np.isfinite(v) else float(v)
        return {"format": "handcal-dip-coupling", "version": FORMAT_VERSION, "finger": self.finger,
                "model": self.model_, "params": self.params_, "params_sd": self.params_sd_,
                "curve": self.curve_.to_dict() if self.curve_ is not None else None,
                "dip_sd_deg": self.dip_sd_deg_, "cv_rms_deg": nan(self.cv_rms_deg_),
                "candidates": {k: nan(v) for k, v in self.candidates_.items()}, "cv_method": self.cv_method_,
                "n_frames": self.n_frames_, "trials": list(self.trials_),
                "pip_range_deg": list(self.pip_range_deg_) if self.pip_range_deg_ else None,
                "provenance": self.provenance_, "notes": list(self.notes_)}

    @classmethod
    def from_dict(cls, d) -> "CouplingFit":
        if d.get("version") != FORMAT_VERSION:
            raise ValueError(f"dip coupling: version {d.get('version')!r} (expected {FORMAT_VERSION})")
        f = cls(d["finger"])
        f.model_ = d["model"]
        f.curve_ = DipCoupling.from_dict(d["curve"]) if d.get("curve") else None
        f.params_, f.params_sd_ = dict(d.get("params", {})), dict(d.get("params_sd", {}))
        f.dip_sd_deg_ = dict(d.get("dip_sd_deg", {}))
        f.cv_rms_deg_ = d.get("cv_rms_deg")
        f.candidates_ = {k: (np.nan if v is None else v) for k, v in d.get("candidates", {}).items()}
        f.cv_method_, f.n_frames_ = d.get("cv_method", ""), int(d.get("n_frames", 0))
        f.trials_ = tuple(d.get("trials", ()))
        f.pip_range_deg_ = tuple(d["pip_range_deg"]) if d.get("pip_range_deg") else None
        f.provenance_, f.notes_ = d.get("provenance", "paper"), tuple(d.get("notes", ()))
        return f


def _jackknife(fits, kind) -> tuple[dict, dict]:
    """Jackknife SDs over the fold fits: of the readable parameters and of DIP at PIP 45 and 90 deg."""
    k = len(fits)
    if k < 2:
        return {}, {}
    scale = np.sqrt((k - 1) / k)

    def sd(v):
        v = np.asarray(v, float)
        return scale * np.sqrt(np.sum((v - v.mean(0)) ** 2, axis=0))

    dips = np.array([[float(np.rad2deg(c(np.deg2rad(p)))) for p in (45.0, 90.0)] for c in fits])
    dsd = sd(dips)
    out = {}
    if kind in ("proportional", "affine"):
        ps = [_params(c) for c in fits]
        out = {key: float(sd([p[key] for p in ps])) for key in ps[0] if key != "knots_deg"}
    return out, {"45": float(dsd[0]), "90": float(dsd[1])}


def fit_finger(finger: str, by_source: dict, anchor=None, rate_hz: float | None = None,
               angles: str = "reference angles") -> CouplingFit:
    """by_source: {"flexion" | "pip_dip_fe": ([pip (N,)], [dip (N,)], [trial names])} (degrees).
    flexion if it can carry a fit, else pip_dip_fe, else the paper's value (see the module doc); anchor:
    (pip, dip) of the extended trials; rate_hz: the trials' frame rate (fitted on the changes; CouplingFit.fit);
    angles: what the angles are, in the provenance's words."""
    fit = CouplingFit(finger)
    whys = []
    for src in COUPLING_SOURCES:
        if src not in by_source:
            whys.append(f"no {src} trial")
            continue
        pips, dips, names = by_source[src]
        why = fit.enough(pips, dips)
        if why is None:
            fit.fit(pips, dips, names, src, anchor, rate_hz, angles)
            if whys:
                fit.notes_ = fit.notes_ + (f"{finger}: {'; '.join(whys)}",)
            return fit
        whys.append(f"{src}: {why}")
    return fit.fallback("; ".join(whys))


__all__ = ["CouplingFit", "fit_finger", "MODELS"]
