"""Crash-safe recording of one trial from live sources, and recovery of unfinished recordings.

While recording, every sample goes (on the device thread, via a sink) into memory and into an
append-only journal in `<session>/.recording/<trial>/`:
    header.json   written first (atomically): format, trial, kind, labels, sensors, rates, layout
    markers.bin   float64 little-endian rows [t, x0, y0, z0, x1, ...] (1 + 3 n_labels columns)
    glove.bin     float64 little-endian rows [t, c0, c1, ...]          (1 + n_sensors columns)
A flusher thread flushes and fsyncs both files every `flush_interval_s` (default 0.25 s), so a
crash loses at most that much. `stop()` writes `<trial>.c3d` and `<trial>.glove.csv` atomically,
adds the trial to session.json (atomically) and only then removes the journal. `recover(folder)`
turns every unfinished journal into a trial, ignoring a torn last record.

Recording window, on the sources' own clock (their time stamps, never the wall clock): a take is
[t_start, t_stop]. `start(t_start)` (default: the newest stamp either source has emitted) also
takes the samples from t_start that the sources emitted before it was called; `stop(t_stop)`
(default: the newest stamp now) waits until every running source has reached t_stop (at most
`timeout_s` of real time), then trims both streams to the window. The journal keeps every sample as
it arrives (a source running late sends samples from before t_start after it); recovery trims to
t_start and keeps everything after. A stream that starts or ends more than `LATE_S` inside the
window is reported plainly ("the tracker sent nothing for the first 2.3 s of the take") and the take
is cut to the part both streams cover, never padded with rows of missing markers.

Trial clock: the first marker frame is frame 0 (or a few NaN frames before it, so that no glove
sample has a negative time); frame k is at k / rate_hz. Marker frames are placed on that grid by
their time stamps (a missing frame is a NaN row, never a dropped row). Glove samples keep their
own time stamps, relative to the same origin. Non-increasing time stamps are dropped and counted.
Both sources must stamp on one clock (time.monotonic() for live devices).

The take's `started` (session.json) is the wall time of its window's start on that clock
(`StreamSource.utc_of`), not the wall clock when Record was pressed: the simulator's clock, which
may run faster than the wall's, places the takes where its glove warmed (`docs/drift.md`); a source
without a wall clock behind its stamps (a replay) gives the header's `created`.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import shutil
import threading
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from handcal.core.atomic import atomic_write_text, fsync_dir
from handcal.core.options import check_choice

from handcal.core.errors import InputError
from handcal.core.records import Trial, check_started, check_subject_id
from handcal.devices.live.replay import TimingMonitor, in_order_mask, check_stream_timing
from handcal.core.trial_kinds import TRIAL_KINDS

log = logging.getLogger(__name__)

JOURNAL_DIR = ".recording"
JOURNAL_FORMAT = "handcal-journal"
JOURNAL_VERSION = 1
HEADER_FILE = "header.json"
MARKERS_FILE = "markers.bin"
GLOVE_FILE = "glove.bin"
ROW_DTYPE = "<f8"
FLUSH_INTERVAL_S = 0.25
LATE_S = 0.25                   # a stream this much inside the window at either end is reported
STOP_TIMEOUT_S = 3.0            # real s to wait at stop() for a running source to reach t_stop
STREAM_NAMES = {"markers": "tracker", "glove": "glove"}
WINDOW_EPS_S = 1e-9             # a stamp this close to a window edge is inside (float rounding)
JOURNAL_BUFFER = 1 << 20        # large user-space buffer: the flusher, not the buffer size, bounds loss

_active_journals: set[str] = set()
_active_lock = threading.Lock()


class RecordingError(RuntimeError):
    """Recording or finalising a trial failed; the message says where the journal is kept."""


# ------------------------------------------------------------------ journal I/O
def _write_json_atomic(path: Path, obj) -> None:
    atomic_write_text(path, json.dumps(obj, indent=1))


def read_journal_rows(path: Path, n_columns: int) -> tuple[np.ndarray, int]:
    """Rows (m, n_columns) float64 of a journal file and the number of torn trailing bytes ignored."""
    if not path.exists():
        return np.zeros((0, n_columns)), 0
    raw = path.read_bytes()
    row_bytes = 8 * n_columns
    m = len(raw) // row_bytes
    torn = len(raw) - m * row_bytes
    rows = np.frombuffer(raw, dtype=ROW_DTYPE, count=m * n_columns).reshape(m, n_columns).astype(np.float64)
    return rows, torn


class _JournalStream:
    """One stream's journal file + in-memory copy; append() runs on the device thread."""

    def __init__(self, path: Path, n_columns: int, rate_hz: float, name: str, buffering: int):
        self.path = path
        self.n_columns = n_columns
        self.rate_hz = rate_hz
        self.name = name
        self.lock = threading.Lock()
        self.blocks: list[np.ndarray] = []
        self.n = 0
        self.monitor = TimingMonitor(rate_hz, name)
        self.first_t: float | None = None
        self.write_error: OSError | None = None
        self.file = open(path, "ab", buffering=buffering)

    def append(self, t, data) -> None:
        k = len(t)
        rows = np.empty((k, self.n_columns), dtype=ROW_DTYPE)
        rows[:, 0] = t
        rows[:, 1:] = np.asarray(data, dtype=np.float64).reshape(k, -1)
        with self.lock:
            if self.first_t is None and k:
                self.first_t = float(rows[0, 0])
            self.blocks.append(rows)
            self.n += k
            if self.file is not None and self.write_error is None:
                try:
                    self.file.write(rows.tobytes())
                except OSError as exc:       # disk full etc.: memory keeps everything, journal stops
                    self.write_error = exc
                    log.error("journal %s: write failed (%s); recording continues in memory", self.path, exc)
        self.monitor.check(t)

    def flush(self, sync: bool = True) -> None:
        with self.lock:
            f = self.file
            if f is None or self.write_error is not None:
                return
            try:
                f.flush()
            except OSError as exc:
                self.write_error = exc
                log.error("journal %s: flush failed (%s)", self.path, exc)
                return
        if sync:
            try:
                os.fsync(f.fileno())
            except (OSError, ValueError):
                pass

    def close(self) -> None:
        self.flush()
        with self.lock:
            f, self.file = self.file, None
        if f is not None:
            try:
                f.close()
            except OSError as exc:
                self.write_error = self.write_error or exc

    def rows(self) -> np.ndarray:
        with self.lock:
            if not self.blocks:
                return np.zeros((0, self.n_columns))
            return np.concatenate(self.blocks).astype(np.float64)


