"""Reference joint angles (the paper's section 2.3) from the joint centres of every frame, `docs/angles.md`
definitions, relative to the static trial. Radians inside; the AngleTable is in degrees. MCP ab-ad is the
azimuth of the finger's flexion plane (= that of MCP->PIP, and still defined when the proximal phalanx points
nearly straight down), MCP f-e its in-plane elevation.

    reference_trial(markers, personalised, static, modes=None) -> AngleTable
    raw_angles(tracks, ring_mcp) -> {column: (N,) rad}   (absolute, before the static is subtracted)

A digit whose chain cannot be solved because its middle marker is missing from the files (`modes`
'proximal', see handcal.calibration.angles.determinacy.digit_modes) keeps the angles its proximal marker determines: a
finger's MCP angles from the direction MCP centre -> PIP marker, the thumb's CMC angles from CMC centre ->
MCP1 marker (relative to static, so the marker's constant offset from the bone cancels); its other angles
are NaN. Which frames each column may have is `handcal.calibration.angles.determinacy`'s to say.
"""
from __future__ import annotations

import numpy as np

from handcal.calibration.angles.angle_table import AngleTable
from handcal.calibration.personalised.joint_centres import digit_tracks
from handcal.hand_model.angles import ANGLE_COLUMNS, RELATIVE_ABAD, THUMB_COLUMNS, finger_columns
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.geometry import normalise
from handcal.hand_model.marker_labels import DIGIT_LABELS, FINGER_LABELS, THUMB_LABELS

CMC_P_PALMAR_MM = 20.0      # P = ring MCP centre - 20 mm along n (docs/angles.md, after Kramer)
Z = np.array([0.0, 0.0, 1.0])


def thumb_cmc_angles(u, u0, cmc, ring_mcp):
    """(a, b) rad (N,) with u = R(e_fe, a) R(e_ab, b) u0 (docs/angles.md): a flexion, b adduction."""
    p = np.asarray(ring_mcp, float) - CMC_P_PALMAR_MM * Z
    e_fe = normalise(np.asarray(cmc, float) - p)
    u0 = normalise(np.asarray(u0, float))
    e_ab = normalise(np.cross(e_fe, u0))
    e3 = np.cross(e_fe, e_ab)
    u = normalise(u)
    b = np.arccos(np.clip(u @ e_fe, -1, 1)) - np.arccos(np.clip(u0 @ e_fe, -1, 1))
    a = np.arctan2(u @ e_ab, -(u @ e3))
    return a, b


def raw_angles(tracks: dict, ring_mcp, cmc=None, u0=None) -> dict:
    """{column: (N,) rad} absolute angles from the digit tracks; the thumb CMC pair needs u0 (static
    metacarpal direction; when None it is left NaN and filled by `reference_trial` from the static)."""
    out = {}
    for f in FINGERS:
        tr = tracks[f]
        u1 = tr.centres[:, 1] - tr.centres[:, 0]
        cols = finger_columns(f)
        out["_estimated_" + f] = tr.estimated
        # the finger moves in its flexion plane: the azimuth of the proximal phalanx is the plane's (read from
        # its axis, so it stays defined when the phalanx points nearly straight down), its elevation the
        # in-plane angle from the palm plane
        out[cols[0]] = np.where(np.isfinite(u1).all(1), np.arctan2(-tr.axis[:, 0], tr.axis[:, 1]), np.nan)
        out[cols[1]] = tr.phi[:, 0]
        out[cols[2]] = tr.phi[:, 1]
        out[cols[3]] = tr.phi[:, 2]
    tr = tracks["thumb"]
    u = tr.centres[:, 1] - tr.centres[:, 0]
    out["_thumb_u"] = u
    out["_estimated_thumb"] = tr.estimated
    if u0 is not None and cmc is not None:
        out["thumb_cmc_fe"], out["thumb_cmc_abad"] = thumb_cmc_angles(u, u0, cmc, ring_mcp)
    else:
        out["thumb_cmc_fe"] = out["thumb_cmc_abad"] = np.full(u.shape[0], np.nan)
    out["thumb_mcp_fe"] = tr.phi[:, 1]
    out["thumb_ip_fe"] = tr.phi[:, 2]
    return out


