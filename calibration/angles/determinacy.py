"""Which markers determine which angle, and the NaN contract: an angle only where its markers are there.

    requirements(method, markers_are, modes) -> {column: labels}     the markers each column rests on
    availability(markers, labels, max_gap_frames) -> (avail, filled)  per label (N,) bool
    apply_mask(table, markers, reqs, pose_ok, max_gap_frames, estimated=None) -> (AngleTable, causes)
    report(causes_by_trial, warnings, method)                          one warning line per cause

A marker sample counts as available where it was measured, or inside an interior gap no longer than the
fill limit (`handcal.devices.gapfill.DEFAULT_MAX_GAP_S`, 0.2 s): those samples are filled (the AngleTable's
`filled` mask). A column is NaN in every frame where one of its markers is not available or the hand
frame is lost, whatever the method computed there; each such stretch is a `Cause` naming the column(s),
the marker(s) and why (not in the file, never seen, gaps longer than the fill limit, hand frame lost).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handcal.calibration.angles.angle_table import AngleTable
from handcal.calibration.angles.methods import METHODS
from handcal.devices.gapfill import DEFAULT_MAX_GAP_S, true_runs
from handcal.hand_model.angles import ANGLE_COLUMNS, RELATIVE_ABAD, THUMB_COLUMNS, finger_columns
from handcal.hand_model.digits import FINGERS, FINGER_NUMBER
from handcal.hand_model.marker_labels import THUMB_CHAIN

FRAME = "hand frame"
MIN_REPORT_S = 0.1          # NaN stretches of gaps or method failures shorter than this in all are not said
SMALL_SHARE = 0.05          # below this share of its trial, a marker's gaps are said in one summary line


def max_gap_frames(rate_hz: float, max_gap_s: float = DEFAULT_MAX_GAP_S) -> int:
    return int(np.floor(max_gap_s * rate_hz + 1e-9))


def digit_modes(static, markers_are: str = "skin") -> dict:
    """{digit: 'chain' | 'proximal' | 'none'} from what the static trial shows. Fingers: 'chain' with PIPk,
    DIPk, TIPk seen, 'proximal' with PIPk only (MCP angles from it, PIP and DIP NaN); thumb: 'chain' with
    MCP1, IP1, TIP1, 'proximal' with MCP1 (CMC angles). Joint centres need their base too (MCPk, CMC1)."""
    seen = lambda lab: static.has(lab) and bool(np.isfinite(static.get(lab)).all(axis=1).any())
    out = {}
    for f, d in FINGER_NUMBER.items():
        base_ok = markers_are != "joint_centres" or seen(f"MCP{d}")
        if base_ok and seen(f"PIP{d}") and seen(f"DIP{d}") and seen(f"TIP{d}"):
            out[f] = "chain"
        elif base_ok and seen(f"PIP{d}"):
            out[f] = "proximal"
        else:
            out[f] = "none"
    base_ok = markers_are != "joint_centres" or seen("CMC1")
    if base_ok and seen("MCP1") and seen("IP1") and seen("TIP1"):
        out["thumb"] = "chain"
    elif base_ok and seen("MCP1"):
        out["thumb"] = "proximal"
    else:
        out["thumb"] = "none"
    return out


def requirements(method: str, markers_are: str = "skin", modes: dict | None = None) -> dict:
    """{column: entries it needs (all of them)} for `method` ('reference' or 'ik'); an entry is a label, or
    a tuple of labels any one of which will do."""
    modes = modes or {}
    jc = markers_are == "joint_centres"
    out = {}
    for f, d in FINGER_NUMBER.items():
        abad, mcp, pip, dip = finger_columns(f)
        full = (f"PIP{d}", f"DIP{d}", f"TIP{d}")
        if method == "ik":                         # the IK marker of each finger (docs/markers.md)
            out.update({c: (f"DIP{d}",) for c in (abad, mcp, pip, dip)})
            continue
        base = (f"MCP{d}",) if jc else ()
        if modes.get(f, "chain") == "proximal":
            out.update({abad: base + (f"PIP{d}",), mcp: base + (f"PIP{d}",), pip: base + full, dip: base + full})
        elif jc:
            out.update({abad: base + (f"PIP{d}",), mcp: base + (f"PIP{d}",), pip: base + full[:2],
                        dip: base + full})
        else:
            # the finger's plane from any of its markers; the proximal phalanx from PIPk and one beyond it
            out.update({abad: (full,), mcp: (full[0], full[1:]), pip: full[:2], dip: full})
    cmc_fe, cmc_ab, t_mcp, t_ip = THUMB_COLUMNS
    full = THUMB_CHAIN
    if method == "ik":
        out.update({c: full for c in THUMB_COLUMNS})
    else:
        base = ("CMC1",) if jc else ()
        if modes.get("thumb", "chain") == "proximal":
            out.update({cmc_fe: base + ("MCP1",), cmc_ab: base + ("MCP1",), t_mcp: base + full, t_ip: base + full})
        elif jc:
            out.update({cmc_fe: base + ("MCP1",), cmc_ab: base + ("MCP1",), t_mcp: base + full[:2],
                        t_ip: base + full})
        else:
            out.update({cmc_fe: (full[0], full[1:]), cmc_ab: (full[0], full[1:]), t_mcp: full[:2], t_ip: full})
    for col, (f1, f2) in zip(RELATIVE_ABAD, zip(FINGERS[:-1], FINGERS[1:])):
        out[col] = tuple(dict.fromkeys(out[finger_columns(f1)[0]] + out[finger_columns(f2)[0]]))
    return out


def entry_labels(entries) -> list:
    """The labels named by requirement entries (alternatives flattened)."""
    return [lab for e in entries for lab in ((e,) if isinstance(e, str) else e)]


def entry_name(entry) -> str:
    return entry if isinstance(entry, str) else "/".join(entry)


def entry_avail(entry, av) -> tuple:
    """(available (N,), measured (N,)) of one entry: any of its alternatives."""
    alts = (entry,) if isinstance(entry, str) else entry
    ok = av[alts[0]][0].copy()
    meas = av[alts[0]][0] & ~av[alts[0]][1]
    for lab in alts[1:]:
        ok |= av[lab][0]
        meas |= av[lab][0] & ~av[lab][1]
    return ok, meas


def availability(markers, labels, gap_frames: int) -> dict:
    """{label: (avail (N,) bool, filled (N,) bool)}: measured, or inside an interior gap of at most
    `gap_frames` frames (filled)."""
    n = markers.n_frames
    out = {}
    for lab in labels:
        if not markers.has(lab):
            out[lab] = (np.zeros(n, bool), np.zeros(n, bool))
            continue
        meas = np.isfinite(markers.get(lab)).all(axis=1)
        meas_raw = meas & ~markers.filled[:, markers.index(lab)]
        avail = meas_raw.copy()
        starts, ends = true_runs(~meas_raw)
        ok = (starts > 0) & (ends < n) & (ends - starts <= gap_frames)
        for s, e in zip(starts[ok], ends[ok]):
            avail[s:e] = True
        # a sample the input already filled (rigid dorsum fill) counts as available and filled
        avail |= meas
        out[lab] = (avail, avail & ~meas_raw)
    return out


@dataclass(frozen=True)
class Cause:
    """Frames of `columns` left NaN because of `labels` (or the hand frame): reason 'absent' (not in the
    file), 'never' (in the file, never seen in this trial), 'gaps' (gaps longer than the fill limit),
    'frame' (fewer than three dorsum markers), 'zero' (not seen in the static trial, so no zero) or
    'method' (the method found no solution); frames (count), n_frames (of the trial), rate_hz."""
    columns: tuple
    labels: tuple
    reason: str
    frames: int
    n_frames: int
    rate_hz: float


def apply_mask(table: AngleTable, markers, reqs: dict, pose_ok, gap_frames: int, estimated: dict | None = None,
               zero_missing=()) -> tuple[AngleTable, list]:
    """The table with NaN wherever a column's markers are not available (or the pose is lost), its
    per-sample `filled` mask, and the Causes of the NaN frames. estimated {digit: (N,) bool}: frames the
    method bridged itself (counted as filled). zero_missing: columns without a static zero."""
    labels = sorted({lab for labs in reqs.values() for lab in entry_labels(labs)})
    av = availability(markers, labels, gap_frames)
    ev = {e: entry_avail(e, av) for labs in reqs.values() for e in labs}
    n = table.n_frames
    pose_ok = np.ones(n, bool) if pose_ok is None else np.asarray(pose_ok, bool)
    values = table.values.copy()
    filled = np.zeros(values.shape, bool)
    per_col = {}
    for j, col in enumerate(table.columns):
        labs = reqs.get(col, ())
        ok = pose_ok.copy()
        fl = np.zeros(n, bool)
        for e in labs:
            ok &= ev[e][0]
            fl |= ev[e][0] & ~ev[e][1]
        for d, e in (estimated or {}).items():
            if e is not None and (col.startswith(d + "_") or (col in RELATIVE_ABAD and d in col.split("_")[:2])):
                fl |= np.asarray(e, bool)
        values[~ok, j] = np.nan
        filled[:, j] = fl & np.isfinite(values[:, j])
        per_col[col] = ok
    causes: dict[tuple, set] = {}
    absent = {e: all(not markers.has(x) for x in entry_labels((e,))) for e in ev}
    never = {e: (not absent[e]) and not ev[e][0].any() for e in ev}
    for j, col in enumerate(table.columns):
        nan = ~np.isfinite(values[:, j])
        if not nan.any():
            continue
        labs = reqs.get(col, ())
        if col in zero_missing:
            causes.setdefault(("zero", tuple(entry_name(e) for e in labs)), set()).add((col, int(nan.sum())))
            continue
        left = nan.copy()
        lost = left & ~pose_ok
        if lost.any():
            causes.setdefault(("frame", (FRAME,)), set()).add((col, int(lost.sum())))
            left &= pose_ok
        groups = [("absent", tuple(e for e in labs if absent[e])),
                  ("never", tuple(e for e in labs if never[e]))]
        groups += [("gaps", (e,)) for e in labs if not absent[e] and not never[e]]
        for reason, bad in groups:
            if not bad or not left.any():
                continue
            miss = ~ev[bad[0]][0]
            for e in bad[1:]:
                miss = miss | ~ev[e][0]
            hit = left & miss
            if hit.any():
                causes.setdefault((reason, tuple(entry_name(e) for e in bad)), set()).add((col, int(hit.sum())))
                left &= ~hit
        if left.any():
            causes.setdefault(("method", tuple(entry_name(e) for e in labs)), set()).add((col, int(left.sum())))
    out = []
    for (reason, labs), items in causes.items():
        cols = tuple(c for c in table.columns if c in {i[0] for i in items})
        frames = max(i[1] for i in items)
        out.append(Cause(cols, labs, reason, frames, n, markers.rate_hz))
    out.sort(key=lambda c: table.columns.index(c.columns[0]))
    return AngleTable(table.time_s, table.columns, values, _fractions(filled, values), filled), out


def _fractions(filled, values) -> np.ndarray:
    fin = np.isfinite(values)
    cnt = fin.sum(axis=0)
    return np.where(cnt > 0, (filled & fin).sum(axis=0) / np.maximum(cnt, 1), 0.0)


_WHY = {"absent": "{labs} not in the file", "never": "{labs} never seen",
        "gaps": "{labs} missing longer than the {limit:g} s fill limit",
        "frame": "the hand frame lost (fewer than three dorsum markers seen)",
        "zero": "{labs} not seen in the static trial (no zero pose)", "method": "no solution from {labs}"}


def _cols_text(cols) -> str:
    return ", ".join(cols) if len(cols) <= 6 else f"{', '.join(cols[:5])} and {len(cols) - 5} more"


def report(causes_by_trial: dict, warnings, method: str, max_gap_s: float = DEFAULT_MAX_GAP_S) -> None:
    """One `warnings` line per cause: which angle(s), which marker(s), how much of the trial, with the
    reason as the notice's `cause` (so the same reason in several takes and methods is said once, grouped).
    A cause that leaves its columns NaN throughout every trial is said once for the session. Stretches
    (gaps, the hand frame lost, no solution) under MIN_REPORT_S in all are not said; under SMALL_SHARE of
    their trial they go into one summary line with their seconds, never as "0 % of the trial"."""
    if warnings is None:
        return
    from handcal.calibration.vocabulary import angle_short, method_name

    who = method_name(method)
    trials = [t for t in causes_by_trial]
    everywhere: dict[tuple, int] = {}
    for causes in causes_by_trial.values():
        for c in causes:
            if c.frames == c.n_frames:
                key = (c.columns, c.labels, c.reason)
                everywhere[key] = everywhere.get(key, 0) + 1
    said = {k for k, cnt in everywhere.items() if cnt == len(trials) and len(trials) > 1}
    order = {c: i for i, c in enumerate(ANGLE_COLUMNS)}
    for key in sorted(said, key=lambda k: order.get(k[0][0], 0)):
        cols, labs, reason = key
        why = _WHY[reason].format(labs=", ".join(labs), limit=max_gap_s)
        warnings.warn(f"{who}: {_cols_text(cols)}: NaN in every trial", topic="angle", fraction=1.0, cause=why)
    small: dict[str, list] = {}
    for t, causes in causes_by_trial.items():
        for c in causes:
            if (c.columns, c.labels, c.reason) in said:
                continue
            stretch = c.reason in ("gaps", "method", "frame") and c.frames < c.n_frames
            if stretch and c.frames / c.rate_hz < MIN_REPORT_S:
                continue
            why = _WHY[c.reason].format(labs=", ".join(c.labels), limit=max_gap_s)
            share = c.frames / max(c.n_frames, 1)
            if stretch and share < SMALL_SHARE:
                for what in ((", ".join(c.labels),) if c.reason == "gaps" else c.columns if c.reason == "method"
                             else ("",)):
                    per = small.setdefault(c.reason, {})
                    per[what] = per.get(what, 0.0) + c.frames / c.rate_hz
                continue
            how = ("NaN throughout" if c.frames == c.n_frames else
                   f"NaN in {c.frames / c.rate_hz:.1f} s ({100 * share:.0f} % of the trial)")
            warnings.warn(f"{t}, {who}: {_cols_text(c.columns)}: {how}", topic="angle", fraction=share, cause=why)
    if small:
        parts = []
        if "gaps" in small:
            parts.append(f"markers missing longer than the {max_gap_s:g} s fill limit "
                         f"({_seconds_text(small['gaps'], 'marker')})")
        if "method" in small:
            short = {angle_short(col): t for col, t in small["method"].items()}
            parts.append(f"angles the markers seen could not give ({_seconds_text(short, 'angle')})")
        if "frame" in small:
            parts.append(f"the hand frame lost ({small['frame']['']:.1f} s)")
        warnings.warn(f"{who}: {', '.join(parts)}", topic="angle",
                      cause=f"short NaN stretches (each under {100 * SMALL_SHARE:.0f} % of its trial; seconds "
                            "summed over the trials)")


def _seconds_text(seconds: dict, noun: str, top: int = 3) -> str:
    """'TIP3 4.1 s, DIP2 3.4 s, MCP1 2.8 s and 13 other markers, each 2.7 s or less' of {name: seconds},
    the longest first."""
    items = sorted(seconds.items(), key=lambda kv: -kv[1])
    head = ", ".join(f"{k} {v:.1f} s" for k, v in items[:top])
    rest = items[top:]
    if not rest:
        return head
    return f"{head} and {len(rest)} other {noun}{'s' if len(rest) > 1 else ''}, each {rest[0][1]:.1f} s or less"


def coverage(present, markers_are: str = "skin") -> dict:
    """{method: {column: missing labels}} for a file with the spec labels `present` (missing () = the
    column can be computed, given the markers are seen): what `handcal labels` tells before a run."""
    present = set(present)
    modes = {}
    for f, d in FINGER_NUMBER.items():
        chain = {f"PIP{d}", f"DIP{d}", f"TIP{d}"} <= present
        modes[f] = "chain" if chain else "proximal" if f"PIP{d}" in present else "none"
    modes["thumb"] = ("chain" if set(THUMB_CHAIN) <= present else
                      "proximal" if "MCP1" in present else "none")
    out = {}
    for method in METHODS:
        reqs = requirements(method, markers_are, modes if method == "reference" else None)
        out[method] = {col: tuple(entry_name(e) for e in labs
                                  if not any(x in present for x in entry_labels((e,))))
                       for col, labs in reqs.items()}
    return out
