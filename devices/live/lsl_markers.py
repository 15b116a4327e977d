"""Tracker markers over Lab Streaming Layer: find marker streams, read their layout, `LslMarkerSource`.

The lab's tracker bridge (Qualisys, OptiTrack, PhaseSpace LSL apps, a Vicon bridge) publishes a
numeric stream described in its XML as `desc/channels/channel/{label, type, unit, marker, object}`:
labels `<marker>_X`, `_Y`, `_Z` (also `<marker>.x`, `<marker> X`, `Subject:Marker:X`, ...; or `type`
PositionX with a `marker` child), units mm / cm / m per channel or for the stream (none given: read
from the values, `guess_unit`), a marker's `_Conf` / `:Valid` channel kept with it. Other channels
(rigid bodies and segments, orientation, trigger; incomplete triplets; the repeats of a marker name)
are set aside, listed in `ignored` and said in `notes` (`docs/devices.md`, "Each bridge as it is").

    list_marker_streams(timeout=1.0) -> [LslStreamRecord]      (name, type, channels, rates, host, notes, ...)
    marker_layout(channels, channel_count, where) -> MarkerChannelLayout
    LslMarkerSource(name=None, source_id=None, labels_map=None, ...)   a StreamSource, kind "markers"

`LslMarkerSource` emits `(k, n_labels, 3)` mm, NaN = missing (NaN, an exact (0, 0, 0), a confidence
<= 0 or a valid flag 0 in the stream), labels through the project's label mapping (spec labels
first), at the rate the samples arrive at (measured before it opens). A dropped outlet is looked for
again by name and source id; the gap is noted (`notes_between`). Time stamps are the LSL
stamps plus the inlet's `time_correction()` (the sender's clock -> this machine's LSL clock), mapped
onto the sources' clock (`handcal.devices.live.lsl_clock`): the glove and the tracker share one clock.
"""
from __future__ import annotations

import dataclasses
import logging
import re
import threading
import time
import xml.etree.ElementTree as ET
from collections import deque
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from handcal.core.errors import InputError
from handcal.core.units import STREAM_UNIT_NAMES, UNIT_TO_MM, UNITS
from handcal.devices.live.lsl_clock import clock_map, import_pylsl, lsl_errors
from handcal.devices.live.sources import DeviceDisconnected, StreamSource

log = logging.getLogger(__name__)

NUMERIC_FORMATS = {1: "float32", 2: "double64", 4: "int32", 5: "int16", 6: "int8", 7: "int64"}
_AXIS_LABEL = re.compile(r"^(.*?\S)[\s_.:/-]+(?:pos(?:ition)?[\s_.-]*)?([xyz])$", re.IGNORECASE)
_AXIS_TYPE = re.compile(r"^pos(?:ition)?[\s_.-]*([xyz])$", re.IGNORECASE)
_ROTATION_TYPE = re.compile(r"orient|rot|quat|euler|angle|trigger", re.IGNORECASE)
_ROTATION_UNIT = re.compile(r"^(quaternions?|deg(rees?)?|rad(ians?)?|boolean)$", re.IGNORECASE)
_LAST_TOKEN = re.compile(r"^(.*?\S)[\s_.:/-]+(\w+)$")
_QUATERNION = re.compile(r"^q[xyzw]$", re.IGNORECASE)
_STATE_LABEL = re.compile(r"^(.*?\S)[\s_.:/-]+(conf|confidence|valid)$", re.IGNORECASE)
DEFAULT_NAME = re.compile(r"^marker\s*\d+$", re.IGNORECASE)
METRE_SPAN_LIMIT = 1.0          # positions of a hand spanning less than this (stated in no unit) are metres
TIME_CORRECTION_EVERY_S = 1.0
OFFSET_HISTORY = 30
AMBIGUITY_WAIT_S = 0.5
RATE_TOLERANCE = 0.05           # a nominal rate further than this from the measured one is not used
MIN_RATE_SAMPLES = 10           # fewer samples than this measure no rate
PROBE_S = 0.5                   # how long a stream is listened to before use (rate, units)
PROBE_MAX_SAMPLES = 2000
RECONNECT_POLL_S = 0.02         # a dropped outlet is looked for again this often (plus the resolve wait)
RESOLVE_WAVE_S = 0.1
DEFAULT_NAMES_NOTE = ("its markers have the bridge's default names (Marker0, Marker1, ...), which say nothing "
                      "about where they sit: match them in the label map table (the wizard's Map labels, or "
                      "--labels MAP.json)")


class LslStreamNotFound(DeviceDisconnected):
    """No LSL stream matched (or it went away before it could be opened)."""


