"""Tracker markers over Lab Streaming Layer: find marker streams, read their layout, `LslMarkerSource`.

The lab's tracker bridge (Qualisys, Vicon, OptiTrack LSL apps) publishes one numeric stream of
3·n channels, described in the stream's XML as `desc/channels/channel/{label, type, unit, marker}`:
labels `<marker>_X`, `_Y`, `_Z` (also `<marker>.x`, `<marker> X`, ...; or `type` PositionX with a
`marker` child), units mm / cm / m (none given: mm). Other channels (rigid bodies: a channel with an
`object` child or an Orientation type; incomplete triplets) are left out and listed in `ignored`.

    list_marker_streams(timeout=1.0) -> [LslStreamRecord]      (name, type, channels, rate, host, ...)
    marker_layout(channels, channel_count, where) -> MarkerChannelLayout
    LslMarkerSource(name=None, source_id=None, labels_map=None, ...)   a StreamSource, kind "markers"

`LslMarkerSource` emits `(k, n_labels, 3)` mm, NaN = missing (NaN or an exact (0, 0, 0) in the
stream), labels through the project's label mapping (spec labels first). Time stamps are the LSL
stamps plus the inlet's `time_correction()` (the sender's clock -> this machine's LSL clock), mapped
onto the sources' clock (`devices.lsl_clock`): the glove and the tracker share one clock.
"""
from __future__ import annotations

import re
import threading
import time
import xml.etree.ElementTree as ET
from collections import deque
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from devices.errors import InputError
from hand_model.input_ranges import UNIT_TO_MM, UNITS
from devices.lsl_clock import clock_map, import_pylsl, lsl_errors
from devices.sources import DeviceDisconnected, StreamSource

# the unit words bridges write in a stream's description -> hand_model.input_ranges.UNITS (none given: mm)
UNIT_WORDS = {"": "mm", **{u: u for u in UNITS},
              **{w + e: u for u, w in (("mm", "millimet"), ("cm", "centimet"), ("m", "met")) for e in ("er", "ers", "re", "res")}}
NUMERIC_FORMATS = {1: "float32", 2: "double64", 4: "int32", 5: "int16", 6: "int8", 7: "int64"}
_AXIS_LABEL = re.compile(r"^(.*?\S)[\s_.:/-]+(?:pos(?:ition)?[\s_.-]*)?([xyz])$", re.IGNORECASE)
_AXIS_TYPE = re.compile(r"^pos(?:ition)?[\s_.-]*([xyz])$", re.IGNORECASE)
_ROTATION_TYPE = re.compile(r"orient|rot|quat|euler|angle", re.IGNORECASE)
TIME_CORRECTION_EVERY_S = 1.0
OFFSET_HISTORY = 30
AMBIGUITY_WAIT_S = 0.5


class LslStreamNotFound(DeviceDisconnected):
    """No LSL stream matched (or it went away before it could be opened)."""


# ------------------------------------------------------------------ description
def channels_from_xml(xml_text: str) -> list[dict]:
    """The channel descriptions of a stream's XML: [{label, type, unit, marker, object}] ('' if absent).

    Reads `desc/channels/channel/*`; a `desc/channels` holding bare `label` / `unit` elements (some
    bridges write them so) gives one channel per `label`.
    """
    try:
        root = ET.fromstring(xml_text)
    except ET.ParseError:
        return []
    channels = root.find("desc/channels")
    if channels is None:
        return []
    keys = ("label", "type", "unit", "marker", "object")
    out = []
    for ch in channels.findall("channel"):
        d = {k: (ch.findtext(k) or "").strip() for k in keys}
        if ch.find("object") is not None and not d["object"]:
            d["object"] = "?"                   # an empty <object/> still marks a rigid-body channel
        out.append(d)
    if out:
        return out
    labels = [(e.text or "").strip() for e in channels.findall("label")]
    units = [(e.text or "").strip() for e in channels.findall("unit")]
    return [{"label": lab, "type": "", "unit": units[i] if i < len(units) else "", "marker": "", "object": ""}
            for i, lab in enumerate(labels)]


@dataclass(frozen=True)
class MarkerChannelLayout:
    """Where each marker's X, Y, Z are in a stream: labels (n,) as the stream spells them,
    columns (n, 3) channel indices, scale_to_mm (n, 3), ignored channel labels, generic (no labels given)."""

    labels: tuple[str, ...]
    columns: np.ndarray
    scale_to_mm: np.ndarray
    ignored: tuple[str, ...] = ()
    generic: bool = False
    unit: str = "mm"

    @property
    def n_markers(self) -> int:
        return len(self.labels)

    def points(self, values: np.ndarray, zero_is_missing: bool = True) -> np.ndarray:
        """Samples (k, channel_count) -> (k, n_markers, 3) mm; a marker with any coordinate NaN (or,
        with zero_is_missing, exactly (0, 0, 0)) is missing: all three NaN."""
        pts = np.asarray(values, dtype=np.float64)[:, self.columns] * self.scale_to_mm
        missing = np.isnan(pts).any(axis=2)
        if zero_is_missing:
            missing |= np.all(pts == 0.0, axis=2)
        pts[missing] = np.nan
        return pts


