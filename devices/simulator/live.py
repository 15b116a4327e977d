"""Live simulated devices: `SimulatedTracker` (markers, 60 Hz) and `SimulatedGlove` (5DT counts, ~75 Hz).

Both share one `SimulatedHand`: one virtual subject, one glove donning, one movement script the
wizard switches per trial kind (`set_movement(kind)`, blended over 0.5 s), and one clock. Sample
times are seconds on that clock: `time.monotonic()` at the hand's creation plus the simulated time,
which runs `speed` times faster than real time (speed > 1 for tests). The glove reports at time t
the hand as it was at t - lag_s (the true lag of the donning, `hand.glove.lag_s`).
"""
from __future__ import annotations

import threading
import time

import numpy as np

from devices.glove_5dt import SENSORS_5DT14
from devices.markers import SPEC_LABELS
from devices.records import TRIAL_KINDS
from devices.simulator import kinematics as kin
from devices.simulator.glove_model import GloveModel
from devices.simulator.movements import DEFAULT_DURATIONS, Movement
from devices.simulator.signals import smoothstep
from devices.simulator.subject import VirtualSubject
from devices.simulator.tracker_model import NOISE_MM, RATE_HZ, occlusion_mask
from devices.sources import StreamSource

BLEND_S = 0.5
MAX_BLOCK_S = 0.5        # at most this much simulated time per emitted block
MIN_WAIT_S = 0.03         # wall s between wake-ups at least: frames come in blocks (a 30 Hz display needs no more)


class SimulatedHand:
    """The shared virtual hand: subject, glove model, current movement, clock.

    `SimulatedHand(subject=None, seed=0, donning_seed=None, speed=1.0, kind="static")`.
    """

    def __init__(self, subject: VirtualSubject | None = None, seed: int = 0, donning_seed: int | None = None,
                 speed: float = 1.0, kind: str = "static", clock=time.monotonic):
        if not speed > 0:
            raise ValueError(f"speed {speed!r} (expected > 0)")
        self.subject = subject if subject is not None else VirtualSubject(seed)
        self.seed = int(seed)
        self.glove = GloveModel(seed, seed if donning_seed is None else donning_seed)
        self.speed = float(speed)
        self._clock = clock
        self._t0 = clock()
        self._lock = threading.Lock()
        self._n_switch = 0
        self._pose = Movement("flexion", 10.0, seed * 1000 + 999, self.subject)
        self._current = (0.0, self._make(kind))
        self._previous = None

    # ------------------------------------------------------------------ clock
    def now(self) -> float:
        """Simulated seconds since the hand was created."""
        return (self._clock() - self._t0) * self.speed

    def stamp(self, t_sim) -> np.ndarray:
        """Simulated times -> time stamps on the shared (monotonic-based) clock."""
        return self._t0 + np.asarray(t_sim, dtype=float)

    # --------------------------------------------------------------- movement
    def _make(self, kind: str) -> Movement:
        self._n_switch += 1
        return Movement(kind, DEFAULT_DURATIONS[kind], self.seed * 1000 + 500 + self._n_switch, self.subject)

    @property
    def movement_kind(self) -> str:
        with self._lock:
            return self._current[1].kind

    def set_movement(self, kind: str) -> None:
        """Switch the script to a trial kind (TRIAL_KINDS); the hand blends into it over 0.5 s."""
        if kind not in TRIAL_KINDS:
            raise ValueError(f"unknown trial kind {kind!r} (expected one of {', '.join(TRIAL_KINDS)})")
        move = self._make(kind)
        t = self.now()
        with self._lock:
            self._previous = self._current
            self._current = (t, move)

    @staticmethod
    def _eval(entry, t) -> np.ndarray:
        start, move = entry
        local = np.clip(t - start, 0.0, None)
        return move.angles(np.mod(local, move.duration_s))

    def angles(self, t_sim) -> np.ndarray:
        """q (N, 21) rad at simulated times."""
        t = np.asarray(t_sim, dtype=float).reshape(-1)
        with self._lock:
            cur, prev = self._current, self._previous
        q = self._eval(cur, t)
        if prev is not None:
            w = smoothstep((t - cur[0]) / BLEND_S)[:, None]
            if np.any(w < 1.0):
                q = self._eval(prev, t) * (1.0 - w) + q * w
        return q

    def markers_lab(self, t_sim) -> np.ndarray:
        """True marker positions (N, 21, 3) mm in the lab (mirrored for a left hand)."""
        t = np.asarray(t_sim, dtype=float).reshape(-1)
        hand = kin.markers_hand(self.subject, self.angles(t), t)
        R, p = self._pose.pose(t)
        lab = kin.to_lab(hand, R, p)
        return kin.mirror_lab(lab) if self.subject.side == "left" else lab