def _bridge(v, max_gap: int):
    """(N,) or (N,3) values linearly interpolated across interior NaN gaps of at most max_gap frames."""
    from handcal.devices.gapfill import true_runs

    v = np.array(v, float)
    bad = ~np.isfinite(v).reshape(v.shape[0], -1).all(axis=1)
    if not bad.any() or bad.all():
        return v
    starts, ends = true_runs(bad)
    ok = (starts > 0) & (ends < bad.size) & (ends - starts <= max_gap)
    if not ok.any():
        return v
    good = np.flatnonzero(~bad)
    fill = np.concatenate([np.arange(s, e) for s, e in zip(starts[ok], ends[ok])])
    flat = v.reshape(v.shape[0], -1)
    for c in range(flat.shape[1]):
        flat[fill, c] = np.interp(fill, good, flat[good, c])
    return flat.reshape(v.shape)


def proximal_angles(raw: dict, pts: dict, centres, modes: dict | None, max_gap: int = 12) -> dict:
    """Overwrite in `raw` the angles of digits in mode 'proximal' by those their proximal marker gives
    (bridged across gaps of at most `max_gap` frames, like every marker)."""
    if not modes:
        return raw
    for f in FINGERS:
        if modes.get(f) != "proximal":
            continue
        cols = finger_columns(f)
        d = _bridge(pts[FINGER_LABELS[f][1]], max_gap) - np.asarray(centres.mcp[f], float)
        raw[cols[0]] = np.arctan2(d[:, 1], d[:, 0])
        raw[cols[1]] = np.arctan2(-d[:, 2], np.hypot(d[:, 0], d[:, 1]))
        raw[cols[2]] = raw[cols[3]] = np.full(d.shape[0], np.nan)
        raw["_estimated_" + f] = None
    if modes.get("thumb") == "proximal" and centres.cmc is not None:
        u = _bridge(pts["MCP1"], max_gap) - np.asarray(centres.cmc, float)
        raw["_thumb_u"] = u
        raw["_estimated_thumb"] = None
        raw["thumb_mcp_fe"] = raw["thumb_ip_fe"] = np.full(u.shape[0], np.nan)
        raw["thumb_cmc_fe"] = raw["thumb_cmc_abad"] = np.full(u.shape[0], np.nan)
    return raw


def hand_points(markers, frame, labels) -> dict:
    """{label: (N,3)} markers in the hand frame via the dorsum pose of every frame."""
    from handcal.calibration.personalised.hand_frame import to_hand

    r, t = frame.poses(markers)
    pts = to_hand(np.stack([markers.get(lab) for lab in labels], 1), r, t)
    return {lab: pts[:, i] for i, lab in enumerate(labels)}




EXTENDED_MIN_FRAMES = 30    # an extended-finger trial counts as a zero epoch with at least this many frames


def max_gap_frames_of(markers) -> int:
    from handcal.calibration.angles.determinacy import max_gap_frames

    return max_gap_frames(markers.rate_hz)


