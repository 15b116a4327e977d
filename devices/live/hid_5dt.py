"""5DT Data Glove over USB HID: enumeration, the report parser, and the `Glove5DT` live source.

Facts (`docs/glove-5dt.md`): vendor 0x5D70; product-ID bits: 0 left, 1 wireless, 2 second
port, 4 five-sensor model. The glove streams 64-byte input reports by itself; bytes 0-31 hold 16
int16 counts (12-bit, 0-4095), big-endian per the VRPN driver, confirmed only on the 5-sensor glove,
so the byte order is decided at run time ("auto"). A read may carry a leading report-ID byte (65).
The `hidapi` PyPI package (module `hid` with `hid.device`) is imported lazily.
"""
from __future__ import annotations

import json
import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handcal.devices.glove_5dt import COUNTS_MAX, SENSORS_5DT14, VENDOR_ID
from handcal.devices.live.sources import DeviceDisconnected, StreamSource

log = logging.getLogger(__name__)

REPORT_SIZE = 64
N_VALUES = 16
SENSOR_INDEX = {14: tuple(range(14)), 5: (0, 3, 6, 9, 12)}
PID_LEFT, PID_WIRELESS, PID_PORT2, PID_FIVE = 0x01, 0x02, 0x04, 0x10
REJECT_REASONS = ("garbage", "short", "long", "out_of_range", "info", "flat")
INFO_MASK = 0x80          # the SDK's info-packet mask (DG14U_INFO); its 32-byte layout is not public
RAW_LOG_FORMAT = "handcal-5dt-raw-reports"
RAW_LOG_VERSION = 1


class HidBackendError(RuntimeError):
    """The hidapi Python module is missing or the wrong `hid` package is installed."""


def import_hidapi():
    """Return the `hid` module of the `hidapi` package, or raise HidBackendError saying what to do."""
    try:
        import hid  # noqa: PLC0415 (lazy: heavy, optional native library)
    except ImportError as exc:
        raise HidBackendError(f"cannot import the USB HID module 'hid' ({exc}); install the 'hidapi' "
                              "package: pip install hidapi") from exc
    if hasattr(hid, "device") and hasattr(hid, "enumerate"):
        return hid
    if hasattr(hid, "Device"):
        raise HidBackendError("the installed module 'hid' comes from the PyPI package 'hid' (hid.Device API); "
                              "handcal needs the package 'hidapi' (hid.device): pip uninstall hid && pip install hidapi")
    raise HidBackendError(f"the module 'hid' at {getattr(hid, '__file__', '?')} has neither hid.device (hidapi) "
                          "nor hid.Device; install the 'hidapi' package")


# ------------------------------------------------------------------ enumeration
@dataclass(frozen=True)
class GloveDescriptor:
    """One 5DT glove seen by HID enumeration (fields decoded from the product ID)."""

    path: bytes
    vendor_id: int
    product_id: int
    hand: str                 # "right" | "left"
    sensors: int              # 14 | 5
    wireless: bool
    port: int                 # 1 | 2 (wireless port; 1 for wired)
    serial: str | None = None
    product_string: str | None = None

    @classmethod
    def from_ids(cls, path, vendor_id: int, product_id: int, serial=None, product_string=None):
        pid = int(product_id)
        return cls(path=path, vendor_id=int(vendor_id), product_id=pid,
                   hand="left" if pid & PID_LEFT else "right", sensors=5 if pid & PID_FIVE else 14,
                   wireless=bool(pid & PID_WIRELESS), port=2 if pid & PID_PORT2 else 1,
                   serial=serial or None, product_string=product_string or None)

    @property
    def label(self) -> str:
        kind = "wireless" if self.wireless else "USB"
        port = f" port {self.port}" if self.wireless else ""
        serial = f" serial {self.serial}" if self.serial else ""
        return f"5DT {self.sensors}-sensor {self.hand} glove ({kind}{port}{serial})"


def enumerate_gloves(hid_module=None) -> list[GloveDescriptor]:
    """All attached 5DT gloves (vendor 0x5D70), one per HID path, in enumeration order."""
    hid = import_hidapi() if hid_module is None else hid_module
    try:
        infos = hid.enumerate(VENDOR_ID, 0)
    except TypeError:
        infos = hid.enumerate()
    out, seen = [], set()
    for info in infos:
        if int(info.get("vendor_id", -1)) != VENDOR_ID:
            continue
        path = info.get("path")
        if path in seen:
            continue
        seen.add(path)
        out.append(GloveDescriptor.from_ids(path, info["vendor_id"], info.get("product_id", 0),
                                            info.get("serial_number"), info.get("product_string")))
    return out


