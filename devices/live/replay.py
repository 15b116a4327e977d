"""Replay a recorded trial as live streams, and timing checks for tracker streams.

`ReplayMarkers(MarkerData)` / `ReplayGlove(GloveData)` emit the recorded samples from their thread in
(scaled) real time on the `StreamSource` interface. Time stamps are the trial's own times (s):
marker frame k at k / rate_hz (+ one trial length per loop), glove samples at their time_s.
`speed` scales playback (`float('inf')` = as fast as possible, for tests). Sources given the same
`ReplayClock` start together and stay aligned.

`check_stream_timing(t, rate_hz)` lists stalls (gaps > 3 frame periods) and non-increasing time
stamps; `TimingMonitor` does it incrementally and says which samples to keep (out-of-order ones
are dropped and counted, never reordered or silently misaligned).
"""
from __future__ import annotations

import math
import threading
import time

import numpy as np

from handcal.devices.glove import GloveData
from handcal.devices.markers import MarkerData
from handcal.devices.live.sources import StreamSource

GAP_PERIODS = 3.0
MAX_LISTED = 5


# ------------------------------------------------------------------ timing checks
def in_order_mask(t: np.ndarray, last_t: float) -> np.ndarray:
    """Keep sample i iff t_i is finite and later than every earlier time stamp (and last_t)."""
    t = np.asarray(t, dtype=float)
    safe = np.where(np.isfinite(t), t, -np.inf)
    prev = np.maximum.accumulate(np.concatenate([[last_t], safe]))[:-1]
    return np.isfinite(t) & (t > prev)


def _gap_warnings(t_kept: np.ndarray, rate_hz: float, last_t: float, name: str) -> list[str]:
    if not (rate_hz and rate_hz > 0) or t_kept.size == 0:
        return []
    seq = np.concatenate([[last_t], t_kept]) if np.isfinite(last_t) else t_kept
    dt = np.diff(seq)
    limit = GAP_PERIODS / rate_hz
    idx = np.flatnonzero(dt > limit)
    out = []
    for i in idx[:MAX_LISTED]:
        missing = int(round(dt[i] * rate_hz)) - 1
        out.append(f"{name}: stall of {dt[i]:.3f} s (~{missing} frames missing) after t={seq[i]:.3f} s")
    if idx.size > MAX_LISTED:
        out.append(f"{name}: {idx.size - MAX_LISTED} more stalls longer than {GAP_PERIODS:g} frame periods")
    return out