def static_reference(static_markers, personalised, extended=(), modes=None, rest=()) -> dict:
    """{column: rad} the static pose's absolute angles (medians over its frames), plus '_thumb_u0'.

    extended: MarkerData of trials in which the protocol keeps PIP and DIP extended (`mcp_fe`, `abad`,
    non-validation). Each finger's PIP/DIP zero is then the mean of the per-trial medians (static, each of
    these and each resting take below), so the slow skin drift of several epochs averages instead of the
    static trial's alone. The thumb's zero (MCP, IP and the metacarpal direction '_thumb_u0') averages the
    same way over the epochs in which the thumb was seen resting near the static pose (`_thumb_rest_zero`).

    rest: MarkerData of takes in which the protocol leaves the fingers alone (`FINGER_REST_KINDS`: a closing
    static take, the thumb's takes): each finger's MCP f-e zero is the mean of the static's median and those
    of the takes in which that finger was seen resting near the static pose (`_finger_rest_zero`); their PIP
    and DIP medians (`_finger_rest_medians`) join the PIP/DIP zero's epochs. "Extended" while the MCP flexes
    or spreads is a few degrees of PIP flexion (0-3 deg in the simulator), which the zero takes for the
    straight finger: with the static and the two extended takes alone the reference PIP read 1.0-1.1 deg low
    at rest; the resting takes dilute that and average more drift (`docs/error-budget.md`, "The PIP/DIP zero
    traced").

    '_zero_se': {column: rad} each averaged zero's standard error (`zero_standard_errors`: the spread of the
    epochs' medians it averages, pooled over the four fingers for a finger column, over sqrt(their number); the
    thumb CMC's of its epochs' metacarpal directions as CMC angles), what the glove's zero weighs the target's
    level by (`glove.fit.pinned_to_zero`); '_zero_epochs': {column: [rad]} those epochs' values (the static's
    first)."""
    raw = _raw_of_takes([static_markers], personalised, modes)[0]
    ref = {k: float(np.nanmedian(v)) if np.isfinite(v).any() else np.nan
           for k, v in raw.items() if not k.startswith("_")}
    u = raw["_thumb_u"]
    ref["_thumb_u0"] = normalise(np.nanmedian(u, axis=0)) if np.isfinite(u).all(1).any() else np.full(3, np.nan)
    pipdip = [col for f in FINGERS for col in finger_columns(f)[2:4]]
    epochs = {col: [ref[col]] for col in pipdip if np.isfinite(ref[col])}
    extended_raw = _raw_of_takes(extended, personalised, modes)
    for r in extended_raw:
        for col in epochs:
            v = r[col][np.isfinite(r[col])]
            if v.size >= EXTENDED_MIN_FRAMES:
                epochs[col].append(float(np.median(v)))
    rest_raw = _raw_of_takes(rest, personalised, modes)
    mcp = _finger_rest_zero(ref, rest_raw)
    rest_meds = _finger_rest_medians(ref, rest_raw)
    for col, meds in rest_meds.items():
        if col in epochs:
            epochs[col] += meds
    for col, meds in epochs.items():
        ref[col] = float(np.mean(meds))
    rates = [m.rate_hz for m in extended]
    spread = dict(epochs)
    spread.update({col: [ref[col]] + meds for col, meds in rest_meds.items() if col.endswith("_mcp_fe")})
    thumb_meds, dirs = _thumb_rest_epochs(ref, extended_raw, rates)
    spread.update(thumb_meds)
    if len(dirs) > 1:           # each resting epoch's metacarpal direction as CMC angles from their mean
        c, u0 = personalised.centres, normalise(np.mean(dirs, axis=0))
        ab = np.stack(thumb_cmc_angles(np.asarray(dirs), u0, c.cmc, c.mcp["ring"]), 1)    # (epochs, 2)
        ab -= np.stack(thumb_cmc_angles(u0[None], u0, c.cmc, c.mcp["ring"]), 1)
        ab = np.angle(np.exp(1j * ab))
        spread["thumb_cmc_fe"], spread["thumb_cmc_abad"] = list(ab[:, 0]), list(ab[:, 1])
    ref["_zero_epochs"] = {col: [float(x) for x in v] for col, v in spread.items()}
    ref["_zero_se"] = zero_standard_errors(ref["_zero_epochs"])
    return ref | _thumb_rest_zero(ref, extended_raw, rates) | mcp


