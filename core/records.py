"""Frozen records: subject, glove, tracker, trial, session (`docs/session-files.md`)."""
from __future__ import annotations

import re
from datetime import datetime
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

from handcal.core.errors import InputError
from handcal.core.input_ranges import hand_problems
from handcal.core.options import check_choice
from handcal.core.units import UNITS, unit_scale

SIDES = ("right", "left")
MARKER_KINDS = ("skin", "joint_centres")      # tracker.markers_are
SESSION_FORMAT = "handcal-session"
SESSION_VERSION = 1
_SAFE_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
# names Windows keeps for devices, whatever the case and with any extension ("nul.txt" too)
WINDOWS_RESERVED = frozenset({"CON", "PRN", "AUX", "NUL", "CONIN$", "CONOUT$"}
                             | {f"{dev}{i}" for dev in ("COM", "LPT") for i in range(10)})
_WINDOWS_FORBIDDEN = set('<>:"/\\|?*') | {chr(i) for i in range(32)}


def windows_name_problem(name: str) -> str | None:
    """Why `name` cannot be one file or folder name on Windows (the lab PC beside the tracker), or None.

    -> the words that follow the quoted name in a message, e.g. "is a device name on Windows (...)"."""
    bad = sorted(set(name) & _WINDOWS_FORBIDDEN)
    if bad:
        shown = " ".join(repr(c) for c in bad)
        return f"has {shown} (expected none of < > : \" / \\ | ? * or control characters: Windows forbids them)"
    if name.endswith((".", " ")):
        return ("ends with a dot or a space, which Windows drops (expected a name ending in a letter, a digit, "
                "'_' or '-')")
    if name.split(".")[0].rstrip(" ").upper() in WINDOWS_RESERVED:
        return ("is a device name on Windows (CON, PRN, AUX, NUL, COM0-9, LPT0-9, in any case and with any "
                "extension; expected another name)")
    return None


def check_safe_name(name: str, where: str, what: str = "folder name") -> str:
    """Return `name` if it is a safe file or folder name on every platform (letters, digits, '_', '-', '.', at
    most 64, not starting with '.', and no name Windows refuses), else raise InputError naming `where`."""
    if not isinstance(name, str) or not _SAFE_ID.match(name) or name in (".", ".."):
        raise InputError(where, f"{name!r} is not a safe {what} "
                                "(letters, digits, '_', '-', '.', at most 64, not starting with '.')")
    problem = windows_name_problem(name)
    if problem is not None:
        raise InputError(where, f"{name!r} {problem}")
    return name


def check_subject_id(subject_id: str, where: str = "subject.id") -> str:
    """Return `subject_id` if it is a safe folder name, else raise InputError (`check_safe_name`)."""
    return check_safe_name(subject_id, where, "folder name")


def check_started(value, where: str) -> str | None:
    """`trials[].started`: null or an ISO 8601 date-time with a time zone; returned as given."""
    if value is None:
        return None
    try:
        ok = isinstance(value, str) and datetime.fromisoformat(value).tzinfo is not None
    except ValueError:
        ok = False
    if not ok:
        raise InputError(where, f"{repr(value)[:60]} (expected an ISO 8601 date and time with a time zone, "
                                "e.g. 2026-12-24T09:30:00+01:00)")
    return value


@dataclass(frozen=True)
class Subject:
    id: str
    side: str
    hand_length_mm: float
    palm_width_mm: float

    def __post_init__(self):
        check_subject_id(self.id)
        if self.side not in SIDES:
            raise InputError("subject.side", f"{self.side!r} (expected 'right' or 'left')")
        for name, problem in hand_problems(self.hand_length_mm, self.palm_width_mm).items():
            raise InputError(f"subject.{name}", problem)          # the first one (handcal.core.input_ranges)


@dataclass(frozen=True)
class GloveInfo:
    """broken_sensors: sensor name -> why (`glove.broken_sensors`: nothing is fitted to them, every angle
    only they measure is NaN); sensor_map: the name a value is read under -> the sensor it really comes
    from, when the glove check found the glove's order differs from the driver's (`glove.sensor_map`,
    a permutation of sensor names; the glove files already hold the corrected columns)."""
    model: str = "5DT Data Glove 14 Ultra"
    serial: str | None = None
    sensors: tuple[str, ...] = ()
    broken_sensors: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))
    sensor_map: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))


@dataclass(frozen=True)
class TrackerInfo:
    """model, rate_hz (None: not stated); markers_are: "skin" | "joint_centres" | None (not stated: skin,
    unless the markers show otherwise); units: "mm" | "cm" | "m" | None (not stated: mm) for marker files
    that do not state their units."""
    model: str | None = None
    rate_hz: float | None = None
    markers_are: str | None = None
    units: str | None = None

    def __post_init__(self):
        check_choice(self.markers_are, MARKER_KINDS, "tracker.markers_are", optional=True)
        check_choice(self.units, UNITS, "tracker.units", optional=True)

    @property
    def unit_scale(self) -> float:
        """mm per file unit for marker files that do not state units (1 unless tracker.units says cm or m)."""
        return unit_scale(self.units)


@dataclass(frozen=True)
class Trial:
    name: str
    kind: str
    markers: str | None = None
    glove: str | None = None
    validation: bool = False
    # unknown keys of this trial's entry in session.json, kept and written back (not compared/hashed)
    extra: Mapping = field(default_factory=lambda: MappingProxyType({}), compare=False, hash=False)
    # (start, end) s: only that part of the marker and glove files is the trial; None = all of it
    window_s: tuple[float, float] | None = None
    # when the take started: ISO 8601 with a time zone on the lab's clock (`trials[].started`); None = not said
    started: str | None = None
    # the diameter of the object a `grasp_cylinder` take holds (`trials[].object_mm`, mm); None = not said
    object_mm: float | None = None


@dataclass(frozen=True)
class Session:
    subject: Subject
    glove: GloveInfo
    tracker: TrackerInfo
    trials: tuple[Trial, ...]
    # spec label -> file label, plus optionally "dorsum": (file labels of a cluster rigid with the dorsum);
    # resolved from a preset when labels_preset names one (handcal.devices.labels)
    labels: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))
    extra: Mapping = field(default_factory=lambda: MappingProxyType({}))
    path: Path | None = None
    labels_preset: str | None = None      # session.json gave `labels` as this preset's name
    operator: str | None = None           # who ran the session (`operator`), free text
    notes: str | None = None              # the operator's notes on the session (`notes`), free text
    # a re-donning session: the earlier calibration.json it re-dons (`calibration`), as written (relative to
    # the session folder or absolute); None = not a re-donning session
    calibration: str | None = None

    def trial(self, name: str) -> Trial:
        for t in self.trials:
            if t.name == name:
                return t
        raise InputError(f"{self.path or 'session'}: trial {name!r}", "not in session.json")

    def of_kind(self, kind: str, validation: bool | None = None) -> tuple[Trial, ...]:
        return tuple(t for t in self.trials if t.kind == kind and (validation is None or t.validation == validation))
