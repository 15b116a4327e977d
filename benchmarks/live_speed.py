"""Live-path speed: the live angle estimator, the simulated sources' real-time pace, a replay's pace.

- LiveAngleEstimator.update on 10-frame blocks as the live view feeds it: median ms (target <= 1 ms;
  the test that used to bound it at 2.5 ms is now tests/test_live_angles.py, accuracy only).
- The simulated tracker + glove (one SimClock) for `seconds` of wall time at speeds 1, 25 and unpaced:
  simulated seconds per real second reached, CPU ms per simulated second, simulated time skipped
  (the sources fell behind the pacing and did not catch up). At speed 1 the wizard needs ~1.0x.
- A 1-s replay at 4x: real seconds it took (0.25 s ideally).
Run: .venv/bin/python benchmarks/live_speed.py [seconds]
"""
from __future__ import annotations

import math
import resource
import sys
import time

import numpy as np


def live_angles() -> float:
    from handcal.calibration.live.live_angles import LiveAngleEstimator
    from handcal.devices.simulator.glove_model import GloveModel
    from handcal.devices.simulator.session import simulate_trial
    from handcal.devices.simulator.subject import VirtualSubject

    subj, glove, rng = VirtualSubject(0), GloveModel(0, 0), np.random.default_rng(0)
    st = simulate_trial(subj, glove, "static", 3.0, 20, rng, occlusion=0.0)
    fl = simulate_trial(subj, glove, "flexion", 8.0, 21, rng, occlusion=0.0)
    est = LiveAngleEstimator(subj.hand_length_mm, subj.palm_width_mm, "right", st.markers)
    pts, labels = fl.markers.points, fl.markers.labels
    est.update(pts[:10], labels)
    times = []
    for i in range(0, 600, 10):
        t0 = time.perf_counter()
        est.update(pts[i:i + 10], labels)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def simulator(speed: float, seconds: float) -> dict:
    from handcal.devices.simulator.live import simulated_devices
    tracker, glove = simulated_devices(seed=0, speed=speed)
    hand = tracker.hand
    c0, w0 = _cpu(), time.monotonic()
    tracker.start()
    glove.start()
    time.sleep(seconds)
    sim = hand.now()
    tracker.stop()
    glove.stop()
    wall, cpu = time.monotonic() - w0, _cpu() - c0
    return {"x": sim / wall, "cpu_ms_per_sim_s": 1000 * cpu / max(sim, 1e-9), "skipped_s": hand.clock.skipped_s,
            "frames": tracker.buffer.seq, "glove": glove.buffer.seq}


def replay(speed: float = 4.0) -> float:
    from handcal.devices.glove import GloveData
    from handcal.devices.glove_5dt import SENSORS_5DT14
    from handcal.devices.markers import MarkerData
    from handcal.hand_model.marker_labels import SPEC_LABELS
    from handcal.devices.live.replay import ReplayClock, ReplayGlove, ReplayMarkers
    md = MarkerData(SPEC_LABELS, np.zeros((60, len(SPEC_LABELS), 3)), 60.0)
    gd = GloveData(np.arange(75) / 75.0, SENSORS_5DT14, np.zeros((75, 14)))
    clock = ReplayClock(speed)
    ms, gs = ReplayMarkers(md, clock=clock), ReplayGlove(gd, clock=clock)
    t0 = time.monotonic()
    ms.start()
    gs.start()
    ms.wait(30)
    gs.wait(30)
    return time.monotonic() - t0


def main(seconds: float = 3.0) -> None:
    print(f"live angle estimator, 10-frame update: median {live_angles() * 1e3:.2f} ms (target <= 1 ms)")
    for speed in (1.0, 25.0, math.inf):
        r = simulator(speed, seconds)
        label = "unpaced" if math.isinf(speed) else f"{speed:g}x"
        print(f"simulated sources at {label:>7}: {r['x']:6.1f} simulated s per real s, "
              f"{r['cpu_ms_per_sim_s']:5.1f} CPU ms per simulated s, skipped {r['skipped_s']:.2f} s "
              f"({r['frames']} frames, {r['glove']} glove samples in {seconds:g} s)")
    print(f"replay of 1 s at 4x: {replay():.3f} s real (ideal 0.25)")


if __name__ == "__main__":
    main(*(float(a) for a in sys.argv[1:2]))