def zero_standard_errors(epochs: dict, pool: bool = True) -> dict:
    """{column: rad} the standard error of each zero averaged over its epochs ({column: [rad]} `static_reference`'s
    '_zero_epochs'): s / sqrt(n), s the sd of the column's n epoch values; NaN when s is not measured.

    pool: a finger column's s is pooled over the four fingers' columns of its kind (MCP f-e, PIP, DIP: the sum of
    their squared deviations from their own means over the sum of their n - 1), so a finger with one epoch gets
    one too. The epochs' spread is their markers' skin drift, the same mechanism on every finger: from 2-4 epochs a
    finger's own s has 1-3 degrees of freedom and comes out near 0 often enough to make its zero look exact (on
    the MCP f-e, four epochs, four held-out simulated subjects: 0.06-0.08 deg in 6 of 32 columns; `docs/
    benchmarks.md`, "The glove zero weight's uncertainties checked"). The thumb's columns keep their own s."""
    out = {col: float(np.std(v, ddof=1) / np.sqrt(len(v))) if len(v) > 1 else float("nan")
           for col, v in epochs.items()}
    if not pool:
        return out
    for kind in ("_mcp_fe", "_pip_fe", "_dip_fe"):
        cols = [f + kind for f in FINGERS if len(epochs.get(f + kind, ())) > 0]
        ss = sum(float(np.sum((np.asarray(epochs[c]) - np.mean(epochs[c])) ** 2)) for c in cols)
        dof = sum(len(epochs[c]) - 1 for c in cols)
        if dof > 0:
            out.update({c: float(np.sqrt(ss / dof / len(epochs[c]))) for c in cols})
    return out


THUMB_REST_STEP_S = 0.5        # a thumb epoch rests if its MCP and IP change little over this time (s):
THUMB_REST_STEP_RATIO = 3.0    # ... by at most this times their frame-to-frame change (90th percentiles of |change|)
THUMB_REST_STEP_DEG = 4.0      # ... or at most this
THUMB_REST_NEAR_DEG = 12.0     # ... and their medians lie within this of the static's (else it was held elsewhere)
THUMB_REST_U_NEAR_DEG = 8.0    # the metacarpal rests if its direction turns as slowly as MCP and IP must change, from a
                               # median within this of the static's


def _thumb_rest_zero(ref: dict, extended_raw: list, rates_hz=None) -> dict:
    """The thumb's zero averaged over its resting epochs: {'thumb_mcp_fe', 'thumb_ip_fe': rad, '_thumb_u0':
    (3,) unit} (only the keys that have at least one resting epoch besides the static; else {}).

    Over a take the thumb's markers drift by about a millimetre each, independently and slowly, so the
    static take's readings carry that take's drift: its MCP and IP zero is off by 1-3 deg (7 deg on a child's
    hand, seed 0 of benchmarks/accuracy_levels.py), and every other take inherits it. Where the thumb rests in
    a take that holds the fingers extended (mcp_fe, abad: still, straight, near the static pose), that take's
    median is another sample of the same zero under another drift: the zero is the mean of the static's and
    theirs, as for the fingers' PIP/DIP. MCP and IP count together (a drifting IP1 marker moves both, in
    opposite senses); the metacarpal direction separately (abad moves the CMC but leaves MCP and IP
    straight). extended_raw: the raw angles (`raw_angles`, masked) of each extended take; rates_hz: their frame
    rates (None: 60 Hz each).

    Resting is told from the readings' speed, not their spread: the drift (0.01-0.12 Hz) spreads a resting
    thumb's IP by 4-20 deg over a take (more at the noisy level, and more than any fixed bound that still
    refuses a moving thumb), yet moves it by about the tracker's frame-to-frame jitter within
    THUMB_REST_STEP_S (0.5 s); a flexing thumb moves 20-60 deg in that time. So a take rests if
    its MCP and IP change within that time by no more than THUMB_REST_STEP_RATIO times their own
    frame-to-frame change (the take's jitter, whatever the level), or THUMB_REST_STEP_DEG (a noise-free
    reading), and their medians lie near the static's (a thumb held still but bent is no sample of the zero)."""
    meds, dirs = _thumb_rest_epochs(ref, extended_raw, rates_hz)
    out = {}
    if len(meds.get("thumb_mcp_fe", ())) > 1:
        out.update({c: float(np.mean(v)) for c, v in meds.items()})
    if len(dirs) > 1:
        out["_thumb_u0"] = normalise(np.mean(dirs, axis=0))
    return out


