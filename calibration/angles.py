"""Joint angles of a session's trials by either method, as AngleTables (degrees).

    trial_angles(session, method="reference" | "ik", trials=None, personalised=None, progress=None,
                 cancel=None) -> {trial name: AngleTable}

Left hands are mirrored into right hands first. For IK gaps are filled (devices.gapfill); the reference
method bridges them itself from the markers still seen (joint_centres.digit_tracks). Each column's
filled_fraction says how much of it rests on filled or bridged samples. A digit without its markers gets NaN columns.
"""
from __future__ import annotations

from devices.errors import InputError

METHODS = ("reference", "ik")
EXTENDED_KINDS = ("mcp_fe", "abad")      # PIP and DIP held extended by the protocol


def _prepare(markers, side, fill: bool = True):
    """Mirrored for a left hand; gaps filled (devices.gapfill) when `fill` (the IK needs every marker; the
    reference method bridges gaps itself, from the markers it still sees, see joint_centres.digit_tracks)."""
    m = markers.mirrored() if side == "left" else markers
    if not fill:
        return m
    from devices.gapfill import fill_gaps

    return fill_gaps(m)


def _cancelled():
    try:
        from calibration.pipeline import Cancelled
        return Cancelled()
    except ImportError:
        return InterruptedError("cancelled")


def trial_angles(session, method: str = "reference", trials=None, personalised=None, progress=None,
                 cancel=None) -> dict:
    """{trial name: AngleTable} for `trials` (names or Trial records; default every trial with markers)."""
    from devices.session_io import load_trial_markers

    if method not in METHODS:
        raise ValueError(f"method {method!r} (expected 'reference' or 'ik')")
    say = progress or (lambda f, m: None)
    statics = [t for t in session.of_kind("static") if t.markers]
    if not statics:
        where = f"{session.path / 'session.json'}" if session.path is not None else "session.json"
        raise InputError(f"{where}: trials", "no trial of kind 'static' with markers (expected one: it is "
                                             "the zero pose every angle is measured from)")
    if personalised is None:
        from calibration.personalise import personalise

        say(0.0, "personalising the hand model")
        personalised = personalise(session, cancel=cancel)
    side = session.subject.side
    fill = method != "reference"
    static = _prepare(load_trial_markers(session, statics[0]), side, fill)
    prepared = {statics[0].name: static}
    if method == "reference":
        from calibration.reference import reference_trial, static_reference

        # PIP/DIP zero: static plus the trials the protocol holds extended (session-format.md)
        zero = getattr(personalised, "reference_zero", None)      # the coupling fit made it already
        if zero is None:
            ext = [_prepare(load_trial_markers(session, t), side, fill) for t in session.trials
                   if t.markers and t.kind in EXTENDED_KINDS and not t.validation]
            zero = static_reference(static, personalised, ext)
        run = lambda m, kind: reference_trial(m, personalised, zero)
        done = dict(getattr(personalised, "reference_tables", None) or {})
    else:
        from calibration.ik_angles import ik_static, ik_trial

        zero = ik_static(static, personalised)
        run = lambda m, kind: ik_trial(m, personalised, zero, kind=kind)     # the kind: its DIP-PIP coupling
        done = {}
    chosen = [t for t in session.trials if t.markers] if trials is None else \
        [session.trial(t) if isinstance(t, str) else t for t in trials]
    out = {}
    for i, tr in enumerate(chosen):
        if cancel is not None and cancel():
            raise _cancelled()
        say(0.2 + 0.8 * i / max(len(chosen), 1), f"{method} angles: {tr.name}")
        if not tr.markers:
            continue
        if tr.name in done:
            out[tr.name] = done[tr.name]
            continue
        m = prepared.pop(tr.name, None)
        out[tr.name] = run(m if m is not None else _prepare(load_trial_markers(session, tr), side, fill), tr.kind)
    say(1.0, "done")
    return out