# ------------------------------------------------------------------ description
def channels_from_xml(xml_text: str) -> list[dict]:
    """The channel descriptions of a stream's XML: [{label, type, unit, marker, object}] ('' if absent).

    Reads `desc/channels/channel/*`; a `desc/channels` holding bare `label` / `unit` elements (some
    bridges write them so) gives one channel per `label`. A unit given once for the whole stream
    (`desc/unit`, a single `desc/channels/unit`) is the unit of every channel that states none.
    """
    try:
        root = ET.fromstring(xml_text)
    except ET.ParseError:
        return []
    channels = root.find("desc/channels")
    if channels is None:
        return []
    keys = ("label", "type", "unit", "marker", "object")
    units = [(e.text or "").strip() for e in channels.findall("unit")]
    stream_unit = (root.findtext("desc/unit") or "").strip() or (units[0] if len(units) == 1 else "")
    out = []
    for ch in channels.findall("channel"):
        d = {k: (ch.findtext(k) or "").strip() for k in keys}
        if ch.find("object") is not None and not d["object"]:
            d["object"] = "?"                   # an empty <object/> still marks a rigid-body channel
        d["unit"] = d["unit"] or stream_unit
        out.append(d)
    if out:
        return out
    labels = [(e.text or "").strip() for e in channels.findall("label")]
    return [{"label": lab, "type": "", "unit": units[i] if len(units) > 1 and i < len(units) else stream_unit,
             "marker": "", "object": ""} for i, lab in enumerate(labels)]


def marker_sets_from_xml(xml_text: str) -> tuple[str, ...]:
    """The marker-set names a stream's description lists (OptiTrack's bridge: `setup/objects/object`
    with `class` MarkerSet and a `label`), () if none."""
    try:
        root = ET.fromstring(xml_text)
    except ET.ParseError:
        return ()
    return tuple((o.findtext("label") or "").strip() for o in root.findall("desc/setup/objects/object")
                 if (o.findtext("class") or "").strip().lower() == "markerset" and (o.findtext("label") or "").strip())


def layout_from_xml(xml_text: str, channel_count: int, where: str = "LSL stream") -> "MarkerChannelLayout":
    """`marker_layout` of a stream's full XML description (its channels and marker sets)."""
    return marker_layout(channels_from_xml(xml_text), channel_count, where, marker_sets_from_xml(xml_text))


@dataclass(frozen=True)
class MarkerChannelLayout:
    """Where each marker's X, Y, Z are in a stream: labels (n,) as the stream spells them,
    columns (n, 3) channel indices, scale_to_mm (n, 3), ignored channel labels (set aside: not
    marker positions, incomplete or duplicate), generic (no labels given).

    conf_columns / valid_columns (n,): the channel of each marker's confidence (PhaseSpace `_Conf`)
    or valid flag (Vicon `:Valid`), -1 if it has none. unit_stated: the description gives a unit
    for the positions (otherwise `with_unit` sets the one the values show). notes: what the layout
    found that the operator should know (duplicates, channels set aside), one sentence each.
    """

    labels: tuple[str, ...]
    columns: np.ndarray
    scale_to_mm: np.ndarray
    ignored: tuple[str, ...] = ()
    generic: bool = False
    unit: str = "mm"
    conf_columns: np.ndarray | None = None
    valid_columns: np.ndarray | None = None
    unit_stated: bool = True
    notes: tuple[str, ...] = ()

    @property
    def n_markers(self) -> int:
        return len(self.labels)

    @property
    def default_names(self) -> bool:
        """Every marker has a bridge's default name (PhaseSpace `Marker<id>`): only a label map can match them."""
        return bool(self.labels) and all(DEFAULT_NAME.match(lab) for lab in self.labels)

    def with_unit(self, unit: str) -> "MarkerChannelLayout":
        """The same layout with every position in `unit` (mm, cm or m): for a stream that states none."""
        return dataclasses.replace(self, scale_to_mm=np.full(self.columns.shape, UNIT_TO_MM[unit]), unit=unit)

    def points(self, values: np.ndarray, zero_is_missing: bool = True) -> np.ndarray:
        """Samples (k, channel_count) -> (k, n_markers, 3) mm. A marker is missing (all three NaN)
        when any coordinate is NaN, its confidence is <= 0 (or NaN), its valid flag is not 1, or
        (zero_is_missing) it is exactly (0, 0, 0)."""
        values = np.asarray(values, dtype=np.float64)
        pts = values[:, self.columns] * self.scale_to_mm
        missing = np.isnan(pts).any(axis=2)
        if zero_is_missing:
            missing |= np.all(pts == 0.0, axis=2)
        for cols, bad in ((self.conf_columns, lambda c: ~(c > 0)), (self.valid_columns, lambda v: ~(v >= 0.5))):
            if cols is not None and np.any(cols >= 0):
                has = cols >= 0
                missing[:, has] |= bad(values[:, cols[has]])
        pts[missing] = np.nan
        return pts


def _unit_scale(unit: str, where: str) -> float:
    key = unit.strip().lower()
    if key not in STREAM_UNIT_NAMES:
        raise InputError(where, f"unit {unit!r} (expected {', '.join(UNITS[:-1])} or {UNITS[-1]})")
    return UNIT_TO_MM[STREAM_UNIT_NAMES[key]]


def _few(names, k: int = 4) -> str:
    names = list(names)
    return ", ".join(names[:k]) + (f", ... ({len(names)} in all)" if len(names) > k else "")