# ------------------------------------------------------------- rows -> data
def _clean(t: np.ndarray, rate_hz: float, name: str):
    """Mask of samples kept (strictly increasing, finite time) and the warnings."""
    keep = in_order_mask(t, -np.inf)
    return keep, check_stream_timing(t, rate_hz, name)


def place_on_grid(t: np.ndarray, values: np.ndarray, rate_hz: float, origin: float):
    """Put samples (m,) / (m, ...) on the grid k / rate_hz from `origin` -> (frames (K, ...), info).

    k = round((t - origin) * rate); collisions (jitter) move a frame to the next free slot;
    empty slots are NaN rows. t must be strictly increasing.
    """
    if t.size == 0:
        return np.zeros((0, *values.shape[1:])), {"missing_frames": 0, "shifted_frames": 0}
    k = np.rint((t - origin) * rate_hz).astype(np.int64)
    ar = np.arange(k.size)
    fixed = np.maximum.accumulate(k - ar) + ar
    fixed = np.maximum(fixed, 0)
    fixed = np.maximum.accumulate(fixed - ar) + ar
    out = np.full((int(fixed[-1]) + 1, *values.shape[1:]), np.nan)
    out[fixed] = values
    return out, {"missing_frames": int(out.shape[0] - t.size), "shifted_frames": int(np.sum(fixed != k))}