def _thumb_rest_epochs(ref: dict, extended_raw: list, rates_hz=None) -> tuple:
    """The thumb's zero epochs (`_thumb_rest_zero`): ({'thumb_mcp_fe', 'thumb_ip_fe': [rad]} the static's medians
    and those of the resting takes ({} when the static's are not finite), [(3,) unit] the static's metacarpal
    direction and the resting takes' ([] when the static's is not finite))."""
    out = {}
    cols = ("thumb_mcp_fe", "thumb_ip_fe")
    rates = [60.0] * len(extended_raw) if rates_hz is None else rates_hz
    if all(np.isfinite(ref.get(c, np.nan)) for c in cols):
        meds = [[ref[c] for c in cols]]
        for r, rate in zip(extended_raw, rates):
            v = np.stack([r[c] for c in cols], 1)                # (frames, 2), NaN where unseen: gaps keep their time
            seen = np.isfinite(v).all(1)
            if seen.sum() < EXTENDED_MIN_FRAMES:
                continue
            med = np.median(v[seen], axis=0)
            if _changes_slowly(v, rate, lambda a, b: np.rad2deg(np.abs(a - b))) and \
                    (np.rad2deg(np.abs(med - meds[0])) <= THUMB_REST_NEAR_DEG).all():
                meds.append(list(med))
        out = {c: [float(m[k]) for m in meds] for k, c in enumerate(cols)}
    u0 = np.asarray(ref.get("_thumb_u0", np.full(3, np.nan)), float)
    if np.isfinite(u0).all():
        dirs = [u0]
        turn = lambda a, b: np.rad2deg(np.arccos(np.clip(np.sum(a * b, axis=1, keepdims=True), -1.0, 1.0)))
        for r, rate in zip(extended_raw, rates):
            u = np.asarray(r["_thumb_u"], float)                 # (frames, 3), NaN where unseen: gaps keep their time
            seen = np.isfinite(u).all(1)
            if seen.sum() < EXTENDED_MIN_FRAMES:
                continue
            u = u / np.linalg.norm(u, axis=1, keepdims=True)
            med = normalise(np.median(u[seen], axis=0))
            if _changes_slowly(u, rate, turn) and np.rad2deg(np.arccos(np.clip(med @ u0, -1, 1))) <= THUMB_REST_U_NEAR_DEG:
                dirs.append(med)
    else:
        dirs = []
    return out, dirs


def _changes_slowly(x, rate_hz: float, change) -> bool:
    """Whether a reading x (frames, k) moves over THUMB_REST_STEP_S by no more than THUMB_REST_STEP_RATIO times
    its own frame-to-frame change or THUMB_REST_STEP_DEG (90th percentiles, per column of `change`); change(a, b)
    -> (n, m) deg between rows a and b. NaN rows are unseen frames, so a gap keeps its time; False with fewer
    than two changes of either kind."""
    w = int(min(max(1, round(THUMB_REST_STEP_S * float(rate_hz))), x.shape[0] - 1))
    steps, diffs = change(x[w:], x[:-w]), change(x[1:], x[:-1])
    steps, diffs = steps[np.isfinite(steps).all(1)], diffs[np.isfinite(diffs).all(1)]
    if steps.shape[0] < 2 or diffs.shape[0] < 2:
        return False
    step, jitter = np.percentile(steps, 90, axis=0), np.percentile(diffs, 90, axis=0)
    return bool((step <= np.maximum(THUMB_REST_STEP_RATIO * jitter, THUMB_REST_STEP_DEG)).all())


FINGER_REST_SPREAD_DEG = 5.0   # a finger rests in a take if its MCP f-e (10th-90th percentile) moves less than this,
FINGER_REST_NEAR_DEG = 5.0     # ... its median lies within this of the static's (else it was held elsewhere)
FINGER_REST_PIP_NEAR_DEG = 12.0  # ... and its PIP's median within this of the static's (not curled; PIP reads noisier)


def _raw_of_takes(takes, personalised, modes) -> list:
    """The raw angles (`raw_angles` with the proximal ones, masked) of each take in `takes` (MarkerData)."""
    c = personalised.centres
    out = []
    for m in takes:
        p = hand_points(m, personalised.frame, DIGIT_LABELS)
        tr = digit_tracks(c, p, m.n_frames, max_gap_frames_of(m), m.rate_hz)
        out.append(_masked(proximal_angles(raw_angles(tr, c.mcp["ring"]), p, c, modes, max_gap_frames_of(m)), m, modes))
    return out