def marker_layout(channels: list[dict], channel_count: int, where: str = "LSL stream",
                  marker_sets=()) -> MarkerChannelLayout:
    """Group a stream's channels into markers (see the module docstring); InputError if none can be.

    marker_sets: the marker-set names the description lists; a marker named `<set>_<marker>` (or
    `<set>:<marker>`) is then the marker `<marker>`, so the same marker in two sets is one name.

    Set aside (listed in `ignored`, said in `notes`): rigid-body / segment channels (an `object`
    child, or a name that also has orientation channels: Euler `_R/_P/_H`, quaternion `_A.._D` or
    `QX..QW`), orientation, trigger and other non-position channels, incomplete triplets, and every
    group after the first of a marker name that appears twice (OptiTrack's `all` marker set).
    """
    if not channels:
        if channel_count <= 0 or channel_count % 3:
            raise InputError(where, f"no channel labels in the stream description and {channel_count} channels "
                                    "(expected channels/channel/label as <marker>_X, <marker>_Y, <marker>_Z)")
        n = channel_count // 3
        labels = tuple(f"M{i + 1:03d}" for i in range(n))
        return MarkerChannelLayout(labels, np.arange(3 * n).reshape(n, 3), np.ones((n, 3)), generic=True,
                                   unit_stated=False)
    if len(channels) != channel_count:
        raise InputError(where, f"the description lists {len(channels)} channels but the stream has "
                                f"{channel_count} (expected one channels/channel entry per channel)")
    sets = sorted({m for m in marker_sets if m}, key=len, reverse=True)
    prefixed: set[str] = set()
    groups: list[dict] = []                 # in stream order: {key, label, X/Y/Z: (i, unit), conf, valid}
    by_key: dict[str, list[dict]] = {}
    set_aside: list[str] = []
    bodies: set[str] = set()                # keys that are rigid bodies / segments (they have an orientation)
    for i, ch in enumerate(channels):
        label = ch.get("label", "")
        ctype = ch.get("type", "")
        unit = ch.get("unit", "")
        name = label or f"channel {i + 1}"
        last = _LAST_TOKEN.match(label)
        if ch.get("object"):
            set_aside.append(name)
            continue
        if (_ROTATION_TYPE.search(ctype) or _ROTATION_UNIT.match(unit.strip())
                or (last and _QUATERNION.match(last.group(2)))):
            set_aside.append(name)
            if last:
                bodies.add(last.group(1).upper())
            continue
        ms = _STATE_LABEL.match(label)
        if ms or ctype.lower() in ("confidence", "valid"):
            base = _without_set(ch.get("marker") or (ms.group(1) if ms else ""), sets)[0]
            what = "valid" if (ms and ms.group(2).lower() == "valid") or ctype.lower() == "valid" else "conf"
            owners = by_key.get(base.upper(), [])
            owner = next((g for g in reversed(owners) if what not in g), None)
            if owner is None:
                set_aside.append(name)
            else:
                owner[what] = i
            continue
        base = axis = None
        mt = _AXIS_TYPE.match(ctype)
        if mt and ch.get("marker"):
            base, axis = ch["marker"], mt.group(1).upper()
        else:
            ml = _AXIS_LABEL.match(label)
            if ml:
                base, axis = ml.group(1), ml.group(2).upper()
        if base is None:
            set_aside.append(name)
            continue
        base, in_set = _without_set(base, sets)
        if in_set:
            prefixed.add(in_set)
        key = base.upper()
        owners = by_key.setdefault(key, [])
        g = next((g for g in owners if axis not in g), None)
        if g is None:
            g = {"key": key, "label": base, "names": []}
            owners.append(g)
            groups.append(g)
        g[axis] = (i, unit)
        g["names"].append(name)
    labels, cols, scales, conf, valid, units, stated = [], [], [], [], [], set(), False
    used: set[str] = set()
    duplicates: list[str] = []
    repeated: list[str] = []
    incomplete: list[str] = []
    for g in groups:
        if g["key"] in bodies:
            set_aside.extend(g["names"])
            continue
        if not all(a in g for a in "XYZ"):
            incomplete.extend(g["names"])
            continue
        if g["key"] in used:
            duplicates.append(g["label"])
            repeated.extend(g["names"])
            continue
        used.add(g["key"])
        labels.append(g["label"])
        cols.append([g[a][0] for a in "XYZ"])
        scales.append([_unit_scale(g[a][1], f"{where}: channel {g[a][0] + 1} {g['names'][k]!r}")
                       for k, a in enumerate("XYZ")])
        conf.append(g.get("conf", -1))
        valid.append(g.get("valid", -1))
        for a in "XYZ":
            if g[a][1]:
                stated = True
                units.add(g[a][1])
    notes = []
    if prefixed:
        notes.append(f"marker names are read without their marker set's prefix ({', '.join(sorted(prefixed))})")
    if duplicates:
        notes.append(f"{len(duplicates)} marker name{'s' if len(duplicates) > 1 else ''} appear more than once "
                     f"({_few(sorted(set(duplicates)))}): the first channels of each are used, the others ignored")
    if set_aside:
        notes.append(f"{len(set_aside)} channels that are not marker positions are set aside ({_few(set_aside)})")
    if incomplete:
        notes.append(f"{len(incomplete)} channels without the other axes of their marker are set aside "
                     f"({_few(incomplete)})")
    if not labels:
        why = (f"only rigid bodies or segments with an orientation: {_few(sorted(bodies))}" if bodies
               else "no <marker>_X, <marker>_Y, <marker>_Z labels")
        raise InputError(where, f"no marker positions among the {channel_count} channels ({why}; found "
                                f"{', '.join(repr(c.get('label', '')) for c in channels[:6])}"
                                f"{', ...' if len(channels) > 6 else ''})")
    return MarkerChannelLayout(tuple(labels), np.asarray(cols, dtype=int), np.asarray(scales, dtype=float),
                               tuple(set_aside + incomplete + repeated), unit=", ".join(sorted(units)) if stated else "mm",
                               conf_columns=np.asarray(conf, dtype=int), valid_columns=np.asarray(valid, dtype=int),
                               unit_stated=stated, notes=tuple(notes))