def build_trial_data(header: dict, marker_rows: np.ndarray | None, glove_rows: np.ndarray | None):
    """Journal rows -> (MarkerData | None, GloveData | None, info dict with counts and warnings)."""
    from handcal.devices.glove import GloveData
    from handcal.devices.markers import MarkerData

    info = {"warnings": []}
    mh, gh = header.get("markers"), header.get("glove")
    tm = tg = None
    if mh is not None and marker_rows is not None and len(marker_rows):
        keep, w = _clean(marker_rows[:, 0], mh["rate_hz"], "tracker")
        info["warnings"] += w
        info["markers_dropped_out_of_order"] = int((~keep).sum())
        marker_rows = marker_rows[keep]
        tm = marker_rows[:, 0]
    if gh is not None and glove_rows is not None and len(glove_rows):
        keep, w = _clean(glove_rows[:, 0], gh["rate_hz"], "glove")
        info["warnings"] += w
        info["glove_dropped_out_of_order"] = int((~keep).sum())
        glove_rows = glove_rows[keep]
        tg = glove_rows[:, 0]
    if tm is not None and tm.size:
        rate = float(mh["rate_hz"])
        origin = float(tm[0])
        if tg is not None and tg.size and tg[0] < origin:
            origin -= math.ceil((origin - tg[0]) * rate - 1e-9) / rate
    elif tg is not None and tg.size:
        origin = float(tg[0])
    else:
        return None, None, info
    info["origin_source_clock_s"] = origin
    markers = glove = None
    if tm is not None and tm.size:
        labels = tuple(mh["labels"])
        pts = marker_rows[:, 1:].reshape(len(tm), len(labels), 3)
        grid, ginfo = place_on_grid(tm, pts, float(mh["rate_hz"]), origin)
        info.update(ginfo)
        info["marker_frames"] = int(grid.shape[0])
        markers = MarkerData(labels, grid, float(mh["rate_hz"]), source=header.get("trial", ""))
    if tg is not None and tg.size:
        glove = GloveData(tg - origin, tuple(gh["sensors"]), glove_rows[:, 1:], source=header.get("trial", ""))
        info["glove_samples"] = int(tg.size)
    return markers, glove, info


# ------------------------------------------------------------- the window
def apply_window(rows: dict, t_start: float | None, t_stop: float | None, late: dict | None = None):
    """Trim journal rows to the recording window [t_start, t_stop] (source clock; None = open).

    rows: {"markers" | "glove": (m, 1 + ...) rows, column 0 = time stamp}; late: {kind: seconds a
    source was still behind t_stop when stop() gave up waiting}. Returns (rows, info, problems):
    info = {"start_s", "stop_s", "kept_s": [first, last] | None, "problems"}; problems are one-line
    sentences. A stream that begins (ends) more than LATE_S after t_start (before t_stop) while the
    other does not is reported, and both streams are cut to the span both cover."""
    late = late or {}
    out, spans, problems = {}, {}, []
    for kind, r in rows.items():
        if r is None:
            continue
        t = r[:, 0]
        keep = np.isfinite(t)
        if t_start is not None:
            keep &= t >= t_start - WINDOW_EPS_S
        if t_stop is not None:
            keep &= t <= t_stop + WINDOW_EPS_S
        out[kind] = r[keep]
        if keep.any():
            spans[kind] = (float(np.min(t[keep])), float(np.max(t[keep])))
    lo = t_start if t_start is not None else min((a for a, _ in spans.values()), default=None)
    hi = t_stop if t_stop is not None else max((b for _, b in spans.values()), default=None)
    for kind in out:
        name = STREAM_NAMES[kind]
        if kind not in spans:
            problems.append(f"the {name} sent nothing during the take")
            continue
        first, last = spans[kind]
        if lo is not None and first - lo > LATE_S:
            problems.append(f"the {name} sent nothing for the first {first - lo:.1f} s of the take")
        if kind in late:
            problems.append(f"the {name} was {late[kind]:.1f} s late at Stop: its last {hi - last:.1f} s "
                            f"of the take are missing")
        elif hi is not None and hi - last > LATE_S and t_stop is not None:
            problems.append(f"the {name} sent nothing for the last {hi - last:.1f} s of the take")
    kept = None
    if spans:
        a = max(first for first, _ in spans.values())
        b = min(last for _, last in spans.values())
        late_start = lo is not None and len(spans) > 1 and a - lo > LATE_S
        early_end = hi is not None and len(spans) > 1 and hi - b > LATE_S and t_stop is not None
        a = a if late_start else min(first for first, _ in spans.values())
        b = b if early_end else max(last for _, last in spans.values())
        if (late_start or early_end) and b > a:
            out = {k: r[(r[:, 0] >= a - WINDOW_EPS_S) & (r[:, 0] <= b + WINDOW_EPS_S)] for k, r in out.items()}
            problems.append(f"the take was cut to the {b - a:.1f} s both streams cover")
        kept = [a, b]
    info = {"start_s": _safe_float(t_start), "stop_s": _safe_float(t_stop), "kept_s": kept, "problems": problems}
    return out, info, problems