# ----------------------------------------------------------------------- parser
@dataclass(frozen=True)
class ParsedReport:
    """counts (n_sensors,) int64 in 0-4095, the byte order used, and the report-ID byte if present."""

    counts: np.ndarray
    byte_order: str
    report_id: int | None = None
    values: np.ndarray = field(default=None, repr=False)    # all 16 decoded int16


class ReportParser:
    """Decode 64/65-byte 5DT input reports into counts; never raises on bad bytes.

    byte_order: "big" (VRPN), "little" or "auto". In "auto" each report that is in range (0-4095)
    in exactly one order votes for it and is decoded in that order; once one order leads by
    `decide_after` votes it is locked in `byte_order_` and later reports must be in range in it.
    A report in range in both orders before the decision is decoded tentatively big-endian.
    Never data (a report that does not read as plausible 12-bit counts): counts outside 0-4095 in the
    order used -> "out_of_range" (big-endian, a first byte with the SDK's info mask 0x80 is a negative
    count); before the order is decided, a first byte with the mask -> "info" (it reads in range only
    little-endian, where byte 0 is a low byte: an info block is as likely as data, so it neither votes
    nor is data); every used value the same (a blank block, never 14 worn fibres) -> "flat".
    Rejected reports are counted in `rejected_[reason]` (reasons: REJECT_REASONS).
    """

    def __init__(self, n_sensors: int = 14, byte_order: str = "auto", decide_after: int = 3):
        if n_sensors not in SENSOR_INDEX:
            raise ValueError(f"n_sensors {n_sensors} (expected 14 or 5)")
        if byte_order not in ("auto", "big", "little"):
            raise ValueError(f"byte_order {byte_order!r} (expected 'auto', 'big' or 'little')")
        self.n_sensors = n_sensors
        self.byte_order = byte_order
        self.decide_after = int(decide_after)
        self._index = np.array(SENSOR_INDEX[n_sensors])
        self.byte_order_: str | None = None if byte_order == "auto" else byte_order
        self.votes_ = {"big": 0, "little": 0}
        self.accepted_ = 0
        self.ambiguous_ = 0
        self.rejected_ = {r: 0 for r in REJECT_REASONS}
        self.last_reject_reason_: str | None = None
        self._lock = threading.Lock()

    @property
    def n_rejected(self) -> int:
        return sum(self.rejected_.values())

    def _reject(self, reason: str, detail: str):
        self.rejected_[reason] += 1
        self.last_reject_reason_ = f"{reason}: {detail}"
        return None

    def _valid(self, values: np.ndarray) -> bool:
        used = values[self._index]
        return bool(np.all((used >= 0) & (used <= COUNTS_MAX)))

    def parse(self, report) -> ParsedReport | None:
        """One read (bytes, bytearray, or hidapi's list of ints) -> ParsedReport, or None if rejected."""
        with self._lock:
            return self._parse(report)

    def _parse(self, report):
        try:
            raw = bytes(report)
        except (TypeError, ValueError) as exc:
            return self._reject("garbage", f"not a byte string ({type(report).__name__}: {exc})")
        report_id = None
        if len(raw) == REPORT_SIZE + 1:           # hidapi may prepend the report-ID byte
            report_id, raw = raw[0], raw[1:]
        elif len(raw) < REPORT_SIZE:
            return self._reject("short", f"{len(raw)} bytes (expected 64 or 65)")
        elif len(raw) > REPORT_SIZE + 1:
            return self._reject("long", f"{len(raw)} bytes (expected 64 or 65)")
        big = np.frombuffer(raw, dtype=">i2", count=N_VALUES).astype(np.int64)
        little = np.frombuffer(raw, dtype="<i2", count=N_VALUES).astype(np.int64)
        if self.byte_order_ is not None:
            order = self.byte_order_
            values = big if order == "big" else little
            if not self._valid(values):
                return self._reject("out_of_range", f"counts outside 0-{COUNTS_MAX} ({order}-endian)")
        else:
            ok_big, ok_little = self._valid(big), self._valid(little)
            if not (ok_big or ok_little):
                return self._reject("out_of_range", f"counts outside 0-{COUNTS_MAX} in either byte order")
            if raw[0] & INFO_MASK:      # in range only little-endian: an info packet as likely as data
                return self._reject("info", f"first byte 0x{raw[0]:02x} has the info mask 0x80 (layout unknown) "
                                            "and the byte order is not known yet")
            if ok_big and ok_little:
                self.ambiguous_ += 1
                lead = "little" if self.votes_["little"] > self.votes_["big"] else "big"
                order = lead
            else:
                order = "big" if ok_big else "little"
                self.votes_[order] += 1
                other = "little" if order == "big" else "big"
                if self.votes_[order] - self.votes_[other] >= self.decide_after:
                    self.byte_order_ = order
            values = big if order == "big" else little
        used = values[self._index]
        if used.size > 1 and np.all(used == used[0]):
            return self._reject("flat", f"every value reads {int(used[0])} (not {self.n_sensors} worn sensors)")
        self.accepted_ += 1
        values.flags.writeable = False
        return ParsedReport(counts=values[self._index].copy(), byte_order=order, report_id=report_id,
                            values=values)

    def describe(self) -> str:
        """One line on the byte order and the rejects, for a status bar."""
        if self.byte_order_ is None:
            order = "byte order not decided yet" if self.byte_order == "auto" else ""
        elif self.byte_order == "auto":
            order = (f"byte order {self.byte_order_}-endian (detected: {self.votes_[self.byte_order_]} reports "
                     f"in range only that way)")
        else:
            order = f"byte order {self.byte_order_}-endian (configured)"
        rej = self.n_rejected
        rej_text = f"; {rej} reports rejected (last: {self.last_reject_reason_})" if rej else ""
        return order + rej_text