def _without_set(name: str, sets) -> tuple[str, str]:
    """(marker name without a leading `<set>_` / `<set>:`, the set's name or "")."""
    for st in sets:
        for sep in ("_", ":"):
            if name.upper().startswith((st + sep).upper()) and len(name) > len(st) + 1:
                return name[len(st) + 1:], st
    return name, ""


def guess_unit(layout: MarkerChannelLayout, values: np.ndarray) -> tuple[MarkerChannelLayout, str]:
    """A layout whose description states no unit, and samples of it (k, channel_count) -> (layout in
    the unit the values show, the sentence saying so). A hand's markers span well under 1 in metres and
    tens of mm or more in mm; with no value seen, mm."""
    pts = layout.points(values)
    if not np.isfinite(pts).any():
        return layout.with_unit("mm"), "the stream states no unit and sent no marker position yet: taken as mm"
    span = float(np.nanmax(np.nanmax(pts, axis=(0, 1)) - np.nanmin(pts, axis=(0, 1))))
    unit = "m" if span < METRE_SPAN_LIMIT else "mm"
    word = "metres" if unit == "m" else "mm"
    return layout.with_unit(unit), (f"the stream states no unit: its markers span {span:.3g} units, so they are "
                                    f"taken as {word}")


# -------------------------------------------------------------- label mapping
def map_marker_labels(labels, labels_map: Mapping | None = None, where: str = "LSL stream"):
    """Stream labels -> (names, order): the project's label mapping, as files mode applies it.

    names (n,) = spec labels found (spec order), then the stream's other labels (stream order);
    order (n,) = index into `labels` of each name. Raises InputError like `apply_label_map`.
    """
    # Seam: the same mapping as files mode (handcal.devices.labels). It maps MarkerData, so run it on one
    # frame whose x coordinate is each marker's index and read the order back.
    from handcal.devices.labels import apply_label_map
    from handcal.devices.markers import MarkerData

    n = len(labels)
    probe = np.zeros((1, n, 3))
    probe[0, :, 0] = np.arange(n)
    mapped = apply_label_map(MarkerData(tuple(labels), probe, 1.0, source=where), labels_map, where=where)
    return tuple(mapped.labels), mapped.points[0, :, 0].astype(int)


# ------------------------------------------------------------------ discovery
@dataclass(frozen=True)
class LslStreamRecord:
    """A stream seen on the network. rate_hz 0 = irregular (the bridge gives no nominal rate);
    measured_rate_hz: the rate its samples arrived at while it was looked at (NaN: none came).

    marker_labels: the markers its description lists (stream spelling); problem: why it cannot be
    opened as a marker stream ("" = it can); notes: what handcal makes of it (rate, units, channels
    set aside, duplicates, default names), one sentence each.
    """

    name: str
    type: str
    channel_count: int
    rate_hz: float
    host: str
    source_id: str
    uid: str
    channel_format: str
    marker_labels: tuple[str, ...] = ()
    unit: str = ""
    problem: str = ""
    measured_rate_hz: float = float("nan")
    notes: tuple[str, ...] = ()
    default_names: bool = False

    @property
    def label(self) -> str:
        rate = f"{self.rate_hz:g} Hz" if self.rate_hz > 0 else "irregular rate"
        if np.isfinite(self.measured_rate_hz) and not _rate_agrees(self.rate_hz, self.measured_rate_hz):
            rate += f", arriving at {self.measured_rate_hz:g} Hz"
        return (f"{self.name} ({self.type or 'no type'}, {len(self.marker_labels)} markers / "
                f"{self.channel_count} channels, {rate}, on {self.host or '?'})")


def _rate_agrees(nominal: float, measured: float) -> bool:
    return nominal > 0 and np.isfinite(measured) and abs(measured / nominal - 1.0) <= RATE_TOLERANCE