# ------------------------------------------------------------ finalisation
def _session_names(session) -> set[str]:
    return {t.name for t in session.trials}


def _free_name(folder: Path, session, base: str, recovered: bool) -> str:
    taken = _session_names(session)

    def free(n):
        return n not in taken and not (folder / f"{n}.c3d").exists() and not (folder / f"{n}.glove.csv").exists()

    if recovered:
        candidates = [base, f"{base}_recovered"] + [f"{base}_recovered{i}" for i in range(2, 1000)]
    else:
        candidates = [base] + [f"{base}_{i}" for i in range(2, 1000)]
    for n in candidates:
        if free(n):
            return n
    raise RecordingError(f"{folder}: no free trial name for {base!r}")


def _finalise(folder: Path, header: dict, marker_rows, glove_rows, journal: Path, recovered: bool,
              extra_info: dict | None = None) -> Trial:
    """Write the trial's files and add it to session.json; remove the journal last."""
    from handcal.devices.files.c3d_io import write_c3d
    from handcal.devices.files.glove_csv import write_glove_csv
    from handcal.devices.files.session_io import load_session, save_session

    markers, glove, info = build_trial_data(header, marker_rows, glove_rows)
    info["warnings"] += list((extra_info or {}).get("window", {}).get("problems", []))
    if markers is None and glove is None:
        raise RecordingError(f"{journal}: no samples were recorded for trial {header.get('trial')!r}")
    session = load_session(folder)
    name = _free_name(folder, session, header["trial"], recovered)
    written: list[Path] = []
    try:
        mfile = gfile = None
        if markers is not None:
            mfile = f"{name}.c3d"
            write_c3d(folder / mfile, markers)        # atomic itself
            written.append(folder / mfile)
        if glove is not None:
            gfile = f"{name}.glove.csv"
            write_glove_csv(folder / gfile, glove)    # atomic itself
            written.append(folder / gfile)
        trial = Trial(name=name, kind=header["kind"], markers=mfile, glove=gfile,
                      validation=bool(header.get("validation", False)),
                      started=check_started(header.get("started") or header.get("created"),
                                            "journal header.started"))
        if recovered and "extra" in {f.name for f in dataclasses.fields(Trial)}:
            trial = dataclasses.replace(trial, extra={**dict(trial.extra), "recovered": True})
        extra = dict(session.extra)
        recs = dict(extra.get("recordings", {}))
        rec = {"recorded_at": header.get("created"), "recovered": bool(recovered),
               "marker_source": header.get("marker_source"), "glove_source": header.get("glove_source"),
               **info}
        if name != header["trial"]:
            rec["recorded_as"] = header["trial"]
        rec.update(extra_info or {})
        recs[name] = rec
        extra["recordings"] = recs
        save_session(folder, dataclasses.replace(session, trials=tuple(session.trials) + (trial,), extra=extra))
    except BaseException as exc:
        for p in written:                       # the journal still holds everything: no orphans
            try:
                p.unlink()
            except OSError:
                pass
        if isinstance(exc, OSError):
            raise RecordingError(f"{folder}: could not save trial {header['trial']!r}: {exc}; nothing was lost: "
                                 f"the recording is kept in {journal} (free space, then run recover)") from exc
        raise
    shutil.rmtree(journal, ignore_errors=True)
    fsync_dir(journal.parent)
    return trial


