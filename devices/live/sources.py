"""`StreamSource`: base class of every live stream (tracker, glove, replay, simulator).

A source owns one device thread that fills `buffer` (a `RingBuffer`) and calls the sinks.
Marker sources emit `(k, n_labels, 3)` mm (NaN = missing), glove sources `(k, n_sensors)` raw
counts; `t` (k,) is seconds on the source's clock (`time.monotonic()` based for live devices, data
time for a replay, the shared simulated clock for the simulator). Whatever the clock, everything that
times a recording (its window, the elapsed time shown, the auto-stop) uses only these stamps
(`newest_time`), never the wall clock, so a source that runs late or fast is still cut right.

Subclassing: implement ONE of
- `_run(stop_event)`: a loop that calls `self._emit(t, data)` until `stop_event.is_set()`; or
- `_read_block()` -> `(t, data)` or None (nothing this time; should block briefly, e.g. <= 0.1 s),
  with optional `_open()` / `_close()` hooks; the default `_run` opens, loops, closes.
Raising `DeviceDisconnected` (or any OSError) from the thread sets state "disconnected"; any other
exception sets "error". Returning from `_run` without a stop request sets "stopped" ("finished").
With `auto_reconnect=True` a disconnected source retries `_run` every `reconnect_interval_s`.
"""
from __future__ import annotations

import logging
import threading
import time

import numpy as np

from handcal.devices.live.ringbuffer import RingBuffer

log = logging.getLogger(__name__)

STATES = ("stopped", "running", "disconnected", "error")
KINDS = ("markers", "glove")


class DeviceDisconnected(OSError):
    """The device went away (unplugged, read failed). Raised inside the device thread."""


