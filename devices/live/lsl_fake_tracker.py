"""A fake tracker bridge: the simulated tracker published as an LSL marker stream, in its own process.

    python -m handcal.devices.live.lsl_fake_tracker [--name NAME] [--source-id ID] [--seed N] [--occlusion F]
        [--unit mm|cm|m] [--rename SPEC=LABEL ...] [--movement KIND] [--frames N] [--log FILE]
        [--bridge qualisys|optitrack|phasespace|vicon [--rate HZ] [--nominal-rate HZ] [--default-names]
         [--no-all-set] [--set-prefix] [--drop-at-s S --drop-for-s S]]

Publishes `SimulatedTracker` (60 Hz, the 21 spec markers, real time) as a `MoCap` stream laid out
like the Qualisys / Vicon bridges (`<label>_X/_Y/_Z`, unit in the description); `--rename` publishes
a marker under another label (what a lab's marker set does), to exercise label maps. Prints
`ready <source_id>` once the outlet exists, runs until SIGINT / SIGTERM (or `--frames` published, or
its parent process ends: a test run killed leaves no publisher behind). Once told to stop it ends
within STOP_GRACE_S whatever closing the outlets does (liblsl may wait on a consumer that no longer
reads), and a second SIGINT / SIGTERM ends it at once.
`--log FILE` appends every published block as float64 rows [t_lsl, channel values as sent]
(unbuffered), so a test can compare what arrived with what was sent.

`--bridge NAME` publishes instead the outlet(s) of that vendor's bridge, laid out as its public source
builds them (`handcal.devices.live.lsl_fake_bridges`), frames at `--rate` (default 60 Hz), the stream saying
`--nominal-rate` (default: the bridge's own choice). Its `--log` rows are then [t_lsl, the marker
positions handcal should read, mm, NaN where the bridge said a marker was lost]. `--drop-at-s A
--drop-for-s B` drops the outlet A s after the start and makes a new one B s later (as QTM does
between captures): prints `dropped` and `recreated <lsl time>`; frames in between are not sent.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import threading

import numpy as np

STOP_GRACE_S = 5.0          # from the stop request to the process's end, at most
PARENT_POLL_S = 0.5


def _stop_on_signal_or_orphan(stop: threading.Event) -> None:
    """SIGINT / SIGTERM and the parent's end set `stop`; from then on the process ends within
    STOP_GRACE_S (exit code 3 if it had to be cut short). A second signal takes the default action."""
    def on_signal(signum, _frame):
        signal.signal(signum, signal.SIG_DFL)
        stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    parent = os.getppid()

    def watch():                  # its own thread: runs while the main thread waits in liblsl
        while not stop.wait(PARENT_POLL_S):
            if os.getppid() != parent:
                stop.set()
        threading.Event().wait(STOP_GRACE_S)
        print(f"lsl_fake_tracker: not ended {STOP_GRACE_S:g} s after the stop request: exiting now",
              file=sys.stderr, flush=True)
        os._exit(3)

    threading.Thread(target=watch, name="stop-watch", daemon=True).start()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m handcal.devices.live.lsl_fake_tracker", description=__doc__.splitlines()[0])
    p.add_argument("--name", default="handcal fake tracker")
    p.add_argument("--source-id", default="handcal-fake-tracker")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--occlusion", type=float, default=0.0)
    p.add_argument("--unit", choices=("mm", "cm", "m"), default="mm")
    p.add_argument("--rename", action="append", default=[], metavar="SPEC=LABEL")
    p.add_argument("--movement", default="flexion")
    p.add_argument("--frames", type=int, default=0, help="stop after this many frames (0: until a signal)")
    p.add_argument("--log", default=None)
    p.add_argument("--bridge", default=None, choices=("qualisys", "optitrack", "phasespace", "vicon"))
    p.add_argument("--rate", type=float, default=60.0, help="--bridge: frames per second sent")
    p.add_argument("--nominal-rate", type=float, default=None, help="--bridge: the rate the stream says")
    p.add_argument("--default-names", action="store_true", help="--bridge phasespace: markers named Marker<id>")
    p.add_argument("--no-all-set", action="store_true", help="--bridge optitrack: no 'all' marker set")
    p.add_argument("--set-prefix", action="store_true", help="--bridge optitrack: names as <set>_<marker>")
    p.add_argument("--drop-at-s", type=float, default=None)
    p.add_argument("--drop-for-s", type=float, default=0.5)
    args = p.parse_args(argv)
    if args.bridge:
        return _bridge_main(args)

    from handcal.devices.live.lsl_clock import clock_map
    from handcal.core.units import UNIT_TO_MM
    from handcal.devices.live.lsl_outlets import MarkerOutlet
    from handcal.devices.simulator.live import SimulatedHand, SimulatedTracker

    rename = dict(r.split("=", 1) for r in args.rename)
    hand = SimulatedHand(seed=args.seed, kind=args.movement)
    tracker = SimulatedTracker(hand, occlusion=args.occlusion)
    labels = [rename.get(lab, lab) for lab in tracker.names]
    outlet = MarkerOutlet(tracker, args.name, args.source_id, unit=args.unit, labels=labels)
    stop = threading.Event()
    log = open(args.log, "ab", buffering=0) if args.log else None
    to_lsl = clock_map().to_lsl
    scale = 1.0 / UNIT_TO_MM[args.unit]

    def sink(t, points):
        if stop.is_set():
            return
        n = min(len(t), args.frames - outlet.pushed) if args.frames else len(t)
        if n <= 0:
            stop.set()
            return
        t, points = t[:n], points[:n]
        outlet(t, points)
        if log is not None:
            sent = (np.asarray(points).reshape(n, -1) * scale).astype(np.float32).astype(np.float64)
            log.write(np.column_stack([to_lsl(t), sent]).astype("<f8").tobytes())
        if args.frames and outlet.pushed >= args.frames:
            stop.set()

    _stop_on_signal_or_orphan(stop)
    tracker.add_sink(sink)
    tracker.start()
    print(f"ready {args.source_id}", flush=True)
    while not stop.wait(0.1):
        pass
    tracker.stop()
    tracker.remove_sink(sink)
    outlet.close()                # here, while the stop watch still runs
    if log is not None:
        log.close()
    print(f"published {outlet.pushed} frames", flush=True)
    return 0


def _bridge_main(args) -> int:
    import time

    from handcal.devices.live.lsl_clock import clock_map, import_pylsl
    from handcal.devices.live.lsl_fake_bridges import FakeBridge
    from handcal.devices.simulator.live import SimulatedHand, SimulatedTracker

    pylsl = import_pylsl()
    rename = dict(r.split("=", 1) for r in args.rename)
    hand = SimulatedHand(seed=args.seed, kind=args.movement)
    tracker = SimulatedTracker(hand, occlusion=args.occlusion, rate_hz=args.rate)
    labels = [rename.get(lab, lab) for lab in tracker.names]
    bridge = FakeBridge(args.bridge, labels, args.rate, args.source_id, nominal_rate_hz=args.nominal_rate,
                        all_set=not args.no_all_set, default_names=args.default_names, set_prefix=args.set_prefix,
                        name=args.name if args.name != "handcal fake tracker" else None)
    lock = threading.Lock()
    outlets = [pylsl.StreamOutlet(info) for info in bridge.infos()]
    stop = threading.Event()
    log = open(args.log, "ab", buffering=0) if args.log else None
    to_lsl = clock_map().to_lsl
    sent = [0]

    def sink(t, points):
        if stop.is_set():
            return
        n = min(len(t), args.frames - sent[0]) if args.frames else len(t)
        if n <= 0:
            stop.set()
            return
        t, points = t[:n], np.asarray(points[:n])
        values = bridge.samples(points)
        with lock:
            if not outlets:                       # dropped: these frames are not sent
                return
            stamps = to_lsl(t).tolist()
            for outlet, v in zip(outlets, values):
                outlet.push_chunk(np.ascontiguousarray(v), stamps)
        sent[0] += n
        if log is not None:
            log.write(np.column_stack([to_lsl(t), points.reshape(n, -1)]).astype("<f8").tobytes())
        if args.frames and sent[0] >= args.frames:
            stop.set()

    _stop_on_signal_or_orphan(stop)
    tracker.add_sink(sink)
    tracker.start()
    print(f"ready {args.source_id}", flush=True)
    t0 = time.monotonic()
    dropped = False
    while not stop.wait(0.02):
        if args.drop_at_s is not None and not dropped and time.monotonic() - t0 >= args.drop_at_s:
            dropped = True
            with lock:
                old = list(outlets)
                outlets.clear()
            del old                               # liblsl may take a while to close the old outlet
            print("dropped", flush=True)
            stop.wait(args.drop_for_s)
            fresh = [pylsl.StreamOutlet(info) for info in FakeBridge.infos(bridge)]
            with lock:
                outlets.extend(fresh)
            del fresh
            print(f"recreated {pylsl.local_clock():.6f}", flush=True)
    tracker.stop()
    tracker.remove_sink(sink)
    with lock:
        outlets.clear()           # the outlets close here, while the stop watch still runs
    if log is not None:
        log.close()
    print(f"published {sent[0]} frames", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