def measured_rate(stamps) -> float:
    """Samples' LSL stamps (k,) -> the rate they arrived at (Hz; NaN with fewer than MIN_RATE_SAMPLES):
    frames over the span of their stamps, snapped to a whole number of Hz within 0.5 %."""
    t = np.asarray(stamps, dtype=np.float64)
    t = t[np.isfinite(t)]
    if t.size < MIN_RATE_SAMPLES or not t[-1] > t[0]:
        return float("nan")
    rate = (t.size - 1) / (t[-1] - t[0])
    whole = round(rate)
    return float(whole) if whole > 0 and abs(rate / whole - 1.0) <= 0.005 else round(float(rate), 2)


def rate_decision(nominal: float, measured: float) -> tuple[float, str]:
    """The rate a take follows and the sentence saying why ("" when the stream's own rate is right).
    The measured rate wins when the nominal one is 0 or differs from it by more than 5 %."""
    if not np.isfinite(measured):
        if nominal > 0:
            return nominal, ""
        return float("nan"), "the stream gives no nominal rate and sent too few samples to measure one"
    if _rate_agrees(nominal, measured):
        return nominal, ""
    if nominal > 0:
        return measured, (f"the stream says {nominal:g} Hz but its samples arrive at {measured:g} Hz: "
                          f"the take follows {measured:g} Hz")
    return measured, f"the stream gives no nominal rate (irregular); its samples arrive at {measured:g} Hz"


def probe_samples(pylsl, info, seconds: float, timeout: float):
    """Listen to a stream for `seconds` once it is open (at most `timeout` to open it) ->
    (stamps (k,), values (k, channel_count)); nothing if it cannot be opened or sends nothing. A
    stream that has sent something but fewer than 2 * MIN_RATE_SAMPLES samples (a slow sender, a busy
    machine) is listened to longer, up to `timeout`, so that its rate can be measured."""
    n = int(info.channel_count())
    stamps: list[float] = []
    rows: list = []
    try:
        inlet = pylsl.StreamInlet(info, max_buflen=max(2, int(np.ceil(seconds)) + 1), recover=False)
        try:
            inlet.open_stream(timeout=timeout)
            start = time.monotonic()
            while len(stamps) < PROBE_MAX_SAMPLES:
                waited = time.monotonic() - start
                if waited >= seconds and (not stamps or len(stamps) >= 2 * MIN_RATE_SAMPLES or waited >= timeout):
                    break
                data, ts = inlet.pull_chunk(timeout=0.05, max_samples=256)
                stamps.extend(ts)
                rows.extend(data)
        finally:
            inlet.close_stream()
            del inlet
    except RuntimeError as exc:             # pylsl's TimeoutError, LostError (RuntimeError): what came so far is the answer
        log.debug("LSL stream %r: listening stopped (%s: %s)", info.name(), type(exc).__name__, exc)
    values = np.asarray(rows, dtype=np.float64).reshape(-1, n) if rows else np.zeros((0, n))
    return np.asarray(stamps, dtype=np.float64)[: len(values)], values


def _record(info, full_xml: str | None, stamps=None, values=None) -> LslStreamRecord:
    fmt = NUMERIC_FORMATS.get(info.channel_format(), "string" if info.channel_format() == 3 else "unknown")
    measured = measured_rate(stamps if stamps is not None else ())
    base = dict(name=info.name(), type=info.type(), channel_count=int(info.channel_count()),
                rate_hz=float(info.nominal_srate()), host=info.hostname(), source_id=info.source_id(),
                uid=info.uid(), channel_format=fmt, measured_rate_hz=measured)
    where = f"LSL stream {info.name()!r}"
    if fmt not in NUMERIC_FORMATS.values():
        return LslStreamRecord(**base, problem=f"{fmt} channels (expected numbers: marker positions)")
    if full_xml is None:
        return LslStreamRecord(**base, problem="its description could not be read")
    try:
        layout = layout_from_xml(full_xml, base["channel_count"], where)
    except InputError as exc:
        return LslStreamRecord(**base, problem=str(exc))
    notes = list(layout.notes)
    if not layout.unit_stated:
        layout, said = guess_unit(layout, values if values is not None else np.zeros((0, base["channel_count"])))
        notes.append(said)
    _, said = rate_decision(base["rate_hz"], measured)
    if said:
        notes.append(said)
    if layout.default_names:
        notes.append(DEFAULT_NAMES_NOTE)
    return LslStreamRecord(**base, marker_labels=layout.labels, unit=layout.unit, notes=tuple(notes),
                           default_names=layout.default_names)


def _full_xml(pylsl, info, timeout: float) -> str | None:
    try:
        inlet = pylsl.StreamInlet(info, max_buflen=1, recover=False)
        try:
            return inlet.info(timeout=timeout).as_xml()
        finally:
            inlet.close_stream()
            del inlet
    except RuntimeError as exc:             # pylsl's TimeoutError, LostError (RuntimeError): not usable now
        log.debug("LSL stream %r: description not read (%s: %s)", info.name(), type(exc).__name__, exc)
        return None