class StreamSource:
    """One live stream: kind, names, rate_hz, simulated, description, state, buffer, sinks."""

    clock = staticmethod(time.monotonic)
    reads_hardware_order = False     # a glove whose values come in the hardware's order (the 5DT over USB)
    speed = 1.0                      # source seconds per real second (a replay or the simulator may run faster)
    side: str | None = None          # glove: the hand it is made for, 'right' | 'left'; None: cannot tell (replay)

    def __init__(self, kind: str, names, rate_hz: float, *, simulated: bool = False,
                 description: str = "", buffer_seconds: float = 120.0, capacity: int | None = None,
                 auto_reconnect: bool = False, reconnect_interval_s: float = 1.0):
        if kind not in KINDS:
            raise ValueError(f"StreamSource kind {kind!r} (expected one of {KINDS})")
        self.kind = kind
        self.names = tuple(names)
        self.rate_hz = float(rate_hz)
        self.simulated = bool(simulated)
        self.description = description or f"{kind} source"
        self.auto_reconnect = bool(auto_reconnect)
        self.reconnect_interval_s = float(reconnect_interval_s)
        width = (len(self.names), 3) if kind == "markers" else (len(self.names),)
        if capacity is None:
            capacity = max(1024, int(np.ceil(buffer_seconds * max(self.rate_hz, 1.0))))
        self.buffer = RingBuffer(capacity, width)
        self.sink_errors = 0
        self.last_sink_error: BaseException | None = None
        self._sinks: tuple = ()
        self._lock = threading.RLock()
        self._emit_lock = threading.Lock()     # buffer append + sink snapshot vs add_sink(since_t=...)
        self._state = "stopped"
        self._status = "stopped"
        self._thread: threading.Thread | None = None
        self._stop_event = threading.Event()
        self._sensor_map: dict = {}
        self._order = None                     # glove: column order applied to every block (sensor map)

    # ---------------------------------------------------------------- sensor order (glove)
    @property
    def sensor_map(self) -> dict:
        """Glove: the name a value is read under -> the sensor it really comes from, applied to every block
        emitted from now on (`handcal.devices.sensor_map`; {} = the driver's order)."""
        return dict(self._sensor_map)

    def set_sensor_map(self, mapping) -> None:
        """Glove: apply this sensor order (read name -> real sensor, a permutation; None or {} = the driver's
        order) to every block from now on: the buffer, the sinks and the recorded files see corrected columns.
        InputError for a map that is not a reordering of `names`."""
        from handcal.devices.sensor_map import check_sensor_map, sensor_order
        if self.kind != "glove":
            raise ValueError("a sensor map applies to a glove source only")
        m = check_sensor_map(mapping, self.names)
        self._sensor_map = m
        self._order = sensor_order(m, self.names) if m else None

    # ---------------------------------------------------------------- state
    @property
    def width(self) -> tuple:
        return self.buffer.width

    @property
    def state(self) -> str:
        with self._lock:
            return self._state

    @property
    def status_text(self) -> str:
        with self._lock:
            return self._status

    def _set_state(self, state: str, status: str | None = None) -> None:
        if state not in STATES:
            raise ValueError(f"state {state!r}")
        with self._lock:
            self._state = state
            self._status = status if status is not None else state
        log.debug("%s: %s (%s)", self.description, state, self._status)

    def set_status(self, status: str) -> None:
        """Change the status text only (for subclasses: e.g. 'byte order: big-endian')."""
        with self._lock:
            self._status = status

    @property
    def measured_rate_hz(self) -> float:
        """Rate from the time stamps of the newest samples (up to ~2 s of them); NaN if < 2."""
        n = int(min(max(8, 2 * self.rate_hz), self.buffer.capacity))
        t, _ = self.buffer.latest(n)
        if t.size < 2:
            return float("nan")
        span = t[-1] - t[0]
        return float((t.size - 1) / span) if span > 0 else float("nan")

    @property
    def running(self) -> bool:
        th = self._thread
        return th is not None and th.is_alive()

    @property
    def newest_time(self) -> float | None:
        """Time stamp (s, source clock) of the newest sample emitted, None before the first."""
        return self.buffer.newest_t

    def utc_of(self, t: float) -> float | None:
        """UTC (s since the epoch) when the sample stamped t (source clock) was taken: stamps on
        `time.monotonic()` (live devices; the simulator's: the hand's creation plus simulated time) map by
        the wall clock's offset from it. None where the stamps are no such clock (a replay's data time)."""
        return time.time() - time.monotonic() + float(t)

    # ---------------------------------------------------------------- sinks
    def add_sink(self, sink, since_t: float | None = None) -> None:
        """sink(t (k,), data (k, ...)) is called on the device thread for every block; must not block.

        since_t: first hand the sink the buffered samples stamped at or after since_t (those the
        source emitted before the sink was added), then every new block, in order, none twice."""
        with self._emit_lock:
            if since_t is not None:
                t, data = self.buffer.since_time(since_t)
                if t.size:
                    t.flags.writeable = False
                    data.flags.writeable = False
                    sink(t, data)
            with self._lock:
                if sink not in self._sinks:
                    self._sinks = self._sinks + (sink,)

    def remove_sink(self, sink) -> None:
        with self._lock:
            self._sinks = tuple(s for s in self._sinks if s is not sink and s != sink)

    def _emit(self, t, data) -> None:
        """Push one block (t (k,), data (k, *width)) into the buffer and every sink (device thread)."""
        t = np.array(t, dtype=np.float64).reshape(-1)
        data = np.array(data, dtype=np.float64).reshape((t.size, *self.width))
        if t.size == 0:
            return
        order = self._order
        if order is not None:
            data = data[:, order]
        t.flags.writeable = False
        data.flags.writeable = False
        with self._emit_lock:
            self.buffer.append(t, data)
            sinks = self._sinks
        for sink in sinks:                # tuple snapshot: add/remove from other threads is safe
            try:
                sink(t, data)
            except Exception as exc:      # a broken sink must not kill the device thread
                self.sink_errors += 1
                self.last_sink_error = exc
                log.exception("%s: sink %r failed", self.description, sink)

    # ------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Start the device thread (no-op if it is already running)."""
        with self._lock:
            if self.running:
                return
            self._stop_event = threading.Event()
            self._starting(self._stop_event)
            self._set_state("running", f"{self.description}: starting")
            self._thread = threading.Thread(target=self._thread_main, args=(self._stop_event,),
                                            name=f"source-{self.description}", daemon=True)
            self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        """Ask the thread to stop and join it. State becomes "stopped" (an "error" is kept)."""
        with self._lock:
            th, ev = self._thread, self._stop_event
        ev.set()
        if th is not None and th is not threading.current_thread():
            th.join(timeout)
            if th.is_alive():
                log.warning("%s: device thread did not stop within %.1f s", self.description, timeout)
        with self._lock:
            if self._state != "error":
                self._set_state("stopped", f"{self.description}: stopped")

    def reconnect(self) -> None:
        """Stop (if needed) and start again: re-opens the device."""
        self.stop()
        self.start()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until the device thread ends by itself (e.g. a replay finished). True if it ended."""
        th = self._thread
        if th is None:
            return True
        th.join(timeout)
        return not th.is_alive()

    def wait_samples(self, n: int, timeout: float = 5.0) -> bool:
        """Wait until the buffer has received at least n samples in total. True if it did."""
        end = time.monotonic() + timeout
        while self.buffer.seq < n:
            if time.monotonic() > end:
                return False
            time.sleep(0.005)
        return True

    def _thread_main(self, stop: threading.Event) -> None:
        while True:
            try:
                self._run(stop)
                if not stop.is_set():
                    self._set_state("stopped", f"{self.description}: finished")
                return
            except OSError as exc:                 # includes DeviceDisconnected, IOError
                if stop.is_set():
                    return
                self._set_state("disconnected", f"{self.description}: disconnected ({exc}); "
                                f"{self.buffer.seq} samples received are kept")
            except Exception as exc:
                log.exception("%s: device thread failed", self.description)
                self._set_state("error", f"{self.description}: error: {type(exc).__name__}: {exc}")
                return
            if not self.auto_reconnect or stop.wait(self.reconnect_interval_s):
                return

    def notes_between(self, t0: float | None, t1: float | None) -> list[str]:
        """What a take from t0 to t1 (source clock; None = open) should say about how this source was
        read (one sentence each: e.g. an LSL bridge's rate or a gap where it was lost); none here."""
        return []

    # ------------------------------------------------------ subclass hooks
    def _run(self, stop: threading.Event) -> None:
        """Default loop: _open(), then _read_block() -> _emit() until stop, then _close()."""
        self._open()
        self._set_state("running", self._running_status())
        try:
            while not stop.is_set():
                block = self._read_block()
                if block is not None:
                    self._emit(*block)
        finally:
            self._close()

    def _running_status(self) -> str:
        return f"{self.description}: running"

    def _starting(self, stop: threading.Event) -> None:
        """Called by start() before the device thread starts (its stop event identifies that run)."""

    def _open(self) -> None:
        """Open the device (raise DeviceDisconnected / OSError if it is not there)."""

    def _close(self) -> None:
        """Close the device (must not raise)."""

    def _read_block(self):
        raise NotImplementedError("a StreamSource subclass implements _run(stop_event) or _read_block()")

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.kind} {len(self.names)} @ {self.rate_hz:g} Hz {self.state}>"
