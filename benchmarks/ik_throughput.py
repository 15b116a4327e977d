"""IK throughput: the session finger IK (the path `handcal angles --method ik` and `process` run) and the
closed forms.

1. Session finger IK: `handcal.calibration.angles.ik_robust.estimate_fingers` (skin-aware reach curve, the priors, the
   branch choice and the smoother; the DIP-PIP coupling and marker model of the personalised model) on every
   non-static trial of a simulated session (markers already in the hand frame), all four fingers. "cold"
   builds every look-up table first (as a fresh process does), "warm" reuses them. Target >= 2e5
   finger-frames/s (finger-frames = fingers x frames).
2. Closed forms: hand_model.finger_ik (DIP marker, branch="auto") for four fingers and thumb_ik, random poses.
   Prints finger-frames per second = 5 digits x frames / seconds.

Best of a few repeats. Run: .venv/bin/python benchmarks/ik_throughput.py [--frames 100000] [--seed 0]
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from handcal.hand_model import HandModel, finger_ik, finger_marker, thumb_ik, thumb_markers  # noqa: E402
from handcal.hand_model.digits import FINGERS  # noqa: E402
from handcal.hand_model.sampling import random_finger_q, random_thumb_q  # noqa: E402


def session_inputs(seed: int, work: Path):
    """(personalised model, ik_static zero, [(kind, {label: (N,3)} hand frame, rate)]) of a simulated session."""
    from handcal.calibration.angles.ik_angles import ik_static
    from handcal.hand_model.marker_labels import DIP_LABELS
    from handcal.calibration.personalised.personalise import personalise
    from handcal.calibration.angles.reference import hand_points
    from handcal.devices.gapfill import fill_gaps
    from handcal.devices.files.session_io import load_session, load_trial_markers
    from handcal.devices.simulator import simulate_session

    simulate_session(work / "S", seed=seed)
    session = load_session(work / "S")
    pers = personalise(session)
    static = fill_gaps(load_trial_markers(session, session.of_kind("static")[0]))
    zero = ik_static(static, pers)
    trials = []
    for t in session.trials:
        if t.kind == "static" or not t.markers:
            continue
        m = fill_gaps(load_trial_markers(session, t))
        trials.append((t.kind, hand_points(m, pers.frame, tuple(DIP_LABELS.values())), m.rate_hz))
    return pers, zero, trials


def session_ik(pers, zero, trials) -> int:
    """Run the session finger IK over every trial; returns the finger-frames done."""
    from handcal.calibration.angles.ik_angles import marker_model, model_for_kind
    from handcal.hand_model.marker_labels import DIP_LABELS
    from handcal.calibration.angles.ik_robust import estimate_fingers

    done = 0
    for kind, pts, rate in trials:
        model = model_for_kind(pers, kind)
        est = estimate_fingers(model, {f: pts[DIP_LABELS[f]] for f in FINGERS},
                               {f: marker_model(pers, f) for f in FINGERS},
                               {f: zero["finger"][f] for f in FINGERS}, zero["noise_mm"], rate_hz=rate)
        done += sum(q.shape[0] for q, _ in est.values())
    return done


def bench_session(seed: int, repeats: int) -> float:
    from handcal.calibration.angles import ik_robust as ik_fingers

    with tempfile.TemporaryDirectory() as tmp:
        pers, zero, trials = session_inputs(seed, Path(tmp))
    best = {"cold": [np.inf, np.inf], "warm": [np.inf, np.inf]}     # wall, CPU of this process
    n = 0
    for _ in range(repeats):
        for mode in ("cold", "warm"):
            if mode == "cold":
                ik_fingers.clear_caches()
            t, c = time.perf_counter(), time.process_time()
            n = session_ik(pers, zero, trials)
            best[mode][0] = min(best[mode][0], time.perf_counter() - t)
            best[mode][1] = min(best[mode][1], time.process_time() - c)
    frames = sum(p[next(iter(p))].shape[0] for _, p, _ in trials)
    print(f"session finger IK, simulated seed {seed}: {len(trials)} trials, {frames} frames x 4 fingers "
          f"(best of {repeats}; CPU = this process's CPU time, less disturbed by a busy machine)")
    for k, (wall, cpu) in best.items():
        print(f"  {k}: wall {wall:.3f} s -> {n / wall:,.0f} finger-frames/s; CPU {cpu:.3f} s -> "
              f"{n / cpu:,.0f}  (target >= 200,000)")
    return n / best["cold"][0]


def bench_closed(frames: int, repeats: int) -> float:
    model = HandModel.anthropometric(204, 90)
    rng = np.random.default_rng(0)
    markers = {f: finger_marker(model, f, random_finger_q(model, f, rng, frames)) for f in FINGERS}
    tm = thumb_markers(model, random_thumb_q(model, rng, frames))
    best = np.inf
    per = {}
    for _ in range(repeats):
        t_all = time.perf_counter()
        for f in FINGERS:
            t = time.perf_counter()
            finger_ik(model, f, markers[f])
            per[f] = min(per.get(f, np.inf), time.perf_counter() - t)
        t = time.perf_counter()
        thumb_ik(model, tm["MCP1"], tm["IP1"], tm["TIP1"])
        per["thumb"] = min(per.get("thumb", np.inf), time.perf_counter() - t)
        best = min(best, time.perf_counter() - t_all)
    rate = 5 * frames / best
    print("closed forms:")
    for k, v in per.items():
        print(f"  {k:>7}: {v * 1e3:7.1f} ms for {frames} frames")
    print(f"  total: {best:.3f} s for 5 digits x {frames} frames -> {rate:,.0f} finger-frames/s")
    return rate


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=100_000, help="frames for the closed forms")
    ap.add_argument("--seed", type=int, default=0, help="simulated session of the session IK")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    bench_session(args.seed, args.repeats)
    bench_closed(args.frames, args.repeats)


if __name__ == "__main__":
    main()
