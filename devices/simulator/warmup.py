"""A glove warming to the skin, and the session clock its takes are recorded on.

Warm-up drift: per sensor s, the raw reading at a fixed pose moves by
    offset_s(t) = d_s * (1 - exp(-t / tau_s))          counts, t = seconds since the glove was put on
drawn per glove and donning over the range real gloves span: the session's largest move A is none
(NO_DRIFT_SHARE of donnings: the glove was warm already) or 5-60 counts; each sensor moves 0.5-1 x A,
a quarter of them downward; the glove settles with one time constant of 2-10 min, each sensor's within
+-20 % of it. `WarmupDrift(seed, donning_seed, amplitude_counts=None, tau_s=None)`: amplitude and tau
override the draws (0 = a glove that does not move).

The session clock (`take_starts`): the first take starts 1-3 min after donning (the glove check, the
markers), then 30-100 s between takes (instructions, rest), so the protocol's takes span 15-20 min.
"""
from __future__ import annotations

import numpy as np

from handcal.devices.glove_5dt import SENSORS_5DT14

AMPLITUDE_RANGE = (5.0, 60.0)       # counts, the largest sensor's move over the warm-up
NO_DRIFT_SHARE = 0.2                # donnings whose glove does not move
TAU_RANGE_S = (120.0, 600.0)        # settling time constant (s): 2-10 min
LEAD_S = (60.0, 180.0)              # donning to the first take (s)
GAP_S = (30.0, 100.0)               # between the end of one take and the start of the next (s)


class WarmupDrift:
    """Counts added to the glove's readings over the session clock (see the module doc)."""

    def __init__(self, seed: int = 0, donning_seed: int = 0, amplitude_counts: float | None = None,
                 tau_s: float | None = None):
        rng = np.random.default_rng([int(seed), int(donning_seed), 2203])
        n = len(SENSORS_5DT14)
        none, drawn = rng.random() < NO_DRIFT_SHARE, rng.uniform(*AMPLITUDE_RANGE)
        share, down = rng.uniform(0.5, 1.0, n), rng.random(n) < 0.25
        tau, jitter = rng.uniform(*TAU_RANGE_S), rng.uniform(0.8, 1.2, n)
        a = (0.0 if none else drawn) if amplitude_counts is None else float(amplitude_counts)
        share[np.argmax(share)] = 1.0                       # the largest sensor moves by A
        self.amplitude_counts = a
        self.d = a * share * np.where(down, -1.0, 1.0)      # (14,) counts at t -> infinity
        self.tau_glove_s = float(tau if tau_s is None else tau_s)
        self.tau_s = self.tau_glove_s * jitter              # (14,) s

    @property
    def moves(self) -> bool:
        return bool(np.any(self.d != 0.0))

    def offset(self, t_s) -> np.ndarray:
        """t (N,) s since donning -> (N, 14) counts added to the readings."""
        t = np.maximum(np.asarray(t_s, dtype=float).reshape(-1), 0.0)
        return self.d * (1.0 - np.exp(-t[:, None] / self.tau_s))

    def to_json(self) -> dict:
        return {"model": "offset = d * (1 - exp(-t / tau)), t s since donning", "sensors": list(SENSORS_5DT14),
                "amplitude_counts": self.amplitude_counts, "d_counts": self.d.tolist(),
                "tau_glove_s": self.tau_glove_s, "tau_s": self.tau_s.tolist()}


def take_starts(durations_s, seed: int = 0) -> np.ndarray:
    """Start of each take (n,) in s since donning, for takes of these durations (s), one after another."""
    d = np.asarray(durations_s, dtype=float).reshape(-1)
    rng = np.random.default_rng([int(seed), 2204])
    lead, gaps = rng.uniform(*LEAD_S), rng.uniform(*GAP_S, size=d.size)
    starts = lead + np.concatenate([[0.0], np.cumsum(d[:-1] + gaps[:-1])])
    return starts
