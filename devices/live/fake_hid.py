"""A fake 5DT glove behind an emulation of the `hidapi` module API (for tests and demos).

    glove = FakeGlove(counts (n, 14) ints, rate_hz=1000)     # the physical device
    hid = FakeHidModule([glove])                             # stands in for `import hid` (hidapi)
    src = Glove5DT(hid_module=hid)                           # the real backend on the fake device
    glove.unplug(); glove.replug()

Report i of the script is due at `t_plug + (i - i_plug) / rate_hz` (real time); `read()` returns
the next due report (a backlog is delivered in order, as the OS queues reports), else waits up
to the timeout and returns [] like hidapi. While unplugged the script pauses; an open handle
from before an unplug stays dead (reads raise OSError), as a vanished device node does.
"""
from __future__ import annotations

import threading
import time

import numpy as np

from handcal.devices.glove_5dt import VENDOR_ID
from handcal.devices.live.hid_5dt import encode_report


class FakeGlove:
    """Scripted glove: emits counts[i] at rate_hz; `inject` maps script index -> raw bytes to send instead."""

    def __init__(self, counts, rate_hz: float = 75.0, *, product_id: int = 0x0000, serial: str = "FAKE0001",
                 path: bytes = b"fake-5dt-0", byte_order: str = "big", report_id: bool = False,
                 loop: bool = False, inject: dict | None = None, product_string: str = "5DT Data Glove 14 Ultra"):
        self.counts = np.asarray(counts, dtype=np.int64)
        if self.counts.ndim != 2:
            raise ValueError("counts must be (n, 14) or (n, 5)")
        self.rate_hz = float(rate_hz)
        self.product_id = product_id
        self.serial = serial
        self.path = path
        self.byte_order = byte_order
        self.report_id = report_id
        self.loop = loop
        self.inject = dict(inject or {})
        self.product_string = product_string
        self.plugged = True
        self.generation = 0
        self.sent = 0                       # script index of the next report
        self._plug_t = time.monotonic()
        self._plug_i = 0
        self._cond = threading.Condition()

    # -- physical actions
    def unplug(self) -> None:
        with self._cond:
            self.plugged = False
            self.generation += 1
            self._cond.notify_all()

    def replug(self) -> None:
        with self._cond:
            self.plugged = True
            self._plug_t = time.monotonic()
            self._plug_i = self.sent
            self._cond.notify_all()

    @property
    def exhausted(self) -> bool:
        return not self.loop and self.sent >= len(self.counts)

    def info(self) -> dict:
        return {"path": self.path, "vendor_id": VENDOR_ID, "product_id": self.product_id,
                "serial_number": self.serial, "release_number": 0x0100, "manufacturer_string": "5DT",
                "product_string": self.product_string, "usage_page": 0xFF00, "usage": 1,
                "interface_number": 0}

    def _report(self, i: int) -> bytes:
        if i in self.inject:
            return bytes(self.inject[i])
        row = self.counts[i % len(self.counts)]
        return encode_report(row, self.byte_order, 0 if self.report_id else None)

    def _next(self, generation: int, timeout_s: float):
        """Next report for a handle of `generation`; b'' on timeout; raises OSError if gone."""
        end = time.monotonic() + timeout_s
        with self._cond:
            while True:
                if not self.plugged or generation != self.generation:
                    raise OSError("read error (device disconnected)")
                now = time.monotonic()
                if not self.exhausted:
                    due = self._plug_t + (self.sent - self._plug_i) / self.rate_hz
                    if due <= now:
                        i = self.sent
                        self.sent += 1
                        return self._report(i)
                    wake = min(due, end)
                else:
                    wake = end
                if now >= end:
                    return b""
                self._cond.wait(max(0.0, wake - now))


class FakeHidDevice:
    """Emulates hidapi's `hid.device`: open_path/open, read(max_length, timeout_ms), close, strings."""

    def __init__(self, module: "FakeHidModule"):
        self._module = module
        self._glove: FakeGlove | None = None
        self._generation = -1
        self._nonblocking = False

    def open_path(self, path) -> None:
        glove = self._module._by_path(path)
        if glove is None or not glove.plugged:
            raise OSError("open failed")
        self._glove, self._generation = glove, glove.generation

    def open(self, vendor_id=0, product_id=0, serial_number=None) -> None:
        for g in self._module.gloves:
            if g.plugged and VENDOR_ID == vendor_id and (product_id in (0, g.product_id)) \
                    and serial_number in (None, g.serial):
                self._glove, self._generation = g, g.generation
                return
        raise OSError("open failed")

    def _need(self) -> FakeGlove:
        if self._glove is None:
            raise ValueError("not open")
        return self._glove

    def set_nonblocking(self, v) -> int:
        self._nonblocking = bool(v)
        return 0

    def read(self, max_length: int, timeout_ms: int = 0):
        """A list of ints like hidapi (at most max_length), [] on timeout; OSError when unplugged."""
        glove = self._need()
        if self._nonblocking:
            timeout_s = 0.0
        elif timeout_ms > 0:
            timeout_s = timeout_ms / 1000.0
        else:
            timeout_s = 3600.0
        data = glove._next(self._generation, timeout_s)
        self._module.reads += 1
        return list(data[:max_length])

    def write(self, data) -> int:
        glove = self._need()
        if not glove.plugged or self._generation != glove.generation:
            raise OSError("write error")
        return len(data)

    def get_serial_number_string(self) -> str:
        return self._need().serial

    def close(self) -> None:
        self._glove = None


class FakeHidModule:
    """Stands in for the `hid` module of the `hidapi` package: enumerate() and device()."""

    def __init__(self, gloves=(), extra_devices=()):
        self.gloves = list(gloves)
        self.extra_devices = list(extra_devices)      # other vendors' HID devices (info dicts)
        self.reads = 0

    def _by_path(self, path):
        for g in self.gloves:
            if g.path == path:
                return g
        return None

    def enumerate(self, vendor_id: int = 0, product_id: int = 0) -> list[dict]:
        infos = [g.info() for g in self.gloves if g.plugged] + [dict(d) for d in self.extra_devices]
        return [i for i in infos if vendor_id in (0, i["vendor_id"]) and product_id in (0, i["product_id"])]

    def device(self) -> FakeHidDevice:
        return FakeHidDevice(self)
