"""Glove calibration: per sensor, pair raw counts with target angles and pick a model by CV.

``fit_glove(pairs, lag_s)`` with pairs = [(trial_name, GloveData, AngleTable), ...] (AngleTable:
time_s (N,) s on the tracker clock, columns, values (N, C) degrees) -> ``GloveCalibration``.
The target angle is sampled at each glove sample's time minus ``lag_s`` (glove time - lag = tracker
clock), linearly between tracker frames, NaN where a neighbouring frame is missing; NaN pairs are
dropped. Samples are weighted inversely to how often their angle occurs (the paper's remedy for
lingering). Candidate models (``glove_models``) are scored by leave-one-trial-out CV over the trials
that exercise the sensor's angle (contiguous k-fold blocks when fewer than two do; trials that hold
the angle still always train); the simplest model within ``tolerance`` (3 %) of the best CV error
wins and is refitted on all samples. CV and fit RMS are lingering-weighted, degrees.
"""
from __future__ import annotations

import re

from dataclasses import dataclass, field, replace
from typing import Callable, Mapping, Sequence

import numpy as np

from handcal.calibration.glove.models import FIT_ERRORS, CrossTalk, LogLinear, MonotoneSpline, SensorModel
from handcal.core.options import expected_one_of
from handcal.core.progress import check_cancel
from handcal.devices.glove_5dt import SENSOR_TARGET

# Which other sensors a 5DT sensor also feels (same finger, adjacent spread sensors).
CROSSTALK_NEIGHBOURS = {
    "thumb_near": ("thumb_far", "thumb_index"),
    "thumb_far": ("thumb_near",),
    "thumb_index": ("thumb_near", "index_near"),
    "index_near": ("index_far", "index_middle"),
    "index_far": ("index_near",),
    "index_middle": ("index_near", "middle_near"),
    "middle_near": ("middle_far", "index_middle", "middle_ring"),
    "middle_far": ("middle_near",),
    "middle_ring": ("middle_near", "ring_near"),
    "ring_near": ("ring_far", "middle_ring", "ring_little"),
    "ring_far": ("ring_near",),
    "ring_little": ("ring_near", "little_near"),
    "little_near": ("little_far", "ring_little"),
    "little_far": ("little_near",),
}
CANDIDATES = ("loglinear", "spline", "crosstalk")     # in order of simplicity (ties go left)
MIN_SAMPLES = 10
CV_MAX_SAMPLES = 2500      # cross-validate on at most this many (evenly decimated) samples
WARM_KINDS = ("loglinear",)     # candidates whose CV folds start from a fit on all CV samples
# The target's slow drift per take (``take_drift_basis``): knots no closer than this many of the take's movement
# periods (the period: 1 / the frequency below which MOVEMENT_QUANTILE of the take's target variance lies), and
# the backfitting rounds (refits of the curve on the target less the drift) after the first fit.
DRIFT_PERIODS = 2.5
MOVEMENT_QUANTILE = 0.5
DRIFT_ROUNDS = 2
# `static_reading`: a static take whose reading the warm-up drift model moved by this much (deg) counts half; the
# drift module's ABSORB_DEG (what a calibration cannot absorb), not tuned
DRIFT_SCALE_DEG = 1.0


@dataclass(frozen=True)
class SensorCalibration:
    """One sensor's chosen model and its figures (degrees)."""

    sensor: str
    angle: str
    model: SensorModel
    cv_rms_deg: float | None
    candidates: Mapping[str, float | None]      # model type -> CV RMS (None: could not be scored)
    fit_rms_deg: float
    raw_range: tuple[float, float]
    n_samples: int
    trials: tuple[str, ...]
    cv_method: str
    inputs: tuple[str, ...]                     # raw columns the model reads, own sensor first
    notes: tuple[str, ...] = ()

    @property
    def model_type(self) -> str:
        return self.model.type_name

    def predict_glove(self, glove) -> tuple[np.ndarray, np.ndarray]:
        """GloveData -> (angle (n,) deg, out_of_range (n,) bool)."""
        cols = [glove.sensors.index(s) for s in self.inputs]
        X = glove.raw[:, cols]
        return self.model.predict(X if len(cols) > 1 else X[:, 0])