def encode_report(counts, byte_order: str = "big", report_id: int | None = None, tail: bytes = b"") -> bytes:
    """Inverse of the parser (for the fake device and tests): counts (14,) or (5,) -> 64/65 bytes."""
    counts = np.asarray(counts, dtype=np.int64).reshape(-1)
    idx = SENSOR_INDEX.get(counts.size)
    if idx is None:
        raise ValueError(f"{counts.size} counts (expected 14 or 5)")
    values = np.zeros(N_VALUES, dtype=np.int64)
    values[list(idx)] = counts
    body = values.astype(">i2" if byte_order == "big" else "<i2").tobytes()
    body = (body + tail + bytes(REPORT_SIZE))[:REPORT_SIZE]
    return (bytes([report_id]) if report_id is not None else b"") + body


# ---------------------------------------------------------------- live source
class Glove5DT(StreamSource):
    """Live 5DT glove over hidapi: one report -> one sample, stamped with time.monotonic().

    hid_module: module-like with enumerate() and device() (default: the real hidapi, lazily).
    hid_factory: callable -> unopened device object with open_path/read/close (default hid_module.device).
    path: HID path to open; None = the first glove enumerated (matching `serial` and `hand` if given).
    Unplugging ends the stream with state "disconnected"; reconnect() or auto_reconnect re-opens it.
    sensor_map: the sensor order the glove check found (read name -> real sensor, `StreamSource.set_sensor_map`).
    start_raw_log(path) / stop_raw_log(): every report read, as bytes, to a file (`RawReportLog`).
    """

    reads_hardware_order = True

    def __init__(self, path=None, *, hid_module=None, hid_factory=None, serial: str | None = None,
                 hand: str | None = None, n_sensors: int = 14, byte_order: str = "auto",
                 read_timeout_ms: int = 100, silence_timeout_s: float = 2.0, auto_reconnect: bool = False,
                 rate_hz: float = 75.0, description: str = "", buffer_seconds: float = 120.0,
                 sensor_map=None):
        names = tuple(SENSORS_5DT14[i] for i in SENSOR_INDEX[n_sensors])
        super().__init__("glove", names, rate_hz, simulated=False,
                         description=description or f"5DT {n_sensors}-sensor glove",
                         buffer_seconds=buffer_seconds, auto_reconnect=auto_reconnect)
        self._hid_module = hid_module
        self._hid_factory = hid_factory
        self.path = path
        self.serial = serial
        self.hand = hand
        self.n_sensors = n_sensors
        self.read_timeout_ms = int(read_timeout_ms)
        self.silence_timeout_s = float(silence_timeout_s)
        self.parser = ReportParser(n_sensors, byte_order)
        if sensor_map:
            self.set_sensor_map(sensor_map)           # the order the glove check found (glove.sensor_map)
        self.descriptor: GloveDescriptor | None = None
        self._dev = None
        self.reports_read = 0
        self._raw_log = None                  # RawReportLog while the raw reports are written to a file
        self._raw_lock = threading.Lock()

    @property
    def side(self) -> str | None:
        """'right' | 'left' from the USB product ID of the glove found (bit 0), else the `hand` asked for."""
        return self.descriptor.hand if self.descriptor is not None else self.hand

    # -- hid plumbing
    def _module(self):
        if self._hid_module is None:
            self._hid_module = import_hidapi()
        return self._hid_module

    def _find_path(self):
        if self.path is not None and self._hid_module is None and self._hid_factory is not None:
            return self.path                          # explicit path, injected factory: no enumeration
        gloves = enumerate_gloves(self._module())
        for g in gloves:
            if self.path is not None and g.path != self.path:
                continue
            if self.serial is not None and g.serial != self.serial:
                continue
            if self.hand is not None and g.hand != self.hand:
                continue
            if g.sensors != self.n_sensors:
                continue
            self.descriptor = g
            return g.path
        want = ", ".join(f"{k} {v}" for k, v in (("path", self.path), ("serial", self.serial),
                                                 ("hand", self.hand)) if v is not None)
        raise DeviceDisconnected(f"no {self.n_sensors}-sensor 5DT glove found"
                                 + (f" with {want}" if want else "") + " (is it plugged in?)")

    def _open(self) -> None:
        path = self._find_path()
        factory = self._hid_factory or self._module().device
        dev = factory()
        try:
            dev.open_path(path)
        except (OSError, IOError) as exc:
            raise DeviceDisconnected(f"cannot open {path!r}: {exc} (unplugged, or no permission: "
                                     "on Linux a udev rule for vendor 5d70 is needed)") from exc
        self._dev = dev
        if self.serial is None:
            try:
                self.serial = dev.get_serial_number_string() or None
            except (OSError, ValueError) as exc:      # hidapi's errors; optional: some devices have no serial
                log.info("%s: no serial number (%s)", path, exc)
        self._last_report_t = self.clock()

    def _running_status(self) -> str:
        where = self.descriptor.label if self.descriptor else self.description
        return f"{where}: streaming; {self.parser.describe()}"

    def _still_enumerated(self) -> bool:
        if self._hid_module is None:
            return True
        try:
            return any(g.path == self.path or (self.descriptor and g.path == self.descriptor.path)
                       for g in enumerate_gloves(self._hid_module))
        except OSError as exc:                        # hidapi could not enumerate now: the read decides
            log.debug("%s: enumerating HID devices failed (%s)", self.description, exc)
            return True

    def _read_block(self):
        dev = self._dev
        try:
            data = dev.read(REPORT_SIZE + 1, self.read_timeout_ms)
        except (OSError, IOError, ValueError) as exc:   # hidapi: IOError on read error, ValueError if closed
            raise DeviceDisconnected(f"read failed: {exc}") from exc
        t = self.clock()
        if data is None or (isinstance(data, int) and data < 0):
            raise DeviceDisconnected("read returned an error")
        if len(data) == 0:                              # timeout: the glove streams by itself
            silent = t - self._last_report_t
            if silent > self.silence_timeout_s:
                if not self._still_enumerated():
                    raise DeviceDisconnected(f"no data for {silent:.1f} s and the glove is no longer listed")
                self.set_status(f"{self.description}: no data for {silent:.1f} s")
            return None
        self.reports_read += 1
        self._last_report_t = t
        parsed = self.parser.parse(data)
        with self._raw_lock:
            if self._raw_log is not None:
                self._raw_log.write(t, data, parsed, self.parser.last_reject_reason_)
        if parsed is None:
            if self.parser.n_rejected in (1, 10, 100) or self.parser.n_rejected % 1000 == 0:
                self.set_status(self._running_status())
            return None
        if self.parser.accepted_ <= self.parser.decide_after + 1 or self.reports_read % 256 == 0:
            self.set_status(self._running_status())
        return np.array([t]), parsed.counts[None, :].astype(np.float64)

    # -- the raw reports to a file (what a lab's glove sends)
    def start_raw_log(self, path) -> Path:
        """Write every report read from now on, accepted or not, to `path` (`RawReportLog`); returns it."""
        info = {"descriptor": None if self.descriptor is None else {
                    "vendor_id": f"0x{self.descriptor.vendor_id:04x}", "product_id": f"0x{self.descriptor.product_id:04x}",
                    "hand": self.descriptor.hand, "sensors": self.descriptor.sensors, "wireless": self.descriptor.wireless,
                    "serial": self.descriptor.serial, "product_string": self.descriptor.product_string},
                "n_sensors": self.n_sensors, "sensor_names": list(self.names), "byte_order": self.parser.describe(),
                "sensor_map_applied_after_parsing": self.sensor_map}
        log_ = RawReportLog(path, info)
        with self._raw_lock:
            old, self._raw_log = self._raw_log, log_
        if old is not None:
            old.close()
        return log_.path

    def stop_raw_log(self) -> int:
        """Stop writing raw reports; the number written (0 if none was being written)."""
        with self._raw_lock:
            log_, self._raw_log = self._raw_log, None
        return log_.close() if log_ is not None else 0

    @property
    def raw_log_path(self) -> Path | None:
        log_ = self._raw_log
        return log_.path if log_ is not None else None

    def _close(self) -> None:
        dev, self._dev = self._dev, None
        if dev is not None:
            try:
                dev.close()
            except (OSError, ValueError) as exc:      # hidapi: an unplugged or already closed device
                log.debug("%s: closing the device: %s", self.description, exc)


