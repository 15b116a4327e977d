"""`handcal record SESSION --trial NAME --kind KIND --seconds S [--tracker lsl:NAME|simulated|none]
[--glove 5dt|simulated|none] [--labels MAP.json|PRESET] [--validation]` (`docs/cli.md`).

One take, headless, with the wizard's recorder (`handcal.devices.live.recorder.TrialRecorder`: samples to a journal
as they arrive, the take's window on the sources' own clock): `<trial>.c3d` (mm, at the rate the
tracker's samples arrive at, NaN where missing), `<trial>.glove.csv` and the trial's entry in
session.json. A folder without session.json needs --subject/--side/--hand-length/--palm-width; it is
written only once the devices are open. What the tracker's bridge did (rate, units, channels set aside,
duplicates, a reconnect), the quality gate's findings and a marker set too small for a method are
`handcal: note:` / `handcal: warning:` lines; the take is written (exit 0) whatever markers it has.
"""
from __future__ import annotations

import dataclasses
import logging
import math
import sys
import threading
import time
from pathlib import Path

from handcal.core.errors import InputError
from handcal.core.options import check_choice
from handcal.core.reading import parse_json

log = logging.getLogger(__name__)

MAX_SECONDS = 3600.0
FIRST_SAMPLE_TIMEOUT_S = 10.0     # a source that sends nothing this long after it is opened is not there
LSL_FIND_S = 3.0                  # how long `lsl:NAME` is looked for
STALL_S = 10.0                    # recording gives up when no sample came for this long


@dataclasses.dataclass
class RecordOptions:
    """What `handcal record` was asked (argparse's namespace, checked)."""

    session: Path
    trial: str
    kind: str
    seconds: float
    tracker: str = "simulated"
    glove: str = "simulated"
    labels: str | None = None
    validation: bool = False
    subject: str | None = None
    side: str | None = None
    hand_length_mm: float | None = None
    palm_width_mm: float | None = None


def _say(kind: str, text: str) -> None:
    print(f"handcal: {kind}: {text}", file=sys.stderr)


def _label_map(value: str | None, session) -> dict:
    from handcal.devices.labels import resolve_labels

    if value is None:
        return dict(session.labels) if session is not None else {}
    if value.lower().endswith(".json") or Path(value).is_file():
        try:
            text = Path(value).read_text(encoding="utf-8-sig")
        except FileNotFoundError:
            raise InputError(value, "not found (expected a MAP.json or a preset name)") from None
        value = parse_json(text, value)
    mapping, _ = resolve_labels(value, "--labels")
    return mapping


def _session_subject(opts: RecordOptions):
    """(existing Session or None, Subject) -- InputError when the folder has no session.json and the
    subject options are missing, or when they contradict session.json."""
    from handcal.core.records import Subject
    from handcal.devices.files.session_io import load_session

    given = {"--subject": opts.subject, "--side": opts.side, "--hand-length": opts.hand_length_mm,
             "--palm-width": opts.palm_width_mm}
    if (opts.session / "session.json").is_file():
        session = load_session(opts.session)
        s = session.subject
        have = {"--subject": s.id, "--side": s.side, "--hand-length": s.hand_length_mm,
                "--palm-width": s.palm_width_mm}
        for key, value in given.items():
            if value is not None and value != have[key]:
                raise InputError(key, f"{value!r}, but {opts.session / 'session.json'} says {have[key]!r} "
                                      "(leave it out to record into this session)")
        return session, s
    missing = [k for k, v in given.items() if v is None]
    if missing:
        raise InputError(opts.session, "no session.json here: a new session needs --subject ID --side right|left "
                                       f"--hand-length MM --palm-width MM ({', '.join(missing)} not given)")
    return None, Subject(opts.subject, opts.side, float(opts.hand_length_mm), float(opts.palm_width_mm))


