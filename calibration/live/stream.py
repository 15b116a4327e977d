"""Calibrated joint angles, live: glove blocks in, `apply`'s angles out, published as they come.

    BlockCalibrator(calibration, sensors)(t, raw) -> (t - lag_s, degrees (k, n_columns), out_of_range)
        exactly `handcal.calibration.glove.apply.apply_calibration` on each block (same columns, same numbers)
    GloveLslTime(source)(t, arrival) -> the glove stamps on the LSL clock
    AngleStreamer(calibration, source, publish)   a sink queues each block; step()/run() calibrate and
        publish it on the caller's thread, timing every sample from its arrival to its publication
    run_stream(...)                              the loop of `handcal stream` (until stop or end of file)
    BackgroundAngleStream(calibration, source, name)   the same in a thread, for the wizard's button
    calibration_id(calibration), stream_meta(calibration, glove_description)   the stream description

The published stamp of a sample is its glove time on the LSL clock minus the glove lag found at
calibration, so the angles line up with the tracker's stream, as `apply` puts them on the tracker's
clock.
"""
from __future__ import annotations

import math
import queue
import threading
import time

import numpy as np

from handcal.calibration.output.calibration_file import calibration_id  # noqa: F401  (its home; the stream's description uses it)
from handcal.calibration.output.calibration_file import calibration_source

STREAM_TYPE = "JointAngles"


# ------------------------------------------------------------------ calibrate
class BlockCalibrator:
    """`apply_calibration` on live blocks of raw counts (k, len(sensors)) of the glove's `sensors`.

    Built once (`handcal.calibration.glove.apply.CalibrationApplier`: models, couplings and count tables), so a glove
    whose sensors do not match the calibration fails at once (InputError naming `source`), `columns`
    are known before data comes, and a block costs a few table look-ups.
    """

    def __init__(self, calibration: dict, sensors, source: str = "glove"):
        from handcal.calibration.glove.apply import CalibrationApplier

        self.calibration = calibration
        self.sensors = tuple(sensors)
        self.source = source
        self.applier = CalibrationApplier(calibration, self.sensors, source)
        self.flag_sensors = self.applier.flag_sensors
        self.columns = self.applier.columns

    def __call__(self, t, raw):
        """-> (t - lag_s (k,), degrees (k, n_columns), out_of_range (k, len(flag_sensors)) bool)."""
        return self.applier(t, raw)




def stream_meta(calibration: dict, glove_description: str = "", anonymous: bool = False) -> dict:
    """The JointAngles stream's description: subject, calibration (id, file, created, lag), glove, timing.

    Every machine on the lab's network can read it. anonymous: without what identifies the subject
    (the subject's id, the calibration file's path, the glove source's description, which may name a
    replayed file); the hand's side and the calibration's content id stay."""
    subject = calibration.get("subject", {})
    glove = calibration.get("glove", {})
    return {
        "subject": {"side": subject.get("side")} if anonymous else {"id": subject.get("id"), "side": subject.get("side")},
        "calibration": {"id": calibration_id(calibration),
                        "file": None if anonymous else calibration_source(calibration, None),
                        "created": calibration.get("created"),
                        "program": (calibration.get("program") or {}).get("version"),
                        "lag_s": calibration.get("lag_s"),
                        "calibrated_against": calibration.get("calibrated_against") or None},
        "glove": {"model": glove.get("model"), "serial": glove.get("serial"),
                  "source": None if anonymous else (glove_description or None)},
        "timing": {"stamps": "glove sample time minus lag_s: the tracker's clock",
                   "missing": "NaN"},
        "acquisition": {"manufacturer": "handcal", "model": "handcal stream"},
    }


def stream_identity(calibration: dict, name: str | None = None, anonymous: bool = False) -> tuple[str, str]:
    """(stream name, source id) of a JointAngles stream: default name `handcal <subject id>` (anonymous:
    `handcal`), source id `handcal-<subject id>-<calibration id>` (anonymous: `handcal-<calibration id>`)."""
    from handcal.devices.live.lsl_clock import check_stream_name

    subject = str((calibration.get("subject") or {}).get("id") or "")
    default = "handcal" if anonymous or not subject else f"handcal {subject}"
    name = check_stream_name(name if name is not None else default)
    cid = calibration_id(calibration)
    return name, (f"handcal-{cid}" if anonymous or not subject else f"handcal-{subject}-{cid}")


