"""The wizard's data folder: subjects, their session folders (one per donning) and calibrations.

Layout (pure Python, no Qt)::

    <root>/                              default: platform data folder + "handcal"
      <subject_id>/
        subject.json                     {"format": "handcal-subject", "version": 1, "subject": {...}}
        <YYYYmmdd-HHMMSS>[-n]/           one session folder per wizard run (one glove donning)
          session.json, <trial>.c3d, <trial>.glove.csv, calibration.json, report.html
          .recording/<trial>/            journal of a recording that did not finish (handcal.devices.live.recorder)

A session folder is never reused or overwritten: a second run in the same second gets a `-2`, `-3`...
suffix. Calibration files of earlier donnings stay where they are.
"""
from __future__ import annotations

import json
import logging
import os
import sys
from dataclasses import asdict, dataclass
from datetime import datetime
from pathlib import Path

from handcal.core.errors import InputError
from handcal.core.records import Subject, check_subject_id

SUBJECT_FORMAT = "handcal-subject"
SUBJECT_VERSION = 1
SUBJECT_FILE = "subject.json"
CALIBRATION_FILE = "calibration.json"
RECORDING_DIR = ".recording"
_SESSION_STAMP = "%Y%m%d-%H%M%S"

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Recovery:
    """The outcome of recovering one session folder's unfinished recordings at start-up.

    trials: names of the trials created (as listed in session.json); seconds: their length from the
    journal (rows / rate of the longer stream), None if unknown; error: one
    line if the recovery failed (the journals are then left where they are)."""

    subject_id: str
    session: Path
    trials: tuple[str, ...] = ()
    seconds: tuple[float | None, ...] = ()
    error: str | None = None


def default_root(platform: str | None = None, environ=None, home: Path | None = None) -> Path:
    """Platform data folder + 'handcal': XDG_DATA_HOME (Linux), %APPDATA% (Windows), Application Support (macOS)."""
    platform = sys.platform if platform is None else platform
    environ = os.environ if environ is None else environ
    home = Path.home() if home is None else Path(home)
    if platform.startswith("win"):
        base = environ.get("APPDATA")
        return (Path(base) if base else home / "AppData" / "Roaming") / "handcal"
    if platform == "darwin":
        return home / "Library" / "Application Support" / "handcal"
    base = environ.get("XDG_DATA_HOME")
    return (Path(base) if base and Path(base).is_absolute() else home / ".local" / "share") / "handcal"


def write_json_atomic(path: Path, obj) -> Path:
    """Write obj as JSON to path via a temporary file + os.replace (never a partial file)."""
    from handcal.core.atomic import atomic_write_text

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(obj, indent=2) + "\n")
    return path


def _is_session_name(name: str) -> bool:
    stem = name.split("-")
    if len(stem) not in (2, 3) or not (stem[0].isdigit() and stem[1].isdigit()):
        return False
    if len(stem) == 3 and not stem[2].isdigit():
        return False
    try:
        datetime.strptime(f"{stem[0]}-{stem[1]}", _SESSION_STAMP)
    except ValueError:
        return False
    return True


