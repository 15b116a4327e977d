"""Joint angles of a session's trials by either method, as AngleTables (degrees).

    trial_angles(session, method="reference" | "ik" | "best", trials=None, personalised=None, progress=None,
                 cancel=None, warnings=None, markers_are=None) -> {trial name: AngleTable}

Left hands are mirrored into right hands first. For IK gaps are filled (handcal.devices.gapfill); the reference
method bridges them itself from the markers still seen (joint_centres.digit_tracks). Every table then
gets the NaN contract of `handcal.calibration.angles.determinacy`: a column is NaN wherever one of the markers it rests
on is missing for longer than the fill limit (or absent, or never seen), its `filled` mask marks the
samples resting on filled or bridged ones, and each NaN stretch is one line in `warnings`. Values outside
the joint's range and impossibly fast steps are flagged (`handcal.calibration.checks.plausibility`), never smoothed.
On joint centres (`markers_are`, default: the session's, else what `plausibility.marker_kind` finds) the
reference angles are the chain's geometry (`handcal.calibration.angles.chain_angles`).
"""
from __future__ import annotations

import numpy as np

from handcal.calibration.angles.methods import CALIBRATION_METHODS
from handcal.core.progress import check_cancel
from handcal.core.errors import InputError
from handcal.core.trial_kinds import EXTENDED_KINDS, FINGER_REST_KINDS



def _prepare(markers, side, fill: bool = True):
    """Mirrored for a left hand; gaps filled (handcal.devices.gapfill) when `fill` (the IK needs every marker; the
    reference method bridges gaps itself, from the markers it still sees, see joint_centres.digit_tracks)."""
    m = markers.mirrored() if side == "left" else markers
    if not fill:
        return m
    from handcal.devices.gapfill import fill_gaps

    return fill_gaps(m)


