"""Live-plot cost and dropped samples of the wizard (offscreen Qt).

1. Time per live-plot update (`JointPlots.poll()` + repaint) of the busiest recording page (open and close
   the hand: 11 joint plots, each with its angle from the markers (21 markers, 60 Hz, through the live
   angle estimator) and its glove sensor (75 Hz) on a second axis, over a 10-s window, and the 10
   sensors' counts-vs-angle scatters, side by side), fed 1/30 s of new samples per update, as the ~30 Hz
   GUI timer sees them, after `WARMUP` untimed updates (the first paints: fonts, axis pictures).
   Target: mean <= 4 ms, p99 <= 12 ms. The angle estimator's share and each view's paint are timed inside
   the loop and reported separately; the plots run the estimator every `JointPlots.angle_every`-th update
   (15 Hz) on all the frames since its last call.
2. Dropped samples over a simulated 10-minute recording: the simulated tracker and glove run at
   `--speed` x real time into a TrialRecorder while a 30 Hz GUI timer polls the live plots; counts
   samples the ring buffers overwrote before the plots read them and samples missing from the
   written trial files. Target: zero.

Run: `python benchmarks/live_plot.py [--updates 600] [--minutes 10] [--speed 20]`.
Side by side with another checkout (e.g. main's worktree), the same benchmark code driving each tree's
`handcal.app.live_plots` and estimator in turn, in fresh processes, best of `--rounds`:
`python benchmarks/live_plot.py --compare /path/to/other/checkout [--rounds 4] [--updates 600]`.
Wall times include waiting for a busy CPU; the GUI thread's CPU time per update (`thread_time`) is printed
beside them and moves less with the machine's load (printed too).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
if "--tree" in sys.argv:                     # measure another checkout's plots and estimator with this code
    sys.path.insert(0, str(Path(sys.argv[sys.argv.index("--tree") + 1]).resolve()))

import numpy as np  # noqa: E402


class _StandInAngles:
    """Vectorised stand-in with the 23 angle columns (used only if handcal.calibration.live.live_angles is missing,
    so the plotting cost can still be measured; the report says so)."""

    def __init__(self):
        from handcal.hand_model.angles import ANGLE_COLUMNS
        self.columns = ANGLE_COLUMNS

    def update(self, points, labels):
        p = np.asarray(points, float)
        d = np.linalg.norm(np.diff(p, axis=1), axis=2)               # (k, n-1) inter-marker distances
        return np.degrees(np.arctan2(d[:, np.arange(len(self.columns)) % d.shape[1]], 50.0))


ESTIMATOR = "handcal.calibration.live.live_angles.LiveAngleEstimator"
WARMUP = 30                        # updates (1 s) before the timed ones


def _estimator(side="right"):
    global ESTIMATOR
    try:
        from handcal.calibration.live.live_angles import LiveAngleEstimator
    except ImportError:
        ESTIMATOR = "stand-in (handcal.calibration.live.live_angles missing)"
        return _StandInAngles()
    return LiveAngleEstimator(190.0, 85.0, side)


def bench_updates(n_updates: int, window_s: float = 10.0):
    from PySide6 import QtWidgets
    from handcal.app.live_plots.page import JointPlots
    from handcal.calibration.vocabulary import MOVEMENT_ANGLES
    from handcal.devices.simulator.live import simulated_devices

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    tracker, glove = simulated_devices(seed=0, speed=1.0)
    tracker.hand.set_movement("flexion")
    est = _estimator()
    # pre-generate the streams (simulated subject, not timed): window + updates at 30 Hz
    total_s = window_s + (WARMUP + n_updates) / 30.0 + 1.0
    t_m = np.arange(int(total_s * tracker.rate_hz)) / tracker.rate_hz
    pts = tracker.hand.markers_lab(t_m)
    t_g = np.arange(int(total_s * glove.rate_hz)) / glove.rate_hz
    from handcal.devices.simulator import kinematics as kin
    raw, _ = glove.hand.glove.raw(kin.spec_angles(glove.hand.angles(t_g)), np.random.default_rng(0), None)

    plots = JointPlots(MOVEMENT_ANGLES["flexion"], window_s=window_s)
    plots.resize(1000, 420)
    plots.show()
    from PySide6 import QtCore

    paint_counter = {"n": 0}
    spent = {"joints": 0.0, "scatter": 0.0, "estimator": 0.0}

    class _Count(QtCore.QObject):
        def eventFilter(self, obj, ev):
            if ev.type() == QtCore.QEvent.Paint:
                paint_counter["n"] += 1
            return False
    counter = _Count()
    plots.joints_view.viewport().installEventFilter(counter)

    def timed(key, fn):                      # the time spent inside fn, added to spent[key]
        def call(*a):
            t0 = time.perf_counter()
            try:
                return fn(*a)
            finally:
                spent[key] += time.perf_counter() - t0
        return call
    plots.joints_view.paintEvent = timed("joints", plots.joints_view.paintEvent)
    plots.scatter_view.paintEvent = timed("scatter", plots.scatter_view.paintEvent)
    est.update = timed("estimator", est.update)
    plots.attach(glove, tracker, est)
    im = ig = 0

    def feed(until_s):
        nonlocal im, ig
        jm = int(np.searchsorted(t_m, until_s))
        jg = int(np.searchsorted(t_g, until_s))
        if jm > im:
            tracker.buffer.append(t_m[im:jm], pts[im:jm])
        if jg > ig:
            glove.buffer.append(t_g[ig:jg], raw[ig:jg].astype(float))
        im, ig = jm, jg

    feed(window_s)                 # a full window first
    plots.poll()
    app.processEvents()
    for u in range(WARMUP):        # not timed: the first paints (fonts, axis pictures), the ranges settling
        feed(window_s + (u + 1) / 30.0)
        plots.poll()
        app.processEvents()
    window_s += WARMUP / 30.0
    paint_counter["n"] = 0
    spent.update(joints=0.0, scatter=0.0, estimator=0.0)
    times_poll, times_total, cpu_total, per_update = [], [], [], []
    for u in range(n_updates):
        feed(window_s + (u + 1) / 30.0)
        c0 = time.thread_time()
        t0 = time.perf_counter()
        plots.poll()
        t1 = time.perf_counter()
        app.processEvents()                    # delivers the scheduled repaint (one paint per update)
        t2 = time.perf_counter()
        cpu_total.append(time.thread_time() - c0)
        per_update.append(dict(spent))
        times_poll.append(t1 - t0)
        times_total.append(t2 - t0)
    # estimator alone, as the plots call it: every angle_every-th update, 2 frames (1/30 s at 60 Hz) per update
    est2 = _estimator()
    k = 2 * plots.angle_every
    t0 = time.perf_counter()
    for u in range(200):
        est2.update(pts[k * u:k * u + k], tracker.names)
    est_ms = (time.perf_counter() - t0) / 200 * 1000 / plots.angle_every
    n_angle_curves = len(plots.joint_plots)
    paints = paint_counter["n"]
    plots.close()
    bench_updates.cpu_ms = np.array(cpu_total) * 1000
    bench_updates.spent_ms = {k: v / n_updates * 1000 for k, v in spent.items()}   # per update, in the loop
    bench_updates.per_update_ms = {k: np.diff([0.0] + [d[k] for d in per_update]) * 1000 for k in spent}
    return np.array(times_poll) * 1000, np.array(times_total) * 1000, est_ms, n_angle_curves, paints


def bench_drops(minutes: float, speed: float):
    """Simulated recording of `minutes` at `speed` x; GUI timer at 30 Hz polls the plots."""
    from PySide6 import QtCore, QtWidgets
    from handcal.app.live_plots.page import JointPlots
    from handcal.calibration.vocabulary import MOVEMENT_ANGLES
    from handcal.devices.files.c3d_io import read_c3d
    from handcal.devices.files.glove_csv import read_glove_csv
    from handcal.devices.live.recorder import TrialRecorder
    from handcal.core.records import GloveInfo, Session, Subject, TrackerInfo
    from handcal.devices.files.session_io import save_session
    from handcal.devices.simulator.live import simulated_devices

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    folder = Path(tempfile.mkdtemp(prefix="handcal-bench-"))
    save_session(folder, Session(Subject("BENCH", "right", 190.0, 85.0), GloveInfo(sensors=()), TrackerInfo(),
                                 trials=()))
    tracker, glove = simulated_devices(seed=1, speed=speed)
    tracker.set_movement("flexion")
    plots = JointPlots(MOVEMENT_ANGLES["flexion"])
    plots.resize(1000, 420)
    plots.show()
    plots.attach(glove, tracker, _estimator())
    tracker.start()
    glove.start()
    tracker.wait_samples(2)
    glove.wait_samples(2)
    rec = TrialRecorder(folder, "flexion", "flexion", tracker, glove)
    counted = {"markers": 0, "glove": 0}

    def counter(kind):
        def sink(t, data):
            counted[kind] += t.size
        return sink
    sinks = {"markers": counter("markers"), "glove": counter("glove")}
    rec.start()
    tracker.add_sink(sinks["markers"])        # counts what streamed while the recorder listened
    glove.add_sink(sinks["glove"])
    timer = QtCore.QTimer()
    timer.timeout.connect(plots.poll)
    timer.start(33)
    wall = minutes * 60.0 / speed
    end = time.monotonic() + wall
    slow = 0
    while time.monotonic() < end:
        t0 = time.perf_counter()
        app.processEvents(QtCore.QEventLoop.AllEvents, 50)
        slow += (time.perf_counter() - t0) > 0.1
        time.sleep(0.002)
    tracker.remove_sink(sinks["markers"])
    glove.remove_sink(sinks["glove"])
    trial = rec.stop()
    timer.stop()
    plots.poll()
    tracker.stop()
    glove.stop()
    markers = read_c3d(folder / trial.markers)
    gl = read_glove_csv(folder / trial.glove)
    return {"wall_s": wall, "plot_dropped": plots.dropped, "sink_errors": tracker.sink_errors + glove.sink_errors,
            "marker_frames_file": markers.n_frames, "marker_frames_stream": counted["markers"],
            "marker_frames_nan_rows": int(np.isnan(markers.points).all(axis=(1, 2)).sum()),
            "recorder_counts": (rec.n_marker_frames, rec.n_glove_samples),
            "glove_samples_file": gl.n_samples, "glove_samples_stream": counted["glove"],
            "sim_minutes": (markers.n_frames / markers.rate_hz) / 60.0, "folder": str(folder)}


def _figures(n_updates: int) -> dict:
    poll_ms, total_ms, est_ms, n_ang, paints = bench_updates(n_updates)
    cpu_ms = bench_updates.cpu_ms
    return {"poll_mean": poll_ms.mean(), "poll_p99": np.percentile(poll_ms, 99),
            "mean": total_ms.mean(), "p99": np.percentile(total_ms, 99), "median": np.median(total_ms),
            "cpu_mean": cpu_ms.mean(), "cpu_p99": np.percentile(cpu_ms, 99), "est": est_ms,
            **{f"{k}_ms": v for k, v in bench_updates.spent_ms.items()},
            "n_plots": n_ang, "paints": paints, "load": os.getloadavg()[0], "estimator": ESTIMATOR}


def compare(other: Path, rounds: int, n_updates: int) -> None:
    """This tree and `other` alternately, each in a fresh process, the same benchmark code; best of rounds."""
    here = Path(__file__).resolve()
    trees = {"this": None, "other": other.resolve()}
    rows = {k: [] for k in trees}
    for r in range(rounds):
        for name, tree in (trees.items() if r % 2 == 0 else reversed(trees.items())):
            cmd = [sys.executable, str(here), "--json", "--updates", str(n_updates)]
            if tree is not None:
                cmd += ["--tree", str(tree)]
            out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
            f = json.loads(out.strip().splitlines()[-1])
            rows[name].append(f)
            print(f"  round {r + 1} {name:5s}: poll+paint mean {f['mean']:5.2f} p99 {f['p99']:5.2f} ms | CPU mean "
                  f"{f['cpu_mean']:5.2f} p99 {f['cpu_p99']:5.2f} ms | estimator {f['estimator_ms']:.2f}, joints "
                  f"paint {f['joints_ms']:.2f}, scatter paint {f['scatter_ms']:.2f} ms | "
                  f"load {f['load']:.1f}", flush=True)
    print(f"best of {rounds} ({n_updates} updates each; this = {here.parents[1]}, other = {trees['other']}):")
    for name, fs in rows.items():
        best = lambda k: min(f[k] for f in fs)  # noqa: B023  (called at once, in this iteration)
        print(f"  {name:5s}: poll+paint mean {best('mean'):.2f} ms, p99 {best('p99'):.2f} ms; CPU mean "
              f"{best('cpu_mean'):.2f}, p99 {best('cpu_p99'):.2f} ms; per update: estimator {best('estimator_ms'):.2f}, "
              f"joints paint {best('joints_ms'):.2f}, scatter paint {best('scatter_ms'):.2f} ms; "
              f"load {min(f['load'] for f in fs):.1f}-{max(f['load'] for f in fs):.1f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=600)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--speed", type=float, default=20.0)
    ap.add_argument("--compare", type=Path, help="another checkout: run both alternately (no drop check)")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--tree", type=Path, help=argparse.SUPPRESS)        # read before the imports, see the top
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)   # the update figures only, as JSON
    args = ap.parse_args(argv)
    if args.compare is not None:
        compare(args.compare, args.rounds, args.updates)
        return 0
    if args.json:
        f = _figures(args.updates)
        print(json.dumps({k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in f.items()}))
        return 0
    f = _figures(args.updates)
    print(f"live-plot update, {f['n_plots']} joint plots (angle + glove sensor) and their scatters, 10-s window, "
          f"{args.updates} updates at 30 Hz ({f['paints']} paints of the joint plots), load {f['load']:.1f}:")
    print(f"  poll (read_since + rolling append + setData): mean {f['poll_mean']:.2f} ms, "
          f"p99 {f['poll_p99']:.2f} ms")
    print(f"  poll + paint:                               mean {f['mean']:.2f} ms, "
          f"p99 {f['p99']:.2f} ms   (target mean <= 4, p99 <= 12)")
    print(f"  poll + paint, GUI thread CPU time:          mean {f['cpu_mean']:.2f} ms, p99 {f['cpu_p99']:.2f} ms")
    print(f"  of which, per update: live angle estimator {f['estimator_ms']:.2f} ms (one call of 4 frames every "
          f"2nd update; alone, outside the loop: {f['est']:.2f} ms) [{f['estimator']}], joint plots' paint "
          f"{f['joints_ms']:.2f} ms, scatters' paint {f['scatter_ms']:.2f} ms")
    d = bench_drops(args.minutes, args.speed)
    lost_m = d["marker_frames_stream"] - d["marker_frames_file"]
    lost_g = d["glove_samples_stream"] - d["glove_samples_file"]
    print(f"simulated recording: {d['sim_minutes']:.1f} min at {args.speed:g}x ({d['wall_s']:.0f} s wall)")
    print(f"  live-plot samples dropped (ring buffer overwritten before read): {d['plot_dropped']}")
    print(f"  marker frames streamed {d['marker_frames_stream']}, in the C3D {d['marker_frames_file']} "
          f"(all-NaN rows {d['marker_frames_nan_rows']}); glove samples streamed {d['glove_samples_stream']}, "
          f"in the CSV {d['glove_samples_file']}; sink errors {d['sink_errors']}; recorder counted "
          f"{d['recorder_counts'][0]} frames / {d['recorder_counts'][1]} samples")
    print("  (streamed = counted by a sink attached after start() and removed before stop(): a lower bound)")
    print(f"  dropped: {d['plot_dropped']} (plots), {max(lost_m, 0)} marker frames, {max(lost_g, 0)} glove samples "
          "(target 0)")
    ok = (f["mean"] <= 4 and f["p99"] <= 12 and d["plot_dropped"] == 0
          and lost_m <= 0 and lost_g <= 0)
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
