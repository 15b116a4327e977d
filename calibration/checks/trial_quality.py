"""Was a calibration trial good enough? Duration, marker gaps, range of motion, protocol kept, the glove's
sensors; plain-words advice.

    check_trial(kind, markers, angles=None, glove=None, expected_duration_s=None)
        -> QualityReport(ok, messages, figures)

`angles` is the trial's AngleTable (reference or IK, degrees); without it only the marker gaps are judged.
`glove` (GloveData of the take): a sensor the movement should move that stayed flat, or any sensor at its
limit, fails the take. `expected_duration_s` (the protocol's suggested duration): a take shorter than
MIN_DURATION_FRACTION of it fails as too short, and then its range of motion is not blamed. Each failure
message starts with "Redo" and says why, in words for a clinician (names from handcal.calibration.vocabulary).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from handcal.calibration.vocabulary import (ANGLE_SENSOR, MOVEMENT_ANGLES, angle_name, join_names, movement_name,
                                    sensor_name)
from handcal.core.options import check_choice
from handcal.devices.glove_5dt import COUNTS_MAX
from handcal.core.trial_kinds import MIN_DURATION_S
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.marker_labels import DORSUM_LABELS, FINGER_LABELS, THUMB_LABELS

FINGER_SET = tuple(lab for f in FINGERS for lab in FINGER_LABELS[f])
MAX_MISSING_PCT = 20.0
# a take shorter than this share of the movement's suggested duration is too short (two slow cycles at
# least); the same minimum as the session plausibility check's (a static pose 1 s, a movement 4 s) applies
MIN_DURATION_FRACTION = 0.5
GLOVE_FLAT_COUNTS = 20.0       # 2-98 % range below this while its joint moved: the sensor did not respond
GLOVE_LIMITS = (0.0, float(COUNTS_MAX))
GLOVE_AT_LIMIT_SHARE = 0.05

# kind: (labels needed, [(columns, min range deg, what)], [(columns, max range deg, what must stay still)])
RULES = {
    "static": (DORSUM_LABELS + FINGER_SET + THUMB_LABELS, [], []),
    "mcp_fe": (DORSUM_LABELS + FINGER_SET,
               [(tuple(f"{f}_mcp_fe" for f in FINGERS), 50.0, "bend the knuckles (MCP joints)")],
               [(tuple(f"{f}_pip_fe" for f in FINGERS), 15.0, "the middle finger joints (PIP) must stay straight")]),
    "pip_dip_fe": (DORSUM_LABELS + FINGER_SET,
                   [(tuple(f"{f}_pip_fe" for f in FINGERS), 50.0, "bend the middle finger joints (PIP)")],
                   [(tuple(f"{f}_mcp_fe" for f in FINGERS), 15.0, "the knuckles (MCP joints) must stay still")]),
    "thumb_mcp_ip_fe": (DORSUM_LABELS + THUMB_LABELS,
                        [(("thumb_mcp_fe",), 30.0, "bend the thumb's middle joint (MCP)"),
                         (("thumb_ip_fe",), 30.0, "bend the thumb's tip joint (IP)")],
                        [(("thumb_cmc_fe", "thumb_cmc_abad"), 10.0, "the base of the thumb (CMC) must stay still")]),
    "thumb_circumduction": (DORSUM_LABELS + THUMB_LABELS,
                            [(("thumb_cmc_fe",), 20.0, "circle the thumb from its base (CMC flexion)"),
                             (("thumb_cmc_abad",), 15.0, "circle the thumb from its base (CMC ab-adduction)")],
                            [(("thumb_mcp_fe", "thumb_ip_fe"), 15.0, "the thumb's middle and tip joints must stay still")]),
    "abad": (DORSUM_LABELS + FINGER_SET + THUMB_LABELS,
             [(tuple(f"{f}_mcp_abad" for f in ("index", "little")), 10.0, "spread the fingers apart")], []),
    "flexion": (DORSUM_LABELS + FINGER_SET + THUMB_LABELS,
                [(tuple(f"{f}_pip_fe" for f in FINGERS), 50.0, "open and close the hand fully")], []),
    # held poses (re-donning anchors): nothing must move
    "fist": (DORSUM_LABELS + FINGER_SET + THUMB_LABELS, [],
             [(tuple(f"{f}_{j}_fe" for f in FINGERS for j in ("mcp", "pip")), 10.0, "hold the fist still")]),
    "grasp_cylinder": (DORSUM_LABELS + FINGER_SET + THUMB_LABELS, [],
                       [(tuple(f"{f}_{j}_fe" for f in FINGERS for j in ("mcp", "pip")), 10.0,
                         "hold the grasp still")]),
}


@dataclass(frozen=True)
class QualityReport:
    """ok: nothing to redo; messages: plain-words findings (failures start with 'Redo'); figures: numbers
    ({"missing_pct": {label: %}, "range_deg": {column: deg}, ...}); live: what was wrong with the live
    angles the operator watched (`check_live_angles`; the take itself may still be good)."""
    ok: bool
    messages: tuple = ()
    figures: dict = field(default_factory=dict)
    live: tuple = ()


# the live angles (what the operator watched): a line may not move faster than a hand does (a quick finger
# flexes at several hundred degrees per second; the protocol's movements are slower), nor leave what the
# joint can do (relative to the flat hand; wide margins)
LIVE_MAX_SPEED_DEG_S = 600.0
LIVE_LIMITS_DEG = {"mcp_fe": (-45.0, 110.0), "pip_fe": (-30.0, 130.0), "dip_fe": (-35.0, 110.0),
                   "mcp_abad": (-40.0, 40.0), "thumb_cmc_fe": (-50.0, 70.0), "thumb_cmc_abad": (-40.0, 80.0),
                   "thumb_mcp_fe": (-35.0, 100.0), "thumb_ip_fe": (-35.0, 110.0)}


def _live_limits(column: str):
    for key, lim in LIVE_LIMITS_DEG.items():
        if column == key or (column.endswith(key) and not column.startswith("thumb")):
            return lim
    return None


def check_live_angles(kind: str, live, rate_hz: float, untrusted=None) -> tuple[list, dict]:
    """What the live plot of a take showed that cannot be right, in plain words: ([findings], figures).
    live: the take's live AngleTable (degrees, `handcal.calibration.live.live_angles.live_angles_of`); rate_hz: its frame
    rate; untrusted {column: why it was not shown}. Judged: the angles the movement exercises (every angle
    for the static pose): lines that jump faster than a hand moves (LIVE_MAX_SPEED_DEG_S), values beyond
    what the joint can do (LIVE_LIMITS_DEG); figures also list those not shown."""
    cols = MOVEMENT_ANGLES.get(kind) or tuple(c for c in live.columns if _live_limits(c) is not None)
    max_step = LIVE_MAX_SPEED_DEG_S / float(rate_hz)
    out, jumps, beyond = [], {}, {}
    for c in cols:
        if c not in live.columns:
            continue
        v = live.column(c)
        d = np.abs(np.diff(v))
        big = d > max_step
        if big.any():
            jumps[c] = (int(big.sum()), float(np.nanmax(d)))
        lim = _live_limits(c)
        if lim is not None and np.isfinite(v).any():
            lo, hi = float(np.nanmin(v)), float(np.nanmax(v))
            if lo < lim[0] or hi > lim[1]:
                beyond[c] = (lo, hi, lim)
    for c, (n, worst) in jumps.items():
        out.append(f"Live view: {angle_name(c)} jumped {n} time{'s' if n > 1 else ''} by more than "
                   f"{max_step:.0f}° between two frames (up to {worst:.0f}°): faster than a hand moves.")
    for c, (lo, hi, (a, b)) in beyond.items():
        out.append(f"Live view: {angle_name(c)} read {lo:.0f}° to {hi:.0f}°, beyond what the joint can do "
                   f"({a:.0f}° to {b:.0f}°).")
    return out, {"live_jumps": jumps, "live_beyond": {c: (lo, hi) for c, (lo, hi, _) in beyond.items()},
                 "live_not_shown": [c for c in dict(untrusted or {}) if c in cols]}


def _range(values) -> float:
    v = values[np.isfinite(values)]
    if v.size < 5:
        return np.nan
    lo, hi = np.percentile(v, [2, 98])          # robust to a few wild frames
    return float(hi - lo)


def _active_frames(angles, moving_cols) -> np.ndarray:
    """(N,) frames of the working phase: where the movement's joints are beyond a quarter of their range
    (a joint asked to stay still is judged there, not while the hand settles into the start posture)."""
    cols = [c for c in moving_cols if c in angles.columns]
    if not cols:
        return np.ones(angles.n_frames, bool)
    v = np.stack([angles.column(c) for c in cols], 1)
    with np.errstate(invalid="ignore"):
        lo, hi = np.nanpercentile(v, 2, axis=0), np.nanpercentile(v, 98, axis=0)
        act = ((v - lo) > 0.25 * (hi - lo)).any(axis=1)
    return act if act.sum() >= 10 else np.ones(angles.n_frames, bool)


def take_duration_s(markers=None, glove=None) -> float:
    """Seconds the take lasts: its marker frames / rate, else its glove samples' time span."""
    if markers is not None and markers.n_frames:
        return float(markers.n_frames / markers.rate_hz)
    if glove is not None and glove.n_samples > 1:
        return float(glove.time_s[-1] - glove.time_s[0])
    return 0.0


