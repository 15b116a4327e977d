"""Re-zero on a static pose, live (issue 26.4): the re-donning machinery restricted to the offsets.

    out = rezero_calibration(base, current, t, raw, sensors)     # the last REZERO_WINDOW_S of raw counts
    out.calibration     # the re-zeroed calibration (dict; `redon` block, method "offsets only ...") or None
    out.text            # one line for the operator: what moved, or why nothing was done

`RawHistory` keeps the last seconds of a live glove's raw counts for it (`handcal.calibration.live.stream.AngleStreamer` and
`handcal.app.services.try_live_compare.LiveCalibratedGlove` feed one). The subject holds the static pose (`static`: the zero pose
of the calibration session) when the operator asks; every sensor's offset (counts) is fitted so that this pose
reads what the calibration session's static take read (`redon_anchors`, else 0), the curves, gains and onsets
of `base` kept. Always from `base` (the calibration as loaded), so re-zeroing twice does not accumulate.
Refused, with the joint named, when the hand moved in the window (more than STILL_DEG on a calibrated angle).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handcal.devices.live.ringbuffer import RingBuffer

REZERO_WINDOW_S = 1.5
STILL_DEG = 4.0              # 5-95 % range of a calibrated angle over the window above this: the hand moved
MIN_SAMPLES = 20


@dataclass(frozen=True)
class RezeroOutcome:
    calibration: dict | None
    text: str


class RawHistory:
    """The last `seconds` of a glove's raw counts: append(t (k,), raw (k, S)); window(s) -> (t, raw)."""

    def __init__(self, n_sensors: int, rate_hz: float, seconds: float = 5.0):
        self.buffer = RingBuffer(max(64, int(np.ceil(seconds * max(rate_hz, 1.0) * 1.5))), n_sensors)

    def append(self, t, raw) -> None:
        if len(t):
            self.buffer.append(np.asarray(t, float), np.asarray(raw, float))

    def window(self, seconds: float):
        t, raw = self.buffer.latest(self.buffer.capacity)
        keep = t >= (t[-1] - seconds) if t.size else np.zeros(0, bool)
        return t[keep], raw[keep]


def rezero_calibration(base: dict, current: dict, t, raw, sensors, window_s: float = REZERO_WINDOW_S) -> RezeroOutcome:
    """Offsets of `base` refitted on the static pose held over the last `window_s` of (t, raw) (glove's `sensors`).
    current: the calibration in use (judges whether the hand was still)."""
    from handcal.calibration.glove.apply import CalibrationApplier
    from handcal.calibration.redon.carry_over import RedonEstimator
    from handcal.devices.glove import GloveData

    t = np.asarray(t, float).reshape(-1)
    raw = np.asarray(raw, float).reshape(t.size, -1)
    if t.size:
        keep = t >= t[-1] - window_s
        t, raw = t[keep], raw[keep]
    if t.size < MIN_SAMPLES:
        return RezeroOutcome(None, f"not re-zeroed: {t.size} glove samples in the last {window_s:g} s "
                                   f"(need {MIN_SAMPLES}); wait a moment and ask again")
    app = CalibrationApplier(current, sensors, "glove")
    deg = app(t, raw)[1]
    with np.errstate(invalid="ignore"):
        spread = np.nanpercentile(deg, 95, axis=0) - np.nanpercentile(deg, 5, axis=0)
    moved = [(c, s) for c, s in zip(app.columns, spread) if np.isfinite(s) and s > STILL_DEG]
    if moved:
        c, s = max(moved, key=lambda x: x[1])
        return RezeroOutcome(None, f"not re-zeroed: the hand moved ({c} by {s:.0f} deg in the last {window_s:g} s); "
                                   "hold the static pose still and ask again")
    glove = GloveData(t, tuple(sensors), raw, "re-zero window")
    est = RedonEstimator(free=("offset",)).fit(base, [("static", glove)])
    from handcal.calibration.output.calibration_file import calibration_source

    new = est.calibration(base, source_file=str(calibration_source(base)), session="live glove",
                          trials=[f"static pose held {t[-1] - t[0]:.1f} s"])
    off = [c.offset_counts for c in est.changes_.values()]
    return RezeroOutcome(new, f"re-zeroed on the static pose: offsets {min(off):+.0f} to {max(off):+.0f} counts "
                              f"(from the calibration as loaded)")
