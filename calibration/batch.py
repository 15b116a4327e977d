"""A study: every session folder under one folder, each processed as `handcal process` does (`docs/study.md`).

    sessions = find_sessions(study, out_dir)           # relative paths of the folders holding session.json
    rows = run_batch(study, out_dir, jobs=2, say=print)  # one BatchRow per session, in path order

Each session's outputs go to `out_dir/<session path>/` (calibration.json, report.html: the pipeline's
`write_outputs`), with `batch.json` beside them: the digest of what made them (the bytes of session.json
and of every file its trials name, the settings, handcal's version and the digest of its code) and the
session's summary row. A session whose digest matches its `batch.json` (and whose outputs are there) is
not processed again. A session that fails is a row with its error; the others go on. Sessions run on a
`concurrent.futures.ProcessPoolExecutor` of `jobs` processes (`jobs` 1: one after another, in this process).
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping

from handcal.core.errors import InputError

SESSION_FILE = "session.json"
STAMP_FILE = "batch.json"
STAMP_FORMAT, STAMP_VERSION = "handcal-batch-stamp", 1
OK = "ok"
_CODE_PACKAGES = ("core", "calibration", "devices", "hand_model")


@dataclass(frozen=True)
class BatchRow:
    """One session of the summary: its folder relative to the study (POSIX), subject id, donning date
    (YYYY-MM-DD of its earliest `trials[].started`, "" when none says), verdict (PASS/CHECK/FAIL, "" on an
    error), validation RMS per sensor (deg, NaN without validation), the count of warnings, status (`ok` or
    `error: <one line>`), whether it was processed in this run (False: up to date) and how long it took (s)."""

    session: str
    subject: str = ""
    date: str = ""
    verdict: str = ""
    rms_deg: Mapping[str, float] = field(default_factory=dict)
    warnings: int = 0
    status: str = OK
    processed: bool = True
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == OK

    def to_dict(self) -> dict:
        return {"session": self.session, "subject": self.subject, "date": self.date, "verdict": self.verdict,
                "rms_deg": {k: (None if not math.isfinite(v) else v) for k, v in self.rms_deg.items()},
                "warnings": self.warnings, "status": self.status}

    @classmethod
    def from_dict(cls, d: Mapping, processed: bool = False) -> "BatchRow":
        rms = {k: float("nan") if v is None else float(v) for k, v in dict(d.get("rms_deg") or {}).items()}
        return cls(str(d["session"]), str(d.get("subject", "")), str(d.get("date", "")), str(d.get("verdict", "")),
                   rms, int(d.get("warnings", 0)), str(d.get("status", OK)), processed)


def _inside(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def find_sessions(study, out_dir=None) -> list[str]:
    """Relative POSIX paths of the session folders (holding session.json) under `study`, sorted; a session
    folder is not searched further, nor are hidden folders or `out_dir`. InputError: no such folder, or none."""
    study = Path(study)
    if not study.is_dir():
        raise InputError(study, "not a folder (expected a study: a folder of session folders)")
    skip = Path(out_dir).resolve() if out_dir is not None else None
    found = []
    for root, dirs, files in os.walk(study):
        here = Path(root)
        if SESSION_FILE in files:
            found.append(here.relative_to(study).as_posix())
            dirs[:] = []
            continue
        dirs[:] = sorted(d for d in dirs if not d.startswith(".")
                         and not (skip is not None and (here / d).resolve() == skip))
    if not found:
        raise InputError(study, f"no session folder under it (expected folders holding {SESSION_FILE})")
    return sorted(found)


def check_output(study, out_dir, sessions) -> None:
    """InputError when `out_dir` is the study itself or lies inside one of its sessions."""
    study, out = Path(study).resolve(), Path(out_dir).resolve()
    if out == study:
        raise InputError(out_dir, "is the study folder itself (expected an output folder beside or outside "
                                  "the sessions, e.g. STUDY.batch)")
    for rel in sessions:
        folder = (study / rel).resolve()
        if _inside(out, folder):
            raise InputError(out_dir, f"is inside the session folder {study / rel} (expected an output "
                                      "folder outside every session)")


def code_digest() -> str:
    """sha256 of handcal's own code (every .py and .json file of its packages): a changed program is a new version."""
    h = hashlib.sha256()
    root = Path(__file__).resolve().parent.parent
    for pkg in _CODE_PACKAGES:
        for p in sorted((root / pkg).rglob("*")):
            if p.suffix in (".py", ".json") and "__pycache__" not in p.parts:
                h.update(p.relative_to(root).as_posix().encode())
                h.update(p.read_bytes())
    return h.hexdigest()