def check_duration(kind: str, duration_s: float, expected_duration_s: float) -> str | None:
    """'Redo: too short: ...' when the take is shorter than MIN_DURATION_FRACTION of the movement's
    suggested duration (and than MIN_DURATION_S, when that is below the suggestion), else None."""
    need = MIN_DURATION_FRACTION * float(expected_duration_s)
    need = max(need, min(MIN_DURATION_S.get(kind, 0.0), float(expected_duration_s)))
    if duration_s >= need:
        return None
    return (f"Redo: too short: {duration_s:.1f} s of the {expected_duration_s:g} s this movement needs. "
            f"Record until the progress bar is full (at least {need:.0f} s).")


def check_glove(kind: str, glove, angle_ranges: dict | None = None, judge_flat: bool = True,
                broken=()) -> tuple[list, dict]:
    """Glove findings of a take -> (failure messages, figures {"glove_range_counts": {sensor: counts},
    "glove_at_limit_pct": {sensor: %}}). A sensor at a limit (0 or 4095 counts) in more than 5 % of the
    samples fails; a sensor the movement should move (its angle in MOVEMENT_ANGLES) whose 2-98 % range
    stays below GLOVE_FLAT_COUNTS fails, but only where its angle did move (angle_ranges {column: deg}
    from the markers, when known) so a lazy movement is not blamed on the glove. Sensors in `broken` (the
    session's glove.broken_sensors) are not judged."""
    fails, rng, lim = [], {}, {}
    raw = np.asarray(glove.raw, float)
    lo, hi = GLOVE_LIMITS
    for j, s in enumerate(glove.sensors):
        if s in broken:
            continue
        v = raw[:, j][np.isfinite(raw[:, j])]
        if v.size < 5:
            continue
        p2, p98 = np.percentile(v, [2, 98])
        rng[s] = float(p98 - p2)
        lim[s] = 100.0 * float(((v <= lo) | (v >= hi)).mean())
    at_limit = [s for s, p in lim.items() if p > 100 * GLOVE_AT_LIMIT_SHARE]
    if at_limit:
        fails.append("Redo: the glove's " + join_names(
            f"{sensor_name(s)} ({lim[s]:.0f}% of the readings at its limit)" for s in at_limit)
            + ": the sensor is pinched, bent too far in the glove, or damaged. Re-seat the glove and run "
              "the glove check again.")
    want = {ANGLE_SENSOR[c]: c for c in MOVEMENT_ANGLES.get(kind, ()) if ANGLE_SENSOR.get(c)} if judge_flat else {}
    flat = []
    for s, col in want.items():
        if s not in rng or s in at_limit or rng[s] >= GLOVE_FLAT_COUNTS:
            continue
        moved = None if angle_ranges is None else angle_ranges.get(col)
        if angle_ranges is not None and not (moved is not None and np.isfinite(moved) and moved >= 20.0):
            continue
        flat.append(f"{sensor_name(s)} (changed {rng[s]:.0f} counts" +
                    (f" while the {angle_name(col)} moved {moved:.0f}°)" if moved is not None else ")"))
    if flat:
        fails.append("Redo: the glove did not follow the movement: " + join_names(flat)
                     + ". Check that the glove sits snugly on that finger and run the glove check again.")
    return fails, {"glove_range_counts": rng, "glove_at_limit_pct": lim}