def _unit_scale(unit: str, where: str) -> float:
    key = unit.strip().lower()
    if key not in UNIT_WORDS:
        raise InputError(where, f"unit {unit!r} (expected {', '.join(UNITS[:-1])} or {UNITS[-1]})")
    return UNIT_TO_MM[UNIT_WORDS[key]]


def marker_layout(channels: list[dict], channel_count: int, where: str = "LSL stream") -> MarkerChannelLayout:
    """Group a stream's channels into markers (see the module docstring); InputError if none can be."""
    if not channels:
        if channel_count <= 0 or channel_count % 3:
            raise InputError(where, f"no channel labels in the stream description and {channel_count} channels "
                                    "(expected channels/channel/label as <marker>_X, <marker>_Y, <marker>_Z)")
        n = channel_count // 3
        labels = tuple(f"M{i + 1:03d}" for i in range(n))
        return MarkerChannelLayout(labels, np.arange(3 * n).reshape(n, 3), np.ones((n, 3)), generic=True)
    if len(channels) != channel_count:
        raise InputError(where, f"the description lists {len(channels)} channels but the stream has "
                                f"{channel_count} (expected one channels/channel entry per channel)")
    groups: dict[str, dict] = {}
    order: list[str] = []
    ignored: list[str] = []
    for i, ch in enumerate(channels):
        label = ch.get("label", "")
        ctype = ch.get("type", "")
        name = label or f"channel {i + 1}"
        if ch.get("object") or _ROTATION_TYPE.search(ctype):
            ignored.append(name)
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
            ignored.append(name)
            continue
        key = base.upper()
        if key not in groups:
            groups[key] = {"label": base}
            order.append(key)
        g = groups[key]
        if axis in g:
            raise InputError(where, f"channel {i + 1} {name!r}: marker {base!r} has two {axis} channels "
                                    f"(channels {g[axis][0] + 1} and {i + 1})")
        g[axis] = (i, _unit_scale(ch.get("unit", ""), f"{where}: channel {i + 1} {name!r}"), ch.get("unit", ""))
    labels, cols, scales, units = [], [], [], set()
    for key in order:
        g = groups[key]
        if not all(a in g for a in "XYZ"):
            ignored.extend(f"{g['label']}_{a}" for a in "XYZ" if a in g)
            continue
        labels.append(g["label"])
        cols.append([g[a][0] for a in "XYZ"])
        scales.append([g[a][1] for a in "XYZ"])
        units.update(g[a][2] or "mm" for a in "XYZ")
    if not labels:
        raise InputError(where, f"no marker channels among the {channel_count} channels (expected labels "
                                "<marker>_X, <marker>_Y, <marker>_Z; found "
                                f"{', '.join(repr(c.get('label', '')) for c in channels[:6])}"
                                f"{', ...' if len(channels) > 6 else ''})")
    return MarkerChannelLayout(tuple(labels), np.asarray(cols, dtype=int), np.asarray(scales, dtype=float),
                               tuple(ignored), unit=", ".join(sorted(units)))


# -------------------------------------------------------------- label mapping
def map_marker_labels(labels, labels_map: Mapping | None = None, where: str = "LSL stream"):
    """Stream labels -> (names, order): the project's label mapping, as files mode applies it.

    names (n,) = spec labels found (spec order), then the stream's other labels (stream order);
    order (n,) = index into `labels` of each name. Raises InputError like `apply_label_map`.
    """
    # Seam: the same mapping as files mode (devices.labels). It maps MarkerData, so run it on one
    # frame whose x coordinate is each marker's index and read the order back.
    from devices.labels import apply_label_map
    from devices.markers import MarkerData

    n = len(labels)
    probe = np.zeros((1, n, 3))
    probe[0, :, 0] = np.arange(n)
    mapped = apply_label_map(MarkerData(tuple(labels), probe, 1.0, source=where), labels_map, where=where)
    return tuple(mapped.labels), mapped.points[0, :, 0].astype(int)


