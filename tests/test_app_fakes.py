"""Test doubles for the wizard tests (no tests here): synthetic live sources, a small fake ProcessResult."""
from __future__ import annotations

import threading
import time

import numpy as np

from handcal.devices.glove_5dt import SENSORS_5DT14
from handcal.devices.live.sources import StreamSource
from handcal.hand_model.marker_labels import SPEC_LABELS


class FakeStream(StreamSource):
    """Emits smooth synthetic samples at rate_hz x speed (markers: a flat hand, all seen unless hidden)."""

    def __init__(self, kind, rate_hz=60.0, speed=1.0, hidden=()):
        names = SPEC_LABELS if kind == "markers" else SENSORS_5DT14
        super().__init__(kind, names, rate_hz, simulated=True, description=f"fake {kind}")
        self.speed = speed
        self.hidden = set(hidden)
        self.movement = None
        rng = np.random.default_rng(1)
        self._base = rng.uniform(-80, 80, (len(names), 3)) if kind == "markers" else rng.uniform(800, 2000, len(names))

    def set_movement(self, kind):
        self.movement = kind
        partner = getattr(self, "partner", None)
        if partner is not None:
            partner.set_movement(kind)

    def _moving(self):
        """Glove: which sensors the movement asked for moves (the glove check's single movements one each)."""
        if self.kind != "glove" or not (self.movement or "").startswith("check:"):
            return np.ones(len(self.names))
        return (np.array(self.names) == self.movement[6:]).astype(float)

    def _run(self, stop: threading.Event):
        self._set_state("running", f"{self.description}: running")
        t0 = time.monotonic()
        k = 0
        while not stop.is_set():
            now = (time.monotonic() - t0) * self.speed
            n = int(now * self.rate_hz) - k
            if n > 0:
                t = (k + np.arange(n)) / self.rate_hz
                if self.kind == "markers":
                    data = self._base[None] + 5 * np.sin(t)[:, None, None]
                    for lab in self.hidden:
                        data[:, self.names.index(lab)] = np.nan
                else:
                    data = self._base[None] + 300 * np.sin(t)[:, None] * self._moving()[None, :]
                self._emit(t, data)
                k += n
            stop.wait(0.03)                 # a block every 30 ms, like the simulator


class FakeEstimator:
    """A stand-in for handcal.calibration.live.live_angles.LiveAngleEstimator with the interface the live plot
    reads (columns, geometry, untrusted, update, redraw): a geometry that never changes (so the window is never
    redrawn) and nothing untrusted unless a test says so. Subclasses give `columns` and `update`."""

    columns: tuple = ()
    geometry = None

    def __init__(self):
        self.untrusted: dict = {}

    def update(self, points, labels, times_s=None):
        raise NotImplementedError

    def redraw(self, points, labels):
        return self.update(points, labels)


def fake_result(sensors=SENSORS_5DT14[:3]):
    rng = np.random.default_rng(0)
    plots = {}
    for s in sensors:
        raw = np.linspace(900, 2500, 200)
        ang = 0.05 * (raw - 900)
        t = np.arange(300) / 60.0
        vraw = 900 + 800 * (1 - np.cos(t))
        plots[s] = {"angle": "index_mcp_fe", "calib_raw": raw, "calib_angle": ang + rng.normal(0, 1, raw.size),
                    "curve_raw": raw, "curve_angle": ang, "valid_time": t, "valid_raw": vraw,
                    "valid_ref": 0.05 * (vraw - 900) + 1, "valid_error": rng.normal(0.5, 1.5, t.size)}
    tables = {"Table 4": {"columns": ["angle", "mean (deg)", "sd (deg)"],
                          "rows": [["index_mcp_fe", -1.5, 1.5], ["index_pip_fe", -0.6, 1.4]]}}
    from handcal.calibration.pipeline import ProcessResult
    return ProcessResult(calibration={"format": "x"}, summary_text="angle   mean  sd\nindex   -1.5  1.5",
                         tables=tables, lag_s=0.033, skipped=(), sensor_plots=plots)