def _open_sources(opts: RecordOptions, subject, labels_map: dict):
    """-> (marker source or None, glove source or None, tracker description for session.json)."""
    from handcal.devices.live.lsl_clock import LslUnavailable

    tracker_spec, glove_spec = opts.tracker, opts.glove
    if tracker_spec == "none" and glove_spec == "none":
        raise InputError("--tracker/--glove", "both are none (expected at least one device to record)")
    markers = glove = None
    sim_tracker = sim_glove = None
    if "simulated" in (tracker_spec, glove_spec):
        from handcal.devices.simulator.live import simulated_devices
        from handcal.devices.simulator.subject import VirtualSubject

        virtual = VirtualSubject(0, subject.hand_length_mm, subject.palm_width_mm, subject.side)
        sim_tracker, sim_glove = simulated_devices(seed=0, subject=virtual)
    if tracker_spec == "simulated":
        markers = sim_tracker
    elif tracker_spec.startswith("lsl:") and tracker_spec[4:].strip():
        from handcal.devices.live.lsl_markers import LslMarkerSource, LslStreamNotFound

        name = tracker_spec[4:].strip()
        try:
            try:
                markers = LslMarkerSource(name, labels_map=labels_map or None, timeout=LSL_FIND_S)
            except LslStreamNotFound as by_name:
                try:                              # NAME may be the stream's source id
                    markers = LslMarkerSource(source_id=name, labels_map=labels_map or None, timeout=LSL_FIND_S)
                except LslStreamNotFound:
                    raise by_name from None
        except LslStreamNotFound as exc:
            raise InputError(f"--tracker {tracker_spec}", str(exc)) from None
        except LslUnavailable as exc:
            raise InputError("pylsl", str(exc)) from None
    elif tracker_spec != "none":
        raise InputError("--tracker", f"{tracker_spec!r} (expected lsl:NAME, simulated or none)")
    if glove_spec == "simulated":
        glove = sim_glove
    elif glove_spec == "5dt":
        from handcal.app.cli.stream import open_glove

        glove, _ = open_glove("5dt")
    elif glove_spec != "none":
        raise InputError("--glove", f"{glove_spec!r} (expected 5dt, simulated or none)")
    return markers, glove


def _tracker_info(markers, previous):
    from handcal.core.records import TrackerInfo

    if previous is not None:
        return previous.tracker
    if markers is None:
        return TrackerInfo()
    model = "simulated tracker" if markers.simulated else f"LSL {markers.stream.name}"
    return TrackerInfo(model=model, rate_hz=float(markers.rate_hz))


def _new_session(folder: Path, subject, markers, glove):
    from handcal.core.records import GloveInfo, Session
    from handcal.devices.files.session_io import save_session

    ginfo = GloveInfo(serial="SIMULATED-0" if glove is not None and glove.simulated else None,
                      sensors=tuple(glove.names) if glove is not None else ())
    session = Session(subject=subject, glove=ginfo, tracker=_tracker_info(markers, None), trials=())
    folder.mkdir(parents=True, exist_ok=True)
    save_session(folder, session)


def _wait_first_samples(sources) -> None:
    end = time.monotonic() + FIRST_SAMPLE_TIMEOUT_S
    for src in sources:
        if not src.wait_samples(1, max(0.0, end - time.monotonic())):
            raise InputError(src.description, f"sent no sample within {FIRST_SAMPLE_TIMEOUT_S:g} s of being "
                                              f"opened ({src.status_text})")


def _record(rec, seconds: float, stop: threading.Event, progress) -> float:
    """Run the take until `seconds` of source time have passed (or stop / a stall) -> seconds recorded."""
    rec.start()
    last_change, last = time.monotonic(), (0, 0)
    while not stop.is_set():
        elapsed = rec.elapsed_s
        if elapsed >= seconds:
            break
        counts = (rec.n_marker_frames, rec.n_glove_samples)
        if counts != last:
            last, last_change = counts, time.monotonic()
        elif time.monotonic() - last_change > STALL_S:
            _say("warning", f"no sample came for {STALL_S:g} s: the take ends at {elapsed:.1f} s")
            break
        if progress is not None:
            progress(min(1.0, elapsed / seconds) * 0.999, f"recording {elapsed:.1f} of {seconds:g} s")
        stop.wait(0.05)
    return rec.elapsed_s


def _angles(session, trial, markers):
    """Marker-chain angles of the take zeroed on the session's static take (the take itself if it is
    one), as the wizard's quality gate judges them; None when they cannot be had (only gaps are judged)."""
    from handcal.calibration.angles.marker_angles import marker_chain_angles
    from handcal.devices.files.session_io import load_trial_markers

    static_trial = trial if trial.kind == "static" else next(
        (t for t in reversed(session.trials) if t.kind == "static" and t.markers), None)
    if static_trial is None:
        return None
    try:
        static = markers if static_trial is trial else load_trial_markers(session, static_trial)
        if session.subject.side == "left":
            static, markers = static.mirrored(), markers.mirrored()
        return marker_chain_angles(static, markers, session.subject.hand_length_mm)
    except (ValueError, KeyError) as exc:    # InputError (a reduced marker set: no hand frame): the gap check still runs
        log.info("%s: no marker-chain angles, only gaps are judged (%s)", trial.name, exc)
        return None


