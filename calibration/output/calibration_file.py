"""The exported calibration file (JSON, format "handcal-calibration", version 1).

``build_calibration(...)`` assembles the dict from the fit; ``validate_calibration(data, where)``
checks it against ``schema/calibration.schema.json`` plus what a schema cannot say (models rebuild,
sensors belong to the glove, ranges ordered); ``save_calibration(path, data)`` validates, then writes
atomically; ``load_calibration(path)`` -> validated ``CalibrationDict`` (a dict remembering its path).
Every problem is an InputError: ``<file>: <JSON path>: <what is wrong>``, one line.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
from functools import lru_cache
from pathlib import Path
from typing import Mapping, Sequence

from handcal.core.atomic import atomic_write_text
from handcal.core.errors import InputError

FORMAT = "handcal-calibration"
VERSION = 1
SCHEMA_PATH = Path(__file__).with_name("schema") / "calibration.schema.json"


class CalibrationDict(dict):
    """A loaded calibration: a plain dict plus ``source`` (the file it came from)."""

    source: str = "calibration"


def calibration_source(calibration: Mapping, default: str | None = "calibration") -> str | None:
    """The file a calibration was loaded from (`CalibrationDict.source`), else `default` (a dict built in memory)."""
    return calibration.source if isinstance(calibration, CalibrationDict) else default


@lru_cache(maxsize=1)
def schema() -> dict:
    with open(SCHEMA_PATH, encoding="utf-8") as f:
        return json.load(f)


def program_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("handcal")
    except PackageNotFoundError:             # run from a checkout that is not installed
        return "unknown"


def _json_path(parts) -> str:
    out = "$"
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else f".{p}"
    return out


def _short(text: str, n: int = 160) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= n else text[: n - 3] + "..."


def validate_calibration(data, where: str = "calibration") -> dict:
    """Return ``data`` if it is a valid version-1 calibration, else raise InputError (one line)."""
    if not isinstance(data, dict):
        raise InputError(where, f"$: expected a JSON object, got {type(data).__name__}")
    if data.get("format") != FORMAT:
        raise InputError(where, f"$.format: {data.get('format')!r} (expected {FORMAT!r})")
    if data.get("version") != VERSION:
        raise InputError(where, f"$.version: unsupported calibration version {data.get('version')!r} "
                                f"(this program reads version {VERSION})")
    from jsonschema import Draft202012Validator
    from jsonschema.exceptions import best_match

    err = best_match(Draft202012Validator(schema()).iter_errors(data))
    if err is not None:
        raise InputError(where, f"{_json_path(err.absolute_path)}: {_short(err.message)}")
    _check_semantics(data, where)
    return data


def _check_semantics(data, where):
    from handcal.calibration.glove.models import model_from_dict

    glove_sensors = data["glove"]["sensors"]
    if data["glove"].get("sensor_map"):
        from handcal.devices.sensor_map import check_sensor_map
        check_sensor_map(data["glove"]["sensor_map"], glove_sensors, f"{where}: $.glove.sensor_map")
    for sensor, entry in data["sensors"].items():
        path = f"$.sensors.{sensor}"
        if sensor not in glove_sensors:
            raise InputError(where, f"{path}: sensor {sensor!r} is not among glove.sensors")
        lo, hi = entry["raw_range"]
        if not lo <= hi:
            raise InputError(where, f"{path}.raw_range: [{lo}, {hi}] (expected min <= max)")
        try:
            model_from_dict({**entry["model"], "raw_range": entry["raw_range"]})
        except (ValueError, KeyError, TypeError) as exc:
            raise InputError(where, f"{path}.model: {_short(exc)}") from None
        if entry["model"]["type"] == "crosstalk":
            for j, nb in enumerate(entry["model"]["params"]["neighbours"]):
                if nb not in glove_sensors:
                    raise InputError(where, f"{path}.model.params.neighbours[{j}]: {nb!r} is not among glove.sensors")
                if nb in data.get("broken_sensors", {}):
                    raise InputError(where, f"{path}.model.params.neighbours[{j}]: {nb!r} is a broken sensor "
                                            "(broken_sensors): a model cannot read it")
    skipped = data.get("skipped_sensors", {})
    for sensor in data.get("broken_sensors", {}):
        path = f"$.broken_sensors.{sensor}"
        if sensor not in glove_sensors:
            raise InputError(where, f"{path}: sensor {sensor!r} is not among glove.sensors")
        if sensor in data["sensors"]:
            raise InputError(where, f"{path}: a broken sensor has a model in sensors (expected none)")
        if sensor not in skipped:
            raise InputError(where, f"{path}: a broken sensor is not listed in skipped_sensors")
    for sensor in ((data.get("glove_drift") or {}).get("sensors") or {}):
        if sensor not in glove_sensors:
            raise InputError(where, f"$.glove_drift.sensors.{sensor}: sensor {sensor!r} is not among glove.sensors")


def _reject_constant(name):
    raise ValueError(f"{name} is not valid JSON")


def load_calibration(path) -> CalibrationDict:
    """Read and validate a calibration file -> CalibrationDict (``.source`` = the path)."""
    where = str(path)
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f, parse_constant=_reject_constant)
    except FileNotFoundError:
        raise InputError(where, "no such file (expected a handcal calibration JSON file)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(where, f"cannot read: {_short(exc)}") from None
    except ValueError as exc:       # JSONDecodeError is a ValueError
        raise InputError(where, f"not valid JSON: {_short(exc)}") from None
    validate_calibration(data, where)
    out = CalibrationDict(data)
    out.source = where
    return out


def save_calibration(path, data: Mapping) -> Path:
    """Validate ``data``, then write it atomically (temp file in the same folder + os.replace)."""
    path = Path(path)
    data = json.loads(json.dumps(dict(data), allow_nan=False, default=_jsonable))
    validate_calibration(data, str(path))
    text = json.dumps(data, indent=1, allow_nan=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, text + "\n")
    return path


def _jsonable(o):
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, (tuple, set, frozenset)):
        return list(o)
    if hasattr(o, "to_dict"):
        return o.to_dict()
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def calibration_id(calibration: Mapping) -> str:
    """A stable id of a calibration's content: 'sha256:' + the first 16 hex digits of its canonical JSON."""
    import hashlib

    text = json.dumps(dict(calibration), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return "sha256:" + hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def _finite_or_none(x):
    return None if x is None or not math.isfinite(float(x)) else float(x)


def sensor_entry(cal, validation=None) -> dict:
    """One ``sensors`` entry from a glove_fit.SensorCalibration (+ validation DiffStats or None)."""
    m = cal.model.to_dict()
    return {
        "angle": cal.angle,
        "model": {"type": m["type"], "params": m["params"], "notes": m["notes"]},
        "raw_range": [float(cal.raw_range[0]), float(cal.raw_range[1])],
        "fit_rms_deg": float(cal.fit_rms_deg),
        "cv_rms_deg": _finite_or_none(cal.cv_rms_deg),
        "cv_method": cal.cv_method,
        "candidates": {k: _finite_or_none(v) for k, v in cal.candidates.items()},
        "n_samples": int(cal.n_samples),
        "trials": list(cal.trials),
        "validation": None if validation is None else validation.to_dict(),
    }


def _record_dict(obj, keys):
    if isinstance(obj, Mapping):
        return {k: obj.get(k) for k in keys}
    return {k: getattr(obj, k) for k in keys}


def build_calibration(*, subject, glove, glove_calibration, hand_model: Mapping,
                      hand_model_provenance: Mapping, calibrated_against: Mapping[str, str],
                      calibration_trials: Sequence[str], validation_trials: Sequence[str],
                      lag=None, validation: Mapping | None = None,
                      gap_filled_fraction: Mapping | None = None, created: str | None = None,
                      notes: Sequence[str] = (), dip_coupling: Mapping | None = None,
                      static_markers: Mapping | None = None, glove_drift: Mapping | None = None,
                      glove_zero: str | None = None) -> dict:
    """The calibration-file dict (not yet validated; ``save_calibration`` validates).

    subject: handcal.core.records.Subject or dict; glove: GloveInfo or dict; glove_calibration:
    glove_fit.GloveCalibration; hand_model: HandModel.to_dict(); lag: lag.LagEstimate, a dict with
    "method" (+ stderr_s, peak_correlation), or None (= the lag was given, not estimated);
    validation: sensor -> validation.DiffStats (and "<finger>_dip_fe" -> DiffStats of the DIP `apply` infers);
    dip_coupling: finger -> handcal.calibration.personalised.coupling_fit.CouplingFit (or its dict): the DIP-PIP coupling `apply` uses.
    static_markers: `handcal.calibration.personalised.static_markers.static_markers` (where the markers sat; the OpenSim export's).
    glove_drift: handcal.calibration.glove.drift.GloveDrift.to_dict(): the glove's drift over the session.
    glove_zero: where the sensors' curves took their zero from (`ProcessOptions.glove_zero`; None: not said).
    """
    g = _record_dict(glove, ("model", "serial", "sensors"))
    g["sensors"] = list(g["sensors"])
    smap = glove.get("sensor_map") if isinstance(glove, Mapping) else glove.sensor_map     # GloveInfo
    if smap:
        g["sensor_map"] = dict(smap)         # the glove check's order: a live glove applies it (stream)
    if lag is None:
        lag_info = {"method": "given"}
    elif isinstance(lag, Mapping):
        lag_info = dict(lag)
    else:
        lag_info = lag.to_dict()
    for k in ("stderr_s", "peak_correlation"):
        if k in lag_info:
            lag_info[k] = _finite_or_none(lag_info[k])
    data = {
        "format": FORMAT,
        "version": VERSION,
        "created": created or _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "program": {"name": "handcal", "version": program_version()},
        "subject": _record_dict(subject, ("id", "side", "hand_length_mm", "palm_width_mm")),
        "glove": g,
        "sensors": {s: sensor_entry(c, (validation or {}).get(s))
                    for s, c in glove_calibration.sensors.items()},
        "skipped_sensors": dict(glove_calibration.skipped),
        **({"broken_sensors": {s: dict(b) for s, b in glove_calibration.broken.items()}}
           if glove_calibration.broken else {}),
        "calibrated_against": dict(calibrated_against),
        **({"glove_zero": str(glove_zero)} if glove_zero is not None else {}),
        "trials": {"calibration": list(calibration_trials), "validation": list(validation_trials)},
        "lag_s": float(glove_calibration.lag_s),
        "lag": lag_info,
        "hand_model": dict(hand_model),
        "hand_model_provenance": dict(hand_model_provenance),
        "gap_filled_fraction": dict(gap_filled_fraction or {}),
    }
    if dip_coupling:
        data["dip_coupling"] = {}
        for f, c in dip_coupling.items():
            entry = dict(c if isinstance(c, Mapping) else c.to_dict())
            v = (validation or {}).get(f"{f}_dip_fe")
            entry["validation"] = None if v is None else (v if isinstance(v, Mapping) else v.to_dict())
            data["dip_coupling"][f] = entry
    if static_markers:
        data["static_markers"] = dict(static_markers)
    if glove_drift is not None:
        data["glove_drift"] = dict(glove_drift)
    if notes:
        data["notes"] = list(notes)
    return data
