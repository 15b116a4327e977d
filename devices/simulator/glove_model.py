"""A virtual 5DT Data Glove 14 Ultra: true angles (deg) -> raw counts (the paper's section 2.5, Fig. 5).

Per sensor s: bend_s = prebend_s + const_s + sum_c X[s, c] * angle_c (deg; X holds the main angle of
`glove_5dt.SENSOR_TARGET` with a gain near 1 plus a few % of cross-talk from neighbouring joints),
then a play (backlash) hysteresis of +/- h_s degrees, then
    raw = offset_s + gain_s * width_s * softplus((bend - theta0_s) / width_s)
i.e. sensitivity ~0 for small bends rising to a plateau of gain_s counts/deg (Fig. 5), plus noise,
quantised to steps of 5-8 counts (usable resolution below 10 bits) and clipped to 0-4095.
The offset and the pre-bend change with every donning (`donning_seed`); the glove's samples lag the
true movement by `lag_s` (20-60 ms), uneven spacing around 75 Hz. `warmup` (a `warmup.WarmupDrift`, or
None) adds the glove's warm-up drift to samples given their session time (`raw(..., t_session=)`).
"""
from __future__ import annotations

import numpy as np

from handcal.devices.glove_5dt import COUNTS_MAX, SENSORS_5DT14, SENSOR_TARGET
from handcal.hand_model.angles import ANGLE_COLUMNS

RATE_HZ = 75.0
NEIGHBOURS = {"index": ("middle",), "middle": ("index", "ring"), "ring": ("middle", "little"), "little": ("ring",)}