def describe_stream(pylsl, info, timeout: float, probe_s: float = PROBE_S) -> LslStreamRecord:
    """One resolved stream -> its LslStreamRecord: description read, samples listened to for probe_s."""
    if info.channel_format() not in NUMERIC_FORMATS:
        return _record(info, None)
    full = _full_xml(pylsl, info, timeout)
    stamps, values = probe_samples(pylsl, info, probe_s, timeout) if full is not None else (None, None)
    return _record(info, full, stamps, values)


def list_marker_streams(timeout: float = 1.0, include_unusable: bool = False,
                        probe_s: float = PROBE_S) -> list[LslStreamRecord]:
    """Marker streams on the network (waits `timeout` s for answers), sorted by name and host.

    Reads each numeric stream's full description and listens to it for `probe_s` (all streams at
    once) to measure its rate and see its units. include_unusable=True also returns the other
    streams, with `problem` saying why.
    """
    from concurrent.futures import ThreadPoolExecutor

    pylsl = import_pylsl()
    infos = pylsl.resolve_streams(wait_time=timeout)
    if not infos:
        return []
    with ThreadPoolExecutor(max_workers=min(16, len(infos))) as pool:
        recs = list(pool.map(lambda i: describe_stream(pylsl, i, max(timeout, 1.0), probe_s), infos))
    out = [r for r in recs if include_unusable or not r.problem]
    return sorted(out, key=lambda r: (r.name.lower(), r.host, r.source_id))


def _resolve(pylsl, name, source_id, timeout, ambiguity_wait_s=AMBIGUITY_WAIT_S):
    if source_id:
        found = pylsl.resolve_byprop("source_id", source_id, 1, timeout)
        if name:
            found = [f for f in found if f.name() == name]
        what = f"source_id {source_id!r}" + (f" and name {name!r}" if name else "")
    else:
        found = pylsl.resolve_byprop("name", name, 1, timeout)
        if found:                           # resolve returns at the first answer: is there a second?
            found = pylsl.resolve_byprop("name", name, 2, ambiguity_wait_s) or found
        what = f"name {name!r}"
    if not found:
        seen = sorted({f"{i.name()!r} ({i.type()}, {i.hostname()})" for i in pylsl.resolve_streams(wait_time=1.0)})
        raise LslStreamNotFound(f"no LSL stream with {what} found within {timeout:g} s (streams seen: "
                                f"{', '.join(seen) if seen else 'none'})")
    uids = {f.uid() for f in found}
    if len(uids) > 1 and not source_id:
        ids = ", ".join(sorted(f"{f.source_id() or '(none)'} on {f.hostname()}" for f in found))
        raise InputError(f"LSL stream {name!r}", f"{len(uids)} streams have this name ({ids}); choose one by source_id")
    return found[0]


