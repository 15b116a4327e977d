"""Cost of one live-angle update (`LiveAngleEstimator.update`) as the wizard's live plot calls it.

The plots update the angles at 15 Hz with every frame since the last call: about 4 frames of a 60 Hz
tracker (2 to 8 when the GUI timer is late). Measured for both marker sets on a simulated session, with the
geometry of the static take alone and of every calibration take, best of `--repeats` runs of `--updates`
calls each (the machine is shared: the best run is the least disturbed); the CPU time of the calling thread
(`time.thread_time`, hardly moved by other jobs) beside the wall time. Also the time to build the geometry
(`LiveGeometry.from_session`, done once after each take, in a worker). Target: a few ms per update.

    .venv/bin/python benchmarks/live_angles_speed.py [--updates 400] [--repeats 5] [--seed 0]
"""
from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from handcal.calibration.angles.methods import MARKER_SETS  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=400)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    from handcal.calibration.live.live_angles import LiveAngleEstimator, LiveGeometry
    from handcal.devices.files.session_io import load_session, load_trial_markers
    from handcal.devices.simulator import VirtualSubject, simulate_session

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "S"
        simulate_session(folder, seed=args.seed, subject=VirtualSubject(args.seed, nominal=True), occlusion=0.02)
        s = load_session(folder)
        m = load_trial_markers(s, s.trial("flexion"))
        calib = tuple(t for t in s.trials if not t.validation)
        print(f"live angle update cost, best of {args.repeats} runs x {args.updates} updates "
              f"(flexion take, 21 markers, 2 % occlusion)")
        for marker_set in MARKER_SETS:
            for what, trials in (("static take only", (s.trial("static"),)), ("every calibration take", calib)):
                t0 = time.perf_counter()
                geo = LiveGeometry.from_session(replace(s, trials=trials), marker_set)
                build = time.perf_counter() - t0
                for k in (1, 2, 4, 8):
                    best_mean, best_p99, best_cpu = np.inf, np.inf, np.inf
                    for _ in range(args.repeats):
                        est = LiveAngleEstimator(190.0, 85.0, "right", geometry=geo)
                        times, cpu = [], []
                        for i in range(args.updates):
                            j = (i * k) % (m.n_frames - k)
                            t0, c0 = time.perf_counter(), time.thread_time()
                            est.update(m.points[j:j + k], m.labels, m.time_s[j:j + k])
                            times.append(time.perf_counter() - t0)
                            cpu.append(time.thread_time() - c0)
                        times = np.array(times) * 1e3
                        best_mean = min(best_mean, float(times.mean()))
                        best_p99 = min(best_p99, float(np.percentile(times, 99)))
                        best_cpu = min(best_cpu, float(np.mean(cpu)) * 1e3)
                    print(f"  {marker_set:<9} {what:<24} {k} frames: CPU {best_cpu:5.2f} ms, wall mean "
                          f"{best_mean:5.2f} ms, p99 {best_p99:5.2f} ms   (geometry built in {build:.2f} s)")


if __name__ == "__main__":
    main()
