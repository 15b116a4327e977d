"""Labelling errors of the virtual tracker: two neighbouring finger markers trade labels for a while.

Real auto-labelling (Vicon, Qualisys, OptiTrack) now and then gives a marker its neighbour's label when the
two come close, and the neighbour the first one's: for a fraction of a second each trajectory carries the
other marker. The simulator does the same on the pairs that trackers confuse most on a hand:

    draw_swaps(n_frames, rate_hz, rng, per_take=2.0) -> (LabelSwap, ...)   drawn: Poisson count, 0.2-0.7 s
    apply_swaps(points, labels, swaps) -> points                           (frames, n, 3) with the swaps made

A swap is drawn from its own generator (session.py seeds it apart from the noise and occlusion), so a take
with swaps is the same take as without them, sample for sample, outside the swapped stretches.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SWAP_PAIRS = (("PIP3", "PIP4"), ("DIP4", "DIP5"), ("TIP2", "TIP3"))
DURATION_S = (0.2, 0.7)
PER_TAKE = 2.0


@dataclass(frozen=True)
class LabelSwap:
    """Labels a and b trade places for frames start (inclusive) to end (exclusive)."""

    a: str
    b: str
    start: int
    end: int

    def to_json(self, rate_hz: float) -> dict:
        return {"labels": [self.a, self.b], "start_s": self.start / rate_hz, "end_s": self.end / rate_hz,
                "frames": [self.start, self.end]}


def draw_swaps(n_frames: int, rate_hz: float, rng: np.random.Generator, per_take: float = PER_TAKE,
               pairs=SWAP_PAIRS) -> tuple[LabelSwap, ...]:
    """About `per_take` swaps (Poisson) on pairs drawn from `pairs`, each 0.2-0.7 s, inside the take and
    not overlapping another swap of a label they share."""
    n = int(rng.poisson(per_take)) if per_take > 0 else 0
    out: list[LabelSwap] = []
    for _ in range(n):
        a, b = pairs[int(rng.integers(len(pairs)))]
        length = int(round(rng.uniform(*DURATION_S) * rate_hz))
        if n_frames < length + 2:
            continue
        start = int(rng.integers(1, n_frames - length))
        clash = any({a, b} & {s.a, s.b} and start < s.end + 1 and s.start < start + length + 1 for s in out)
        if not clash:
            out.append(LabelSwap(a, b, start, start + length))
    return tuple(sorted(out, key=lambda s: s.start))


def apply_swaps(points, labels, swaps) -> np.ndarray:
    """(frames, n, 3) with each swap's two trajectories exchanged over its frames (a copy)."""
    out = np.array(points, dtype=float, copy=True)
    index = {lab: i for i, lab in enumerate(labels)}
    for s in swaps:
        i, j = index[s.a], index[s.b]
        out[s.start:s.end, [i, j]] = out[s.start:s.end, [j, i]]
    return out