# ------------------------------------------------------------------ discovery
@dataclass(frozen=True)
class LslStreamRecord:
    """A stream seen on the network. rate_hz 0 = irregular (the bridge gives no nominal rate).

    marker_labels: the markers its description lists (stream spelling); problem: why it cannot be
    opened as a marker stream ("" = it can).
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

    @property
    def label(self) -> str:
        rate = f"{self.rate_hz:g} Hz" if self.rate_hz > 0 else "irregular rate"
        return (f"{self.name} ({self.type or 'no type'}, {len(self.marker_labels)} markers / "
                f"{self.channel_count} channels, {rate}, on {self.host or '?'})")


def _record(info, full_xml: str | None) -> LslStreamRecord:
    fmt = NUMERIC_FORMATS.get(info.channel_format(), "string" if info.channel_format() == 3 else "unknown")
    base = dict(name=info.name(), type=info.type(), channel_count=int(info.channel_count()),
                rate_hz=float(info.nominal_srate()), host=info.hostname(), source_id=info.source_id(),
                uid=info.uid(), channel_format=fmt)
    where = f"LSL stream {info.name()!r}"
    if fmt not in NUMERIC_FORMATS.values():
        return LslStreamRecord(**base, problem=f"{fmt} channels (expected numbers: marker positions)")
    if full_xml is None:
        return LslStreamRecord(**base, problem="its description could not be read")
    try:
        layout = marker_layout(channels_from_xml(full_xml), base["channel_count"], where)
    except InputError as exc:
        return LslStreamRecord(**base, problem=str(exc))
    return LslStreamRecord(**base, marker_labels=layout.labels, unit=layout.unit)


def _full_xml(pylsl, info, timeout: float) -> str | None:
    try:
        inlet = pylsl.StreamInlet(info, max_buflen=1, recover=False)
        try:
            return inlet.info(timeout=timeout).as_xml()
        finally:
            inlet.close_stream()
            del inlet
    except Exception:                       # TimeoutError, LostError: the stream is not usable now
        return None


def list_marker_streams(timeout: float = 1.0, include_unusable: bool = False) -> list[LslStreamRecord]:
    """Marker streams on the network (waits `timeout` s for answers), sorted by name and host.

    Reads each numeric stream's full description (an inlet per stream) to find its markers.
    include_unusable=True also returns the other streams, with `problem` saying why.
    """
    pylsl = import_pylsl()
    out = []
    for info in pylsl.resolve_streams(wait_time=timeout):
        numeric = info.channel_format() in NUMERIC_FORMATS
        rec = _record(info, _full_xml(pylsl, info, max(timeout, 1.0)) if numeric else None)
        if include_unusable or not rec.problem:
            out.append(rec)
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
        seen = sorted({f"{i.name()!r} ({i.type()}, {i.hostname()})" for i in pylsl.resolve_streams(wait_time=0.5)})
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
    (an InputError if there is one; a slow network may hide it: prefer source_id). The constructor resolves the stream and reads its description (InputError
    if it has no markers, LslStreamNotFound if it is not there within `timeout`); `rate_hz`
    overrides the nominal rate, which, when the bridge gives none, is measured from the first
    samples. `labels_map` (spec label -> stream label) as in session.json.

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
                 ambiguity_wait_s: float = AMBIGUITY_WAIT_S):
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
        self.layout = marker_layout(channels_from_xml(full), int(self._info.channel_count()), where)
        self.stream = _record(self._info, full)
        names, self._order = map_marker_labels(self.layout.labels, labels_map, where)
        self.stream_labels = tuple(self.layout.labels[i] for i in self._order)
        rate = float(rate_hz) if rate_hz else float(self._info.nominal_srate())
        if not rate > 0:
            rate = self._measure_rate()
        self.clock_map = clock_map()
        self._tc = float("nan")
        self._tc_history: deque = deque(maxlen=OFFSET_HISTORY)
        self._tc_lock = threading.Lock()
        self._inlet = None
        self._connected = threading.Event()
        super().__init__("markers", names, rate, simulated=False,
                         description=description or f"LSL {self.stream.name} ({self.stream.source_id or 'no id'} "
                                                    f"on {self.stream.host})",
                         buffer_seconds=buffer_seconds, auto_reconnect=auto_reconnect)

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
    def _measure_rate(self) -> float:
        pylsl = self._pylsl
        inlet = pylsl.StreamInlet(self._info, max_buflen=10, recover=False)
        stamps: list[float] = []
        end = time.monotonic() + self.timeout
        try:
            while len(stamps) < 30 and time.monotonic() < end:
                _, ts = inlet.pull_chunk(timeout=0.2, max_samples=64)
                stamps.extend(ts)
        finally:
            inlet.close_stream()
        dt = np.diff(np.asarray(stamps))
        dt = dt[dt > 0]
        if dt.size < 3:
            raise LslStreamNotFound(f"LSL stream {self._info.name()!r} gives no nominal rate and sent "
                                    f"{len(stamps)} samples in {self.timeout:g} s (pass rate_hz)")
        return float(1.0 / np.median(dt))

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
        self._inlet = pylsl.StreamInlet(self._info, max_buflen=max(10, int(self.buffer.capacity / self.rate_hz) + 1),
                                        recover=True)
        try:
            self._inlet.open_stream(timeout=self.timeout)
        except self._timeout_error as exc:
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
        self._connected.set()

    def wait_connected(self, timeout: float | None = None) -> bool:
        """Wait until the device thread's inlet is connected (samples pushed from now on arrive)."""
        return self._connected.wait(timeout)

    def _close(self) -> None:
        self._connected.clear()
        inlet, self._inlet = self._inlet, None
        if inlet is not None:
            try:
                inlet.close_stream()
            except Exception:
                pass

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
        return t, pts

    def _running_status(self) -> str:
        return (f"{self.description}: streaming {len(self.names)} markers at {self.rate_hz:g} Hz; "
                f"clock offset {self.clock_offset_s * 1e3:+.2f} ms")


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None