# ---------------------------------------------------------------- recorder
class TrialRecorder:
    """Record one trial from a marker and/or a glove source into a session folder.

    labels: marker labels to write (default: the marker source's names), same length and order.
    start(t_start) registers sinks and starts the journal; stop(t_stop) -> Trial (files written,
    session.json updated, journal removed) or raises RecordingError with the journal kept. Both
    times are on the sources' clock (module docstring); `problems` then lists what the window check
    found (one-line sentences, empty when both streams covered the take).
    """

    def __init__(self, session_folder, trial_name: str, kind: str, marker_source=None, glove_source=None,
                 validation: bool = False, labels=None, flush_interval_s: float = FLUSH_INTERVAL_S,
                 buffering: int = JOURNAL_BUFFER):
        self.folder = Path(session_folder)
        check_subject_id(trial_name, where=f"{self.folder}: trial name")
        check_choice(kind, TRIAL_KINDS, f"{self.folder}: trial {trial_name!r}: kind", what="unknown trial kind ")
        if marker_source is None and glove_source is None:
            raise ValueError("TrialRecorder needs a marker source, a glove source or both")
        if marker_source is not None and marker_source.kind != "markers":
            raise ValueError(f"marker_source is a {marker_source.kind} source")
        if glove_source is not None and glove_source.kind != "glove":
            raise ValueError(f"glove_source is a {glove_source.kind} source")
        self.trial_name = trial_name
        self.kind = kind
        self.validation = bool(validation)
        self.marker_source = marker_source
        self.glove_source = glove_source
        self.labels = tuple(labels) if labels is not None else (tuple(marker_source.names) if marker_source else ())
        if marker_source is not None and len(self.labels) != len(marker_source.names):
            raise ValueError(f"{len(self.labels)} labels for {len(marker_source.names)} markers")
        self.flush_interval_s = float(flush_interval_s)
        self.buffering = int(buffering)
        self.journal = self.folder / JOURNAL_DIR / trial_name
        self.header: dict | None = None
        self.trial: Trial | None = None
        self._streams: dict[str, _JournalStream] = {}
        self._sinks: dict[str, object] = {}
        self._flusher: threading.Thread | None = None
        self._stop_flush = threading.Event()
        self.t_start: float | None = None     # the window, source clock (None: opens at the first sample)
        self.t_stop: float | None = None
        self.problems: list[str] = []
        self.tracker_notes: list[str] = []    # how the tracker was read during the take (its source's notes)
        self.state = "idle"           # idle | recording | finished | failed

    # ---------------------------------------------------------------- live
    @property
    def n_marker_frames(self) -> int:
        s = self._streams.get("markers")
        return s.n if s else 0

    @property
    def n_glove_samples(self) -> int:
        s = self._streams.get("glove")
        return s.n if s else 0

    def _sources(self):
        return [(k, s) for k, s in (("markers", self.marker_source), ("glove", self.glove_source)) if s is not None]

    def newest_time(self) -> float | None:
        """The newest time stamp either source has emitted (source clock), None before any."""
        ts = [t for t in (s.newest_time for _, s in self._sources()) if t is not None]
        return max(ts) if ts else None

    @property
    def elapsed_s(self) -> float:
        """Source-clock seconds from the window's start to the newest sample either source emitted."""
        now = self.newest_time()
        if now is None or self.state == "idle":
            return 0.0
        start = self.t_start
        if start is None:
            firsts = [s.first_t for s in self._streams.values()]
            firsts = [t for t in firsts if t is not None]
            if not firsts:
                return 0.0
            start = min(firsts)
        return max(0.0, now - start)

    @property
    def warnings(self) -> list[str]:
        out = []
        for s in self._streams.values():
            out += s.monitor.warnings
            if s.write_error is not None:
                out.append(f"{s.path}: journal write failed ({s.write_error}); samples kept in memory")
        return out

    # ------------------------------------------------------------ lifecycle
    def start(self, t_start: float | None = None) -> float | None:
        """Open the journal and listen to the sources; the take starts at t_start (source clock).

        Default: the newest time stamp either source has emitted (None if neither has emitted yet:
        the window then opens at the first sample). Samples from t_start that the sources emitted
        before this call are taken from their ring buffers. Returns the window's start."""
        from handcal.devices.files.session_io import load_session

        if self.state != "idle":
            raise RuntimeError(f"recorder of {self.trial_name!r} already {self.state}")
        session = load_session(self.folder)
        if self.trial_name in _session_names(session):
            raise InputError(f"{self.folder / 'session.json'}: trial {self.trial_name!r}",
                             "already exists (choose another name)")
        if self.journal.exists():
            raise RecordingError(f"{self.journal}: an unfinished recording of {self.trial_name!r} exists; "
                                 "run recover() on the session first")
        self.journal.mkdir(parents=True)
        ms, gs = self.marker_source, self.glove_source
        if t_start is None:
            t_start = self.newest_time()
        self.t_start = _safe_float(t_start)
        self.header = {
            "format": JOURNAL_FORMAT, "version": JOURNAL_VERSION, "trial": self.trial_name, "kind": self.kind,
            "validation": self.validation, "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "pid": os.getpid(), "t_start_source_clock": self.t_start, "started": self._started(self.t_start),
            "row_dtype": ROW_DTYPE,
            "marker_source": ms.description if ms else None, "glove_source": gs.description if gs else None,
            "markers": None if ms is None else {"file": MARKERS_FILE, "labels": list(self.labels),
                                                "rate_hz": float(ms.rate_hz), "n_columns": 1 + 3 * len(self.labels),
                                                "simulated": bool(ms.simulated)},
            "glove": None if gs is None else {"file": GLOVE_FILE, "sensors": list(gs.names),
                                              "rate_hz": float(gs.rate_hz), "n_columns": 1 + len(gs.names),
                                              "simulated": bool(gs.simulated)},
        }
        with _active_lock:
            _active_journals.add(str(self.journal.resolve()))
        try:
            _write_json_atomic(self.journal / HEADER_FILE, self.header)
            for kind, source in (("markers", ms), ("glove", gs)):
                if source is None:
                    continue
                h = self.header[kind]
                self._streams[kind] = _JournalStream(self.journal / h["file"], h["n_columns"], h["rate_hz"],
                                                     "tracker" if kind == "markers" else "glove", self.buffering)
        except OSError as exc:               # nothing recorded yet: leave no half journal behind
            for s in self._streams.values():
                s.close()
            self._streams.clear()
            shutil.rmtree(self.journal, ignore_errors=True)
            with _active_lock:
                _active_journals.discard(str(self.journal.resolve()))
            raise RecordingError(f"{self.journal}: cannot start the recording journal: {exc}") from exc
        fsync_dir(self.journal)
        self._stop_flush.clear()
        self._flusher = threading.Thread(target=self._flush_loop, name=f"journal-{self.trial_name}", daemon=True)
        self._flusher.start()
        self.state = "recording"
        for kind, source in (("markers", ms), ("glove", gs)):
            if source is not None:
                sink = self._streams[kind].append
                self._sinks[kind] = sink
                source.add_sink(sink, since_t=None if self.t_start is None else self.t_start - WINDOW_EPS_S)
        return self.t_start

    def _started(self, t: float | None) -> str | None:
        """`trials[].started` of a take starting at source time t: ISO 8601 UTC of the glove's clock there (the
        glove drifts along it, `drift.md`), else the tracker's; None if neither clock has a wall time."""
        for src in (self.glove_source, self.marker_source):
            utc = src.utc_of(t) if src is not None and t is not None else None
            if utc is not None and math.isfinite(utc):
                return datetime.fromtimestamp(utc, timezone.utc).isoformat(timespec="milliseconds")
        return None

    def _flush_loop(self) -> None:
        while not self._stop_flush.wait(self.flush_interval_s):
            for s in list(self._streams.values()):
                s.flush()

    def _detach(self) -> None:
        for kind, source in (("markers", self.marker_source), ("glove", self.glove_source)):
            sink = self._sinks.pop(kind, None)
            if source is not None and sink is not None:
                source.remove_sink(sink)
        self._stop_flush.set()
        if self._flusher is not None:
            self._flusher.join(5)
        for s in self._streams.values():
            s.close()
        with _active_lock:
            _active_journals.discard(str(self.journal.resolve()))

    def abort(self) -> None:
        """Stop recording without saving a trial; the journal stays (recover() can still save it)."""
        if self.state == "recording":
            self._detach()
            self.state = "failed"

    def wait_until(self, t_stop: float, timeout_s: float = STOP_TIMEOUT_S) -> dict:
        """Wait (at most timeout_s real seconds) until every running source has emitted up to t_stop
        (to within 1.5 sample periods: its next sample would be later).

        Returns {kind: seconds still missing} for the sources that did not get there (a source that is
        not running, e.g. unplugged, is not waited for)."""
        end = time.monotonic() + timeout_s
        while True:
            behind = {}
            for kind, src in self._sources():
                t = src.newest_time
                if t is None or t < t_stop - 1.5 / max(src.rate_hz, 1e-3):
                    behind[kind] = (src, math.inf if t is None else t_stop - t)
            waiting = {k: v for k, (src, v) in behind.items() if src.state == "running"}
            if not waiting or time.monotonic() >= end:
                return waiting
            time.sleep(0.005)

    def stop(self, t_stop: float | None = None, timeout_s: float = STOP_TIMEOUT_S) -> Trial:
        """Finish the take at t_stop (source clock; default: the newest stamp now): wait for the
        sources to reach it, trim, write <trial>.c3d / <trial>.glove.csv, add the trial to
        session.json, drop the journal. What the window check found is in `problems`."""
        if self.state != "recording":
            raise RuntimeError(f"recorder of {self.trial_name!r} is {self.state}, not recording")
        if t_stop is None:
            t_stop = self.newest_time()
        late = {}
        if t_stop is not None:
            late = self.wait_until(t_stop, timeout_s)
            for kind, missing in late.items():
                log.warning("%s: the %s did not reach the stop time within %.1f s (%s s behind)", self.trial_name,
                            STREAM_NAMES[kind], timeout_s, f"{missing:.1f}")
        self.t_stop = _safe_float(t_stop)
        self._detach()
        rows, window, self.problems = apply_window({k: s.rows() for k, s in self._streams.items()},
                                                   self.t_start, self.t_stop,
                                                   {k: v for k, v in late.items() if LATE_S < v < math.inf})
        errors = [str(s.write_error) for s in self._streams.values() if s.write_error is not None]
        extra = {"window": window}
        if self.header.get("started") is None and window["kept_s"]:     # the window opened at the first sample
            self.header["started"] = self._started(window["kept_s"][0])
        if self.marker_source is not None:
            self.tracker_notes = list(self.marker_source.notes_between(self.t_start, self.t_stop))
            if self.tracker_notes:
                extra["tracker_notes"] = self.tracker_notes
        if errors:
            extra["journal_errors"] = errors
        try:
            self.trial = _finalise(self.folder, self.header, rows.get("markers"), rows.get("glove"), self.journal,
                                   recovered=False, extra_info=extra)
        except BaseException:
            self.state = "failed"
            raise
        self.state = "finished"
        return self.trial


