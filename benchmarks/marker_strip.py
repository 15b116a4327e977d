"""Cost of the trial page's marker strip per GUI poll (offscreen Qt): which markers the newest 0.25 s of a
21-marker, 60-Hz tracker buffer holds (`DeviceManager.markers_seen`, vectorised over the frames), then
`MarkerStrip.set_seen` and, when a marker changed, its repaint. Two cases: nothing changes (the usual
poll: no repaint), and a marker flickering at every poll (a repaint each time, the worst case).
Budget: a small share of the live-plot update's (benchmarks/live_plot.py: mean <= 4 ms): target <= 0.2 ms.

Run: `python benchmarks/marker_strip.py [--polls 3000]`.
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--polls", type=int, default=3000)
    args = ap.parse_args()
    from PySide6 import QtWidgets

    from handcal.app.marker_strip import MarkerStrip
    from handcal.app.services.device_manager import DeviceManager
    from handcal.devices.live.ringbuffer import RingBuffer
    from handcal.hand_model.marker_labels import SPEC_LABELS

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    buf = RingBuffer(600, (len(SPEC_LABELS), 3))
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(600, len(SPEC_LABELS), 3))
    pts[::7, 3] = np.nan
    buf.append(np.arange(600) / 60.0, pts)

    class _Tracker:                      # what markers_seen reads of a source: names, rate, ring buffer
        names, rate_hz, buffer = SPEC_LABELS, 60.0, buf

    dev = DeviceManager.__new__(DeviceManager)
    dev.tracker = _Tracker()
    strip = MarkerStrip()
    strip.resize(780, 20)
    strip.show()
    from PySide6 import QtGui
    canvas = QtGui.QPixmap(strip.size())
    for case in ("steady", "flicker"):
        times = []
        for i in range(args.polls):
            t0 = time.perf_counter()
            seen = dev.markers_seen(SPEC_LABELS, 0.25)
            if case == "flicker":
                seen["MCP3"] = bool(i % 2)
            if strip.set_seen(seen):
                strip.render(canvas)     # paint now, as the event loop would once per poll
            times.append(time.perf_counter() - t0)
        ms = 1000 * np.array(times[100:])
        print(f"{case:8s}: per poll mean {ms.mean():.3f} ms, p99 {np.percentile(ms, 99):.3f} ms "
              f"({args.polls} polls, {strip.repaints} repaints so far)")
    app.processEvents()


if __name__ == "__main__":
    main()