@dataclass(frozen=True)
class GloveCalibration:
    """Per-sensor calibrations, the lag they were fitted with, and the sensors left out (why)."""

    sensors: Mapping[str, SensorCalibration]
    lag_s: float
    trials: tuple[str, ...]
    skipped: Mapping[str, str] = field(default_factory=dict)
    # sensor -> {"angle": the angle it would give, "reason": why} (the session's broken_sensors)
    broken: Mapping[str, Mapping[str, str]] = field(default_factory=dict)

    def predict(self, glove) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return {s: c.predict_glove(glove) for s, c in self.sensors.items()}


def sample_at(table_time, values, t):
    """Linear interpolation of values (N,) or (N, C) at times t (n,); NaN outside or next to NaN."""
    tt = np.asarray(table_time, dtype=float)
    v = np.asarray(values, dtype=float)
    t = np.asarray(t, dtype=float)
    squeeze = v.ndim == 1
    v = v.reshape(v.shape[0], -1)
    out = np.full((t.size, v.shape[1]), np.nan)
    if tt.size == 0:
        return out[:, 0] if squeeze else out
    if tt.size == 1:
        hit = np.isclose(t, tt[0])
        out[hit] = v[0]
        return out[:, 0] if squeeze else out
    i = np.clip(np.searchsorted(tt, t, side="right") - 1, 0, tt.size - 2)
    t0, t1 = tt[i], tt[i + 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    res = v[i] * (1.0 - f)[:, None] + v[i + 1] * f[:, None]
    # an exact hit on a finite frame is fine even if its neighbour is missing
    res = np.where((f == 0.0)[:, None], v[i], np.where((f == 1.0)[:, None], v[i + 1], res))
    inside = (t >= tt[0]) & (t <= tt[-1])
    out[inside] = res[inside]
    return out[:, 0] if squeeze else out


def lingering_weights(angle, bin_deg: float = 2.0, max_weight: float = 10.0):
    """Inverse-frequency weights (n,) over the angle's range, mean 1, each at most max_weight x median."""
    a = np.asarray(angle, dtype=float)
    w = np.ones(a.size)
    ok = np.isfinite(a)
    if ok.sum() < 2:
        return w
    lo, hi = a[ok].min(), a[ok].max()
    nb = max(1, int(np.ceil((hi - lo) / bin_deg)))
    idx = np.clip(((a[ok] - lo) / max(hi - lo, 1e-9) * nb).astype(int), 0, nb - 1)
    counts = np.bincount(idx, minlength=nb).astype(float)
    ww = 1.0 / counts[idx]
    ww = np.minimum(ww, max_weight * np.median(ww))
    w[ok] = ww / ww.mean()
    return w


def _target_column(table, angle):
    cols = list(table.columns)
    return None if angle not in cols else np.asarray(table.values, dtype=float)[:, cols.index(angle)]


def sampled_targets(glove, table, lag_s):
    """Every angle column of table (N, C) sampled at glove time - lag_s -> (n_glove, C) degrees."""
    return sample_at(table.time_s, np.asarray(table.values, dtype=float), glove.time_s - lag_s)


def paired_samples(pairs, sensor, angle, lag_s, inputs, cache=None, times=False):
    """Raw (m, len(inputs)), angle (m,), trial index (m,), trial names with data, for one sensor
    (times=True: and the glove time (m,) s of each sample, on its take's glove clock, last).

    cache: optional dict reused across sensors (same pairs and lag) holding each trial's targets
    sampled once for all columns (``sampled_targets``)."""
    Xs, ys, gs, names, ts = [], [], [], [], []
    for name, glove, table in pairs:
        if sensor not in glove.sensors or any(s not in glove.sensors for s in inputs):
            continue
        cols = list(table.columns)
        if angle not in cols:
            continue
        if cache is not None:
            key = (id(glove), id(table), float(lag_s))
            if key not in cache:
                cache[key] = (glove, table, sampled_targets(glove, table, lag_s))   # keeps ids alive
            y = cache[key][2][:, cols.index(angle)]
        else:
            y = sample_at(table.time_s, _target_column(table, angle), glove.time_s - lag_s)
        X = glove.raw[:, [glove.sensors.index(s) for s in inputs]]
        ok = np.isfinite(y) & np.isfinite(X).all(axis=1)
        if ok.sum() == 0:
            continue
        Xs.append(X[ok])
        ys.append(y[ok])
        gs.append(np.full(ok.sum(), len(names)))
        ts.append(np.asarray(glove.time_s, dtype=float)[ok])
        names.append(name)
    if not names:
        out = np.zeros((0, len(inputs))), np.zeros(0), np.zeros(0, int), ()
        return out + (np.zeros(0),) if times else out
    out = np.concatenate(Xs), np.concatenate(ys), np.concatenate(gs), tuple(names)
    return out + (np.concatenate(ts),) if times else out


def _make(kind, neighbours):
    if kind == "loglinear":
        return LogLinear()
    if kind == "spline":
        return MonotoneSpline()
    if kind == "crosstalk":
        return CrossTalk(neighbours=neighbours)
    raise ValueError(expected_one_of(kind, CANDIDATES, "unknown candidate model "))


def _fit(kind, neighbours, X, y, w, start=None, base0=None):
    """One candidate fitted: from the fitted model ``start`` when given (``SensorModel.fit_from``);
    a CrossTalk from ``base0``, the LogLinear of the same samples, when given (``CrossTalk.fit``)."""
    m = _make(kind, neighbours)
    X = X if kind == "crosstalk" else X[:, 0]
    if start is not None:
        return m.fit_from(start, X, y, w)
    return m.fit(X, y, w, base0=base0) if kind == "crosstalk" else m.fit(X, y, w)


def _fit_predict(kind, neighbours, Xtr, ytr, wtr, Xte, start=None, base0=None, B=None):
    """The candidate fitted (on the slow drift basis B when given, ``_fit_drifting``) and its prediction at Xte."""
    m = _fit_drifting(kind, neighbours, Xtr, ytr, wtr, B, start, base0)[0]
    return m, m.predict(Xte if kind == "crosstalk" else Xte[:, 0])[0]


def _folds(groups, y, n_folds, informative=0.25):
    """(train mask, test mask) pairs and the method's name.

    Trials that exercise the angle (a 2-98 % range of at least ``informative`` x the pooled range)
    are left out one at a time; the others (static, trials that hold this angle) always train.
    With fewer than two such trials, contiguous blocks of them are left out instead.
    """
    moving = _moving_trials(groups, y, informative)
    if len(moving) >= 2:
        return [(groups != g, groups == g) for g in moving], "leave-one-trial-out"
    sel = np.isin(groups, moving) if moving else np.ones(groups.size, bool)
    pos = np.cumsum(sel) - 1
    block = np.where(sel, np.minimum((pos * n_folds) // max(sel.sum(), 1), n_folds - 1), -1)
    return [(block != b, block == b) for b in range(n_folds)], f"{n_folds}-fold contiguous blocks"


def _wrms(r, w):
    ok = np.isfinite(r)
    return float(np.sqrt(np.sum(w[ok] * r[ok] ** 2) / np.sum(w[ok]))) if ok.any() else float("nan")


def _moving_trials(groups, y, informative=0.25):
    """The trial indices whose angle y moves: a 2-98 % range of at least ``informative`` x the pooled one."""
    lo, hi = np.percentile(y, [2, 98])
    span = max(hi - lo, 1e-9)
    return [g for g in np.unique(groups) if np.ptp(np.percentile(y[groups == g], [2, 98])) >= informative * span]


def movement_frequency(t, y, quantile: float = MOVEMENT_QUANTILE) -> float:
    """Hz: the frequency below which ``quantile`` of the variance of y (n,) lies (its mean removed), y at the
    times t (n,) s resampled uniformly at their median step; NaN when fewer than 8 samples or y is constant."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if t.size < 8 or not np.ptp(t) > 0:
        return float("nan")
    dt = float(np.median(np.diff(np.sort(t))))
    grid = np.arange(t.min(), t.max() + 0.5 * dt, dt) if dt > 0 else t
    order = np.argsort(t)
    v = np.interp(grid, t[order], y[order])
    power = np.abs(np.fft.rfft(v - v.mean())) ** 2
    power[0] = 0.0
    if not power.sum() > 0:
        return float("nan")
    freq = np.fft.rfftfreq(v.size, dt)
    return float(freq[np.searchsorted(np.cumsum(power) / power.sum(), quantile)])


def take_drift_basis(t, groups, y, periods: float = DRIFT_PERIODS) -> np.ndarray:
    """(m, K) the basis of the target's slow drift per take, in its glove time t (m,) s: for every take whose
    angle moves (``_moving_trials``) piecewise-linear hat functions with 1 + floor(duration / L) knots spread
    evenly over the take, L = ``periods`` / its movement frequency (``movement_frequency`` of its target y (m,)
    deg); one knot is a constant, two a straight line. Zero rows: the takes that hold the angle get no drift
    (their level is the curve's at the counts of rest, where a 5DT sensor's dead band lets a free constant
    and the curve trade off: measured, such constants read 2-3 deg off their take's true mean error)."""
    cols = []
    for g in _moving_trials(groups, y):
        sel = np.flatnonzero(groups == g)
        tg = t[sel]
        f = movement_frequency(tg, y[sel])
        dur = float(np.ptp(tg))
        n = 1 if not (np.isfinite(f) and f > 0 and dur > 0) else 1 + int(np.floor(dur * f / periods))
        if n == 1:
            B = np.ones((sel.size, 1))
        else:
            knots = np.linspace(tg.min(), tg.max(), n)
            B = np.clip(1.0 - np.abs(tg[:, None] - knots[None, :]) / (knots[1] - knots[0]), 0.0, None)
        full = np.zeros((t.size, B.shape[1]))
        full[sel] = B
        cols.append(full)
    return np.hstack(cols) if cols else np.zeros((t.size, 0))


def slow_drift(B, r, w) -> np.ndarray:
    """d (m,) deg: the weighted least-squares fit of the residual r (m,) by the drift basis B (m, K)
    (``take_drift_basis``), weights w (m,), 0 on the samples B does not cover. Gauge: the w-weighted mean of d
    over the samples it covers is 0, so the curve keeps the level a fit without the drift gives it (that
    level, the takes' mean drift, no session can tell from the curve's); what d takes out is the moving takes'
    drifts relative to each other and within each take."""
    d = np.zeros(r.size)
    on = B.any(axis=1) if B.size else np.zeros(r.size, bool)
    if not on.any():
        return d
    Bon = B[on][:, B[on].any(axis=0)]
    sw = np.sqrt(w[on])
    coef = np.linalg.lstsq(Bon * sw[:, None], r[on] * sw, rcond=None)[0]
    d[on] = Bon @ coef
    d[on] -= np.sum(w[on] * d[on]) / np.sum(w[on])
    return d


def _fit_drifting(kind, neighbours, X, y, w, B, start=None, base0=None):
    """``_fit`` of the curve f in target = f(counts) + d(t) + noise, d the slow drift per take on the basis B
    (m, K) (``slow_drift``), by backfitting: f fitted, d from its residual, f refitted to y - d, DRIFT_ROUNDS
    times; -> (f, d (m,) deg). d is a nuisance of the fit: only f is kept. B with no column: the plain fit."""
    m = _fit(kind, neighbours, X, y, w, start, base0)
    d = np.zeros(y.size)
    if B is None or B.shape[1] == 0:
        return m, d
    Xin = X if kind == "crosstalk" else X[:, 0]
    for _ in range(DRIFT_ROUNDS):
        d = slow_drift(B, y - m.predict(Xin)[0], w)
        m = _fit(kind, neighbours, X, y - d, w, start=m if kind in WARM_KINDS else None)
    return m, d


def fit_sensor(pairs, sensor, angle, lag_s, candidates=CANDIDATES, n_folds=5, tolerance=0.03,
               neighbours=None, cv_max_samples=CV_MAX_SAMPLES, cache=None, warm_cv=True,
               target_drift=False) -> SensorCalibration | str:
    """Calibrate one sensor; returns a SensorCalibration or a one-line reason it was skipped.

    cache: optional dict shared by the sensors of one fit_glove call (see ``paired_samples``).
    warm_cv: each candidate is first fitted on all the CV samples and every fold's fit starts from that
    fit (``SensorModel.fit_from``: a fold holds most of the same samples, so the refinement starts next
    to its optimum); False: every fold fitted from scratch (the former way, about 3x slower).
    target_drift: every fit (the CV folds' and the last) is the curve of target = f(counts) + d(t), d the
    target's slow drift per take (``take_drift_basis``, ``_fit_drifting``), and only f is kept; the CV scores
    f alone against the left-out take's target, as the calibration is used."""
    nb = tuple(CROSSTALK_NEIGHBOURS.get(sensor, ()) if neighbours is None else neighbours)
    X, y, g, names, t = paired_samples(pairs, sensor, angle, lag_s, (sensor,) + nb, cache, times=True)
    cands = [c for c in candidates if c != "crosstalk" or nb]
    if y.size < MIN_SAMPLES and nb:          # maybe a neighbour is missing: retry on the own sensor
        X, y, g, names, t = paired_samples(pairs, sensor, angle, lag_s, (sensor,), cache, times=True)
        cands, nb = [c for c in cands if c != "crosstalk"], ()
    if y.size < MIN_SAMPLES:
        return f"only {y.size} glove samples paired with a finite {angle} (need {MIN_SAMPLES})"
    w = lingering_weights(y)
    B = take_drift_basis(t, g, y) if target_drift else None
    step = int(np.ceil(y.size / cv_max_samples))          # CV on every step-th sample (75 Hz is smooth)
    Xc, yc, wc, gc = X[::step], y[::step], w[::step], g[::step]
    Bc = None if B is None else B[::step]
    folds, cv_method = _folds(gc, yc, n_folds)
    scores, fold_models, anchors = {}, {}, {}
    for kind in cands:
        pred = np.full(yc.size, np.nan)
        fold_models[kind] = models = {}
        try:
            if warm_cv and kind in WARM_KINDS:
                anchors[kind] = _fit(kind, nb, Xc, yc, wc, base0=anchors.get("loglinear"))
            start = anchors.get(kind)
            for i, (tr, te) in enumerate(folds):
                if tr.sum() < 2:
                    continue
                # a fold's LogLinear is the crosstalk's first Eq. 10 only when both fit the target itself
                base0 = fold_models.get("loglinear", {}).get(i) if kind == "crosstalk" and Bc is None else None
                models[i], pred[te] = _fit_predict(kind, nb, Xc[tr], yc[tr], wc[tr], Xc[te], start, base0,
                                                   None if Bc is None else Bc[tr])
            score = _wrms(pred - yc, wc)
            scores[kind] = score if np.isfinite(score) else None
        except FIT_ERRORS:           # a candidate that cannot be fitted to a fold's data just loses (a bug raises)
            scores[kind] = None
    scored = {k: v for k, v in scores.items() if v is not None}
    if scored:
        best = min(scored.values())
        chosen = next(k for k in cands if k in scored and scored[k] <= best * (1 + tolerance) + 1e-9)
    else:
        chosen = "loglinear"
    model, pred = _fit_predict(chosen, nb, X, y, w, X, B=B)
    inputs = (sensor,) + (nb if chosen == "crosstalk" else ())
    notes = tuple(model.notes_)
    if not scored:
        notes += ("no candidate could be cross-validated: Eq. 10 fitted without a CV score",)
    return SensorCalibration(
        sensor=sensor, angle=angle, model=model, cv_rms_deg=scores.get(chosen),
        candidates={k: scores.get(k) for k in cands}, fit_rms_deg=_wrms(pred - y, w),
        raw_range=model.raw_range_, n_samples=int(y.size), trials=names, cv_method=cv_method,
        inputs=inputs, notes=notes)


BROKEN_WORDS = "broken (accepted at the glove check)"


def broken_reason(why: str) -> str:
    """The `skipped_sensors` line of a sensor the session lists as broken, from its `glove.broken_sensors` text."""
    why = re.sub(r"[,;]?\s*accepted (as broken )?at the glove check\.?$", "", " ".join(str(why).split()),
                 flags=re.IGNORECASE).strip()
    return f"{BROKEN_WORDS}: {why}" if why else BROKEN_WORDS


def fit_glove(pairs: Sequence, lag_s: float, sensors: Mapping[str, str] = SENSOR_TARGET,
              candidates: Sequence[str] = CANDIDATES, trials_for: Mapping[str, Sequence[str]] | None = None,
              n_folds: int = 5, progress: Callable[[float, str], None] | None = None,
              cancel: Callable[[], bool] | None = None, warm_cv: bool = True,
              broken: Mapping[str, str] | None = None, target_drift: bool = False) -> GloveCalibration:
    """Calibrate every sensor of ``sensors`` (sensor -> angle column) that the pairs hold.

    pairs: [(trial_name, GloveData, AngleTable)]; lag_s: glove time - lag_s = tracker time;
    trials_for: optional sensor -> trial names to restrict that sensor to (default: all pairs).
    warm_cv, target_drift: see ``fit_sensor``. broken: sensor -> why (the session's `glove.broken_sensors`): nothing is
    fitted to them, they are skipped with that reason, and no other sensor's cross-talk model reads them
    (a broken sensor's counts are not a signal, so a neighbour term on them would add garbage).
    A cancelled run raises ``handcal.core.progress.Cancelled``.
    """
    pairs = list(pairs)
    broken = dict(broken or {})
    present = set().union(*(set(gl.sensors) for _, gl, _ in pairs)) if pairs else set()
    out, skipped, cache = {}, {}, {}
    todo = [s for s in sensors if s in present and s not in broken]
    for s in sensors:
        if s in broken:
            skipped[s] = broken_reason(broken[s])
        elif s not in present:
            skipped[s] = "not in any glove file"
    for i, sensor in enumerate(todo):
        check_cancel(cancel, "glove calibration cancelled")
        if progress is not None:
            progress(i / max(len(todo), 1), f"calibrating {sensor}")
        use = pairs if trials_for is None or sensor not in trials_for else \
            [p for p in pairs if p[0] in set(trials_for[sensor])]
        nb = tuple(n for n in CROSSTALK_NEIGHBOURS.get(sensor, ()) if n not in broken)
        res = fit_sensor(use, sensor, sensors[sensor], lag_s, candidates=candidates, n_folds=n_folds,
                         neighbours=nb, cache=cache, warm_cv=warm_cv, target_drift=target_drift)
        if isinstance(res, str):
            skipped[sensor] = res
        else:
            out[sensor] = res
    if progress is not None:
        progress(1.0, "glove calibrated")
    return GloveCalibration(sensors=out, lag_s=float(lag_s), trials=tuple(p[0] for p in pairs), skipped=skipped,
                            broken={s: {"angle": sensors[s], "reason": str(why)} for s, why in broken.items()
                                    if s in sensors})


def _take_reading(sc: SensorCalibration, glove) -> tuple:
    """(mean, sd) deg: the take's reading over its glove samples with finite counts; NaN when it has none."""
    if any(s not in glove.sensors for s in sc.inputs):
        return float("nan"), float("nan")
    a = sc.predict_glove(glove)[0]
    a = a[np.isfinite(a)]
    return (float(np.mean(a)), float(np.std(a))) if a.size else (float("nan"), float("nan"))


def _static_takes(sc: SensorCalibration, pairs, takes, recorded=None, scale_deg: float = DRIFT_SCALE_DEG) -> tuple:
    """(readings, weights, sds) (takes,) each static take's mean reading (deg), its weight 1 / (1 + (m /
    scale_deg)^2) and its within-take sd (deg), the takes without a finite reading left out (`static_reading`)."""
    before = {n: g for n, g, _ in recorded or ()}
    vals, weights, sds = [], [], []
    for name, glove, _ in pairs:
        if name not in takes:
            continue
        a, sd = _take_reading(sc, glove)
        if not np.isfinite(a):
            continue
        m = abs(a - _take_reading(sc, before[name])[0]) if name in before else 0.0
        vals.append(a)
        sds.append(sd)
        weights.append(1.0 / (1.0 + (m / scale_deg) ** 2) if np.isfinite(m) else 1.0)
    return np.asarray(vals), np.asarray(weights), np.asarray(sds)


def _weighted_reading(vals, weights) -> float:
    """deg: the static takes' readings (takes,) averaged with their weights (`_static_takes`); NaN for none."""
    return float(np.average(vals, weights=weights)) if vals.size else float("nan")


def static_reading(sc: SensorCalibration, pairs, takes, recorded=None, scale_deg: float = DRIFT_SCALE_DEG) -> float:
    """deg: what the sensor's calibration reads in the static pose, over ``takes`` (names of pairs
    [(name, GloveData, AngleTable)] whose hand is in the static pose) each take's mean reading over its glove
    samples with finite counts (the markers not needed), averaged with the weight 1 / (1 + (m / scale_deg)^2), m
    (deg) how far the warm-up drift model moved the take's reading: its reading on ``recorded`` (the same pairs'
    counts as recorded, before `GloveDrift.refer`; None: every weight 1) against on ``pairs``. A static take early
    in the warm-up leans on the drift model's referral, whose error the reading takes whole (a drift the model did
    not model it cannot weigh: `docs/benchmarks.md`, "The glove's zero from its own counts in the static pose").
    NaN when no take holds the sensor's inputs."""
    vals, weights, _ = _static_takes(sc, pairs, takes, recorded, scale_deg)
    return _weighted_reading(vals, weights)


# `pin_weight`: with one static take the pin's take-to-take error is not measured; it counts as this (deg), the
# drift module's ABSORB_DEG (a move a calibration cannot absorb), not tuned
ONE_TAKE_DEG = DRIFT_SCALE_DEG


def pin_se(readings, sds, one_take_deg: float = ONE_TAKE_DEG) -> float:
    """sP (deg), the pin's standard error as `pin_weight` states it (see there); NaN when no take reads."""
    r, sd = np.asarray(readings, float), np.asarray(sds, float)
    n = r.size
    if n == 0:
        return float("nan")
    return float(np.sqrt(np.var(r, ddof=1) / n + np.mean(sd ** 2) / n if n > 1 else sd[0] ** 2 + one_take_deg ** 2))


def pin_weight(readings, sds, target_se_deg: float, one_take_deg: float = ONE_TAKE_DEG) -> float:
    """The share w in [0, 1] of the pin's shift a sensor's curve takes (`pinned_to_zero`): w = sT^2 / (sT^2 +
    sP^2), sT (deg) the target level's standard error (its zero's, `reference.static_reference`'s '_zero_se'), sP
    the pin's, both as the session measures them. readings, sds: (takes,) deg each static take's mean reading
    and within-take sd; with two takes or more sP^2 = var(readings) / n + mean(sds^2) / n (two takes: half their
    difference, squared, plus the glove's own noise as one sample per take); with one, sds^2 + one_take_deg^2.
    1 (the pin whole) when sT is not finite or no take reads."""
    r = np.asarray(readings, float)
    if not np.isfinite(target_se_deg) or r.size == 0:
        return 1.0
    sp2 = pin_se(r, sds, one_take_deg) ** 2
    st2 = float(target_se_deg) ** 2
    return st2 / (st2 + sp2) if st2 + sp2 > 0 else 1.0


# The finger spread sensors keep their target's level under `pinned_to_zero`: in the static pose the fingers lie
# together, at the closed end of the sensor's range where a 5DT spread sensor barely responds, and pinned there
# they read 0.1-0.2 deg worse (RMS) on four held-out simulated subjects (`docs/benchmarks.md`, "The glove's zero
# from its own counts in the static pose").
ZERO_KEEPS_TARGET = ("index_middle", "middle_ring", "ring_little")


def pinned_to_zero(cal: GloveCalibration, pairs: Sequence, takes: Sequence[str],
                   keep: Sequence[str] = ZERO_KEEPS_TARGET, recorded: Sequence | None = None,
                   target_se: Mapping[str, float] | None = None) -> GloveCalibration:
    """The calibration with every sensor's curve moved so that it reads 0 in the static pose (every angle's
    zero by definition), at the counts the glove gave in ``takes`` (the static takes: `static_reading`),
    in place of the level its target gave it, which carries the target's zero error (the reference's zero
    averaged under the markers' skin drift; `docs/glove-calibration.md`, "The zero"). pairs: the pairs the
    calibration was fitted on (counts referred as they were); the fit RMS is against their targets again, the
    CV score is the model choice's, unchanged. recorded: the pairs' counts as recorded when ``pairs`` were referred
    to the settled glove (`static_reading` weighs the static takes by how far that moved them). A sensor no static
    take holds, and those of ``keep``, keep their curves. target_se: {angle column: deg} the target level's
    standard error (the reference zero's, `reference.static_reference`'s '_zero_se'); given, each curve moves by
    w times the pin's shift, w = `pin_weight` (toward the target's level as the static takes disagree, toward the
    pin as the target's zero epochs do); None, or a column it has no finite value for: the pin whole."""
    takes = set(takes)
    out = {}
    for s, sc in cal.sensors.items():
        vals, weights, sds = _static_takes(sc, pairs, takes, recorded) if s not in keep else (np.empty(0),) * 3
        if not vals.size:
            out[s] = sc
            continue
        w = pin_weight(vals, sds, (target_se or {}).get(sc.angle, float("nan")))
        c = w * _weighted_reading(vals, weights)
        note = f"zero pinned to the static pose: the curve moved by {-c:+.2f} deg" + \
            (f" ({w:.2f} of the pin, weighed against the target's zero)" if w < 1.0 else "")
        model = sc.model.shifted(-c)
        model.notes_ = tuple(model.notes_) + (note,)
        trials = set(sc.trials)
        use = [p for p in pairs if p[0] in trials]
        X, y, _, _ = paired_samples(use, s, sc.angle, cal.lag_s, sc.inputs)
        pred = model.predict(X if len(sc.inputs) > 1 else X[:, 0])[0]
        out[s] = replace(sc, model=model, fit_rms_deg=_wrms(pred - y, lingering_weights(y)),
                         notes=sc.notes + (note,))
    return replace(cal, sensors=out)
