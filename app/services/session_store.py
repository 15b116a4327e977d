"""`SessionStore`: where the wizard's records live on disk (no Qt).

The data folder (`handcal.devices.files.storage.DataFolder`: subjects, sessions, calibrations, unfinished recordings),
the current subject, the current session folder (created at the first recording, never reused) and its
session.json: written whole, atomically, every time a take or a setting changes (nothing is lost).
Also: resuming an interrupted session, naming a new take so nothing is overwritten, reading a take's
markers and glove samples back.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable, Mapping, Sequence

from handcal.core.errors import InputError
from handcal.core.records import GloveInfo, Session, Subject, TrackerInfo, Trial
from handcal.devices.files.storage import DataFolder


class SessionStore:
    """The data folder, subject and session folder of one wizard run. recover: turn unfinished recordings
    of earlier runs into trials now (`recoveries`: handcal.devices.files.storage recovery records)."""

    def __init__(self, data_root=None, recover: bool = True):
        self.data = DataFolder(data_root)
        self.subject: Subject | None = None
        self.folder: Path | None = None           # the current session folder, None before the first take
        self.resumed_from: Path | None = None
        self.operator: str | None = None          # who runs the session, and their notes (session.json)
        self.notes: str | None = None
        self.recoveries = self.data.recover_unfinished() if recover else []

    # ------------------------------------------------------------ data folder and subject
    def set_data_root(self, root) -> None:
        """Use another data folder; recovers what a crash left there. Only before a session has started."""
        if self.folder is not None:
            raise RuntimeError("a session is already recording into " + str(self.folder))
        self.data = DataFolder(root)
        self.recoveries = self.data.recover_unfinished()

    @property
    def data_root(self) -> Path:
        return Path(self.data.root)

    def known_subjects(self) -> list[str]:
        return self.data.list_subjects()

    def load_subject(self, subject_id: str) -> Subject | None:
        """The stored details of an existing subject, or None if there is none (InputError if damaged)."""
        if not self.data.has_subject(subject_id):
            return None
        return self.data.load_subject(subject_id)

    def set_subject(self, subject: Subject) -> bool:
        """Make `subject` the current one and store its subject.json. True if another subject's session was
        open: it is closed (the caller forgets its takes; they stay on disk)."""
        closed = self.subject is not None and self.subject.id != subject.id and self.folder is not None
        if closed:
            self.folder = None
        self.subject = subject
        self.data.save_subject(subject)
        return closed

    def subject_history(self, subject_id: str) -> tuple[int, int]:
        """(earlier calibrations kept, unfinished recordings that can be recovered) of a stored subject."""
        n = len(self.data.calibrations(subject_id))
        unfinished = self.data.unfinished_recordings(subject_id)
        return n, sum(len(v) for v in unfinished.values())

    def donnings(self, subject_id: str) -> list[tuple[Path, str]]:
        """The subject's donnings with a calibration, oldest first: (calibration.json, what it is: 'markers', or
        're-donned, usable' / 're-donned, recalibrate' / 're-zeroed'; 'unreadable' for a damaged file)."""
        import json
        out = []
        for p in self.data.calibrations(subject_id):
            try:
                r = json.loads(p.read_text(encoding="utf-8")).get("redon")
            except (OSError, ValueError):
                out.append((p, "unreadable"))
                continue
            if not r:
                out.append((p, "markers"))
            elif str(r.get("method", "")).startswith("offsets only"):
                out.append((p, "re-zeroed"))
            else:
                out.append((p, "re-donned, " + ("usable" if r.get("verdict", {}).get("usable") else "recalibrate")))
        return out

    def previous_calibrations(self) -> list[Path]:
        return self.data.calibrations(self.subject.id) if self.subject else []

    def unfinished_recordings(self) -> dict:
        return self.data.unfinished_recordings(self.subject.id if self.subject else None)

    # ------------------------------------------------------------ sessions
    def resumable_session(self, subject_id: str) -> Path | None:
        """The subject's newest session if it has recordings but no calibration (an interrupted run)."""
        try:
            return self.data.resumable_session(subject_id)
        except InputError:
            return None

    def recovered_in(self, folder) -> tuple[str, ...]:
        """Trials recovered at start-up in this session folder."""
        return tuple(n for r in self.recoveries if r.session == Path(folder) for n in r.trials)

    def take_names(self, folder) -> list[str]:
        """The takes session.json of `folder` lists (InputError, one line, if it cannot be read)."""
        from handcal.devices.files.session_io import load_session
        return [t.name for t in load_session(folder).trials]

    def open_for_resume(self, folder) -> Session:
        """Make an interrupted session's folder the current one; returns its Session. InputError (one line) if
        session.json is unreadable or belongs to another subject."""
        from handcal.devices.files.session_io import load_session
        folder = Path(folder)
        session = load_session(folder)
        if self.subject is not None and session.subject.id != self.subject.id:
            raise InputError(f"{folder / 'session.json'}: subject.id",
                             f"{session.subject.id!r} is not the subject {self.subject.id!r}")
        self.folder = folder
        self.resumed_from = folder
        self.operator = self.operator or session.operator       # what was typed now wins, else the session's
        self.notes = self.notes or session.notes
        return session

    def set_operator(self, operator: str | None, notes: str | None) -> None:
        """Who runs the session and their notes (free text; blank: none), saved in session.json
        (`operator`, `notes`) and shown in the report."""
        self.operator = (operator or "").strip() or None
        self.notes = (notes or "").strip() or None

    def ensure_folder(self, on_new: Callable[[], None] = lambda: None) -> Path:
        """The current session folder; made for the current subject at the first call (then on_new(), e.g.
        writing session.json). InputError without a subject."""
        if self.subject is None:
            raise InputError("subject", "enter the subject first")
        if self.folder is None:
            self.folder = self.data.new_session_folder(self.subject.id)
            on_new()
        return self.folder

    @property
    def has_session_file(self) -> bool:
        return self.folder is not None and (self.folder / "session.json").is_file()

    def load(self) -> Session:
        """The current session.json."""
        from handcal.devices.files.session_io import load_session
        return load_session(self.folder)

    def save(self, trials: Sequence[Trial], glove: GloveInfo, tracker: TrackerInfo, wizard: Mapping) -> Session:
        """Write session.json: the subject, the devices, these (current) takes and the wizard's settings
        (`extra.wizard`); earlier takes no longer current go to `extra.discarded_takes`, keys others wrote
        (the recorder's `recordings`) are kept."""
        from handcal.devices.files.session_io import save_session
        previous = self.load() if self.has_session_file else None
        session = session_record(previous, self.subject, self.folder, tuple(trials), glove, tracker, wizard,
                                 self.operator, self.notes)
        save_session(self.folder, session)
        return session

    def take_name(self, step_name: str) -> str:
        """`<step>` for the first take, then `<step>_2`, `<step>_3`, ...: a name neither in session.json
        (current or discarded takes) nor on disk (files or an unfinished journal), so no take is overwritten."""
        folder = self.folder
        taken = set()
        if self.has_session_file:
            session = self.load()
            taken = {t.name for t in session.trials}
            taken |= {d.get("name") for d in session.extra.get("discarded_takes", ()) if isinstance(d, dict)}
            taken |= set(session.extra.get("recordings", {}) or {})
        n = 1
        while True:
            name = step_name if n == 1 else f"{step_name}_{n}"
            if name not in taken and not any((folder / f).exists() for f in (
                    f"{name}.c3d", f"{name}.glove.csv", f".recording/{name}")):
                return name
            n += 1

    def note_lsl_clock(self, take: str, info: Mapping) -> None:
        """Keep the LSL stream and its clock with the take (session.json `recordings.<take>.lsl`): the
        glove's LSL-corrected time of a row of `<take>.glove.csv` is `time_s + lsl_time_origin_s`
        (this machine's LSL clock; the same holds for the C3D's frame k at k / rate), and
        `lsl_minus_source_s` is the offset applied (0 where both clocks are one)."""
        from handcal.devices.live.recorder import note_lsl_clock
        note_lsl_clock(self.folder, take, info)

    # ------------------------------------------------------------ takes read back
    def take_markers(self, take: str):
        """MarkerData of take `take` of the current session."""
        from handcal.devices.files.session_io import load_trial_markers
        session = self.load()
        return load_trial_markers(session, session.trial(take))

    def take_glove(self, take: str):
        """GloveData of take `take` of the current session."""
        from handcal.devices.files.session_io import load_trial_glove
        return load_trial_glove(self.load(), take)


def session_record(previous: Session | None, subject: Subject, folder: Path, trials: tuple[Trial, ...],
                   glove: GloveInfo, tracker: TrackerInfo, wizard: Mapping, operator: str | None = None,
                   notes: str | None = None) -> Session:
    """session.json contents: subject, devices, the CURRENT take of every recorded step.

    Earlier takes of a redone step leave `trials` (their files stay on disk) and are listed in
    extra.discarded_takes; extra keys written by others (the recorder's `recordings`) are kept."""
    extra = dict(previous.extra) if previous is not None else {}
    if previous is not None:
        current = {t.name for t in trials}
        discarded = list(extra.get("discarded_takes", []))
        known = {d["name"] for d in discarded}
        for t in previous.trials:
            if t.name not in current and t.name not in known:
                discarded.append({"name": t.name, "kind": t.kind, "markers": t.markers, "glove": t.glove,
                                  "validation": t.validation})
        if discarded:
            extra["discarded_takes"] = discarded
    extra["wizard"] = dict(wizard)
    labels = previous.labels if previous is not None else {}
    return Session(subject=subject, glove=glove, tracker=tracker, trials=trials, labels=labels, extra=extra,
                   path=folder, operator=operator, notes=notes)