def _finger_rest_zero(ref: dict, rest_raw: list) -> dict:
    """Each finger's MCP f-e zero averaged over its resting takes: {'<finger>_mcp_fe': rad} (only the fingers
    seen resting in at least one take besides the static; else {}); see `_finger_rest_medians`."""
    return {col: float(np.mean([ref[col]] + meds)) for col, meds in _finger_rest_medians(ref, rest_raw).items()
            if col.endswith("_mcp_fe") and meds}


def _finger_rest_medians(ref: dict, rest_raw: list) -> dict:
    """{'<finger>_mcp_fe' | '_pip_fe' | '_dip_fe': [rad]} each finger's medians over the takes in which it
    rests (each column over the frames that have it, at least EXTENDED_MIN_FRAMES; the static's not among
    them; only the fingers whose static MCP f-e and PIP are finite).

    The MCP f-e is the elevation of the proximal phalanx, read from the PIP marker 30-50 mm from the MCP
    centre: a millimetre of drift of that marker over the bone turns it by 1-2 deg, and the static take's
    drift is inherited by every take through the zero (`docs/error-budget.md`, "MCP f-e traced"). Where the
    finger rests in a take that leaves it alone (a closing static, the thumb's takes: still, near the static
    pose: its MCP f-e still, its PIP near the static's), that take's median is another sample of the same zero under another
    drift: the zero is the mean of the static's and theirs. rest_raw: the raw angles of each such take."""
    out = {}
    for f in FINGERS:
        cols = finger_columns(f)
        mcp, pip, dip = cols[1], cols[2], cols[3]
        if not (np.isfinite(ref.get(mcp, np.nan)) and np.isfinite(ref.get(pip, np.nan))):
            continue
        meds = {mcp: [], pip: [], dip: []}
        for r in rest_raw:
            v = np.stack([r[mcp], r[pip]], 1)
            v = v[np.isfinite(v).all(1)]
            if v.shape[0] < EXTENDED_MIN_FRAMES:
                continue
            spread = np.rad2deg(np.percentile(v[:, 0], 90) - np.percentile(v[:, 0], 10))
            near = np.rad2deg(np.abs(np.median(v, axis=0) - [ref[mcp], ref[pip]]))
            if spread <= FINGER_REST_SPREAD_DEG and near[0] <= FINGER_REST_NEAR_DEG and \
                    near[1] <= FINGER_REST_PIP_NEAR_DEG:
                meds[mcp].append(float(np.median(v[:, 0])))
                for col in (pip, dip):
                    x = r[col][np.isfinite(r[col])]
                    if x.size >= EXTENDED_MIN_FRAMES:
                        meds[col].append(float(np.median(x)))
        out.update(meds)
    return out


def input_labels(column: str) -> tuple:
    """Marker labels a column rests on (for the filled fraction)."""
    for f in FINGERS:
        if column.startswith(f + "_") and column in finger_columns(f):
            return FINGER_LABELS[f][1:]
    if column in THUMB_COLUMNS:
        return THUMB_LABELS[1:]
    for col, (f1, f2) in zip(RELATIVE_ABAD, zip(FINGERS[:-1], FINGERS[1:])):
        if column == col:
            return FINGER_LABELS[f1][1:] + FINGER_LABELS[f2][1:]
    return ()


def filled_fractions(markers, columns, valid, estimated=None) -> np.ndarray:
    """(C,) share of frames whose inputs rest on gap-filled samples (of the frames with a value).
    estimated {digit: (N,) bool}: frames whose markers were incomplete and whose angles were carried across
    the gap by the reference method (they count as filled)."""
    out = np.zeros(len(columns))
    est = estimated or {}
    for i, col in enumerate(columns):
        labs = [lab for lab in input_labels(col) if markers.has(lab)]
        if not labs:
            continue
        fl = np.stack([markers.filled[:, markers.index(lab)] for lab in labs], 1).any(1)
        for d, e in est.items():
            if col.startswith(d + "_") or (col in RELATIVE_ABAD and d in col.split("_")[:2]):
                fl = fl | e
        v = valid[:, i]
        out[i] = float(fl[v].mean()) if v.any() else 0.0
    return out