class GloveModel:
    """`GloveModel(seed=0, donning_seed=0)`: sensor physics of one glove and one donning."""

    donning = 1                     # which donning of the glove this is (`donning.redon_glove`: 2, 3, ...)
    changes: dict | None = None     # what that later donning changed (`donning.redon_glove`); None: the first

    def __init__(self, seed: int = 0, donning_seed: int = 0, rate_hz: float = RATE_HZ, warmup=None):
        self.warmup = warmup
        self.seed, self.donning_seed, self.rate_hz = int(seed), int(donning_seed), float(rate_hz)
        rng = np.random.default_rng([self.seed, 2201])
        don = np.random.default_rng([self.seed, int(self.donning_seed), 2202])
        n = len(SENSORS_5DT14)
        col = {c: i for i, c in enumerate(ANGLE_COLUMNS)}
        X = np.zeros((n, len(ANGLE_COLUMNS)))
        const = np.zeros(n)
        gain, theta0, width = np.zeros(n), np.zeros(n), np.zeros(n)
        pre_base = np.zeros(n)
        for s, name in enumerate(SENSORS_5DT14):
            target = SENSOR_TARGET[name]
            k = rng.uniform(0.85, 1.05)
            if name.endswith("_near") and name != "thumb_near":
                f = name.split("_")[0]
                X[s, col[target]] = k
                X[s, col[f"{f}_pip_fe"]] = rng.uniform(0.02, 0.05)
                for nb in NEIGHBOURS[f]:
                    X[s, col[f"{nb}_mcp_fe"]] = rng.uniform(0.01, 0.03)
                gain[s], theta0[s], width[s], pre_base[s] = rng.uniform(14, 22), rng.uniform(8, 18), rng.uniform(5, 10), rng.uniform(0, 6)
            elif name.endswith("_far") and name != "thumb_far":
                f = name.split("_")[0]
                X[s, col[target]] = k
                X[s, col[f"{f}_mcp_fe"]] = rng.uniform(0.03, 0.06)
                X[s, col[f"{f}_dip_fe"]] = rng.uniform(0.02, 0.04)
                gain[s], theta0[s], width[s], pre_base[s] = rng.uniform(14, 22), rng.uniform(8, 18), rng.uniform(5, 10), rng.uniform(0, 6)
            elif name in ("index_middle", "middle_ring", "ring_little"):
                f1, f2 = name.split("_")
                X[s, col[target]] = k
                X[s, col[f"{f1}_mcp_fe"]] = rng.uniform(-0.05, 0.05)
                X[s, col[f"{f2}_mcp_fe"]] = rng.uniform(-0.05, 0.05)
                gain[s], theta0[s], width[s], pre_base[s] = rng.uniform(35, 55), rng.uniform(4, 10), rng.uniform(3, 6), rng.uniform(0, 4)
            elif name == "thumb_near":
                X[s, col["thumb_cmc_fe"]] = k
                X[s, col["thumb_mcp_fe"]] = rng.uniform(0.03, 0.06)
                X[s, col["thumb_cmc_abad"]] = rng.uniform(0.02, 0.04)
                gain[s], theta0[s], width[s], pre_base[s] = rng.uniform(15, 25), rng.uniform(6, 14), rng.uniform(4, 8), rng.uniform(5, 15)
            elif name == "thumb_far":
                X[s, col["thumb_ip_fe"]] = k
                X[s, col["thumb_mcp_fe"]] = rng.uniform(0.04, 0.08)
                gain[s], theta0[s], width[s], pre_base[s] = rng.uniform(15, 25), rng.uniform(8, 18), rng.uniform(5, 10), rng.uniform(0, 6)
            elif name == "thumb_index":
                # spread thumb-index: most bent at full abduction (b = 0), straightens as b (adduction) grows
                X[s, col["thumb_cmc_abad"]] = -k
                const[s] = 50.0 * k
                X[s, col["index_mcp_abad"]] = rng.uniform(-0.06, -0.03)
                X[s, col["thumb_cmc_fe"]] = rng.uniform(0.02, 0.04)
                gain[s], theta0[s], width[s], pre_base[s] = rng.uniform(25, 35), rng.uniform(6, 14), rng.uniform(4, 8), rng.uniform(0, 4)
            else:                                                    # pragma: no cover
                raise AssertionError(name)
        self.X, self.const = X, const
        self.gain = gain * don.uniform(0.97, 1.03, n)                # fit of this donning
        self.theta0, self.width = theta0, width
        self.prebend = pre_base + don.normal(0.0, 2.0, n)
        self.offset = np.clip(rng.uniform(300.0, 900.0, n) + don.normal(0.0, 120.0, n), 150.0, 1200.0)
        self.step = rng.choice([5, 6, 8], size=n).astype(float)
        self.noise_counts = rng.uniform(1.0, 2.0, n)
        self.hysteresis_deg = rng.uniform(0.5, 1.2, n)
        self.lag_s = float(rng.uniform(0.02, 0.06))

    # ------------------------------------------------------------ response
    def bend(self, angles_deg) -> np.ndarray:
        """angles (N, len(ANGLE_COLUMNS)) deg -> sensor bend (N, 14) deg, before hysteresis."""
        return np.asarray(angles_deg, dtype=float) @ self.X.T + self.const + self.prebend

    def counts_of_bend(self, bend) -> np.ndarray:
        """Noise-free, unquantised response (N, 14) counts of a bend (N, 14) deg."""
        z = (np.asarray(bend, dtype=float) - self.theta0) / self.width
        return self.offset + self.gain * self.width * np.logaddexp(0.0, z)

    def sensitivity(self, bend) -> np.ndarray:
        """d counts / d bend (counts per degree) at a bend (N, 14): ~0 when straight, gain when bent."""
        z = (np.asarray(bend, dtype=float) - self.theta0) / self.width
        return self.gain / (1.0 + np.exp(-z))

    def hysteresis(self, bend, state=None):
        """Play operator: output follows the input with a dead band of +/- h. -> (out (N,14), state (14,)).

        A sample-by-sample recursion over (14,) vectors; the simulator is offline, not a hot path.
        """
        bend = np.asarray(bend, dtype=float)
        out = np.empty_like(bend)
        y = bend[0].copy() if state is None else np.asarray(state, dtype=float).copy()
        h = self.hysteresis_deg
        lo, hi = bend - h, bend + h
        for k in range(bend.shape[0]):
            y = np.minimum(np.maximum(y, lo[k]), hi[k])
            out[k] = y
        return out, y

    def raw(self, angles_deg, rng: np.random.Generator, state=None, t_session=None):
        """True angles (N, 27) deg at the instants the glove measured -> (counts (N, 14) int, state).
        t_session: those instants (N,) in s since donning, for the warm-up drift (None: none added)."""
        angles_deg = np.atleast_2d(angles_deg)
        if angles_deg.shape[0] == 0:
            return np.zeros((0, len(SENSORS_5DT14)), dtype=int), state
        b, state = self.hysteresis(self.bend(angles_deg), state)
        counts = self.counts_of_bend(b) + rng.normal(0.0, 1.0, b.shape) * self.noise_counts
        if self.warmup is not None and t_session is not None:
            counts = counts + self.warmup.offset(t_session)
        counts = np.round(counts / self.step) * self.step
        return np.clip(counts, 0, COUNTS_MAX).astype(int), state

    def raw_at_zero(self) -> np.ndarray:
        """Noise-free counts (14,) in the zero pose (what the donning offset amounts to)."""
        return self.counts_of_bend(self.bend(np.zeros((1, len(ANGLE_COLUMNS)))))[0]

    def sample_times(self, duration_s: float, rng: np.random.Generator, start: float | None = None) -> np.ndarray:
        """Uneven glove time stamps (n,) in [0, duration_s): ~75 Hz, jitter ~10 %, 1 % missed samples."""
        period = 1.0 / self.rate_hz
        n = int(duration_s * self.rate_hz * 1.2) + 4
        dt = period * np.clip(1.0 + 0.1 * rng.standard_normal(n), 0.5, 1.8)
        dt[rng.random(n) < 0.01] += period
        t0 = rng.uniform(0.0, period) if start is None else float(start)
        t = t0 + np.concatenate([[0.0], np.cumsum(dt[:-1])])
        return t[t < duration_s]

    def to_json(self) -> dict:
        return {
            "seed": self.seed, "donning_seed": self.donning_seed, "rate_hz": self.rate_hz, "lag_s": self.lag_s,
            "sensors": list(SENSORS_5DT14),
            "model": "raw = offset + gain*width*softplus((bend - theta0)/width); bend = prebend + const + X @ angles_deg",
            "offset_counts": self.offset.tolist(), "raw_at_zero_counts": self.raw_at_zero().tolist(),
            "gain_counts_per_deg": self.gain.tolist(), "theta0_deg": self.theta0.tolist(),
            "width_deg": self.width.tolist(), "prebend_deg": self.prebend.tolist(), "const_deg": self.const.tolist(),
            "quantisation_step_counts": self.step.tolist(), "noise_counts": self.noise_counts.tolist(),
            "hysteresis_deg": self.hysteresis_deg.tolist(),
            "angle_columns": list(ANGLE_COLUMNS), "X": self.X.tolist(),
        }
