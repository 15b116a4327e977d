"""Session folders (`docs/session-files.md`): session.json and the trials' marker and glove files.

load_session(folder) -> Session            validates session.json; InputError names file and field
save_session(folder, session)               validated, atomic (temp file + os.replace)
load_trial_markers(session, trial, warnings=None) -> MarkerData   spec labels first (label map, case-
                                            insensitive), only the trial's window_s, tracker.units applied
load_trial_glove(session, trial) -> GloveData   only the trial's window_s
read_markers(path, labels_map=None, unit_scale=1.0, rate_hz=None) -> MarkerData
                                            spec labels first; any file of `marker_files.MARKER_FORMATS`
                                            (.c3d / .tsv / .trc / .csv, by extension), read through
                                            `marker_files.read_marker_file`
"""
from __future__ import annotations

import json
import math
import re
from collections import OrderedDict
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

from handcal.core.atomic import atomic_write_text
from handcal.core.errors import InputError
from handcal.core.options import check_choice
from handcal.core.reading import parse_json, read_text
from handcal.devices.files.marker_files import MARKER_EXTENSIONS, read_marker_file
from handcal.devices.glove import GloveData
from handcal.devices.labels import (CLUSTER_KEY, PRESETS, apply_label_map, check_label_map,  # noqa: F401  (re-exported)
                            check_labels, resolve_labels)
from handcal.devices.markers import MarkerData
from handcal.core.records import (check_safe_name, check_started, GloveInfo, MARKER_KINDS, SESSION_FORMAT, SESSION_VERSION, Session, Subject, TrackerInfo,
                             Trial)
from handcal.core.trial_kinds import TRIAL_KINDS
from handcal.core.input_ranges import RATE_HZ, is_number
from handcal.core.units import UNITS

SESSION_FILE = "session.json"
_KNOWN_TOP = {"format", "version", "subject", "glove", "tracker", "labels", "trials", "operator", "notes",
              "calibration"}
_KNOWN_TRIAL = {"name", "kind", "markers", "glove", "validation", "window_s", "started", "object_mm"}
_DRIVE = re.compile(r"^[A-Za-z]:")


# ----------------------------------------------------------------------------- validation helpers
def _obj(value, where: str, required: bool = True) -> dict:
    if value is None and not required:
        return {}
    if not isinstance(value, dict):
        raise InputError(where, f"{_short(value)} (expected an object {{...}})")
    return value


def _short(value) -> str:
    text = json.dumps(value) if not isinstance(value, str) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _str(d: dict, key: str, where: str, required: bool = True) -> str | None:
    if key not in d or d[key] is None:
        if required:
            raise InputError(f"{where}.{key}", "missing (expected a text value)")
        return None
    v = d[key]
    if not isinstance(v, str) or (required and not v.strip()):
        raise InputError(f"{where}.{key}", f"{_short(v)} (expected a non-empty text value)")
    return v


def check_file_name(name, folder: Path | None, where: str) -> str:
    """A trial file name must stay inside the session folder: no absolute path, no '..' above it."""
    if not isinstance(name, str) or not name.strip():
        raise InputError(where, f"{_short(name)} (expected a file name inside the session folder)")
    norm = name.replace("\\", "/")
    if norm.startswith("/") or _DRIVE.match(norm):
        raise InputError(where, f"{name!r} is an absolute path (expected a file name inside the session folder)")
    depth = 0
    for part in norm.split("/"):
        if part == "..":
            depth -= 1
            if depth < 0:
                raise InputError(where, f"{name!r} points outside the session folder")
        elif part not in ("", "."):
            depth += 1
    if depth == 0:
        raise InputError(where, f"{name!r} (expected a file name inside the session folder)")
    if folder is not None:
        root = Path(folder).resolve()
        target = (root / norm).resolve()
        if target != root and root not in target.parents:
            raise InputError(where, f"{name!r} points outside the session folder (through a symbolic link)")
    return name