def _input_files(folder: Path) -> list[Path]:
    """session.json and every file its trials name that exists (what the outputs depend on)."""
    files = [folder / SESSION_FILE]
    try:
        doc = json.loads((folder / SESSION_FILE).read_text(encoding="utf-8-sig"))
        trials = doc.get("trials") if isinstance(doc, dict) else None
    except (OSError, ValueError):
        trials = None
    names = set()
    for t in trials if isinstance(trials, list) else []:
        for key in ("markers", "glove"):
            name = t.get(key) if isinstance(t, dict) else None
            if isinstance(name, str) and name:
                names.add(name)
    return files + [folder / n for n in sorted(names) if (folder / n).is_file()]


def input_digest(folder, settings: Mapping, version: str) -> str:
    """sha256 over the bytes of the session's input files (with their names), the settings and the version."""
    folder = Path(folder)
    h = hashlib.sha256()
    h.update(json.dumps({"settings": dict(settings), "version": version}, sort_keys=True).encode())
    for p in _input_files(folder):
        h.update(b"\0" + p.name.encode() + b"\0")
        h.update(p.read_bytes())
    return h.hexdigest()


def _read_stamp(out: Path) -> dict | None:
    try:
        d = json.loads((out / STAMP_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(d, dict) or d.get("format") != STAMP_FORMAT or d.get("version") != STAMP_VERSION:
        return None
    return d


def up_to_date(out: Path, digest: str) -> BatchRow | None:
    """The stored row when `out` holds this digest's outputs, else None."""
    d = _read_stamp(out)
    if d is None or d.get("digest") != digest or not isinstance(d.get("row"), dict):
        return None
    if not ((out / "calibration.json").is_file() and (out / "report.html").is_file()):
        return None
    try:
        return BatchRow.from_dict(d["row"])
    except (KeyError, TypeError, ValueError):
        return None


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _session_facts(folder: Path) -> tuple[str, str]:
    """(subject id, donning date) from session.json, ("", "") when it cannot be read."""
    from handcal.devices.files.session_io import load_session

    try:
        s = load_session(folder)
    except (InputError, OSError, ValueError):
        return "", ""
    started = sorted(t.started for t in s.trials if t.started)
    return s.subject.id, (started[0][:10] if started else "")


def process_one(study: str, rel: str, out_root: str, settings: Mapping, digest: str) -> BatchRow:
    """Process one session as `handcal process` does and write its outputs and stamp (runs in a worker).
    Never raises for the session's own faults: they become the row's `error: ...` status."""
    from handcal.calibration.pipeline import ProcessOptions, process_session, write_outputs
    from handcal.calibration.output.report import VERDICT_WORD
    from handcal.calibration.checks.verdict import review_verdict
    from handcal.core.atomic import atomic_write_text

    t0 = time.perf_counter()
    folder, out = Path(study) / rel, Path(out_root) / rel
    subject, date = _session_facts(folder)
    try:
        options = ProcessOptions(calibrate_against={"fingers": settings["fingers"], "thumb": settings["thumb"]},
                                 lag=settings["lag"], compare_methods=settings["compare"])
        result = process_session(folder, options)
        verdict = review_verdict(result)
        write_outputs(result, out)
        row = BatchRow(rel, subject, date, VERDICT_WORD[verdict.colour],
                       {s.sensor: float(s.rms_deg) for s in verdict.sensors}, len(result.warnings.warnings), OK)
        stamp = {"format": STAMP_FORMAT, "version": STAMP_VERSION, "digest": digest, "settings": dict(settings),
                 "row": row.to_dict()}
        atomic_write_text(out / STAMP_FILE, json.dumps(stamp, indent=1) + "\n")
    except InputError as exc:
        row = BatchRow(rel, subject, date, status=f"error: {_one_line(exc)}")
    except Exception as exc:  # noqa: BLE001 - one session's internal error must not stop the study
        row = BatchRow(rel, subject, date, status=f"error: internal error: {type(exc).__name__}: {_one_line(exc)}")
    return BatchRow(row.session, row.subject, row.date, row.verdict, row.rms_deg, row.warnings, row.status,
                    True, time.perf_counter() - t0)


DEFAULT_SETTINGS = {"command": "process", "fingers": "best", "thumb": "reference", "lag": "auto",
                    "compare": False}


def default_jobs() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:          # not on Linux
        return max(1, os.cpu_count() or 1)


def run_batch(study, out_dir, jobs: int | None = None, settings: Mapping | None = None,
              say: Callable[[str], None] | None = None) -> list[BatchRow]:
    """Every session under `study` (see the module doc) -> rows in session-path order. `say` gets one
    progress line per session as it finishes. InputError for a study without sessions or a bad out_dir."""
    from handcal.calibration.output.calibration_file import program_version

    study, out_dir = Path(study), Path(out_dir)
    sessions = find_sessions(study, out_dir)
    check_output(study, out_dir, sessions)
    jobs = default_jobs() if jobs is None else int(jobs)
    if jobs < 1:
        raise InputError("--jobs", f"{jobs} (expected 1 or more processes)")
    settings = dict(DEFAULT_SETTINGS if settings is None else settings)
    version = f"{program_version()}+{code_digest()[:16]}"
    say = say or (lambda line: None)
    n, done, rows = len(sessions), 0, {}

    def report(row: BatchRow) -> None:
        nonlocal done
        done += 1
        rows[row.session] = row
        if not row.processed:
            what = "up to date" + (f", {row.verdict}" if row.verdict else "")
        elif row.ok:
            what = f"ok, {row.verdict}, {row.warnings} warning(s) ({row.seconds:.1f} s)"
        else:
            what = row.status
        say(f"[{done}/{n}] {row.session}: {what}")

    todo = []
    for rel in sessions:
        try:
            digest = input_digest(study / rel, settings, version)
        except OSError as exc:
            subject, date = _session_facts(study / rel)
            report(BatchRow(rel, subject, date, status=f"error: {_one_line(exc)}"))
            continue
        cached = up_to_date(out_dir / rel, digest)
        if cached is not None:
            report(BatchRow(rel, cached.subject, cached.date, cached.verdict, cached.rms_deg, cached.warnings,
                            cached.status, False))
        else:
            todo.append((rel, digest))
    if jobs == 1 or len(todo) <= 1:
        for rel, digest in todo:
            report(process_one(str(study), rel, str(out_dir), settings, digest))
    elif todo:
        with ProcessPoolExecutor(max_workers=min(jobs, len(todo))) as pool:
            futures = {pool.submit(process_one, str(study), rel, str(out_dir), settings, digest): rel
                       for rel, digest in todo}
            for fut in as_completed(futures):
                try:
                    row = fut.result()
                except Exception as exc:  # noqa: BLE001 - a worker that died (killed, out of memory)
                    rel = futures[fut]
                    row = BatchRow(rel, *_session_facts(study / rel),
                                   status=f"error: internal error: {type(exc).__name__}: {_one_line(exc)}")
                report(row)
    return [rows[rel] for rel in sessions]