def check_stream_timing(t, rate_hz: float, name: str = "stream", last_t: float = -np.inf):
    """Warnings for time stamps t (k,) s of a stream of nominal rate_hz: stalls and disorder.

    Returns a list of one-line strings (empty when all is well). Never raises on bad stamps.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    keep = in_order_mask(t, last_t)
    out = []
    n_bad = int(t.size - keep.sum())
    if n_bad:
        n_nan = int(np.sum(~np.isfinite(t)))
        first = int(np.flatnonzero(~keep)[0])
        out.append(f"{name}: {n_bad} samples with non-increasing time stamps"
                   + (f" ({n_nan} not finite)" if n_nan else "") + f" (first at index {first}); dropped")
    out += _gap_warnings(t[keep], rate_hz, last_t, name)
    return out


class TimingMonitor:
    """Incremental `check_stream_timing`: feed blocks, get (keep mask, warnings); counts kept."""

    def __init__(self, rate_hz: float, name: str = "stream"):
        self.rate_hz = float(rate_hz)
        self.name = name
        self.last_t = -np.inf
        self.n_seen = 0
        self.n_dropped = 0
        self.n_stalls = 0
        self.warnings: list[str] = []

    def check(self, t) -> tuple[np.ndarray, list[str]]:
        t = np.asarray(t, dtype=float).reshape(-1)
        keep = in_order_mask(t, self.last_t)
        warns = check_stream_timing(t, self.rate_hz, self.name, self.last_t)
        self.n_seen += t.size
        self.n_dropped += int(t.size - keep.sum())
        self.n_stalls += sum("stall" in w for w in warns)
        if keep.any():
            self.last_t = float(t[keep][-1])
        if len(self.warnings) < 100:
            self.warnings.extend(warns[:100 - len(self.warnings)])
        return keep, warns


# ---------------------------------------------------------------------- clock
class ReplayClock:
    """Data time of a replay: (wall - start) * speed; shared by sources replayed together.

    It only paces the emission: the samples carry their recorded times, so a replay that falls
    behind emits late but never mis-stamps, and a recording window (source clock) still cuts right."""

    def __init__(self, speed: float = 1.0, wall=time.monotonic):
        if not speed > 0:
            raise ValueError(f"replay speed {speed!r} (expected > 0)")
        self.speed = float(speed)
        self._wall = wall
        self._start: float | None = None
        self._lock = threading.Lock()

    def start(self) -> None:
        """Start the clock (only the first call counts)."""
        with self._lock:
            if self._start is None:
                self._start = self._wall()

    def __call__(self) -> float:
        with self._lock:
            if self._start is None:
                return 0.0
            if math.isinf(self.speed):
                return math.inf
            return (self._wall() - self._start) * self.speed


class _Replay(StreamSource):
    """Common thread: emit every sample whose data time has come, in blocks, every ~10 ms."""

    block_wall_s = 0.01
    fast_block = 2000

    def utc_of(self, t: float) -> float | None:
        return None                       # data time: the take's own, no wall clock behind it

    def __init__(self, kind, names, rate_hz, times, values, period_s, *, speed, loop, clock, description):
        super().__init__(kind, names, rate_hz, simulated=True, description=description,
                         buffer_seconds=max(120.0, (times[-1] - times[0]) + 10.0 if times.size else 120.0))
        self._times = times
        self._values = values
        self._period = period_s
        self.loop = bool(loop)
        self.replay_clock = clock if clock is not None else ReplayClock(speed)
        self.speed = self.replay_clock.speed
        self.clock = self.replay_clock
        self.emitted = 0

    def _run(self, stop: threading.Event) -> None:
        self.replay_clock.start()
        n = self._times.size
        if n == 0:
            return
        self._set_state("running", f"{self.description}: replaying at {self.speed:g}x")
        i, cycle = 0, 0
        fast = math.isinf(self.speed)
        while not stop.is_set():
            offset = cycle * self._period
            if fast:
                j = min(n, i + self.fast_block)
            else:
                now = self.replay_clock() - offset
                j = int(np.searchsorted(self._times, now, side="right"))
            if j > i:
                self._emit(self._times[i:j] + offset, self._values[i:j])
                self.emitted += j - i
                i = j
            if i >= n:
                if not self.loop:
                    return
                i, cycle = 0, cycle + 1
                continue
            if fast:
                time.sleep(0)
            else:
                wait = (self._times[i] + offset - self.replay_clock()) / self.speed
                stop.wait(min(max(wait, 0.0005), self.block_wall_s))


class ReplayMarkers(_Replay):
    """Replays MarkerData frames (k, n_labels, 3) mm at k / rate_hz (s) x `speed`."""

    def __init__(self, markers: MarkerData, speed: float = 1.0, loop: bool = False, clock: ReplayClock | None = None,
                 description: str = ""):
        times = np.arange(markers.n_frames) / markers.rate_hz
        super().__init__("markers", markers.labels, markers.rate_hz, times, markers.points,
                         markers.n_frames / markers.rate_hz, speed=speed, loop=loop, clock=clock,
                         description=description or f"replay of markers {markers.source or ''}".strip())
        self.data = markers


class ReplayGlove(_Replay):
    """Replays GloveData samples (k, n_sensors) counts at their time_s (s) x `speed`."""

    def __init__(self, glove: GloveData, speed: float = 1.0, loop: bool = False, clock: ReplayClock | None = None,
                 description: str = ""):
        t = glove.time_s
        keep = in_order_mask(t, -np.inf)                 # a replay emits only increasing time stamps
        t, raw = t[keep], glove.raw[keep]
        if t.size >= 2:
            dt = float(np.median(np.diff(t)))
            rate = 1.0 / dt if dt > 0 else 75.0
            period = float(t[-1] - t[0]) + dt
        else:
            rate, period = 75.0, 1.0
        super().__init__("glove", glove.sensors, rate, t, raw, period, speed=speed, loop=loop, clock=clock,
                         description=description or f"replay of glove {glove.source or ''}".strip())
        self.data = glove
        self.skipped_out_of_order = int((~keep).sum())