# ----------------------------------------------------------------------------- dict <-> Session
def session_from_dict(data, folder=None, where: str = SESSION_FILE) -> Session:
    """Validate a parsed session.json object and build the Session (InputError naming `where` + field)."""
    w = str(where)
    folder = Path(folder) if folder is not None else None
    top = _obj(data, w)
    if top.get("format") != SESSION_FORMAT:
        raise InputError(f"{w}: format", f"{_short(top.get('format'))} (expected {SESSION_FORMAT!r})")
    version = top.get("version")
    if not (isinstance(version, int) and not isinstance(version, bool) and version == SESSION_VERSION):
        raise InputError(f"{w}: version", f"{_short(version)} (expected {SESSION_VERSION}; "
                                          f"this handcal reads session version {SESSION_VERSION})")
    # subject
    if "subject" not in top:
        raise InputError(f"{w}: subject", "missing (expected id, side, hand_length_mm, palm_width_mm)")
    sub = _obj(top["subject"], f"{w}: subject")
    for key in ("id", "side", "hand_length_mm", "palm_width_mm"):
        if key not in sub:
            raise InputError(f"{w}: subject.{key}", "missing")
    try:
        subject = Subject(id=sub["id"], side=sub["side"], hand_length_mm=sub["hand_length_mm"],
                          palm_width_mm=sub["palm_width_mm"])
    except InputError as exc:
        raise InputError(f"{w}: {exc}") from None
    # glove
    g = _obj(top.get("glove"), f"{w}: glove", required=False)
    sensors = g.get("sensors", [])
    if sensors is None:
        sensors = []
    if not isinstance(sensors, list) or not all(isinstance(s, str) and s.strip() for s in sensors):
        raise InputError(f"{w}: glove.sensors", f"{_short(sensors)} (expected a list of sensor names)")
    if len({s.lower() for s in sensors}) != len(sensors):
        raise InputError(f"{w}: glove.sensors", "a sensor name appears twice")
    if "broken_sensors" in g:
        broken = _name_map(g.get("broken_sensors"), sensors, f"{w}: glove.broken_sensors", "why it is broken")
    else:
        broken = legacy_broken_sensors(top, sensors, w)
    sensor_map = _name_map(g.get("sensor_map"), sensors, f"{w}: glove.sensor_map", "the sensor it comes from")
    if sensor_map and sorted(sensor_map) != sorted(sensor_map.values()):
        raise InputError(f"{w}: glove.sensor_map", "is not a reordering (every sensor named once on each side)")
    glove = GloveInfo(model=_str(g, "model", f"{w}: glove", required=False) or GloveInfo.model,
                      serial=_str(g, "serial", f"{w}: glove", required=False), sensors=tuple(sensors),
                      broken_sensors=MappingProxyType(broken), sensor_map=MappingProxyType(sensor_map))
    # tracker
    t = _obj(top.get("tracker"), f"{w}: tracker", required=False)
    rate = t.get("rate_hz")
    if rate is not None and RATE_HZ.problem(rate):
        raise InputError(f"{w}: tracker.rate_hz", f"{RATE_HZ.problem(rate)}, or null")
    kinds = {}
    for key, allowed in (("markers_are", MARKER_KINDS), ("units", UNITS)):
        v = t.get(key)
        kinds[key] = check_choice(v, allowed, f"{w}: tracker.{key}", shown=_short(v), optional=True)
    tracker = TrackerInfo(model=_str(t, "model", f"{w}: tracker", required=False),
                          rate_hz=None if rate is None else float(rate), **kinds)
    # labels: a map or a preset name
    labels, preset = resolve_labels(top.get("labels") or None, f"{w}: labels")
    # trials
    if "trials" not in top:
        raise InputError(f"{w}: trials", "missing (expected a list of trials)")
    if not isinstance(top["trials"], list):
        raise InputError(f"{w}: trials", f"{_short(top['trials'])} (expected a list of trials)")
    trials, seen = [], {}
    for i, entry in enumerate(top["trials"]):
        tw = f"{w}: trials[{i}]"
        e = _obj(entry, tw)
        name = _str(e, "name", tw)
        check_safe_name(name, f"{tw}.name", "file name")
        if name.lower() in seen:
            raise InputError(f"{tw}.name", f"{name!r} is already the name of trials[{seen[name.lower()]}]")
        seen[name.lower()] = i
        kind = _str(e, "kind", tw)
        check_choice(kind, TRIAL_KINDS, f"{tw}.kind", what="unknown trial kind ")
        files = {}
        for key in ("markers", "glove"):
            v = e.get(key)
            files[key] = None if v is None else check_file_name(v, folder, f"{tw}.{key}")
        if files["markers"] is not None and Path(files["markers"]).suffix.lower() not in MARKER_EXTENSIONS:
            raise InputError(f"{tw}.markers", f"{files['markers']!r} (expected a {', '.join(MARKER_EXTENSIONS)} file)")
        validation = e.get("validation", False)
        if not isinstance(validation, bool):
            raise InputError(f"{tw}.validation", f"{_short(validation)} (expected true or false)")
        window = check_window(e.get("window_s"), f"{tw}.window_s")
        started = check_started(e.get("started"), f"{tw}.started")
        object_mm = e.get("object_mm")
        if object_mm is not None and not (is_number(object_mm) and 0 < float(object_mm) <= 500):
            raise InputError(f"{tw}.object_mm", f"{_short(object_mm)} (expected the object's diameter in mm, "
                                                "0-500, or null)")
        extra = {k: v for k, v in e.items() if k not in _KNOWN_TRIAL}
        trials.append(Trial(name, kind, files["markers"], files["glove"], validation, MappingProxyType(extra),
                            window, started, None if object_mm is None else float(object_mm)))
    extra = {k: v for k, v in top.items() if k not in _KNOWN_TOP}
    return Session(subject=subject, glove=glove, tracker=tracker, trials=tuple(trials),
                   labels=MappingProxyType(labels), extra=MappingProxyType(extra), path=folder,
                   labels_preset=preset, operator=_text(top, "operator", w), notes=_text(top, "notes", w),
                   calibration=_calibration_ref(top, w))