def note_lsl_clock(folder, take: str, info) -> None:
    """Keep an LSL tracker's stream and clock with a take (session.json `recordings.<take>.lsl`): the
    glove's LSL-corrected time of a row of `<take>.glove.csv` is `time_s + lsl_time_origin_s` (this
    machine's LSL clock; the same holds for the C3D's frame k at k / rate), and `lsl_minus_source_s` is
    the offset applied (0 where both clocks are one). info: `LslMarkerSource.clock_info()`."""
    from handcal.devices.files.session_io import load_session, save_session

    session = load_session(folder)
    recs = dict(session.extra.get("recordings") or {})
    rec = dict(recs.get(take) or {})
    origin = rec.get("origin_source_clock_s")
    offset = float(info["lsl_minus_source_s"])
    rec["lsl"] = {**info, "lsl_time_origin_s": origin + offset if origin is not None else None}
    rec["lsl_minus_source_s"] = offset
    recs[take] = rec
    save_session(folder, dataclasses.replace(session, extra={**dict(session.extra), "recordings": recs}))


def _safe_float(x) -> float | None:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


# ---------------------------------------------------------------- recovery
def _pid_alive(pid) -> bool:
    """Whether process `pid` (not this one) is running: a journal it holds is still being recorded."""
    if not isinstance(pid, int) or pid <= 0 or pid == os.getpid():
        return False
    if os.name == "nt":
        return _pid_alive_windows(pid)
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    try:                                         # a zombie (killed, not yet reaped) is not recording
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            return f.read().rsplit(")", 1)[-1].split()[0] != "Z"
    except OSError:
        return True