def _judge(folder: Path, trial, kind: str, seconds: float) -> None:
    """The quality gate's findings and the methods the marker set cannot serve, as warnings."""
    from handcal.calibration.checks.marker_support import METHOD_LABELS, METHOD_WORDS, marker_support
    from handcal.calibration.checks.trial_quality import check_trial
    from handcal.devices.files.session_io import load_session, load_trial_glove, load_trial_markers
    from handcal.hand_model.marker_labels import SPEC_LABELS

    session = load_session(folder)
    markers = load_trial_markers(session, trial) if trial.markers else None
    glove = load_trial_glove(session, trial) if trial.glove else None
    if markers is not None:
        try:
            report = check_trial(kind, markers, _angles(session, trial, markers), glove=glove,
                                 expected_duration_s=seconds, broken_sensors=tuple(session.glove.broken_sensors))
        except InputError as exc:
            _say("warning", f"quality check: {exc}")
        else:
            for msg in report.messages:
                _say("note" if report.ok or not msg.startswith("Redo") else "warning", f"quality check: {msg}")
        present = set(markers.labels) & set(SPEC_LABELS)
        for method in METHOD_LABELS:
            support = marker_support(present, method)
            if support.level != "full":
                _say("warning", f"{METHOD_WORDS[method]}: {support.headline()}")


def record_command(opts: RecordOptions, progress=None) -> int:
    from handcal.app.cli.stream import catch_signals
    from handcal.devices.live.recorder import TrialRecorder, note_lsl_clock
    from handcal.core.records import check_subject_id
    from handcal.core.trial_kinds import TRIAL_KINDS

    check_subject_id(opts.trial, where="--trial")
    check_choice(opts.kind, TRIAL_KINDS, "--kind")
    if not (math.isfinite(opts.seconds) and 0 < opts.seconds <= MAX_SECONDS):
        raise InputError("--seconds", f"{opts.seconds:g} (expected seconds in (0, {MAX_SECONDS:g}])")
    if opts.session.exists() and not opts.session.is_dir():
        raise InputError(opts.session, "is a file (expected a session folder)")
    previous, subject = _session_subject(opts)
    if previous is not None and opts.trial in {t.name for t in previous.trials}:
        raise InputError(f"{opts.session / 'session.json'}: trial {opts.trial!r}", "already exists (choose another name)")
    labels_map = _label_map(opts.labels, previous)
    markers, glove = _open_sources(opts, subject, labels_map)
    sources = [s for s in (markers, glove) if s is not None]
    stop = threading.Event()
    restore = catch_signals(stop)
    try:
        for src in sources:
            src.start()
        _wait_first_samples(sources)
        if previous is None:
            _new_session(opts.session, subject, markers, glove)
        for src in sources:
            if src.simulated:
                _say("note", f"{src.description}: simulated, not a real device")
        rec = TrialRecorder(opts.session, opts.trial, opts.kind, markers, glove, validation=opts.validation)
        elapsed = _record(rec, opts.seconds, stop, progress)
        t_stop = rec.t_start + opts.seconds if elapsed >= opts.seconds and rec.t_start is not None else None
        trial = rec.stop(t_stop)
        if progress is not None:
            progress(1.0, "recorded")
        clock = markers.clock_info() if markers is not None and not markers.simulated else None
    finally:
        for src in sources:
            src.stop()
        restore()
    if clock is not None:
        note_lsl_clock(opts.session, trial.name, clock)
    if stop.is_set():
        _say("warning", f"stopped at {elapsed:.1f} s of {opts.seconds:g} s; what was recorded is kept")
    for note in rec.tracker_notes:
        _say("note", f"tracker: {note}")
    for w in rec.warnings:
        _say("warning", w)
    for p in rec.problems:
        _say("warning", p)
    _judge(opts.session, trial, opts.kind, opts.seconds)
    _summary(opts.session, trial)
    return 0


def _summary(folder: Path, trial) -> None:
    import numpy as np

    from handcal.devices.files.session_io import load_session

    rec = (load_session(folder).extra.get("recordings") or {}).get(trial.name) or {}
    parts = []
    if trial.markers:
        from handcal.devices.files.c3d_io import read_c3d

        m = read_c3d(folder / trial.markers)
        missing = 100.0 * float(np.isnan(m.points).any(axis=2).mean()) if m.points.size else 0.0
        parts.append(f"{trial.markers} ({m.n_frames} frames at {m.rate_hz:g} Hz, {len(m.labels)} markers, "
                     f"{missing:.1f}% of marker samples missing)")
    if trial.glove:
        parts.append(f"{trial.glove} ({rec.get('glove_samples', 0)} glove samples)")
    print(f"recorded trial {trial.name!r} ({trial.kind}{', validation' if trial.validation else ''}, started "
          f"{trial.started}) into {folder}: {' and '.join(parts)}; session.json updated")