def _calibration_ref(top: dict, w: str) -> str | None:
    """`calibration` (re-donning sessions): the earlier calibration.json, a non-empty path, or absent/null."""
    v = top.get("calibration")
    if v is not None and not (isinstance(v, str) and v.strip()):
        raise InputError(f"{w}: calibration", f"{_short(v)} (expected the path of the calibration.json this "
                                              "session re-dons, or null)")
    return v


def _text(top: dict, key: str, w: str) -> str | None:
    """An optional free-text top-level key of session.json (null or absent: None)."""
    v = top.get(key)
    if v is not None and not isinstance(v, str):
        raise InputError(f"{w}: {key}", f"{_short(v)} (expected text, or null)")
    return v


def legacy_broken_sensors(top: dict, sensors, w: str) -> dict:
    """Sessions written before `glove.broken_sensors` existed: the wizard kept the sensors accepted as broken
    at the glove check under `wizard.glove_check.accepted_broken` ([{"sensor", "finding"}]). The one place
    they are read: they become `GloveInfo.broken_sensors` (and `glove.broken_sensors` when the session is
    written again). Ignored when session.json has `glove.broken_sensors`."""
    check = ((top.get("wizard") or {}).get("glove_check") or {}) if isinstance(top.get("wizard"), dict) else {}
    entries = check.get("accepted_broken") if isinstance(check, dict) else None
    if not entries:
        return {}
    where = f"{w}: wizard.glove_check.accepted_broken"
    if not isinstance(entries, list) or not all(isinstance(e, dict) and isinstance(e.get("sensor"), str)
                                                for e in entries):
        raise InputError(where, f"{_short(entries)} (expected a list of {{\"sensor\": name, \"finding\": text}})")
    found = {e["sensor"]: f"{str(e.get('finding') or 'broken').strip()}, accepted at the glove check"
             for e in entries}
    return _name_map(found, sensors, where, "why it is broken")