def assemble(raw: dict, static: dict, time_s, markers) -> AngleTable:
    """Relative-to-static AngleTable (degrees) with the relative ab-ad columns."""
    rel = {}
    for col in ANGLE_COLUMNS:
        if col in RELATIVE_ABAD:
            continue
        v = raw[col]
        s = static.get(col, np.nan)
        if col in ("thumb_cmc_fe", "thumb_cmc_abad"):
            s = 0.0                    # already relative to the static metacarpal direction
        with np.errstate(invalid="ignore"):
            d = v - s
        if col.endswith("_mcp_abad"):
            d = (d + np.pi) % (2 * np.pi) - np.pi
        rel[col] = np.rad2deg(d)
    for col, (f1, f2) in zip(RELATIVE_ABAD, zip(FINGERS[:-1], FINGERS[1:])):
        rel[col] = rel[f"{f1}_mcp_abad"] - rel[f"{f2}_mcp_abad"]
    values = np.stack([rel[c] for c in ANGLE_COLUMNS], 1)
    est = {k[len("_estimated_"):]: v for k, v in raw.items() if k.startswith("_estimated_") and v is not None}
    ff = filled_fractions(markers, ANGLE_COLUMNS, np.isfinite(values), est)
    return AngleTable(np.asarray(time_s, float), ANGLE_COLUMNS, values, ff)


def _masked(raw: dict, markers, modes) -> dict:
    """raw angles NaN where their markers do not determine them (handcal.calibration.angles.determinacy), for the zero."""
    from handcal.calibration.angles.determinacy import availability, entry_avail, entry_labels, requirements

    reqs = requirements("reference", "skin", modes)
    av = availability(markers, sorted({lab for v in reqs.values() for lab in entry_labels(v)}), max_gap_frames_of(markers))
    ok_of = lambda labs: (np.all([entry_avail(e, av)[0] for e in labs], axis=0) if labs
                          else np.ones(markers.n_frames, bool))
    out = dict(raw)
    for col, labs in reqs.items():
        if col in out and not col.startswith("_"):
            out[col] = np.where(ok_of(labs), out[col], np.nan)
    if "_thumb_u" in out:
        out["_thumb_u"] = np.where(ok_of(reqs["thumb_cmc_fe"])[:, None], out["_thumb_u"], np.nan)
    return out


def reference_trial(markers, personalised, static: dict, modes=None) -> AngleTable:
    """AngleTable of one trial (right-hand MarkerData, mirrored already for a left hand)."""
    pts = hand_points(markers, personalised.frame, DIGIT_LABELS)
    tracks = digit_tracks(personalised.centres, pts, markers.n_frames, max_gap_frames_of(markers), markers.rate_hz)
    return angles_of_tracks(tracks, pts, markers, personalised, static, modes)


def angles_of_tracks(tracks: dict, pts: dict, markers, personalised, static: dict, modes=None) -> AngleTable:
    """AngleTable of one trial from its digits' joint-centre tracks (`digit_tracks`, or the joint fit's) and its
    hand-frame points `pts` (label -> (N, 3) mm), relative to `static` (`static_reference`)."""
    c = personalised.centres
    raw = raw_angles(tracks, c.mcp["ring"], c.cmc, static.get("_thumb_u0"))
    raw = proximal_angles(raw, pts, c, modes, max_gap_frames_of(markers))
    if modes and modes.get("thumb") == "proximal" and static.get("_thumb_u0") is not None:
        raw["thumb_cmc_fe"], raw["thumb_cmc_abad"] = thumb_cmc_angles(raw["_thumb_u"], static["_thumb_u0"], c.cmc,
                                                                      c.mcp["ring"])
    return assemble(raw, static, markers.time_s, markers)
