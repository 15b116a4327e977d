"""The "Try it live" page's state (no Qt): the calibrated glove beside the mocap angles, and their difference.

    parts = controller.outputs.prepare_try_live()  # slow (geometry of the session): in a worker
    live = controller.outputs.start_try_live(parts)  # -> TryLiveSession on the running glove and tracker
    view = live.poll()                               # the page's timer: TryLiveView (degrees)

The glove side is `handcal.app.services.try_live_compare.LiveCalibratedGlove` (apply's numbers, on the tracker's clock);
the mocap side is the session's `LiveAngleEstimator` fed from the tracker's ring buffer on the same
timer (the trial pages' live angles). The difference is glove minus mocap over the newest `window_s`
of mocap frames (`LiveCalibratedGlove.difference(...).rms()` per joint).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handcal.devices.live.ringbuffer import RingBuffer

DIFF_WINDOW_S = 5.0


@dataclass(frozen=True)
class TryLiveParts:
    """What `prepare_try_live` builds off the GUI thread: the calibration (dict, as in calibration.json), its
    file, and the mocap estimator (None without a live tracker)."""

    calibration: dict
    path: Path
    estimator: object | None


@dataclass(frozen=True)
class TryLiveView:
    """One poll: glove and mocap {angle column: degrees} (newest sample of each; NaN unknown), rms
    {column: degrees} glove minus mocap over the window (columns both give), counts of samples so far."""

    glove: dict
    mocap: dict
    rms: dict
    n_glove: int
    n_mocap: int
    window_s: float
    glove_columns: tuple = field(default=())

    def degrees(self, order=()) -> list[tuple]:
        """Each joint's absolute angles now, for a goniometer check: [(column, glove deg, markers deg, rms deg)]
        for every column the glove calibrates (markers and rms NaN where not given), in `order` first."""
        cols = list(self.glove_columns or self.glove)
        cols = [c for c in order if c in cols] + [c for c in cols if c not in order]
        nan = float("nan")
        return [(c, float(self.glove.get(c, nan)), float(self.mocap.get(c, nan)), float(self.rms.get(c, nan)))
                for c in cols]


class TryLiveSession:
    """The calibrated glove (and the mocap angles, if a tracker is live) polled by the page's timer."""

    def __init__(self, parts: TryLiveParts, glove_source, tracker_source=None, window_s: float = DIFF_WINDOW_S,
                 buffer_seconds: float = 30.0):
        from handcal.app.services.try_live_compare import LiveCalibratedGlove

        self.parts = parts
        self.glove = LiveCalibratedGlove(parts.calibration, glove_source, buffer_seconds=buffer_seconds)
        self.tracker = tracker_source if parts.estimator is not None else None
        self.estimator = parts.estimator
        self.window_s = float(window_s)
        self.n_glove = 0
        self.n_mocap = 0
        self.mocap = None
        if self.tracker is not None:
            cap = max(256, int(np.ceil(buffer_seconds * max(self.tracker.rate_hz, 1.0))))
            self.mocap = RingBuffer(cap, len(self.estimator.columns))
            self._seq = self.tracker.buffer.seq

    @property
    def columns(self) -> tuple[str, ...]:
        return tuple(self.glove.columns)

    def rezero(self) -> str:
        """Re-zero the glove on the static pose the subject holds now (offsets only) -> one line for the operator."""
        return self.glove.rezero()

    def _poll_mocap(self) -> None:
        self._seq, t, pts, _ = self.tracker.buffer.read_since(self._seq)
        if t.size:
            self.mocap.append(t, self.estimator.update(pts, self.tracker.names, t))
            self.n_mocap += int(t.size)

    def poll(self) -> TryLiveView:
        t, _ = self.glove.poll()
        self.n_glove += int(t.size)
        _, g = self.glove.buffer.latest(1)
        glove = dict(zip(self.glove.columns, g[-1] if g.shape[0] else np.full(len(self.glove.columns), np.nan)))
        mocap, rms = {}, {}
        if self.tracker is not None:
            self._poll_mocap()
            cols = tuple(self.estimator.columns)
            n = max(2, int(self.window_s * self.tracker.rate_hz))
            tm, am = self.mocap.latest(n)
            if am.shape[0]:
                mocap = dict(zip(cols, am[-1]))
                rms = self.glove.difference(tm, am, cols).rms()
        return TryLiveView(glove, mocap, rms, self.n_glove, self.n_mocap, self.window_s, self.columns)