def network_note(calibration: dict, name: str, anonymous: bool) -> str:
    """What every machine on the network can read about a JointAngles stream, in plain words."""
    subject = str((calibration.get("subject") or {}).get("id") or "")
    if anonymous:
        named = f" (the name {name!r} you gave contains it)" if subject and subject in name else ""
        return ("every machine on this network can read the stream's name, source id and description; the "
                f"subject's id and the calibration file's path are left out{named}")
    return (f"every machine on this network can read the stream's name, source id and description, which "
            f"hold the subject's id {subject!r} and the calibration file's path (--anonymous leaves them out)")


# ---------------------------------------------------------------------- time
class GloveLslTime:
    """Glove stamps -> LSL seconds.

    A source stamping on `time.monotonic()` in real time (5DT, the simulator at 1x) maps exactly
    (`handcal.devices.live.lsl_clock`: the same clock on Linux). A replay stamps with its file's times: its first
    block is anchored at its arrival, later stamps keep their spacing (divided by the replay speed).
    """

    def __init__(self, source):
        from handcal.devices.live.lsl_clock import clock_map

        self.map = clock_map()
        self.speed = float(source.speed or 1.0)          # StreamSource.speed, clock
        self.exact = source.clock is time.monotonic and self.speed == 1.0
        self._anchor: tuple[float, float] | None = None

    def __call__(self, t, arrival_monotonic: float) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if self.exact:
            return self.map.to_lsl(t)
        if self._anchor is None:
            self._anchor = (float(t[-1]), float(self.map.to_lsl(arrival_monotonic)))
        t0, lsl0 = self._anchor
        scale = 1.0 / self.speed if math.isfinite(self.speed) else 1.0
        return lsl0 + (t - t0) * scale


# ------------------------------------------------------------------ streamer
class StreamStats:
    """Counts and per-sample latency (s, arrival at handcal -> published) of a stream."""

    def __init__(self, flag_sensors):
        self.received = 0
        self.published = 0
        self.flag_sensors = tuple(flag_sensors)
        self.out_of_range = np.zeros(len(self.flag_sensors), dtype=np.int64)
        self.all_nan = 0
        self._lat: list[np.ndarray] = []
        self._cpu: list[float] = []        # per block: this thread's CPU time calibrating + publishing

    @property
    def latencies_s(self) -> np.ndarray:
        return np.concatenate(self._lat) if self._lat else np.zeros(0)

    @property
    def block_cpu_s(self) -> np.ndarray:
        return np.asarray(self._cpu)

    @property
    def dropped(self) -> int:
        return self.received - self.published

    def percentile_ms(self, q: float) -> float:
        lat = self.latencies_s
        return float(np.percentile(lat, q) * 1e3) if lat.size else float("nan")

    def summary(self) -> str:
        text = f"{self.published} samples published of {self.received} received ({self.dropped} not published)"
        if self.published:
            text += (f"; latency glove sample in -> angles out: median {self.percentile_ms(50):.2f} ms, "
                     f"p99 {self.percentile_ms(99):.2f} ms, max {self.latencies_s.max() * 1e3:.2f} ms")
        return text


