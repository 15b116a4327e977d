"""The glove as it warms: each sensor's reading at the same pose, followed over the session clock.

    drift = follow_drift(session, pairs, gcal, lag_s)   # GloveDrift (pairs: [(trial, GloveData, AngleTable)])
    pairs = drift.refer(pairs)                          # counts as the reference glove (settled) reads them
    drift.to_dict()                                     # calibration.json's `glove_drift`

Session clock: each take's `trials[].started`, in s since the earliest take's start; a glove sample of a
take is at start + its time_s.

Same pose: the zero pose (the static pose, `angles.md`): every sample of the static takes (the opening and
the closing one) and the open-hand moments of every other calibration take (the sensor's angle and every
other angle of its digit within OPEN_DEG of zero). At those samples the sensor's own counts carried to the
zero pose, R - angle / f'(R), f' the first fit's slope in the sensor's own counts (a static take's angle is
zero by definition: its counts as they are; its marker angles carry a degree or two of skin drift). Own
counts, not the model's offset: a cross-talk model reads the neighbours, which drift too. One point per take:
the inter-quartile mean over at least MIN_SAMPLES same-pose samples, at their median session time.
Validation takes give no points (they stay out of every fit); the curve is evaluated at their times.

Settling curve, per sensor s over the points (t, delta):
    delta_s(t) = c_s - b_s * exp(-t / tau) [+ beta_s at the open-hand points]
one tau for the whole glove (it warms as one piece), by a profile over a log grid of the weighted sum of
squared residuals (its 1-sigma interval where that rises by one, scaled by the residual variance); c_s, b_s
and beta_s (the sensor's play: the zero pose approached from a bent hand) by weighted least squares at tau.
A sensor moved when its move between the first and the last point is at least FOUND_SE standard errors and
MIN_MOVE_COUNTS counts; when one did, every sensor is modelled. The calibration then refers to the settled
glove (c_s) or to the glove at the end of the session (the last point), whichever the data pin better, and
says so (docs/drift.md).
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

OPEN_DEG = 5.0             # an open-hand moment: the sensor's angle within this of the zero pose
MIN_SAMPLES = 75           # same-pose samples a take needs to give a point (1 s of the 5DT)
MIN_POINTS = 4             # points a sensor needs for a curve (c, b and the shared tau)
FOUND_SE = 3.0             # a move is found when it is this many standard errors ...
MIN_MOVE_COUNTS = 6.0      # ... and at least this many counts (about one A/D step of the 5DT)
SAY_DEG = 0.5              # a found move is said when it would shift the sensor's angle by more than this
ABSORB_DEG = 1.0           # what the calibration cannot absorb: the settled reading uncertain by this much
TAU_GRID_S = np.geomspace(20.0, 1800.0, 80)   # s: a glove settling slower than 30 min is taken as settling in 30
SLOPE_STEP = 2.0           # counts, for the model's local slope
MAX_COUNTS_PER_DEG = 200.0  # a fit steeper than this near the zero pose gives no point
STATIC_SD_COUNTS = 3.0     # a static take's point: the A/D step (5-8 counts) and the pose held again ...
STATIC_POSE_DEG = 0.3      # ... within this (a sensitive spread sensor: 40 counts/deg)
OPEN_SD_MIN_COUNTS = 3.0   # an open-hand moment's point: at least this (its scatter measured per sensor)


def session_clock(session, names) -> tuple[dict, str | None, str]:
    """({trial: start s since the earliest start}, ISO start of the earliest, why not) for the named takes;
    ({}, None, why) when fewer than MIN_POINTS of them carry `started`."""
    starts = {}
    for n in names:
        st = session.trial(n).started
        if st:
            try:
                starts[n] = _dt.datetime.fromisoformat(st.replace("Z", "+00:00"))
            except ValueError:
                continue
    if len(starts) < MIN_POINTS:
        return {}, None, (f"only {len(starts)} of the {len(names)} takes carry their start time "
                          f"(trials[].started): the session clock is not known")
    t0 = min(starts.values())
    return {n: (t - t0).total_seconds() for n, t in starts.items()}, t0.isoformat(), ""


def _own_slope(sc, glove) -> np.ndarray:
    """f'(R) (n,) deg per count of the sensor's own counts (the neighbours' held), f its fitted model."""
    cols = [glove.sensors.index(s) for s in sc.inputs]
    up, dn = glove.raw[:, cols].copy(), glove.raw[:, cols].copy()
    up[:, 0] += SLOPE_STEP
    dn[:, 0] -= SLOPE_STEP
    p = lambda M: sc.model.predict(M if len(cols) > 1 else M[:, 0])[0]
    return (p(up) - p(dn)) / (2 * SLOPE_STEP)


def _zero_pose_counts(sc, glove, y) -> tuple[np.ndarray, np.ndarray]:
    """(the own sensor's counts carried to the zero pose, R - y / f'(R) (n,); f'(R) (n,) deg per count).
    The raw counts themselves: a model reading the neighbours' counts would mix their drift into this one."""
    slope = _own_slope(sc, glove)
    own = glove.raw[:, glove.sensors.index(sc.sensor)]
    with np.errstate(invalid="ignore", divide="ignore"):
        sens = np.where(np.abs(slope) > 1.0 / MAX_COUNTS_PER_DEG, 1.0 / slope, np.nan)
    return own - np.where(y == 0.0, 0.0, y * sens), slope         # a static take's counts as they are


def _iq_mean(x) -> float:
    lo, hi = np.percentile(x, [25, 75])
    mid = x[(x >= lo) & (x <= hi)]
    return float(np.mean(mid if mid.size else x))


def _pose_columns(sensor: str, angle: str, cols) -> list:
    """Indices of the angle columns of every digit the sensor or its angle names (thumb_index: thumb and
    index): the pose that has to match, not only the sensor's own angle."""
    digits = {"thumb", "index", "middle", "ring", "little"}
    named = (set(sensor.split("_")) | set(angle.split("_"))) & digits
    return [j for j, c in enumerate(cols) if c.split("_")[0] in named and c != angle]


def same_pose_points(pairs, starts: Mapping[str, float], gcal, lag_s: float, static_names=()):
    """{sensor: [(trial, t s, delta counts, n samples, open-hand slope deg/count, static take)]} over the takes with a
    session time (see the module doc)."""
    from handcal.calibration.glove.fit import sampled_targets

    out = {s: [] for s in gcal.sensors}
    for name, glove, table in pairs:
        if name not in starts:
            continue
        cols = list(table.columns)
        Y = sampled_targets(glove, table, lag_s)                     # (n, C) deg at the glove's samples
        for s, sc in gcal.sensors.items():
            if sc.angle not in cols or any(x not in glove.sensors for x in sc.inputs):
                continue
            if name in static_names:     # the zero pose by definition (its marker angles carry skin drift)
                y = np.zeros(glove.n_samples)
            else:
                y = Y[:, cols.index(sc.angle)]
            ok = np.isfinite(y)
            if name not in static_names:
                ok &= np.abs(y) <= OPEN_DEG
                for j in _pose_columns(s, sc.angle, cols):          # the whole digit near the zero pose
                    ok &= ~(np.abs(Y[:, j]) > OPEN_DEG)              # a NaN angle does not veto
            if ok.sum() < MIN_SAMPLES:
                continue
            sub = dataclasses.replace(glove, time_s=glove.time_s[ok], raw=glove.raw[ok])
            delta, slope = _zero_pose_counts(sc, sub, y[ok])
            good = np.isfinite(delta) & np.isfinite(slope)
            if good.sum() < MIN_SAMPLES:
                continue
            delta, slope, ts = delta[good], slope[good], sub.time_s[good]
            out[s].append((name, starts[name] + float(np.median(ts)), _iq_mean(delta), int(good.sum()),
                           float(np.median(slope)), name in static_names))
    return out


@dataclass(frozen=True)
class SensorDrift:
    """One sensor: its points (trial, t s, delta counts), the curve's c, b (counts), the move between the first
    and the last point (counts, with its SD), the move left after the last point, what it costs in degrees
    at the zero pose, and whether it was found / modelled."""

    sensor: str
    points: tuple
    c: float
    b: float
    moved_counts: float
    moved_sd_counts: float
    remaining_counts: float
    residual_rms_counts: float
    slope_deg_per_count: float
    found: bool
    modelled: bool
    unabsorbed_counts: float = 0.0

    @property
    def moved_deg(self) -> float:
        return abs(self.moved_counts * self.slope_deg_per_count)

    @property
    def unabsorbed_deg(self) -> float:
        return abs(self.unabsorbed_counts * self.slope_deg_per_count)

    @property
    def said(self) -> bool:
        return self.found and self.moved_deg > SAY_DEG


@dataclass(frozen=True)
class GloveDrift:
    """The glove's drift over one session (see the module doc). measured False: `why` says why not."""

    measured: bool
    why: str = ""
    session_start: str | None = None
    starts: Mapping[str, float] = field(default_factory=dict)      # take -> s since session_start
    tau_s: float = float("nan")
    tau_range_s: tuple = (float("nan"), float("nan"))
    span_s: tuple = (float("nan"), float("nan"))                   # first and last point's time
    refers_to: str = "as recorded"      # "settled" | "end of session" | "as recorded" (nothing modelled)
    sensors: Mapping[str, SensorDrift] = field(default_factory=dict)

    # ------------------------------------------------------------------ the curve
    def offset(self, sensor: str, t) -> np.ndarray:
        """delta_s(t) (n,) counts at session times t (n,) s."""
        d = self.sensors[sensor]
        return d.c - d.b * np.exp(-np.asarray(t, float) / self.tau_s)

    def reference_offset(self, sensor: str) -> float:
        d = self.sensors[sensor]
        return d.c if self.refers_to == "settled" else float(self.offset(sensor, [self.span_s[1]])[0])

    @property
    def modelled(self) -> tuple:
        return tuple(s for s, d in self.sensors.items() if d.modelled)

    @property
    def found(self) -> bool:
        return any(d.found for d in self.sensors.values())

    @property
    def said(self) -> tuple:
        """The sensors whose move is said (found, and worth more than SAY_DEG at the zero pose)."""
        return tuple(s for s, d in self.sensors.items() if d.said)

    @property
    def unabsorbed(self) -> tuple:
        """The sensors whose reference reading stays uncertain by more than ABSORB_DEG."""
        return tuple(s for s, d in self.sensors.items()
                     if d.said and (d.unabsorbed_deg if d.modelled else d.moved_deg) > ABSORB_DEG)

    def refer(self, pairs: Sequence) -> list:
        """[(trial, GloveData, table)] with every modelled sensor's counts moved to the reference glove:
        R + delta_ref - delta(t). Takes without a session time are returned as they are."""
        out = []
        for name, glove, table in pairs:
            if name not in self.starts or not self.modelled:
                out.append((name, glove, table))
                continue
            raw = glove.raw.copy()
            t = self.starts[name] + glove.time_s
            for s in self.modelled:
                if s in glove.sensors:
                    raw[:, glove.sensors.index(s)] += self.reference_offset(s) - self.offset(s, t)
            out.append((name, dataclasses.replace(glove, raw=raw), table))
        return out

    def reported_only(self) -> "GloveDrift":
        """The same measurement with nothing modelled (the calibration refers to the glove as recorded)."""
        return dataclasses.replace(self, refers_to="as recorded", sensors={
            s: dataclasses.replace(d, modelled=False) for s, d in self.sensors.items()})

    def settle_minutes(self) -> int:
        """Minutes from the first take after which every said sensor's reading stays within what a
        calibration absorbs (ABSORB_DEG at the zero pose): the wait to advise before calibrating."""
        worst = 0.0
        for s in self.said:
            d = self.sensors[s]
            q = ABSORB_DEG / max(abs(d.slope_deg_per_count), 1e-6)      # counts worth ABSORB_DEG
            amp = abs(d.b)                                              # the move still to come at t = 0
            if amp > q:
                worst = max(worst, self.tau_s * math.log(amp / q))
        if self.tau_range_s[1] >= TAU_GRID_S[-1]:     # tau not pinned: at least as long as this session lasted
            worst = min(worst, self.span_s[1] - self.span_s[0])
        return max(1, int(math.ceil(min(worst, 3.0 * self.tau_s) / 60.0)))

    def lines(self) -> tuple:
        """What Review, the report and the CLI say (nothing for a glove that did not move)."""
        from handcal.calibration.vocabulary import join_names, sensor_name

        said = self.said
        if not said:
            return ()
        worst = max(said, key=lambda s: self.sensors[s].moved_deg)
        d = self.sensors[worst]
        mins = self.settle_minutes()
        who = join_names(sensor_name(s) for s in said) if len(said) <= 3 else f"{len(said)} of {len(self.sensors)} sensors"
        most = "" if len(said) == 1 else f"the most: {sensor_name(worst)}, "
        first = (f"The glove's readings moved as it warmed: {who} over "
                 f"{(self.span_s[1] - self.span_s[0]) / 60:.0f} min ({most}"
                 f"{abs(d.moved_counts):.0f} counts, worth about {d.moved_deg:.0f}° at the open hand); ")
        if not self.modelled:
            first += "only reported, not modelled: the calibration refers to the glove as it was recorded."
        elif self.refers_to == "settled":
            first += "modelled over the session clock: the calibration refers to the settled glove."
        elif any(abs(self.sensors[s].remaining_counts * self.sensors[s].slope_deg_per_count) > ABSORB_DEG
                 for s in said):
            left = max(abs(self.sensors[s].remaining_counts * self.sensors[s].slope_deg_per_count) for s in said)
            first += ("modelled over the session clock, but the glove may still have been settling at the end: "
                      "the calibration refers to the glove at the end of the session (the curve expects up to "
                      f"{left:.0f}° more at the open hand; τ {self.tau_s / 60:.0f} min, "
                      f"{self.tau_range_s[0] / 60:.0f}–{self.tau_range_s[1] / 60:.0f} min).")
        else:
            first += ("modelled over the session clock: the calibration refers to the glove at the end of the "
                      "session, settled by then.")
        out = [first]
        bad = self.unabsorbed
        if bad and self.modelled:
            out.append(f"{join_names(sensor_name(s) for s in bad)}: the reading it refers to is uncertain by up to "
                       f"{max(self.sensors[s].unabsorbed_deg for s in bad):.1f}°, more than the calibration "
                       "can absorb.")
        elif bad:
            out.append(f"{join_names(sensor_name(s) for s in bad)}: moved more than the calibration can absorb.")
        if self.tau_range_s[1] >= TAU_GRID_S[-1]:
            out.append(f"Let the glove warm on the hand for at least {mins} more minutes before calibrating: it was "
                       f"still moving {mins} minutes after this session's first take.")
        else:
            out.append(f"Let the glove warm on the hand for {mins} more minutes before calibrating: it settled "
                       f"about {mins} minutes after this session's first take.")
        return tuple(out)

    def to_dict(self) -> dict:
        """calibration.json's `glove_drift` (docs/calibration-file.md)."""
        if not self.measured:
            return {"measured": False, "why": self.why}
        f = lambda x: None if x is None or not math.isfinite(float(x)) else round(float(x), 3)
        unabsorbed = set(self.unabsorbed)
        return {
            "measured": True,
            "model": "reading(t) = c - b * exp(-t / tau) counts (+ beta at the open-hand moments), one tau for "
                     "the glove, per sensor c, b and beta, t s since session_start",
            "pose": "the zero pose: the static takes and the open-hand moments of every calibration take",
            "session_start": self.session_start,
            "takes": {n: f(t) for n, t in self.starts.items()},
            "tau_s": f(self.tau_s), "tau_range_s": [f(self.tau_range_s[0]), f(self.tau_range_s[1])],
            "span_s": [f(self.span_s[0]), f(self.span_s[1])],
            "refers_to": self.refers_to,
            "found": self.found,
            "settle_minutes": self.settle_minutes() if self.said else 0,
            "sensors": {s: {"moved_counts": f(d.moved_counts), "moved_sd_counts": f(d.moved_sd_counts),
                            "moved_deg": f(d.moved_deg), "remaining_counts": f(d.remaining_counts),
                            "unabsorbed_deg": f(d.unabsorbed_deg),
                            "c_counts": f(d.c), "b_counts": f(d.b), "residual_rms_counts": f(d.residual_rms_counts),
                            "found": d.found, "action": "modelled" if d.modelled else "reported",
                            "absorbed": s not in unabsorbed,
                            "points": [{"trial": n, "t_s": f(t), "reading_counts": f(v)} for n, t, v in d.points]}
                        for s, d in self.sensors.items()},
            "lines": list(self.lines()),
        }


def _fit_curve(t, y, w, tau, opened=None):
    """Weighted least squares c, b of y = c - b exp(-t/tau) (+ beta at the open-hand points `opened` (n,)
    bool, when given), weights w = 1/variance -> (c, b, chi2, cov (2, 2) of c and b, residuals)."""
    cols = [np.ones_like(t), -np.exp(-t / tau)]
    if opened is not None:
        cols.append(opened.astype(float))
    A = np.column_stack(cols)
    sw = np.sqrt(w)
    coef, *_ = np.linalg.lstsq(A * sw[:, None], y * sw, rcond=None)
    r = y - A @ coef
    cov = np.linalg.pinv((A * w[:, None]).T @ A)[:2, :2]
    return float(coef[0]), float(coef[1]), float(np.sum(w * r * r)), cov, r


def _open_term(points):
    """The open-hand points (bool (n,)) when both kinds are there and two static takes pin the curve, else
    None: an open-hand moment is the zero pose approached from a bent hand, so the sensor's play (its
    hysteresis, a few counts near the zero pose) shifts all of them alike."""
    static = np.array([q[5] for q in points], bool)
    return ~static if static.sum() >= 2 and (~static).sum() >= 2 and static.size >= MIN_POINTS else None


def _weights(points, open_sd):
    static = np.array([q[5] for q in points], bool)
    slope = abs(float(np.median([q[4] for q in points])))
    sd_static = max(STATIC_SD_COUNTS, STATIC_POSE_DEG / max(slope, 1e-6))
    return np.where(static, 1.0 / sd_static ** 2, 1.0 / open_sd ** 2), static


def fit_drift(points: Mapping[str, list], starts: Mapping[str, float], session_start: str | None) -> GloveDrift:
    """GloveDrift from same-pose points (``same_pose_points``): the profile over tau, then every sensor.

    A static take's point is credited with STATIC_SD_COUNTS (its pose is the zero pose by definition); an
    open-hand moment with the scatter of that sensor's open-hand points around the curve (their reference
    angles carry the marker method's few degrees), at least OPEN_SD_MIN_COUNTS."""
    usable = {s: p for s, p in points.items() if len(p) >= MIN_POINTS}
    if not usable:
        return GloveDrift(False, f"no sensor has a reading at the zero pose in {MIN_POINTS} takes or more",
                          session_start, dict(starts))
    # a sensor seen in two takes only (the statics, say) is fitted at the glove's tau without helping find it
    fitted = {s: p for s, p in points.items() if len(p) >= 2}
    every = {s: (np.array([q[1] for q in p]), np.array([q[2] for q in p])) for s, p in fitted.items()}
    arrays = {s: every[s] for s in usable}
    open_sd = {s: 10.0 for s in fitted}
    opened = {s: _open_term(p) for s, p in fitted.items()}

    def profile():
        return np.array([sum(_fit_curve(t, y, _weights(usable[s], open_sd[s])[0], tau, opened[s])[2]
                             for s, (t, y) in arrays.items()) for tau in TAU_GRID_S])

    for _ in range(3):                      # the open-hand scatter and tau, in turn
        chi = profile()
        tau = float(TAU_GRID_S[int(np.argmin(chi))])
        for s, (t, y) in every.items():
            w, static = _weights(fitted[s], open_sd[s])
            r = _fit_curve(t, y, w, tau, opened[s])[4][~static]
            if r.size >= 3:
                open_sd[s] = max(float(np.sqrt(np.mean(r ** 2) * r.size / max(r.size - 1, 1))), OPEN_SD_MIN_COUNTS)
    chi = profile()
    k = int(np.argmin(chi))
    tau = float(TAU_GRID_S[k])
    n_all = sum(t.size for t, _ in arrays.values())
    n_par = sum(2 + (opened[s] is not None) for s in arrays) + 1
    scale = max(chi[k] / max(n_all - n_par, 1), 1.0)     # chi2 per dof above 1: the SDs were low
    inside = np.flatnonzero(chi <= chi[k] + scale)
    tau_range = (float(TAU_GRID_S[inside.min()]), float(TAU_GRID_S[inside.max()]))
    t_first = min(float(t.min()) for t, _ in arrays.values())
    t_last = max(float(t.max()) for t, _ in arrays.values())
    sensors, u_settled, u_end = {}, {}, {}
    for s, (t, y) in every.items():
        w, static = _weights(fitted[s], open_sd[s])
        c, b, chi_s, cov, r = _fit_curve(t, y, w, tau, opened[s])
        cov = cov * scale
        e0, e1 = math.exp(-t.min() / tau), math.exp(-t.max() / tau)
        moved = b * (e0 - e1)
        moved_sd = abs(e0 - e1) * math.sqrt(max(cov[1, 1], 0.0))
        remaining = b * math.exp(-t_last / tau)
        found = abs(moved) >= max(FOUND_SE * moved_sd, MIN_MOVE_COUNTS)
        # how uncertain each reference reading is: the settled one (c over tau's interval, and c's own SD),
        # or the one at the session's end (the move still to come after it, and that reading's own SD)
        cs = [_fit_curve(t, y, w, tt, opened[s])[0] for tt in TAU_GRID_S[inside]]
        u_settled[s] = max(float(np.ptp(cs)) / 2.0, math.sqrt(max(cov[0, 0], 0.0)))
        g = np.array([1.0, -math.exp(-t_last / tau)])
        u_end[s] = math.sqrt(max(float(g @ cov @ g), 0.0))
        slope = float(np.median([q[4] for q in fitted[s]]))
        rms = float(np.sqrt(np.mean(r ** 2)))
        sensors[s] = SensorDrift(s, tuple((q[0], q[1], q[2]) for q in fitted[s]), c, b, moved, moved_sd,
                                 remaining, rms, slope, bool(found), False, 0.0)
    # the settled glove when the session saw it settle (tau's upper bound within half the span: at the end at
    # most e^-2 of the move is left), else the glove as it was at the end of the session
    refers = "settled" if tau_range[1] <= 0.5 * (t_last - t_first) else "end of session"
    unc = u_settled if refers == "settled" else u_end
    sensors = {s: dataclasses.replace(d, unabsorbed_counts=unc[s]) for s, d in sensors.items()}
    if any(d.found for d in sensors.values()):      # the glove warms as one piece: every sensor is modelled
        sensors = {s: dataclasses.replace(d, modelled=True) for s, d in sensors.items()}
    else:
        refers = "as recorded"
    return GloveDrift(True, "", session_start, dict(starts), tau, tau_range, (t_first, t_last), refers, sensors)


def follow_drift(session, pairs, gcal, lag_s: float, all_takes=()) -> GloveDrift:
    """The glove's drift over the session from the calibration takes `pairs` and the first fit `gcal`.
    all_takes: every take name to place on the session clock (the validation takes too, so `refer` can
    move their counts; they give no points)."""
    names = [p[0] for p in pairs]
    starts, t0, why = session_clock(session, list(dict.fromkeys([*names, *all_takes])))
    placed = sum(1 for n in names if n in starts)
    if placed < MIN_POINTS:
        return GloveDrift(False, why or f"only {placed} of the {len(names)} calibration takes carry their start "
                                        "time (trials[].started): the session clock is not known")
    statics = {t.name for t in session.trials if t.kind == "static"}
    pts = same_pose_points(pairs, starts, gcal, lag_s, statics)
    return fit_drift(pts, starts, t0)