class DataFolder:
    """Subjects and sessions under `root` (created on first write). root=None: `default_root()`."""

    def __init__(self, root: str | Path | None = None):
        self.root = Path(root).expanduser() if root is not None else default_root()

    def __repr__(self) -> str:
        return f"DataFolder({str(self.root)!r})"

    # ------------------------------------------------------------ subjects
    def subject_dir(self, subject_id: str) -> Path:
        return self.root / check_subject_id(subject_id)

    def list_subjects(self) -> list[str]:
        """Ids of the subjects that have a subject.json, sorted."""
        if not self.root.is_dir():
            return []
        return sorted(p.name for p in self.root.iterdir()
                      if p.is_dir() and (p / SUBJECT_FILE).is_file() and not p.name.startswith("."))

    def has_subject(self, subject_id: str) -> bool:
        return (self.subject_dir(subject_id) / SUBJECT_FILE).is_file()

    def load_subject(self, subject_id: str) -> Subject:
        """The subject's details from <root>/<id>/subject.json; InputError if missing or malformed."""
        path = self.subject_dir(subject_id) / SUBJECT_FILE
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError(path, "no such subject file") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputError(path, f"not readable JSON ({exc})") from None
        if not isinstance(doc, dict) or doc.get("format") != SUBJECT_FORMAT:
            raise InputError(f"{path}: format", f"expected {SUBJECT_FORMAT!r}")
        if doc.get("version") != SUBJECT_VERSION:
            raise InputError(f"{path}: version", f"{doc.get('version')!r} (expected {SUBJECT_VERSION})")
        sub = doc.get("subject")
        if not isinstance(sub, dict):
            raise InputError(f"{path}: subject", "expected an object")
        try:
            subject = Subject(id=sub.get("id"), side=sub.get("side"),
                              hand_length_mm=sub.get("hand_length_mm"), palm_width_mm=sub.get("palm_width_mm"))
        except InputError as exc:
            raise InputError(f"{path}: {exc}") from None
        if subject.id != subject_id:
            raise InputError(f"{path}: subject.id", f"{subject.id!r} does not match its folder {subject_id!r}")
        return subject

    def save_subject(self, subject: Subject) -> Path:
        """Write (or update) <root>/<id>/subject.json atomically. Returns its path."""
        path = self.subject_dir(subject.id) / SUBJECT_FILE
        doc = {"format": SUBJECT_FORMAT, "version": SUBJECT_VERSION,
               "updated": datetime.now().astimezone().isoformat(timespec="seconds"),
               "subject": asdict(subject)}
        return write_json_atomic(path, doc)

    # ------------------------------------------------------------ sessions
    def new_session_folder(self, subject_id: str, now: datetime | None = None) -> Path:
        """Create and return a NEW folder <root>/<id>/<YYYYmmdd-HHMMSS>[-n]/ (never an existing one)."""
        base = self.subject_dir(subject_id)
        base.mkdir(parents=True, exist_ok=True)
        stamp = (now or datetime.now()).strftime(_SESSION_STAMP)
        n = 1
        while True:
            folder = base / (stamp if n == 1 else f"{stamp}-{n}")
            try:
                folder.mkdir()                 # atomic: fails if it exists (another run, same second)
                return folder
            except FileExistsError:
                n += 1

    def sessions(self, subject_id: str) -> list[Path]:
        """The subject's session folders, oldest first."""
        base = self.subject_dir(subject_id)
        if not base.is_dir():
            return []
        found = [p for p in base.iterdir() if p.is_dir() and _is_session_name(p.name)]

        def key(p: Path):
            parts = p.name.split("-")
            return (parts[0], parts[1], int(parts[2]) if len(parts) == 3 else 1)
        return sorted(found, key=key)

    def calibrations(self, subject_id: str) -> list[Path]:
        """calibration.json of every earlier session (donning) of the subject, oldest first."""
        return [s / CALIBRATION_FILE for s in self.sessions(subject_id) if (s / CALIBRATION_FILE).is_file()]

    # ------------------------------------------------------- interrupted runs
    @staticmethod
    def unfinished_trials(session_folder: str | Path) -> list[str]:
        """Names of trials whose recording journal is still in <session>/.recording/ (not finished)."""
        if not (Path(session_folder) / RECORDING_DIR).is_dir():
            return []
        from handcal.devices.live.recorder import list_journals        # lazy: journals are the recorder's format
        return [p.name for p in list_journals(session_folder)]

    def unfinished_recordings(self, subject_id: str | None = None) -> dict[Path, list[str]]:
        """{session folder: [trial names]} of every recording that did not finish (all subjects if None)."""
        ids = [subject_id] if subject_id is not None else self.list_subjects()
        out: dict[Path, list[str]] = {}
        for sid in ids:
            for session in self.sessions(sid):
                names = self.unfinished_trials(session)
                if names:
                    out[session] = names
        return out

    @staticmethod
    def recover(session_folder: str | Path):
        """Turn the unfinished journals of one session into trials (handcal.devices.live.recorder.recover)."""
        from handcal.devices.live.recorder import recover          # lazy: the recorder pulls in the C3D writer
        return recover(Path(session_folder))

    def recover_unfinished(self, subject_id: str | None = None) -> list[Recovery]:
        """Recover every unfinished recording (all subjects if None); never raises.

        A journal still being written by a live process is skipped by the recorder and stays listed.
        Sessions whose recovery created no trial (all journals skipped or empty) are left out."""
        out: list[Recovery] = []
        try:
            found = self.unfinished_recordings(subject_id)
        except Exception as exc:                      # an unreadable data folder must not stop start-up
            log.warning("%s: looking for unfinished recordings failed: %s", self.root, exc)
            return out
        for session, _names in found.items():
            sid = session.parent.name
            try:
                seconds = _journal_seconds(session)
                names = tuple(self.recover(session))
            except Exception as exc:
                msg = " ".join(str(exc).split()) or type(exc).__name__
                log.warning("%s: recovering unfinished recordings failed: %s", session, msg)
                out.append(Recovery(sid, session, error=msg))
                continue
            if names:
                out.append(Recovery(sid, session, names, tuple(seconds.get(_recorded_as(session, n)) for n in names)))
        return out

    def latest_session(self, subject_id: str) -> Path | None:
        """The subject's newest session folder, or None."""
        sessions = self.sessions(subject_id)
        return sessions[-1] if sessions else None

    def resumable_session(self, subject_id: str) -> Path | None:
        """The newest session folder if it holds recorded trials but no calibration.json (an
        interrupted run that can be continued), else None."""
        latest = self.latest_session(subject_id)
        if latest is None or (latest / CALIBRATION_FILE).is_file():
            return None
        try:
            doc = json.loads((latest / "session.json").read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            return None
        return latest if isinstance(doc, dict) and doc.get("trials") else None


def _journal_seconds(session: Path) -> dict[str, float]:
    """{journal trial name: seconds recorded} from the journals' sizes and header rates (before recovery)."""
    out = {}
    for journal in (Path(session) / RECORDING_DIR).iterdir():
        try:
            header = json.loads((journal / "header.json").read_text(encoding="utf-8"))
            for kind in ("markers", "glove"):
                h = header.get(kind)
                if h:
                    rows = (journal / h["file"]).stat().st_size // (8 * int(h["n_columns"]))
                    out[str(header["trial"])] = max(out.get(str(header["trial"]), 0.0), rows / float(h["rate_hz"]))
        except (OSError, ValueError, KeyError, TypeError, AttributeError, ZeroDivisionError):
            continue
    return out


def _recorded_as(session: Path, trial: str) -> str:
    """The journal name a recovered trial was recorded under (session.json recordings.<trial>.recorded_as)."""
    try:
        doc = json.loads((Path(session) / "session.json").read_text(encoding="utf-8"))
        return str(doc["recordings"][trial].get("recorded_as", trial))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return trial