class RawReportLog:
    """The glove's raw reports, one a line, written as they arrive (flushed every line).

    Text, UTF-8: line 1 `# handcal-5dt-raw-reports 1`, line 2 `# ` + JSON (the glove as enumerated, the
    parser's byte order, the wall-clock start), line 3 the column names, then per report
    `t_s<TAB>n_bytes<TAB>hex<TAB>verdict`: t_s seconds since the file started (time.monotonic), the
    bytes as read (64, or 65 with a leading report-ID byte), and `data` or why it is not
    (`hid_5dt.REJECT_REASONS`: its detail)."""

    def __init__(self, path, info: dict):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "w", encoding="utf-8", newline="\n")
        self._t0 = time.monotonic()
        self.n = 0
        head = {"format": RAW_LOG_FORMAT, "version": RAW_LOG_VERSION,
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), **info}
        self._f.write(f"# {RAW_LOG_FORMAT} {RAW_LOG_VERSION}\n# {json.dumps(head)}\n"
                      "t_s\tn_bytes\thex\tverdict\n")
        self._f.flush()

    def write(self, t: float, data, parsed, reason: str | None) -> None:
        raw = bytes(data)
        verdict = "data" if parsed is not None else (reason or "rejected")
        self._f.write(f"{t - self._t0:.6f}\t{len(raw)}\t{raw.hex()}\t{verdict}\n")
        self._f.flush()
        self.n += 1

    def close(self) -> int:
        if not self._f.closed:
            self._f.close()
        return self.n


def read_raw_log(path) -> tuple[dict, list[tuple[float, bytes, str]]]:
    """(header dict, [(t_s, report bytes, verdict)]) of a RawReportLog file; InputError if it is not one."""
    from handcal.core.errors import InputError
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    if len(lines) < 3 or lines[0] != f"# {RAW_LOG_FORMAT} {RAW_LOG_VERSION}":
        raise InputError(str(path), f"line 1: expected '# {RAW_LOG_FORMAT} {RAW_LOG_VERSION}'")
    head = json.loads(lines[1][2:])
    rows = []
    for i, line in enumerate(lines[3:], start=4):
        parts = line.split("\t")
        if len(parts) != 4:
            raise InputError(f"{path}: line {i}", f"{len(parts)} fields (expected 4: t_s, n_bytes, hex, verdict)")
        rows.append((float(parts[0]), bytes.fromhex(parts[2]), parts[3]))
    return head, rows