def _name_map(value, sensors, where: str, what: str) -> dict:
    """A `{sensor name: text}` object of session.json's glove (null or absent: {}); names must be among
    glove.sensors when that list is given."""
    if value is None:
        return {}
    if not isinstance(value, dict) or not all(isinstance(k, str) and isinstance(v, str) and v.strip()
                                              for k, v in value.items()):
        raise InputError(where, f"{_short(value)} (expected an object: sensor name -> {what})")
    known = {s.lower() for s in sensors}
    for k in value:
        if known and k.lower() not in known:
            raise InputError(f"{where}.{k}", f"not a sensor of glove.sensors ({', '.join(sensors)})")
    return dict(value)




def check_window(value, where: str) -> tuple[float, float] | None:
    """`window_s`: null or [start, end] seconds, 0 <= start < end; -> (start, end) or None."""
    if value is None:
        return None
    if (not isinstance(value, (list, tuple)) or len(value) != 2 or not all(is_number(v) for v in value)
            or not (0 <= value[0] < value[1])):
        raise InputError(where, f"{_short(list(value) if isinstance(value, tuple) else value)} "
                                "(expected [start, end] in seconds, 0 <= start < end)")
    return float(value[0]), float(value[1])


def _plain(value):
    """Mappings/tuples (MappingProxyType, frozen records' tuples) -> JSON-ready dicts/lists."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def session_to_dict(session: Session) -> dict:
    """The session.json object of `session` (unknown keys of the session and its trials included)."""
    out = {"format": SESSION_FORMAT, "version": SESSION_VERSION}
    s = session.subject
    out["subject"] = {"id": s.id, "side": s.side, "hand_length_mm": s.hand_length_mm, "palm_width_mm": s.palm_width_mm}
    g = session.glove
    out["glove"] = {"model": g.model, "serial": g.serial, "sensors": list(g.sensors)}
    if g.broken_sensors:
        out["glove"]["broken_sensors"] = dict(g.broken_sensors)
    if g.sensor_map:
        out["glove"]["sensor_map"] = dict(g.sensor_map)
    tr = session.tracker
    out["tracker"] = {"model": tr.model, "rate_hz": tr.rate_hz}
    for key, value in (("markers_are", tr.markers_are), ("units", tr.units)):
        if value is not None:
            out["tracker"][key] = value
    preset = session.labels_preset
    if preset is not None and check_label_map(PRESETS.get(preset), "preset") == check_label_map(session.labels, "labels"):
        out["labels"] = preset
    else:
        out["labels"] = {k: (list(v) if k == CLUSTER_KEY else v) for k, v in dict(session.labels).items()}
    trials = []
    for t in session.trials:
        d = {"name": t.name, "kind": t.kind}
        if t.markers is not None:
            d["markers"] = t.markers
        if t.glove is not None:
            d["glove"] = t.glove
        d["validation"] = bool(t.validation)
        if t.window_s is not None:
            d["window_s"] = [float(t.window_s[0]), float(t.window_s[1])]
        if t.started is not None:
            d["started"] = t.started
        if t.object_mm is not None:
            d["object_mm"] = float(t.object_mm)
        for k, v in (t.extra or {}).items():
            if k not in d:
                d[k] = _plain(v)
        trials.append(d)
    out["trials"] = trials
    for key, value in (("operator", session.operator), ("notes", session.notes), ("calibration", session.calibration)):
        if value is not None:
            out[key] = value
    for k, v in (session.extra or {}).items():
        if k not in out:
            out[k] = _plain(v)
    return out


# ----------------------------------------------------------------------------- files
def load_session(folder) -> Session:
    """Read and validate `<folder>/session.json`; InputError names the file and the field at fault."""
    folder = Path(folder)
    path = folder / SESSION_FILE
    text = read_text(path, not_found="not found (expected a session folder holding session.json)")
    return session_from_dict(parse_json(text, path), folder=folder, where=path)


def save_session(folder, session: Session) -> Path:
    """Write `session` as `<folder>/session.json` atomically; it is validated first (InputError)."""
    folder = Path(folder)
    path = folder / SESSION_FILE
    data = session_to_dict(session)
    try:
        text = json.dumps(data, indent=2, allow_nan=False, ensure_ascii=False) + "\n"
    except (TypeError, ValueError) as exc:
        raise InputError(path, f"session cannot be written as JSON ({exc})") from None
    session_from_dict(json.loads(text), folder=folder, where=path)  # never write what load_session rejects
    atomic_write_text(path, text)
    return path


_MARKER_CACHE: "OrderedDict[tuple, MarkerData]" = OrderedDict()
_MARKER_CACHE_SIZE = 16


def read_markers(path, labels_map: Mapping | None = None, unit_scale: float = 1.0,
                 rate_hz: float | None = None) -> MarkerData:
    """Markers of a .c3d / .tsv (Qualisys) / .trc / .csv (plain) file, spec labels first (handcal.devices.labels).
    unit_scale: mm per file unit for files that do not state units (TSV, CSV, C3D without POINT:UNITS);
    rate_hz: the tracker's rate, for a CSV without a time column.

    The last few files read are kept (keyed by path, size, modification time, label map, scale and rate), so
    a pipeline that visits a trial for several steps parses it once; each caller gets its own arrays."""
    path = Path(path)
    try:
        st = path.stat()
        lm = tuple(sorted((k, tuple(v) if isinstance(v, (list, tuple)) else v)
                          for k, v in (labels_map or {}).items()))
        key = (str(path.resolve()), st.st_size, st.st_mtime_ns, lm, float(unit_scale), rate_hz)
    except OSError:
        key = None
    if key is not None and key in _MARKER_CACHE:
        _MARKER_CACHE.move_to_end(key)
        return _copy(_MARKER_CACHE[key])
    markers = _read_markers(path, labels_map, unit_scale, rate_hz)
    if key is not None:
        _MARKER_CACHE[key] = markers
        while len(_MARKER_CACHE) > _MARKER_CACHE_SIZE:
            _MARKER_CACHE.popitem(last=False)
        return _copy(markers)
    return markers


def _copy(m: MarkerData) -> MarkerData:
    return MarkerData(m.labels, m.points.copy(), m.rate_hz, m.filled.copy(), m.source, dict(m.extra))


def _read_markers(path: Path, labels_map: Mapping | None, unit_scale: float = 1.0,
                  rate_hz: float | None = None) -> MarkerData:
    return apply_label_map(read_marker_file(path, unit_scale=unit_scale, rate_hz=rate_hz), labels_map, where=str(path))


def _trial(session: Session, trial) -> tuple[int, Trial]:
    name = trial.name if isinstance(trial, Trial) else trial
    for i, t in enumerate(session.trials):
        if t.name == name:
            return i, t
    raise InputError(f"{_session_file(session)}: trial {name!r}", "not in session.json")


def _session_file(session: Session) -> str:
    return str(Path(session.path) / SESSION_FILE) if session.path is not None else SESSION_FILE


def _trial_file(session: Session, trial, key: str) -> Path:
    i, t = _trial(session, trial)
    name = getattr(t, key)
    where = f"{_session_file(session)}: trials[{i}].{key}"
    if name is None:
        raise InputError(where, f"trial {t.name!r} has no {'marker' if key == 'markers' else 'glove'} file")
    folder = Path(session.path) if session.path is not None else Path(".")
    check_file_name(name, folder, where)
    path = folder / name.replace("\\", "/")        # "sub\\x.c3d" written on Windows reads on Linux too
    if not path.is_file():
        raise InputError(path, f"not found (named by {where})")
    return path


def load_trial_markers(session: Session, trial, warnings=None) -> MarkerData:
    """The markers of `trial` (a Trial or its name): spec labels via session.labels, then the others; only
    the trial's `window_s` (re-timed from 0); tracker.units for files without units, tracker.rate_hz for a
    CSV without times. warnings (handcal.core.notices.Warnings): gets a note of the mapping when labels were
    matched other than by their exact names."""
    i, t = _trial(session, trial)
    path = _trial_file(session, t, "markers")
    m = read_markers(path, session.labels, session.tracker.unit_scale, session.tracker.rate_hz)
    window = t.window_s
    if window is not None:
        m = _cut_markers(m, window, f"{_session_file(session)}: trials[{i}].window_s")
    if warnings is not None:
        match = m.extra.get("labels")
        if match is not None and not match.all_as_named:
            warnings.note(f"labels matched: {match.describe()}", topic="labels")
    return m


def _cut_markers(m: MarkerData, window, where: str) -> MarkerData:
    start, end = window
    duration = (m.n_frames - 1) / m.rate_hz if m.n_frames else 0.0
    if start > duration:
        raise InputError(where, f"[{start:g}, {end:g}] s starts after the end of {Path(m.source).name} "
                                f"({duration:.2f} s)")
    cut = m.window(start, end)
    if cut.n_frames < 2:
        raise InputError(where, f"[{start:g}, {end:g}] s holds {cut.n_frames} frame(s) of {Path(m.source).name} "
                                "(expected a stretch of the take)")
    return cut


def window_start_s(session: Session, trial) -> float:
    """Seconds between the start of the trial's files and its first frame (0 without window_s): the time
    of the first tracker frame inside the window (the glove is shifted by the same amount)."""
    _, t = _trial(session, trial)
    window = t.window_s
    if window is None:
        return 0.0
    rate = None
    if t.markers is not None:
        try:
            m = read_markers(_trial_file(session, t, "markers"), session.labels, session.tracker.unit_scale,
                             session.tracker.rate_hz)
            rate = m.rate_hz
        except InputError:
            rate = None
    rate = rate or session.tracker.rate_hz
    if not rate:
        return float(window[0])
    return math.ceil(window[0] * rate - 1e-9) / rate


def load_trial_glove(session: Session, trial) -> GloveData:
    """The glove samples of `trial`; if session.glove.sensors is set, those columns must all be there. With
    `window_s`, only the samples inside it, on the trial's clock (the window's first tracker frame = 0 s)."""
    from handcal.devices.files.glove_csv import read_glove_csv
    i, t = _trial(session, trial)
    g = read_glove_csv(_trial_file(session, t, "glove"), sensors=session.glove.sensors or None)
    window = t.window_s
    if window is None:
        return g
    t0 = window_start_s(session, t)
    keep = (g.time_s >= window[0] - 1e-9) & (g.time_s <= window[1] + 1e-9)
    if keep.sum() < 2:
        raise InputError(f"{_session_file(session)}: trials[{i}].window_s",
                         f"[{window[0]:g}, {window[1]:g}] s holds {int(keep.sum())} glove sample(s) of "
                         f"{Path(g.source).name or 'the glove file'}")
    return GloveData(g.time_s[keep] - t0, g.sensors, g.raw[keep], g.source)


def override_session(session: Session, labels=None, windows: Mapping | None = None) -> Session:
    """The session with `labels` (a map, a preset name, or a path to a MAP.json file: `--labels`) and
    `windows` ({trial name: (start, end) s}: `--window`) in place of what session.json says."""
    import dataclasses

    if labels is not None:
        value = labels
        if isinstance(labels, (str, Path)) and (str(labels).lower().endswith(".json") or Path(str(labels)).is_file()):
            path = Path(labels)
            text = read_text(path, not_found="not found (expected a label map MAP.json or a preset name: "
                                             f"{', '.join(PRESETS)})", unreadable="cannot be read ({exc})")
            value = parse_json(text, path)
            if isinstance(value, dict) and "labels" in value and len(value) == 1:
                value = value["labels"]
            lmap, preset = resolve_labels(value, str(path))
        else:
            lmap, preset = resolve_labels(value, "--labels")
        session = dataclasses.replace(session, labels=MappingProxyType(lmap), labels_preset=preset)
    if windows:
        trials = list(session.trials)
        for name, window in windows.items():
            i, t = _trial(session, name)
            trials[i] = dataclasses.replace(t, window_s=check_window(window, f"--window {name}"))
        session = dataclasses.replace(session, trials=tuple(trials))
    return session