def _pid_alive_windows(pid: int, kernel32=None) -> bool:
    """Windows: os.kill(pid, 0) would end the process there, so ask the kernel for its exit code instead."""
    import ctypes

    k = kernel32 if kernel32 is not None else ctypes.WinDLL("kernel32")
    process_query_limited_information, still_active = 0x1000, 259
    handle = k.OpenProcess(process_query_limited_information, False, pid)
    if not handle:
        return k.GetLastError() == 5              # ERROR_ACCESS_DENIED: it runs, as another user
    try:
        code = ctypes.c_ulong()
        return bool(k.GetExitCodeProcess(handle, ctypes.byref(code))) and code.value == still_active
    finally:
        k.CloseHandle(handle)



def list_journals(session_folder) -> list[Path]:
    """Unfinished recordings of a session folder (journal directories with a header)."""
    root = Path(session_folder) / JOURNAL_DIR
    if not root.is_dir():
        return []
    return sorted(d for d in root.iterdir() if d.is_dir() and (d / HEADER_FILE).exists())


def recover(session_folder, skip_active: bool = True) -> list[str]:
    """Turn every unfinished journal of the folder into a trial; returns the trial names created.

    The name is the journal's trial name, or `<trial>_recovered` if that is taken; session.json
    gets extra.recordings[<name>].recovered = true. A torn last record is ignored. Journals still
    being written (this process, or a live process) are skipped; unreadable ones are kept and logged.
    """
    folder = Path(session_folder)
    names = []
    for journal in list_journals(folder):
        with _active_lock:
            if str(journal.resolve()) in _active_journals:
                continue
        try:
            header = json.loads((journal / HEADER_FILE).read_text(encoding="utf-8"))
            if header.get("format") != JOURNAL_FORMAT or int(header.get("version", 0)) > JOURNAL_VERSION:
                raise ValueError(f"not a version-{JOURNAL_VERSION} {JOURNAL_FORMAT} header")
        except (OSError, ValueError) as exc:
            log.warning("%s: journal header unreadable (%s); kept", journal, exc)
            continue
        if skip_active and _pid_alive(header.get("pid")):
            log.info("%s: still being recorded by process %s; skipped", journal, header.get("pid"))
            continue
        rows, torn = {}, {}
        for kind in ("markers", "glove"):
            h = header.get(kind)
            if h is not None:
                rows[kind], torn[kind] = read_journal_rows(journal / h["file"], int(h["n_columns"]))
        if not any(len(r) for r in rows.values()):
            log.info("%s: journal holds no samples; removed", journal)
            shutil.rmtree(journal, ignore_errors=True)
            continue
        extra = {"torn_bytes_ignored": {k: v for k, v in torn.items() if v}} if any(torn.values()) else {}
        trimmed, extra["window"], _ = apply_window(rows, _safe_float(header.get("t_start_source_clock")), None)
        if any(len(r) for r in trimmed.values()):       # the take from its start on, as far as it got
            rows = trimmed
        else:                                            # nothing after the start: keep what there is
            extra["window"]["problems"] = ["no sample after the take's start; everything journaled is kept"]
        trial = _finalise(folder, header, rows.get("markers"), rows.get("glove"), journal, recovered=True,
                          extra_info=extra)
        names.append(trial.name)
    return names
