"""IK throughput: all four fingers (DIP marker, branch="auto") and the thumb (MCP1, IP1, TIP1).

Prints finger-frames per second = 5 digits x frames / seconds (best of a few repeats).
Run: .venv/bin/python benchmarks/ik_throughput.py [frames]
"""
from __future__ import annotations

import sys
import time

import numpy as np

from hand_model import HandModel, finger_ik, finger_marker, thumb_ik, thumb_markers
from hand_model.angles import FINGERS
from hand_model.sampling import random_finger_q, random_thumb_q


def main(frames: int = 100_000, repeats: int = 3) -> float:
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
    for k, v in per.items():
        print(f"{k:>7}: {v * 1e3:7.1f} ms for {frames} frames")
    print(f"total: {best:.3f} s for 5 digits x {frames} frames -> {rate:,.0f} finger-frames/s")
    return rate


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100_000)