# ------------------------------------------------------------------- source
class LslMarkerSource(StreamSource):
    """One LSL marker stream as a live tracker source (kind "markers").

    Opened by `source_id` (preferred: stable across restarts of the bridge) and/or `name`, or from an
    `LslStreamRecord`. By name alone it waits `ambiguity_wait_s` for a second stream of that name
    (an InputError if there is one; a slow network may hide it: prefer source_id). The constructor
    resolves the stream, reads its description (InputError if it has no marker positions,
    LslStreamNotFound if it is not there within `timeout`) and listens to it for `probe_s`: the rate
    is the one its samples arrive at when the nominal one is 0 or more than 5 % off (`rate_hz`
    overrides both), the unit the values show when the description states none; `notes` says what
    was found. `labels_map` (spec label -> stream label) as in session.json. A lost stream is looked
    for again by name and source id every 20 ms; `notes_between(t0, t1)` adds each gap in a take.

    Clock: `clock_offset_s` (the latest `time_correction()`: sender's LSL clock -> this machine's),
    `clock_offset_jitter_s` (its spread over the last 30 readings, one a second),
    `timestamp_jitter_s` (RMS deviation of the newest ~2 s of stamps from a straight line through
    their frame numbers),
    `lsl_minus_source_s` (this machine's LSL clock minus the sources' clock; 0 on Linux).
    """

    def __init__(self, name: str | None = None, *, source_id: str | None = None,
                 stream: LslStreamRecord | None = None, labels_map: Mapping | None = None,
                 timeout: float = 5.0, rate_hz: float | None = None, zero_is_missing: bool = True,
                 buffer_seconds: float = 120.0, auto_reconnect: bool = True, description: str = "",
                 ambiguity_wait_s: float = AMBIGUITY_WAIT_S, probe_s: float = PROBE_S):
        if stream is not None:
            name, source_id = name or stream.name, source_id or stream.source_id
        if not name and not source_id:
            raise ValueError("LslMarkerSource needs a stream name or source_id")
        self._pylsl = pylsl = import_pylsl()
        self._timeout_error, self._lost_error = lsl_errors(pylsl)
        self.timeout = float(timeout)
        self.zero_is_missing = bool(zero_is_missing)
        self._info = _resolve(pylsl, name, source_id, self.timeout, ambiguity_wait_s)
        where = f"LSL stream {self._info.name()!r}"
        if self._info.channel_format() not in NUMERIC_FORMATS:
            raise InputError(where, f"{_record(self._info, None).channel_format} channels (expected numbers)")
        full = _full_xml(pylsl, self._info, self.timeout)
        if full is None:
            raise LslStreamNotFound(f"{where}: its description could not be read within {self.timeout:g} s")
        self.layout = layout_from_xml(full, int(self._info.channel_count()), where)
        stamps, values = probe_samples(pylsl, self._info, probe_s, self.timeout) if probe_s > 0 else ((), None)
        self.stream = _record(self._info, full, stamps, values)
        notes = list(self.layout.notes)
        if not self.layout.unit_stated:
            self.layout, said = guess_unit(self.layout, values if values is not None
                                           else np.zeros((0, int(self._info.channel_count()))))
            notes.append(said)
        names, self._order = map_marker_labels(self.layout.labels, labels_map, where)
        self.stream_labels = tuple(self.layout.labels[i] for i in self._order)
        if rate_hz:
            rate = float(rate_hz)
        else:
            rate, said = rate_decision(float(self._info.nominal_srate()), self.stream.measured_rate_hz)
            if said and np.isfinite(rate):
                notes.append(said)
            if not rate > 0:
                raise LslStreamNotFound(f"{where} gives no nominal rate and sent {len(stamps)} samples while "
                                        "handcal listened, too few to measure its rate: start the tracker "
                                        "streaming (its live preview or a capture), then open it again")
        if self.layout.default_names and not labels_map:
            notes.append(DEFAULT_NAMES_NOTE)
        self.notes = tuple(notes)
        self._events: list[tuple[float, float, str]] = []
        self._events_lock = threading.Lock()
        self._opened_before = False
        self._gap_from: float | None = None
        self.clock_map = clock_map()
        self._tc = float("nan")
        self._tc_history: deque = deque(maxlen=OFFSET_HISTORY)
        self._tc_lock = threading.Lock()
        self._inlet = None
        self._connected = threading.Event()
        super().__init__("markers", names, rate, simulated=False,
                         description=description or f"LSL {self.stream.name} ({self.stream.source_id or 'no id'} "
                                                    f"on {self.stream.host})",
                         buffer_seconds=buffer_seconds, auto_reconnect=auto_reconnect,
                         reconnect_interval_s=RECONNECT_POLL_S)

    # ---------------------------------------------------------------- clock
    @property
    def clock_offset_s(self) -> float:
        with self._tc_lock:
            return self._tc

    @property
    def clock_offset_jitter_s(self) -> float:
        with self._tc_lock:
            h = np.array(self._tc_history)
        return float(h.std()) if h.size >= 2 else float("nan")

    @property
    def timestamp_jitter_s(self) -> float:
        t, _ = self.buffer.latest(int(min(max(8, 2 * self.rate_hz), self.buffer.capacity)))
        if t.size < 3:
            return float("nan")
        k = np.rint((t - t[0]) * self.rate_hz)          # frame numbers: a lost frame is not jitter
        if k[-1] < 2:
            return float("nan")
        fit = np.polyfit(k, t - t[0], 1)
        return float(np.sqrt(np.mean((t - t[0] - np.polyval(fit, k)) ** 2)))

    @property
    def lsl_minus_source_s(self) -> float:
        return self.clock_map.lsl_minus_source_s

    def clock_info(self) -> dict:
        """What a recording should keep about this stream and its clock (JSON-ready)."""
        return {"lsl_stream": self.stream.name, "source_id": self.stream.source_id, "host": self.stream.host,
                "uid": self.stream.uid, "stream_labels": list(self.stream_labels),
                "clock_offset_s": _finite(self.clock_offset_s), "clock_offset_jitter_s": _finite(self.clock_offset_jitter_s),
                "timestamp_jitter_s": _finite(self.timestamp_jitter_s),
                "lsl_minus_source_s": self.lsl_minus_source_s}

    # ------------------------------------------------------------ internals
    def notes_between(self, t0: float | None, t1: float | None) -> list[str]:
        """What a take from t0 to t1 (source clock; None = open) should say about this stream: how it was
        read (`notes`), then every loss of the stream in that span (a gap of missing frames)."""
        with self._events_lock:
            events = list(self._events)
        gaps = [text for a, b, text in events if (t1 is None or a <= t1) and (t0 is None or b >= t0)]
        return list(self.notes) + gaps

    def _find_again(self) -> None:
        """After the stream was lost: the bridge's new outlet, by name and source id (same layout)."""
        pylsl = self._pylsl
        pred = f"name='{_quoted(self.stream.name)}'"
        if self.stream.source_id:
            pred += f" and source_id='{_quoted(self.stream.source_id)}'"
        found = pylsl.resolve_bypred(pred, 1, RESOLVE_WAVE_S)
        if not found:
            raise LslStreamNotFound(f"{self.stream.name!r} is gone; looking for it again")
        fresh = [f for f in found if f.uid() != self._info.uid()] or found
        info = fresh[0]
        full = _full_xml(pylsl, info, self.timeout)
        if full is None:
            raise LslStreamNotFound(f"{self.stream.name!r}: the new outlet's description could not be read")
        where = f"LSL stream {info.name()!r}"
        layout = layout_from_xml(full, int(info.channel_count()), where)
        if layout.labels != self.layout.labels or not np.array_equal(layout.columns, self.layout.columns):
            raise InputError(where, "came back with other markers or channels; choose the stream again")
        self._info = info

    def _update_time_correction(self, timeout: float) -> None:
        try:
            tc = float(self._inlet.time_correction(timeout=timeout))
        except self._timeout_error:
            return
        except self._lost_error as exc:
            raise DeviceDisconnected(f"stream lost ({exc})") from exc
        with self._tc_lock:
            self._tc = tc
            self._tc_history.append(tc)
        self._tc_next = time.monotonic() + TIME_CORRECTION_EVERY_S

    def _open(self) -> None:
        pylsl = self._pylsl
        if self._opened_before:
            self._find_again()
        # recover=False: a dropped outlet raises LostError at once, and `_find_again` looks for the new one
        # faster than liblsl's own recovery would
        self._inlet = pylsl.StreamInlet(self._info, max_buflen=max(10, int(self.buffer.capacity / self.rate_hz) + 1),
                                        recover=False)
        try:
            self._inlet.open_stream(timeout=self.timeout)
        except (self._timeout_error, self._lost_error) as exc:
            raise LslStreamNotFound(f"cannot connect to {self.stream.name!r} within {self.timeout:g} s") from exc
        self._tc_next = 0.0
        self._silent = False
        self._update_time_correction(self.timeout)
        if not np.isfinite(self.clock_offset_s):
            raise LslStreamNotFound(f"{self.stream.name!r}: no clock offset within {self.timeout:g} s")
        dtype = np.float32 if self._info.channel_format() == 1 else np.float64
        self._chunk = np.zeros((max(64, int(self.rate_hz)), int(self._info.channel_count())), dtype=dtype)
        if self._info.channel_format() not in (1, 2):
            self._chunk = None                  # integer streams: let pylsl convert
        self._last_data = time.monotonic()
        self._opened_before = True
        self._connected.set()

    def wait_connected(self, timeout: float | None = None) -> bool:
        """Wait until the device thread's inlet is connected (samples pushed from now on arrive)."""
        return self._connected.wait(timeout)

    def _close(self) -> None:
        self._connected.clear()
        self._gap_from = self.newest_time       # noted as a gap if samples come again
        inlet, self._inlet = self._inlet, None
        if inlet is not None:
            try:
                inlet.close_stream()
            except RuntimeError as exc:     # pylsl's errors (RuntimeError): a lost stream may not close cleanly
                log.debug("%s: closing the inlet: %s", self.description, exc)

    def _read_block(self):
        try:
            first, ts0 = self._inlet.pull_sample(timeout=0.1)
            if ts0 is None:
                silent = time.monotonic() - self._last_data
                if silent > 2.0:
                    self._silent = True
                    self.set_status(f"{self.description}: no data for {silent:.1f} s")
                return None
            if self._chunk is not None:
                _, ts = self._inlet.pull_chunk(timeout=0.0, max_samples=self._chunk.shape[0], dest_obj=self._chunk)
                rest = self._chunk[:len(ts)]
            else:
                rest, ts = self._inlet.pull_chunk(timeout=0.0, max_samples=256)
            if time.monotonic() >= self._tc_next:
                self._update_time_correction(0.5)
        except self._lost_error as exc:
            raise DeviceDisconnected(f"stream lost ({exc})") from exc
        if self._silent:
            self._silent = False
            self.set_status(self._running_status())
        self._last_data = time.monotonic()
        values = np.vstack([np.asarray(first, dtype=np.float64)[None, :],
                            np.asarray(rest, dtype=np.float64).reshape(len(ts), len(first))])
        stamps = np.concatenate([[ts0], np.asarray(ts, dtype=np.float64)])
        pts = self.layout.points(values, self.zero_is_missing)[:, self._order]
        t = self.clock_map.from_lsl(stamps + self.clock_offset_s)
        if self._gap_from is not None:
            self._note_gap(self._gap_from, float(t[0]))
        self._gap_from = None
        return t, pts

    def _note_gap(self, last_before: float, first_after: float) -> None:
        self._gap_from = None
        missing = max(0, int(round((first_after - last_before) * self.rate_hz)) - 1)
        text = (f"the stream {self.stream.name!r} was lost and found again: {missing} frames "
                f"({first_after - last_before:.2f} s) are missing (NaN, not interpolated)")
        with self._events_lock:
            self._events.append((last_before, first_after, text))

    def _running_status(self) -> str:
        return (f"{self.description}: streaming {len(self.names)} markers at {self.rate_hz:g} Hz; "
                f"clock offset {self.clock_offset_s * 1e3:+.2f} ms")


def _quoted(text: str) -> str:
    return text.replace("'", "")


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None