class _SimulatedSource(StreamSource):
    def __init__(self, kind, names, rate_hz, hand: SimulatedHand | None, speed: float, seed: int, description: str):
        self.hand = hand if hand is not None else SimulatedHand(seed=seed, speed=speed)
        super().__init__(kind, names, rate_hz, simulated=True, description=description)
        self._rng = np.random.default_rng([self.hand.seed, 4401 if kind == "markers" else 4402])

    def set_movement(self, kind: str) -> None:
        """Switch the shared hand's movement (both sources follow)."""
        self.hand.set_movement(kind)

    @property
    def speed(self) -> float:
        return self.hand.speed

    def _wait(self, stop, t_next_sim: float) -> bool:
        """Sleep until simulated time t_next_sim (or stop). True if stopped."""
        wall = (t_next_sim - self.hand.now()) / self.hand.speed
        return stop.wait(min(max(wall, 0.001), 0.02))

    def _running_status(self) -> str:
        return f"{self.description}: running (simulated, {self.hand.speed:g}x)"


class SimulatedTracker(_SimulatedSource):
    """Simulated optical tracker: full marker set (`SPEC_LABELS`), 60 Hz, 0.1 mm noise, optional gaps."""

    def __init__(self, hand: SimulatedHand | None = None, *, speed: float = 1.0, seed: int = 0,
                 occlusion: float = 0.0, rate_hz: float = RATE_HZ):
        super().__init__("markers", SPEC_LABELS, rate_hz, hand, speed, seed, "simulated tracker")
        self.occlusion = float(occlusion)

    def _run(self, stop) -> None:
        self._set_state("running", self._running_status())
        k = int(np.ceil(self.hand.now() * self.rate_hz))
        while not stop.is_set():
            now = self.hand.now()
            k_end = min(int(np.floor(now * self.rate_hz)), k + int(MAX_BLOCK_S * self.rate_hz))
            if k_end < k:
                if self._wait(stop, k / self.rate_hz):
                    return
                continue
            t = np.arange(k, k_end + 1) / self.rate_hz
            pts = self.hand.markers_lab(t) + self._rng.normal(0.0, NOISE_MM, (t.size, len(SPEC_LABELS), 3))
            if self.occlusion > 0:
                pts[occlusion_mask(t.size, SPEC_LABELS, self.occlusion, self._rng, mean_gap_s=0.1)] = np.nan
            self._emit(self.hand.stamp(t), pts)
            caught_up = k_end == int(np.floor(now * self.rate_hz))
            k = k_end + 1
            if caught_up and stop.wait(MIN_WAIT_S):
                return


class SimulatedGlove(_SimulatedSource):
    """Simulated 5DT Data Glove 14 Ultra: raw counts of `SENSORS_5DT14`, ~75 Hz uneven, lagging by lag_s."""

    def __init__(self, hand: SimulatedHand | None = None, *, speed: float = 1.0, seed: int = 0,
                 side: str | None = None):
        hand = hand if hand is not None else SimulatedHand(seed=seed, speed=speed)
        super().__init__("glove", SENSORS_5DT14, hand.glove.rate_hz, hand, speed, seed, "simulated 5DT glove")
        self._hyst = None
        self.side = side or hand.subject.side      # the hand the glove is made for (settable: a wrong glove)

    @property
    def lag_s(self) -> float:
        return self.hand.glove.lag_s

    def _run(self, stop) -> None:
        self._set_state("running", self._running_status())
        glove = self.hand.glove
        t_next = self.hand.now()
        while not stop.is_set():
            now = self.hand.now()
            if now < t_next:
                if self._wait(stop, t_next):
                    return
                continue
            span = min(now - t_next, MAX_BLOCK_S)
            times = glove.sample_times(span + 1e-9, self._rng, start=0.0) + t_next
            t_next = times[-1] + (1.0 / glove.rate_hz) * float(np.clip(1.0 + 0.1 * self._rng.standard_normal(), 0.5, 1.8))
            q = self.hand.angles(times - glove.lag_s)
            counts, self._hyst = glove.raw(kin.spec_angles(q), self._rng, self._hyst)
            self._emit(self.hand.stamp(times), counts.astype(float))
            if now - times[0] <= MAX_BLOCK_S and stop.wait(MIN_WAIT_S):     # caught up: wait for a block
                return


def simulated_devices(seed: int = 0, speed: float = 1.0, subject: VirtualSubject | None = None,
                      donning_seed: int | None = None, occlusion: float = 0.0):
    """(SimulatedTracker, SimulatedGlove) sharing one SimulatedHand."""
    hand = SimulatedHand(subject, seed=seed, donning_seed=donning_seed, speed=speed)
    return SimulatedTracker(hand, occlusion=occlusion), SimulatedGlove(hand)
