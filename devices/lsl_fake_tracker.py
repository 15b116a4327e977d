"""A fake tracker bridge: the simulated tracker published as an LSL marker stream, in its own process.

    python -m devices.lsl_fake_tracker [--name NAME] [--source-id ID] [--seed N] [--occlusion F]
        [--unit mm|cm|m] [--rename SPEC=LABEL ...] [--movement KIND] [--frames N] [--log FILE]

Publishes `SimulatedTracker` (60 Hz, the 21 spec markers, real time) as a `MoCap` stream laid out
like the Qualisys / Vicon bridges (`<label>_X/_Y/_Z`, unit in the description); `--rename` publishes
a marker under another label (what a lab's marker set does), to exercise label maps. Prints
`ready <source_id>` once the outlet exists, runs until SIGINT / SIGTERM (or `--frames` published).
`--log FILE` appends every published block as float64 rows [t_lsl, channel values as sent]
(unbuffered), so a test can compare what arrived with what was sent.
"""
from __future__ import annotations

import argparse
import signal
import sys
import threading

import numpy as np


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m devices.lsl_fake_tracker", description=__doc__.splitlines()[0])
    p.add_argument("--name", default="handcal fake tracker")
    p.add_argument("--source-id", default="handcal-fake-tracker")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--occlusion", type=float, default=0.0)
    p.add_argument("--unit", choices=("mm", "cm", "m"), default="mm")
    p.add_argument("--rename", action="append", default=[], metavar="SPEC=LABEL")
    p.add_argument("--movement", default="flexion")
    p.add_argument("--frames", type=int, default=0, help="stop after this many frames (0: until a signal)")
    p.add_argument("--log", default=None)
    args = p.parse_args(argv)

    from devices.lsl_clock import clock_map
    from devices.lsl_markers import UNIT_TO_MM
    from devices.lsl_outlets import MarkerOutlet
    from devices.simulator.live import SimulatedHand, SimulatedTracker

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

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    tracker.add_sink(sink)
    tracker.start()
    print(f"ready {args.source_id}", flush=True)
    while not stop.wait(0.1):
        pass
    tracker.stop()
    if log is not None:
        log.close()
    print(f"published {outlet.pushed} frames", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