def check_trial(kind: str, markers, angles=None, glove=None, expected_duration_s: float | None = None,
                broken_sensors=(), labels=None, live=None, live_untrusted=None) -> QualityReport:
    """Judge one trial of `kind` (a TRIAL_KINDS name) from its markers, (optionally) its angles and glove
    data, and the duration the protocol suggests for it. broken_sensors (names, e.g. the session's
    glove.broken_sensors): left out of the glove's judgement, and said so. labels: the marker labels the
    session has (the method's set, or the reduced one the operator agreed to); None = every label the
    kind needs. live: the take's live angles as the operator saw them (AngleTable), live_untrusted {column:
    why not shown}: judged by `check_live_angles` into report.live (they do not fail the take: its files
    hold what is needed; they say what the view got wrong)."""
    check_choice(kind, RULES, what="kind ")
    needed, ranges, still = RULES[kind]
    if labels is not None:
        needed = tuple(lab for lab in needed if lab in set(labels))
    msgs, fails = [], []
    duration = take_duration_s(markers, glove)
    too_short = None if expected_duration_s is None else check_duration(kind, duration, expected_duration_s)
    if too_short:
        fails.append(too_short)
    missing = {}
    for lab in needed:
        pts = markers.get(lab)
        missing[lab] = 100.0 * float((~np.isfinite(pts).all(axis=1)).mean()) if markers.n_frames else 100.0
    absent = [lab for lab, p in missing.items() if p >= 100.0]
    gappy = [lab for lab, p in missing.items() if MAX_MISSING_PCT < p < 100.0]
    if absent:
        fails.append(f"Redo: marker(s) {', '.join(absent)} were never seen; check they are on the hand and "
                     "visible to the cameras.")
    if gappy:
        fails.append("Redo: marker(s) " + ", ".join(f"{lab} ({missing[lab]:.0f}% missing)" for lab in gappy)
                     + " were hidden too often; turn the hand so the cameras see them.")
    figures = {"missing_pct": missing, "n_frames": int(markers.n_frames), "duration_s": duration}
    rng = {}
    if angles is not None:
        for cols, target, what in ranges:
            got = {c: _range(angles.column(c)) for c in cols if c in angles.columns}
            rng.update(got)
            short = [c for c, r in got.items() if np.isfinite(r) and r < target]
            if short and not too_short:
                fails.append(f"Redo: {what} further; " + ", ".join(f"{angle_name(c)} moved {got[c]:.0f}°"
                                                                    for c in short)
                             + f" (at least {target:.0f}° is needed to find the joint centres).")
        moving = [c for cols, _, _ in ranges for c in cols]
        for cols, limit, what in still:
            got = {}
            for c in cols:
                if c in angles.columns:
                    same = [m for m in moving if m.split("_")[0] == c.split("_")[0]] or moving
                    got[c] = _range(angles.column(c)[_active_frames(angles, same)])
            rng.update(got)
            moved = [c for c, r in got.items() if np.isfinite(r) and r > limit]
            if moved:
                fails.append(f"Redo: {what} during this movement, but "
                             + ", ".join(f"{angle_name(c)} moved {got[c]:.0f}°" for c in moved)
                             + f" (at most {limit:.0f}°); that would spoil the joint centres.")
        figures["range_deg"] = rng
    else:
        msgs.append("Angles not available: only the marker gaps were checked.")
    if glove is not None:
        broken = tuple(s for s in broken_sensors if s in glove.sensors)
        gf, gfig = check_glove(kind, glove, None if angles is None else _angle_ranges(angles, kind),
                               judge_flat=not too_short, broken=broken)
        fails += gf
        figures.update(gfig)
        if broken:
            msgs.append(f"{join_names(sensor_name(s) for s in broken)} left out: broken (accepted at the glove "
                        "check).")
    live_msgs = []
    if live is not None:
        live_msgs, lfig = check_live_angles(kind, live, markers.rate_hz, live_untrusted)
        figures.update(lfig)
    if not fails:
        msgs.insert(0, f"{movement_name(kind)}: good.")
    return QualityReport(not fails, tuple(fails + msgs + live_msgs), figures, tuple(live_msgs))


def _angle_ranges(angles, kind) -> dict:
    return {c: _range(angles.column(c)) for c in MOVEMENT_ANGLES.get(kind, ()) if c in angles.columns}
