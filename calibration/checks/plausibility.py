"""Plausibility checks: does the data look like the hand the session describes? Each finding is one warning
(`handcal.core.notices.Warnings`); an InputError only where nothing sensible can follow (markers off by a unit
factor, a hand whose side is unmistakably the other one).

    preflight(session, warnings) -> markers_are   every marker check below, once per session
    marker_kind(trials) -> (kind | None, evidence)  joint centres: segment lengths constant through flexion
    scale_check(static, hand_length_mm, where)      segment lengths against the stated hand size (units)
    side_check(frame, trials, side, where)          fingers must flex toward the palm in the hand frame
    knuckle_order(frame, static, where)             index, middle, ring, little from the thumb side
    identical_digits(trials)                        two digits' markers moving as one
    take_durations(session, trials)                 a take shorter than its movement needs
    glove_checks(gloves, warnings)                  a sensor that never moved or sits at its limit
    flag_angles(table, trial, warnings, method)     outside the joint's range, steps faster than a hand moves
    without_flagged(table) -> (table, left out)     the flagged samples NaN: what every fit is given
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from handcal.core.errors import InputError
from handcal.core.notices import sink
from handcal.core.trial_kinds import MIN_DURATION_S
from handcal.hand_model.angles import RELATIVE_ABAD
from handcal.hand_model.digits import FINGERS, FINGER_NUMBER
from handcal.hand_model.marker_labels import FINGER_CHAIN, FINGER_LABELS, THUMB_CHAIN, THUMB_LABELS

CHECK_FRAMES = 2000            # the checks of a take look at most at this many frames, evenly spread


def _strided(n: int, at_most: int = CHECK_FRAMES) -> slice:
    return slice(None, None, max(1, -(-n // at_most)))

# ---- marker kind
JOINT_CENTRE_SD_MM = 0.5      # segment length SD below this through >= MIN_FLEX_DEG: joint centres
SKIN_SD_MM = 1.0              # above this: skin markers
MIN_FLEX_DEG = 30.0
_CHAINS = [("CAP",) + FINGER_LABELS[f] for f in FINGERS] + [THUMB_LABELS]


def _angle(a, b):
    c = (a * b).sum(-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def _range(x) -> float:
    x = x[np.isfinite(x)]
    return float(np.percentile(x, 98) - np.percentile(x, 2)) if x.size >= 20 else 0.0


def segment_stats(trials) -> list:
    """[(segment 'A-B', length SD mm, flexion range deg)] over the movement trials, for the segments between
    successive spec labels that bent by at least MIN_FLEX_DEG at one of their ends."""
    out = []
    for chain in _CHAINS:
        for k in range(len(chain) - 1):
            a, b = chain[k], chain[k + 1]
            if a == "CAP":
                continue
            sds, flex = [], 0.0
            for m in trials:
                if not (m.has(a) and m.has(b)):
                    continue
                every = _strided(m.n_frames, 1000)
                pa, pb = m.get(a)[every], m.get(b)[every]
                length = np.linalg.norm(pb - pa, axis=1)
                if np.isfinite(length).sum() < 20:
                    continue
                bends = []
                if k >= 1 and m.has(chain[k - 1]):
                    bends.append(_range(_angle(pa - m.get(chain[k - 1])[every], pb - pa)))
                if k + 2 < len(chain) and m.has(chain[k + 2]):
                    bends.append(_range(_angle(pb - pa, m.get(chain[k + 2])[every] - pb)))
                f = max(bends) if bends else 0.0
                if f >= MIN_FLEX_DEG:
                    sds.append(float(np.nanstd(length)))
                    flex = max(flex, f)
            if sds:
                out.append((f"{a}-{b}", float(np.median(sds)), flex))
    return out


def marker_kind(trials) -> tuple[str | None, str]:
    """('joint_centres' | 'skin' | None, evidence): segment lengths constant to a fraction of a millimetre
    through flexion are joint centres; lengths that change by millimetres are skin markers (they sit above
    the joints and move over them); too little flexion or data says nothing (None)."""
    stats = segment_stats(trials)
    if len(stats) < 2:
        return None, "too little flexion between successive markers to tell"
    sd = float(np.median([s for _, s, _ in stats]))
    flex = max(f for _, _, f in stats)
    evidence = (f"the lengths between successive markers vary by {sd:.2f} mm (median SD of {len(stats)} "
                f"segments) through up to {flex:.0f} deg of flexion")
    if sd < JOINT_CENTRE_SD_MM:
        return "joint_centres", evidence
    if sd > SKIN_SD_MM:
        return "skin", evidence
    return None, evidence


def resolve_marker_kind(session, warnings=None, markers=None) -> str:
    """'skin' or 'joint_centres': the session's `tracker.markers_are`, else what the markers show
    (`marker_kind`); a warning when they contradict what the session says, or when the kind
    was found rather than stated."""
    from handcal.devices.files.session_io import load_trial_markers

    stated = session.tracker.markers_are
    trials = [t for t in session.trials if t.markers and t.kind != "static"][:4]
    try:
        found, evidence = marker_kind([markers[t.name] if markers is not None and t.name in markers
                                       else load_trial_markers(session, t) for t in trials])
    except InputError:
        found, evidence = None, ""
    if stated is None:
        if found == "joint_centres":
            if warnings is not None:
                warnings.warn(f"markers: they look like joint centres ({evidence}); treated as joint centres "
                              "(say so in session.json: tracker.markers_are: joint_centres)", topic="markers_are")
            return "joint_centres"
        return "skin"
    if found is not None and found != stated and warnings is not None:
        warnings.warn(f"markers: session.json says tracker.markers_are {stated}, but they look like "
                      f"{'joint centres' if found == 'joint_centres' else 'skin markers'} ({evidence})",
                      topic="markers_are")
    return stated


# ---- size and units
def expected_points(hand_length_mm: float, palm_width_mm: float) -> dict:
    """{label: (3,)} where the spec markers of an anthropometric (Buchholz) hand lie in the flat static pose
    (hand frame, on the bones: a few mm below real skin markers). Good for sizes, not for angles."""
    from handcal.hand_model import HandModel

    hm = HandModel.anthropometric(hand_length_mm, palm_width_mm, "right")
    out = {"CAP": np.array([0.14 * hand_length_mm, 0.0, 0.0])}
    for f, d in FINGER_NUMBER.items():
        g = hm.fingers[f]
        base = np.asarray(g.mcp, float)
        L = np.asarray(g.lengths, float)
        x = np.array([1.0, 0.0, 0.0])
        out[f"MCP{d}"] = base
        out[f"PIP{d}"] = base + L[0] * x
        out[f"DIP{d}"] = base + (L[0] + L[1]) * x
        out[f"TIP{d}"] = base + (L[0] + L[1] + L[2] - 6.0) * x
    t = hm.thumb
    c, u0, L = np.asarray(t.cmc, float), np.asarray(t.u0, float), np.asarray(t.lengths, float)
    out["CMC1"] = c + 0.15 * L[0] * u0
    out["MCP1"] = c + L[0] * u0
    out["IP1"] = c + (L[0] + L[1]) * u0
    out["TIP1"] = c + (L[0] + L[1] + L[2] - 7.0) * u0
    return out


SIZE_WARN = (0.7, 1.45)        # measured / expected hand size: outside this, a warning
SIZE_ERROR = (0.3, 3.0)        # outside this, nothing sensible follows (a unit factor, or not a hand)
_UNITS = ((1e-3, "metres", "m"), (1e-2, "centimetres", "cm"), (1e-1, "decimetres", None), (10.0, None, None),
          (1e3, None, None))


def hand_scale(static, hand_length_mm: float, palm_width_mm: float) -> tuple[float, int]:
    """(median ratio measured / expected distance over pairs of the static markers, number of pairs)."""
    exp = expected_points(hand_length_mm, palm_width_mm)
    pos = {}
    for lab in exp:
        if static.has(lab):
            p = static.get(lab)
            ok = np.isfinite(p).all(axis=1)
            if ok.sum() >= 1:
                pos[lab] = np.median(p[ok], axis=0)
    labs = list(pos)
    ratios = []
    for i, a in enumerate(labs):
        for b in labs[i + 1:]:
            e = float(np.linalg.norm(exp[a] - exp[b]))
            if e >= 30.0:
                ratios.append(float(np.linalg.norm(pos[a] - pos[b])) / e)
    return (float(np.median(ratios)) if ratios else np.nan), len(ratios)


def scale_check(static, hand_length_mm: float, palm_width_mm: float, where: str, warnings=None,
                units_stated: bool = False) -> float:
    """The static markers' size against the stated hand: an InputError when off by a unit-like factor
    (nothing sensible follows), a warning when 30-45 % off (wrong subject, wrong hand size?). -> ratio."""
    w = sink(warnings)
    ratio, n = hand_scale(static, hand_length_mm, palm_width_mm)
    if not np.isfinite(ratio) or n < 2:
        return ratio
    if not (SIZE_ERROR[0] <= ratio <= SIZE_ERROR[1]):
        factor = min(_UNITS, key=lambda u: abs(np.log10(ratio / u[0])))
        if factor[1] is not None:
            fix = (f"the file says mm but looks like {factor[1]}" if units_stated else
                   f"the file looks like {factor[1]}: set tracker.units: {factor[2]} in session.json" if factor[2]
                   else f"the file looks like {factor[1]}")
        else:
            fix = "are the markers in mm, and of this subject's hand?"
        raise InputError(where, f"the hand markers span {ratio:.3g} times what a {hand_length_mm:g} mm hand "
                                f"spans (median of {n} distances): {fix}")
    if not (SIZE_WARN[0] <= ratio <= SIZE_WARN[1]):
        w.warn(f"{Path(where).name}: the static markers span {ratio:.2f} times what the stated hand "
               f"({hand_length_mm:g} x {palm_width_mm:g} mm) would: wrong subject, or wrong hand size in "
               "session.json?", topic="size")
    return ratio


# ---- side, label order, identical digits
SIDE_MIN_MM = 30.0


def side_check(frame, trials, side: str, where: str, warnings=None, field: str = "session.json: subject.side") -> None:
    """Fingers flex toward the palm: in the hand frame the fingertips move far palmar (-z) and little dorsal.
    The opposite on every digit seen is a hand of the other side (or index and little labels swapped):
    an InputError when three or more digits say so and none disagrees, else a warning."""
    w = sink(warnings)
    zr = float(np.nanmean(frame.template_[:, 2]))
    zs: dict[str, list] = {f: [] for f in FINGER_NUMBER}
    for m in trials:
        pick = {}
        for f, d in FINGER_NUMBER.items():
            lab = next((lab for lab in (f"TIP{d}", f"DIP{d}", f"PIP{d}") if m.has(lab)
                        and np.isfinite(m.get(lab)).any()), None)
            if lab is not None:
                pick[f] = lab
        if not pick:
            continue
        sub = m.subset(list(dict.fromkeys([lab for lab in frame.labels if m.has(lab)] + list(pick.values()))))
        every = _strided(sub.n_frames, 1000)
        sub = sub.with_points(sub.points[every], sub.filled[every])
        z = frame.markers_in_hand(sub, tuple(pick.values()))[..., 2]
        for k, f in enumerate(pick):
            zs[f].append(z[:, k])
    votes = {}
    for f, parts in zs.items():
        if not parts:
            continue
        z = np.concatenate(parts)
        z = z[np.isfinite(z)]
        if z.size < 20:
            continue
        up, down = np.percentile(z, 98) - zr, zr - np.percentile(z, 2)
        if max(up, down) < SIDE_MIN_MM:
            continue
        votes[f] = "other" if up > 2 * max(down, 1.0) else "same" if down > 2 * max(up, 1.0) else None
    other = [f for f, v in votes.items() if v == "other"]
    same = [f for f, v in votes.items() if v == "same"]
    if not other:
        return
    other_side = "left" if side == "right" else "right"
    msg = (f"{side} (the session's side), but the markers look like a {other_side} hand: {', '.join(other)} "
           f"flex toward the back of the hand ({Path(where).name}); set subject.side to {other_side} (or check "
           "that the index and little finger labels are not swapped)")
    if len(other) >= 3 and not same:
        raise InputError(field, msg)
    if len(other) > len(same):
        w.warn(f"{field}: {msg}", topic="side")


def knuckle_order(frame, static, where: str, warnings=None) -> None:
    """Along each row of joints (MCP, PIP, DIP, TIP) the fingers lie index, middle, ring, little from the
    thumb's side (+y, radial) in the static pose, and the thumb radial of the index: a warning per pair
    out of order (swapped labels?)."""
    w = sink(warnings)
    rows = {j: [f"{j}{d}" for d in "2345" if static.has(f"{j}{d}")] for j in ("MCP", "PIP", "DIP", "TIP")}
    thumb = [lab for lab in THUMB_CHAIN if static.has(lab)][:1]
    index = [lab for lab in ("MCP2", "PIP2") if static.has(lab)][:1]
    every = [lab for labs in rows.values() for lab in labs] + thumb + index
    if not every:
        return
    y = dict(zip(every, frame.static_points(static, every)[:, 1]))        # one alignment of the static
    for _j, labs in rows.items():
        labs = [lab for lab in labs if np.isfinite(y[lab])]
        for a, b in zip(labs[:-1], labs[1:]):
            if y[a] < y[b] - 2.0:
                w.warn(f"{Path(where).name}: labels along the knuckles: {a} lies on the little-finger side of "
                       f"{b} ({y[b] - y[a]:.0f} mm) in the static pose (expected index, middle, ring, little "
                       "from the thumb): swapped labels?", topic="order")
    if thumb and index:
        yt, yi = y[thumb[0]], y[index[0]]
        if np.isfinite(yt) and np.isfinite(yi) and yt < yi - 2.0:
            w.warn(f"{Path(where).name}: {thumb[0]} lies on the little-finger side of {index[0]} in the static "
                   "pose (expected the thumb beside the index): swapped labels, or the other hand?", topic="order")


IDENTICAL_SD_MM = 0.2          # two markers whose difference varies less than this while both move
MOVED_MM = 10.0


def identical_digits(trials, warnings=None) -> None:
    """A warning for two digits whose markers move as one (the difference of their trajectories constant
    within IDENTICAL_SD_MM while each moves more than MOVED_MM): the same marker exported twice?"""
    w = sink(warnings)
    digits = {**{f: list(FINGER_CHAIN[f]) for f in FINGERS}, "thumb": list(THUMB_CHAIN)}
    for m in trials:
        labs = [(dg, lab) for dg, ls in digits.items() for lab in ls if m.has(lab)]
        if len(labs) < 2:
            continue
        p = np.stack([m.get(lab) for _, lab in labs], axis=1)[_strided(m.n_frames, 500)]    # (N, K, 3)
        ok = np.isfinite(p).all(axis=2)
        both = ok[:, :, None] & ok[:, None, :]                                          # (N, K, K)
        cnt = both.sum(0)
        z = np.where(ok[..., None], p, 0.0)
        d = z[:, :, None, :] - z[:, None, :, :]                                         # (N, K, K, 3)
        bw = both[..., None]
        mean = (d * bw).sum(0) / np.maximum(cnt, 1)[..., None]
        sd = np.sqrt((((d - mean) * bw) ** 2).sum(0).sum(-1) / np.maximum(cnt, 1))
        n_ok = np.maximum(ok.sum(0), 1)[:, None]
        mu = z.sum(0) / n_ok
        moved = np.sqrt(((np.where(ok[..., None], p - mu, 0.0) ** 2).sum(0) / n_ok).sum(-1))   # (K,)
        dg = np.array([g for g, _ in labs])
        hit = ((cnt >= 20) & (sd < IDENTICAL_SD_MM) & (dg[:, None] != dg[None, :])
               & (np.minimum(moved[:, None], moved[None, :]) > MOVED_MM))
        for a, b in zip(*np.nonzero(np.triu(hit, 1))):
            w.warn(f"{Path(m.source).name}: {labs[a][1]} and {labs[b][1]} move identically ({dg[a]} and {dg[b]}: "
                   f"their difference varies by {sd[a, b]:.2f} mm): the same marker exported twice?",
                   topic="identical")


# ---- durations


def take_durations(session, trials: dict, warnings=None) -> None:
    """A warning per take shorter than its movement needs (a static pose 1 s, a movement 4 s: two slow
    cycles). trials {name: MarkerData}."""
    w = sink(warnings)
    for t in session.trials:
        m = trials.get(t.name)
        if m is None:
            continue
        dur = m.n_frames / m.rate_hz
        need = MIN_DURATION_S.get(t.kind, 0.0)
        if dur < need:
            w.warn(f"{t.name}: the take lasts {dur:.1f} s, shorter than a {t.kind} movement needs "
                   f"({need:g} s)", topic="duration")


# ---- glove
GLOVE_LIMITS = (0.0, 4095.0)   # 12-bit counts (docs/glove-5dt.md)
# a sensor whose counts' `moved_span` (1-99 %) over the calibration takes is narrower than this never moved: a
# step or two of the A/D's usable resolution (`glove_check.DEAD_RANGE_COUNTS` is 12 on a live check); the warning
# below and the verdict's red (`verdict._judge`) read it alike
STILL_COUNTS = 8.0
AT_LIMIT_SHARE = 0.05
MOVED_PERCENTILES = (1.0, 99.0)


def moved_span(counts) -> tuple[float, float]:
    """(lo, hi) counts: how far a sensor's counts moved, the MOVED_PERCENTILES of its finite counts (any
    shape), so that a spike or a few glitched samples do not make a flat sensor look moved as min-max would;
    (nan, nan) when none is finite."""
    x = np.asarray(counts, float).ravel()
    x = x[np.isfinite(x)]
    if not x.size:
        return float("nan"), float("nan")
    lo, hi = np.percentile(x, MOVED_PERCENTILES)
    return float(lo), float(hi)


def glove_checks(gloves: dict, warnings=None, limits=GLOVE_LIMITS, skip=()) -> None:
    """gloves {trial: GloveData} (the calibration takes): a warning per sensor that never moved over all of
    them, or sits at its limit in more than 5 % of the samples; sensors in `skip` (known to be broken) are
    not judged."""
    w = sink(warnings)
    if not gloves:
        return
    sensors = [s for s in dict.fromkeys(s for g in gloves.values() for s in g.sensors) if s not in set(skip)]
    for s in sensors:
        x = np.concatenate([g.column(s) for g in gloves.values() if s in g.sensors])
        x = x[np.isfinite(x)]
        if x.size < 10:
            continue
        lo, hi = moved_span(x)
        if hi - lo < STILL_COUNTS:     # "glove ring_near": its plain name ("Ring MCP sensor") says "sensor"
            w.warn(f"glove {s}: never moved in the calibration takes (raw {lo:.0f}-{hi:.0f}): is it "
                   "connected, and did that joint move?", topic="glove")
        for lim, what in ((limits[0], "lower"), (limits[1], "upper")):
            share = float(np.mean(np.abs(x - lim) < 0.5))
            if share > AT_LIMIT_SHARE:
                w.warn(f"glove {s}: sits at its {what} limit ({lim:.0f}) in {100 * share:.0f} % of the "
                       "samples (saturated: the angles there are unknown)", topic="glove", fraction=share)


# ---- angles
ROM_DEG = {"mcp_abad": (-40.0, 40.0), "mcp_fe": (-45.0, 110.0), "pip_fe": (-30.0, 130.0),
           "dip_fe": (-30.0, 100.0), "thumb_cmc_fe": (-60.0, 80.0), "thumb_cmc_abad": (-60.0, 80.0),
           "thumb_mcp_fe": (-40.0, 100.0), "thumb_ip_fe": (-40.0, 110.0), "relative_abad": (-50.0, 50.0)}
MAX_SPEED_DEG_S = 1500.0       # no finger joint turns faster (fast tapping peaks at about 1000-1500 deg/s)
MIN_STEP_DEG = 5.0


def rom_of(column: str) -> tuple[float, float]:
    if column in RELATIVE_ABAD:
        return ROM_DEG["relative_abad"]
    if column.startswith("thumb_"):
        return ROM_DEG[column]
    return ROM_DEG[column.split("_", 1)[1]]


def flag_angles(table, trial: str, warnings=None, method: str = ""):
    """The table with `flags` set where a value lies outside its joint's range of motion (relative to the
    zero pose, `ROM_DEG`) or follows a frame-to-frame step faster than MAX_SPEED_DEG_S; values are kept. One
    warning per column and kind."""
    from handcal.calibration.angles.angle_table import AngleTable

    w = sink(warnings)
    v = table.values
    flags = np.zeros(v.shape, bool)
    t = table.time_s
    dt = np.diff(t) if t.size > 1 else np.zeros(0)
    step_lim = np.maximum(MAX_SPEED_DEG_S * dt, MIN_STEP_DEG)
    pre = f"{trial}: {method}: " if method else f"{trial}: "
    ranges, steps = [], []
    for j, col in enumerate(table.columns):
        lo, hi = rom_of(col)
        x = v[:, j]
        fin = np.isfinite(x)
        if not fin.any():
            continue
        out = fin & ((x < lo) | (x > hi))
        if out.any():
            ranges.append((col, int(out.sum()), float(out.sum() / fin.sum()), lo, hi, np.nanmin(x), np.nanmax(x)))
        fast = np.zeros(x.size, bool)
        if x.size > 1:
            d = np.abs(np.diff(x))
            fast[1:] = np.isfinite(d) & (d > step_lim)
        if fast.any():
            steps.append((col, int(fast.sum()), float(np.nanmax(np.abs(np.diff(x))[fast[1:]])),
                          float(fast.sum() / fin.sum())))
        flags[:, j] = out | fast
    for col, k, share, lo, hi, mn, mx in ranges:
        pct = f"{100 * share:.1f} %" if share >= 0.0005 else "under 0.1 %"      # never "0.0 %"
        w.warn(f"{pre}{col}: {k} sample{'s' if k != 1 else ''} ({pct}) outside the joint's range {lo:g} to {hi:g} deg "
               f"(from {mn:.0f} to {mx:.0f}): flagged, left out of every fit (kept in the angle tables)",
               topic="range", fraction=share)
    if steps:
        cols = ", ".join(f"{c} ({k})" for c, k, _, _ in steps)
        w.warn(f"{pre}{sum(k for _, k, _, _ in steps)} frame-to-frame steps faster than a hand moves in {cols} "
               f"(up to {max(b for _, _, b, _ in steps):.0f} deg in one frame; limit {MAX_SPEED_DEG_S:g} deg/s): "
               "flagged, left out of every fit (kept in the angle tables)", topic="speed", fraction=max(f for *_, f in steps))
    return AngleTable(table.time_s, table.columns, table.values, table.filled_fraction, table.filled, flags)


def without_flagged(table):
    """(the table with every flagged sample NaN, (C,) int how many finite samples per column that left out).
    A table not yet checked is checked first (`flag_angles`, silently). No fit uses a flagged sample."""
    from handcal.calibration.angles.angle_table import AngleTable

    if table.flags is None:
        table = flag_angles(table, "", None)
    drop = table.flags & np.isfinite(table.values)
    vals = np.where(table.flags, np.nan, table.values)
    return (AngleTable(table.time_s, table.columns, vals, table.filled_fraction, table.filled, table.flags),
            drop.sum(axis=0))


# ---- the session, once
def preflight(session, warnings=None, markers=None) -> str:
    """Every marker check, once per session, before anything is fitted: units and size (InputError when off
    by a unit factor), the kind of markers (-> 'skin' | 'joint_centres'), the hand frame, the side
    (InputError when unmistakably the other), label order, identical digits, take durations."""
    from handcal.calibration.personalised.hand_frame import DorsumFrame
    from handcal.devices.files.session_io import load_trial_markers

    w = sink(warnings)
    statics = [t for t in session.of_kind("static") if t.markers]
    if not statics:
        return session.tracker.markers_are or "skin"
    loaded = {}
    for t in session.trials:
        if t.markers:
            loaded[t.name] = markers[t.name] if markers is not None and t.name in markers else \
                load_trial_markers(session, t, w)
    sub = session.subject
    flip = (lambda m: m.mirrored()) if sub.side == "left" else (lambda m: m)
    static = flip(loaded[statics[0].name])
    where = static.source or statics[0].name
    scale_check(static, sub.hand_length_mm, sub.palm_width_mm, where, w,
                units_stated=bool(static.extra.get("units_stated")))
    kind = resolve_marker_kind(session, w, loaded)
    frame = DorsumFrame.fit(static, sub.hand_length_mm, 0.0 if kind == "joint_centres" else 11.0)
    if frame.used_:
        w.note(f"{Path(where).name}: {frame.describe()}", topic="frame")
    # validation takes repeat the calibration movements: the side and duplicate checks look at the others
    fitted = {name: m for name, m in loaded.items() if not session.trial(name).validation}
    moving = [flip(m) for name, m in fitted.items() if session.trial(name).kind != "static"]
    field = f"{Path(session.path) / 'session.json' if session.path is not None else 'session.json'}: subject.side"
    side_check(frame, moving or [static], sub.side, where, w, field)
    knuckle_order(frame, static, where, w)
    identical_digits(list(fitted.values()) or list(loaded.values()), w)
    take_durations(session, loaded, w)
    return kind