def trial_angles(session, method: str = "reference", trials=None, personalised=None, progress=None,
                 cancel=None, warnings=None, markers_are: str | None = None, *, markers=None) -> dict:
    """{trial name: AngleTable} for `trials` (names or Trial records; default every trial with markers).
    markers: optional {trial name: MarkerData} already read (as load_trial_markers gives them), used
    instead of reading those trials' files again."""
    from handcal.calibration.angles.determinacy import apply_mask, digit_modes, max_gap_frames, report, requirements
    from handcal.calibration.checks.plausibility import flag_angles
    from handcal.devices.files.session_io import load_trial_markers

    def load(t):
        return markers[t.name] if markers is not None and t.name in markers else load_trial_markers(session, t, warnings)

    if method not in CALIBRATION_METHODS:
        raise ValueError(f"method {method!r} (expected one of {', '.join(CALIBRATION_METHODS)})")
    if method == "best":         # the reference tables, refitted over each take (best_angles)
        from handcal.calibration.angles.best_angles import session_best_angles

        if personalised is None:
            from handcal.calibration.personalised.personalise import personalise

            personalised = personalise(session, cancel=cancel, markers_are=markers_are, markers=markers)
        ref = trial_angles(session, "reference", trials, personalised, progress, cancel, warnings, markers_are,
                           markers=markers)
        return session_best_angles(session, personalised, ref, markers=markers, warnings=warnings)
    say = progress or (lambda f, m: None)
    statics = [t for t in session.of_kind("static") if t.markers]
    if not statics:
        where = f"{session.path / 'session.json'}" if session.path is not None else "session.json"
        raise InputError(f"{where}: trials", "no trial of kind 'static' with markers (expected one: it is "
                                             "the zero pose every angle is measured from)")
    if markers_are is None:
        markers_are = personalised.provenance.get("markers_are") if personalised is not None else None
        if not markers_are:
            from handcal.calibration.checks.plausibility import preflight

            markers_are = preflight(session, warnings, markers)
    if personalised is None:
        from handcal.calibration.personalised.personalise import personalise

        say(0.0, "personalising the hand model")
        personalised = personalise(session, cancel=cancel, markers_are=markers_are, markers=markers)
    side = session.subject.side
    jc = markers_are == "joint_centres"
    fill = method != "reference" or jc
    static_raw = load(statics[0])
    static = _prepare(static_raw, side, fill)
    prepared = {statics[0].name: static}
    modes = digit_modes(static, markers_are)
    if method == "reference" and jc:
        from handcal.calibration.angles.chain_angles import chain_static, chain_trial

        zero = chain_static(static, personalised, modes)
        run = lambda m, kind: chain_trial(m, personalised, zero, modes)
        done = {}
    elif method == "reference":
        from handcal.calibration.angles.reference import reference_trial, static_reference

        # PIP/DIP zero: static, the trials the protocol holds extended and the resting takes (docs/reference-method.md)
        zero = personalised.reference_zero      # the coupling fit made it already (None: not yet)
        if zero is None:
            ext = [_prepare(load(t), side, fill) for t in session.trials
                   if t.markers and t.kind in EXTENDED_KINDS and not t.validation]
            rest = [_prepare(load(t), side, fill) for t in session.trials
                    if t.markers and t.kind in FINGER_REST_KINDS and not t.validation and t.name != statics[0].name]
            zero = static_reference(static, personalised, ext, modes, rest)
        run = lambda m, kind: reference_trial(m, personalised, zero, modes)
        done = dict(personalised.reference_tables)    # made by the coupling fit
    else:
        from handcal.calibration.angles.ik_angles import ik_static, ik_trial

        zero = None
        run = None
        done = {}
    reqs = requirements(method, markers_are, modes)
    chosen = [t for t in session.trials if t.markers] if trials is None else \
        [session.trial(t) if isinstance(t, str) else t for t in trials]
    if method == "ik":
        zero = ik_static(static, personalised)
        run = lambda m, kind: ik_trial(m, personalised, zero, kind=kind)     # the kind: its DIP-PIP coupling
    zero_missing = _zero_missing(zero, reqs, modes, method)
    out, causes = {}, {}
    for i, tr in enumerate(chosen):
        check_cancel(cancel)
        say(0.2 + 0.8 * i / max(len(chosen), 1), f"{method} angles: {tr.name}")
        if not tr.markers:
            continue
        m = prepared.pop(tr.name, None)
        if m is None:
            m = _prepare(load(tr), side, fill)
        table = done[tr.name] if tr.name in done else run(m, tr.kind)
        rigid = [lab for lab, row in zip(personalised.frame.labels, personalised.frame.template_)
                 if m.has(lab) and np.isfinite(row).all()]
        pose_ok = (np.stack([np.isfinite(m.get(lab)).all(axis=1) for lab in rigid], axis=1).sum(axis=1) >= 3
                   if rigid else np.zeros(m.n_frames, bool))
        table, causes[tr.name] = apply_mask(table, m, reqs, pose_ok, max_gap_frames(m.rate_hz),
                                            zero_missing=zero_missing)
        out[tr.name] = flag_angles(table, tr.name, warnings, method)
    report(causes, warnings, method)
    say(1.0, "done")
    return out


def _zero_missing(zero, reqs, modes, method) -> set:
    """Columns the static pose gave no zero for (their markers not seen in the static trial)."""
    if method != "reference" or not isinstance(zero, dict):
        return set()
    from handcal.hand_model.angles import RELATIVE_ABAD

    out = set()
    for col in reqs:
        if col in RELATIVE_ABAD or col.startswith("thumb_cmc"):
            continue
        digit = col.split("_")[0]
        mode = modes.get(digit, "chain")
        proximal_cols = ("thumb_cmc_fe", "thumb_cmc_abad") if digit == "thumb" else (f"{digit}_mcp_abad",
                                                                                        f"{digit}_mcp_fe")
        if mode == "none" or (mode == "proximal" and col not in proximal_cols):
            continue
        if col in zero and not np.isfinite(zero[col]):
            out.add(col)
    return out
