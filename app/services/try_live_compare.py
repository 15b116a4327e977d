"""Back end of the wizard's "Try it live" page: the calibrated glove beside the mocap hand.

    live = LiveCalibratedGlove(calibration, glove_source)
    t, deg = live.poll()              # calibrates what the glove sent since the last poll (the page's timer)
    live.columns, live.buffer         # RingBuffer of calibrated angles (k, n_columns) deg, tracker clock
    live.rezero()                     # re-zero on the static pose held now (offsets only; `handcal.calibration.live.rezero`)
    d = live.difference(t_markers, marker_angles, marker_columns)     # JointDifference, per joint

Calibration is `apply`'s (`handcal.calibration.live.stream.BlockCalibrator`), run on the caller's thread when it
polls (a few samples per timer tick: well under a millisecond each), never on the device thread.
Time stamps are the glove's minus the calibration's lag: the tracker's clock, as `apply` writes.
The per-joint difference is glove minus mocap at the mocap frames' times (the glove's angles
interpolated linearly between its samples; NaN where the glove has no sample within two periods,
or either side is NaN).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handcal.calibration.live.stream import BlockCalibrator
from handcal.devices.live.ringbuffer import RingBuffer


@dataclass(frozen=True)
class JointDifference:
    """glove - mocap, degrees: columns (c,) the angles both give, t (k,) mocap times, values (k, c)."""

    columns: tuple[str, ...]
    t: np.ndarray
    values: np.ndarray

    def rms(self) -> dict[str, float]:
        """Per joint RMS over the frames where both are known (NaN if none)."""
        out = {}
        for j, col in enumerate(self.columns):
            v = self.values[:, j]
            v = v[np.isfinite(v)]
            out[col] = float(np.sqrt(np.mean(v ** 2))) if v.size else float("nan")
        return out


class LiveCalibratedGlove:
    """Calibrated angles of a live glove source (already started by the caller)."""

    def __init__(self, calibration: dict, glove_source, buffer_seconds: float = 60.0):
        self.source = glove_source
        self.calibrator = BlockCalibrator(calibration, glove_source.names, glove_source.description)
        self.columns = self.calibrator.columns
        self.lag_s = float(calibration["lag_s"])
        capacity = max(256, int(np.ceil(buffer_seconds * max(glove_source.rate_hz, 1.0))))
        self.buffer = RingBuffer(capacity, len(self.columns))
        self.out_of_range = RingBuffer(capacity, len(self.calibrator.flag_sensors))
        self._seq = glove_source.buffer.seq
        self.dropped = 0
        from handcal.calibration.live.rezero import RawHistory
        self._base = calibration
        self._history = RawHistory(len(glove_source.names), glove_source.rate_hz)

    def poll(self):
        """Calibrate the glove samples that arrived since the last poll -> (t (k,), degrees (k, n_columns))."""
        self._seq, t, raw, dropped = self.source.buffer.read_since(self._seq)
        self.dropped += dropped
        if t.size == 0:
            return t, np.zeros((0, len(self.columns)))
        self._history.append(t, raw)
        t_out, values, oor = self.calibrator(t, raw)
        self.buffer.append(t_out, values)
        self.out_of_range.append(t_out, oor.astype(float))
        return t_out, values

    def rezero(self) -> str:
        """Re-zero on the static pose held now (`handcal.calibration.live.rezero`: offsets only, from the calibration as
        loaded); polls first so the newest samples count. -> one line saying what was done, or why not."""
        from handcal.calibration.live.rezero import rezero_calibration

        self.poll()
        t, raw = self._history.window(10.0)
        out = rezero_calibration(self._base, self.calibrator.calibration, t, raw, self.calibrator.sensors)
        if out.calibration is not None:
            self.calibrator = BlockCalibrator(out.calibration, self.calibrator.sensors, self.calibrator.source)
        return out.text

    def difference(self, t_markers, marker_angles, marker_columns) -> JointDifference:
        """glove - mocap at mocap times t_markers (k,) (sources' clock), marker_angles (k, m) degrees
        with names marker_columns (m,) (e.g. `LiveAngleEstimator.columns`); only angles both give."""
        t_m = np.asarray(t_markers, dtype=float).reshape(-1)
        ma = np.asarray(marker_angles, dtype=float).reshape(t_m.size, -1)
        mcols = list(marker_columns)
        common = tuple(c for c in self.columns if c in mcols)
        out = np.full((t_m.size, len(common)), np.nan)
        tg, g = self.buffer.latest(self.buffer.capacity)
        if tg.size >= 2 and t_m.size:
            period = float(np.median(np.diff(tg)))
            i = np.clip(np.searchsorted(tg, t_m), 1, tg.size - 1)
            t0, t1 = tg[i - 1], tg[i]
            ok = (t_m >= tg[0]) & (t_m <= tg[-1]) & (t1 - t0 <= 2.0 * period + 1e-9)
            w = np.where(t1 > t0, (t_m - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0)[:, None]
            gi = [self.columns.index(c) for c in common]
            glove_at = g[i - 1][:, gi] * (1.0 - w) + g[i][:, gi] * w
            mi = [mcols.index(c) for c in common]
            out = np.where(ok[:, None], glove_at - ma[:, mi], np.nan)
        return JointDifference(common, t_m, out)