class AngleStreamer:
    """Calibrate a glove source's blocks and hand them to `publish(t_lsl (k,), degrees (k, n))`.

    `attach()` adds a sink to the source (it only queues: the device thread never waits on us);
    `step(timeout)` takes what is queued (waiting up to `timeout` for the first block), calibrates
    it as one block and publishes it, on the caller's thread. Nothing is ever dropped: the queue is
    unbounded and `stats.received - stats.published` is what is still queued.
    """

    def __init__(self, calibration: dict, source, publish, source_name: str | None = None):
        self.source = source
        self.calibrator = BlockCalibrator(calibration, source.names, source_name or source.description)
        self.columns = self.calibrator.columns
        self.publish = publish
        self.time = GloveLslTime(source)
        self.stats = StreamStats(self.calibrator.flag_sensors)
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._attached = False
        # re-zero at the operator's request (`handcal.calibration.live.rezero`): the last seconds of raw counts, the calibration
        # as loaded (every re-zero starts from it), the request and who hears the outcome (one line)
        from handcal.calibration.live.rezero import RawHistory
        self._base = calibration
        self._history = RawHistory(len(source.names), source.rate_hz)
        self._rezero = threading.Event()
        self.on_rezero = None

    def _sink(self, t, data) -> None:
        self._queue.put((time.monotonic(), t, data))
        self.stats.received += len(t)

    def attach(self) -> None:
        if not self._attached:
            self.source.add_sink(self._sink)
            self._attached = True

    def detach(self) -> None:
        if self._attached:
            self.source.remove_sink(self._sink)
            self._attached = False

    @property
    def pending(self) -> bool:
        return not self._queue.empty()

    def step(self, timeout: float = 0.1) -> int:
        """Publish everything queued (waiting up to `timeout` s for a first block). Returns samples published."""
        try:
            blocks = [self._queue.get(timeout=timeout) if timeout > 0 else self._queue.get_nowait()]
        except queue.Empty:
            return 0
        while True:
            try:
                blocks.append(self._queue.get_nowait())
            except queue.Empty:
                break
        cpu0 = time.thread_time()
        arrival = np.concatenate([np.full(len(b[1]), b[0]) for b in blocks])
        t_lsl = np.concatenate([self.time(b[1], b[0]) for b in blocks])
        raw = np.concatenate([b[2] for b in blocks])
        self._history.append(t_lsl, raw)
        if self._rezero.is_set():
            self._rezero.clear()
            self._do_rezero()
        t_out, values, oor = self.calibrator(t_lsl, raw)
        self.publish(t_out, values)
        done = time.monotonic()
        st = self.stats
        st._cpu.append(time.thread_time() - cpu0)
        st._lat.append(done - arrival)
        st.published += t_out.size
        st.out_of_range += oor.sum(axis=0)
        st.all_nan += int(np.all(np.isnan(values), axis=1).sum()) if values.shape[1] else 0
        return int(t_out.size)


    def request_rezero(self) -> None:
        """Re-zero on the static pose the subject holds now, at the next block (thread- and signal-safe)."""
        self._rezero.set()

    def _do_rezero(self) -> None:
        from handcal.calibration.live.rezero import rezero_calibration

        t, raw = self._history.window(10.0)
        out = rezero_calibration(self._base, self.calibrator.calibration, t, raw, self.calibrator.sensors)
        if out.calibration is not None:
            self.calibrator = BlockCalibrator(out.calibration, self.calibrator.sensors, self.calibrator.source)
        if self.on_rezero is not None:
            self.on_rezero(out.text)


def run_stream(streamer: AngleStreamer, stop: threading.Event, *, outlet=None, wait_for_consumer: bool = False,
               linger_s: float = 5.0, say=None) -> str:
    """The loop of `handcal stream`: publish until `stop` is set or the source ends by itself.

    wait_for_consumer: start the source only once someone listens (a replayed file); after a source
    ended by itself, keep the outlet open until its consumers leave (at most `linger_s`), so they
    get the last samples. Returns why it ended: "stopped", "finished" or the source's status text.
    """
    say = say or (lambda msg: None)
    source = streamer.source
    if wait_for_consumer and outlet is not None:
        say("waiting for a consumer of the stream (LabRecorder, an inlet) before starting the replay")
        while not stop.is_set() and not outlet.wait_for_consumers(0.2):
            pass
        if stop.is_set():
            return "stopped"
    streamer.attach()
    source.start()
    why = "stopped"
    try:
        while not stop.is_set():
            streamer.step(0.1)
            if not source.running and not streamer.pending:
                why = "finished" if source.state == "stopped" else source.status_text
                break
    finally:
        source.stop()
        while streamer.step(0.0):
            pass
        streamer.detach()
    if why == "finished" and outlet is not None:
        end = time.monotonic() + linger_s
        while not stop.is_set() and outlet.have_consumers() and time.monotonic() < end:
            stop.wait(0.05)
    return why


class BackgroundAngleStream:
    """`handcal stream` inside the wizard: an LSL JointAngles outlet fed from an already running
    glove source, on its own thread. `stop()` ends it; `stats`, `columns`, `name`, `error`."""

    def __init__(self, calibration: dict, source, name: str | None = None, source_id: str | None = None,
                 anonymous: bool = False):
        from handcal.devices.live.lsl_outlets import JointAnglesOutlet

        name, sid = stream_identity(calibration, name, anonymous)
        sid = source_id or sid
        self.name = name
        self.anonymous = bool(anonymous)
        self.network_note = network_note(calibration, name, anonymous)
        self.streamer = AngleStreamer(calibration, source, self._publish)
        self.columns = self.streamer.columns
        meta = stream_meta(calibration, source.description, anonymous)
        self.outlet = JointAnglesOutlet(name, self.columns, source.rate_hz, sid, meta)
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._main, name=f"lsl-stream-{name}", daemon=True)
        self.streamer.attach()
        self._thread.start()

    @property
    def stats(self) -> StreamStats:
        return self.streamer.stats

    def _publish(self, t, values) -> None:
        self.outlet.push(t, values)

    def _main(self) -> None:
        try:
            while not self._stop.is_set():
                self.streamer.step(0.1)
        except Exception as exc:          # reported through .error; the wizard shows it
            self.error = exc
        finally:
            self.streamer.detach()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        self._thread.join(timeout)
        self.outlet.close()
