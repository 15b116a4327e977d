"""Live simulated devices: `SimulatedTracker` (markers, 60 Hz) and `SimulatedGlove` (5DT counts, ~75 Hz).

Both share one `SimulatedHand`: one virtual subject, one glove donning, one movement schedule the
wizard extends per trial kind (`set_movement(kind)`, blended over 0.5 s), and one `SimClock`.

Simulated time advances only by what the sources emit. `SimClock.now()` is the newest simulated
time a source has emitted; it stands still while no source runs (or while `hold()` is on). The
sources are paced by the wall clock, `speed` simulated seconds per real second (`inf`: as fast as
the machine allows), and kept within `LOCKSTEP_S` of each other. A source that falls more than
`MAX_LAG_WALL_S` x speed behind the pacing (a busy machine, a high speed) skips the lost time: it is
never caught up in a burst, so the simulated hand simply runs slower than `speed`. Whatever the
machine does, a sample at simulated time t shows the movement the schedule had at t.

Sample times are seconds on the shared clock: `time.monotonic()` at the hand's creation plus the
simulated time (at speed 1 on a machine that keeps up, that is `time.monotonic()` itself). The glove
reports at time t the hand as it was at t - lag_s (the true lag of the donning, `hand.glove.lag_s`).
"""
from __future__ import annotations

import bisect
import math
import threading
import time
from contextlib import contextmanager

import numpy as np

from handcal.core.options import check_choice
from handcal.devices.glove_5dt import SENSORS_5DT14
from handcal.devices.simulator import kinematics as kin
from handcal.devices.simulator.glove_model import GloveModel
from handcal.devices.simulator.movements import DEFAULT_DURATIONS, HELD_DURATIONS, CheckMovement, Movement, is_check_kind
from handcal.devices.simulator.signals import smoothstep
from handcal.devices.simulator.subject import VirtualSubject
from handcal.devices.simulator.warmup import WarmupDrift
from handcal.devices.simulator.tracker_model import NOISE_MM, RATE_HZ, occlusion_mask
from handcal.devices.live.sources import StreamSource
from handcal.core.trial_kinds import TRIAL_KINDS
from handcal.hand_model.marker_labels import SPEC_LABELS

BLEND_S = 0.5
MAX_BLOCK_S = 0.5         # at most this much simulated time per emitted block
LOCKSTEP_S = 0.5          # no source runs further ahead of the slowest running one (simulated s)
MAX_LAG_WALL_S = 0.5      # pacing lag beyond this (real s) is skipped, not caught up
MIN_WAIT_S = 0.03         # wall s between wake-ups at least: frames come in blocks (a 30 Hz display needs no more)


class SimClock:
    """The simulated clock shared by the simulated sources of one hand (thread-safe).

    `SimClock(speed=1.0, wall=time.monotonic)`; speed > 0, `math.inf` = unpaced.
    Sources call `join(key)` before their thread starts, `allowed(key)` for how far they may emit now,
    `emitted(key, t_last, t_next)` after each block and `leave(key)` when their thread ends.
    """

    def __init__(self, speed: float = 1.0, wall=time.monotonic):
        if not speed > 0:
            raise ValueError(f"speed {speed!r} (expected > 0)")
        self.speed = float(speed)
        self._wall = wall
        self._cond = threading.Condition()
        self._newest = 0.0            # simulated time of the newest sample emitted by any source
        self._w0 = wall()             # pacing: target = _s0 + (wall - _w0) * speed
        self._s0 = 0.0
        self._running: dict = {}      # key -> simulated time that source has emitted up to
        self._next: dict = {}         # key -> simulated time of that source's next sample
        self._names: dict = {}
        self._holds = 0
        self._horizon = math.inf      # pause_at(): no source emits beyond this simulated time
        self.skipped_s = 0.0          # simulated time skipped because the sources fell behind the pacing

    def set_speed(self, speed: float) -> None:
        """Run at `speed` simulated seconds per real second from now on (no jump: pacing restarts here)."""
        if not speed > 0:
            raise ValueError(f"speed {speed!r} (expected > 0)")
        with self._cond:
            w = self._wall()
            if math.isfinite(self.speed) and math.isfinite(speed):
                self._s0, self._w0 = self._target(w), w
            elif math.isfinite(speed):
                self._s0, self._w0 = self._newest, w
            self.speed = float(speed)
            self._cond.notify_all()

    @property
    def max_lag_s(self) -> float:
        return MAX_LAG_WALL_S * self.speed

    def now(self) -> float:
        """Simulated seconds: the newest time any source has emitted (frozen while none runs)."""
        with self._cond:
            return self._newest

    def _target(self, wall_now: float) -> float:
        if math.isinf(self.speed):
            return math.inf
        return self._s0 + (wall_now - self._w0) * self.speed

    def join(self, key, name: str = "") -> float:
        """A source starts: returns the simulated time it starts from (the time unobserved is skipped)."""
        with self._cond:
            self._names[key] = name or str(key)
            if not self._running:                 # nothing ran: the subject went on unobserved
                w = self._wall()
                target = self._target(w)
                if math.isfinite(target):
                    self._newest = max(self._newest, target)
                self._s0, self._w0 = self._newest, w
            self._running[key] = self._next[key] = self._newest
            self._cond.notify_all()
            return self._newest

    def leave(self, key) -> None:
        with self._cond:
            self._running.pop(key, None)
            self._next.pop(key, None)
            self._names.pop(key, None)
            self._cond.notify_all()

    def allowed(self, key) -> float:
        """Simulated time up to which source `key` may emit now (pacing, lockstep, hold)."""
        with self._cond:
            mine = self._running.get(key, self._newest)
            if self._holds:
                return mine
            w = self._wall()
            slowest = min(self._running.values(), default=mine)
            target = self._target(w)
            if target - slowest > self.max_lag_s and math.isinf(self._horizon):   # behind: skip, no catch-up
                self.skipped_s += target - slowest - self.max_lag_s
                self._s0, self._w0 = slowest + self.max_lag_s, w
                target = self._s0
            return max(mine, min(target, slowest + LOCKSTEP_S, self._horizon))

    def pacing_lead(self, t: float) -> float:
        """How far (simulated s) the wall-clock pacing is ahead of simulated time t (inf: unpaced)."""
        with self._cond:
            return 0.0 if self._holds else self._target(self._wall()) - t

    def emitted(self, key, t_last: float, t_next: float) -> None:
        """Source `key` emitted a block ending at t_last; its next sample is due at t_next."""
        with self._cond:
            if key in self._running:
                self._running[key] = max(self._running[key], t_last)
                self._next[key] = t_next
            self._newest = max(self._newest, t_last)
            self._cond.notify_all()

    def wait(self, stop: threading.Event, key, t_needed: float) -> bool:
        """Sleep until `key` may emit up to t_needed, a while has passed, or stop. True if stopped."""
        with self._cond:
            mine = self._running.get(key, self._newest)
            slowest = min(self._running.values(), default=mine)
            if self._holds or t_needed > min(slowest + LOCKSTEP_S, self._horizon):   # the other source / a pause
                self._cond.wait(MIN_WAIT_S)
                return stop.is_set()
            wall_s = (t_needed - self._target(self._wall())) / self.speed if math.isfinite(self.speed) else 0.0
        return stop.wait(min(max(wall_s, 0.001), 0.02))

    def pause_at(self, t_sim: float) -> None:
        """Let the sources emit up to simulated time t_sim, then wait there until `resume()`: the
        caller drives the clock in steps (a test can stop the hand half-way through a take)."""
        with self._cond:
            self._horizon = float(t_sim)
            self._cond.notify_all()

    def step(self, dt: float, timeout_s: float = 120.0) -> float:
        """Drive the clock by hand: let the sources emit dt simulated seconds more (from the last pause,
        or from now), wait until every running source has emitted all its samples up to there, and
        pause. Returns the new pause time. TimeoutError if a source does not get there in timeout_s."""
        with self._cond:
            base = self._horizon if math.isfinite(self._horizon) else self._newest
            self._horizon = horizon = base + float(dt)
            self._cond.notify_all()
            done = self._cond.wait_for(lambda: all(t > horizon for t in self._next.values()), timeout_s)
            if not done:
                late = {self._names.get(k, str(k)): horizon - t for k, t in self._next.items() if t <= horizon}
                raise TimeoutError(f"simulated sources did not reach t={horizon:.2f} s within {timeout_s:g} s: "
                                   + ", ".join(f"{n} {d:.2f} s short" for n, d in late.items()))
            return horizon

    def resume(self) -> None:
        """Undo `pause_at`: paced by the wall clock again from where the sources stand."""
        with self._cond:
            self._horizon = math.inf
            if math.isfinite(self.speed) and self._running:
                self._s0, self._w0 = min(self._running.values()), self._wall()
            self._cond.notify_all()

    @contextmanager
    def hold(self):
        """Stop simulated time while the block runs (e.g. while the wizard processes the session)."""
        with self._cond:
            self._holds += 1
        try:
            yield self
        finally:
            with self._cond:
                self._holds -= 1
                w = self._wall()
                if math.isfinite(self.speed) and self._running:      # pacing resumes from where it stood
                    self._s0, self._w0 = min(self._running.values()), w
                self._cond.notify_all()


class SimulatedHand:
    """The shared virtual hand: subject, glove model, movement schedule, clock.

    `SimulatedHand(subject=None, seed=0, donning_seed=None, speed=1.0, kind="static", glove_drift=None)`.
    The glove is put on when the hand is created and warms to the skin from then on, as a real one does
    (`warmup.WarmupDrift` over simulated time): `glove_drift` is its largest sensor's move in counts
    (None: drawn per glove and donning over the range gloves span; 0: a glove that was warm already).
    """

    def __init__(self, subject: VirtualSubject | None = None, seed: int = 0, donning_seed: int | None = None,
                 speed: float = 1.0, kind: str = "static", wall=time.monotonic, glove_drift: float | None = None):
        self.subject = subject if subject is not None else VirtualSubject(seed)
        self.seed = int(seed)
        don = seed if donning_seed is None else donning_seed
        self.glove = GloveModel(seed, don, warmup=WarmupDrift(seed, don, glove_drift))
        self.clock = SimClock(speed, wall=wall)
        self._t0 = wall()
        self._lock = threading.Lock()
        self._n_switch = 0
        self._pose = Movement("flexion", 10.0, seed * 1000 + 999, self.subject)
        self._switch_t: list[float] = [0.0]            # the schedule: movement i from _switch_t[i] on
        self._moves: list[Movement] = [self._make(kind)]

    @property
    def speed(self) -> float:
        return self.clock.speed

    # ------------------------------------------------------------------ clock
    def now(self) -> float:
        """Simulated seconds since the hand was created (the newest time its sources emitted)."""
        return self.clock.now()

    def stamp(self, t_sim) -> np.ndarray:
        """Simulated times -> time stamps on the shared (monotonic-based) clock."""
        return self._t0 + np.asarray(t_sim, dtype=float)

    def sim_time(self, stamp) -> np.ndarray | float:
        """Time stamps of the sources -> simulated times (the inverse of `stamp`)."""
        return np.asarray(stamp, dtype=float) - self._t0

    def hold(self):
        """Context manager: simulated time stands still inside it (see SimClock.hold)."""
        return self.clock.hold()

    # --------------------------------------------------------------- movement
    def _make(self, kind: str) -> Movement:
        self._n_switch += 1
        if is_check_kind(kind):
            return CheckMovement(kind, 12.0, self.seed * 1000 + 500 + self._n_switch)
        return Movement(kind, {**DEFAULT_DURATIONS, **HELD_DURATIONS}[kind], self.seed * 1000 + 500 + self._n_switch,
                        self.subject)

    @property
    def movement_kind(self) -> str:
        """The movement the hand performs now (the last one scheduled)."""
        with self._lock:
            return self._moves[-1].kind

    def movement_at(self, t_sim: float) -> str:
        """The kind of movement scheduled at simulated time t_sim."""
        with self._lock:
            return self._moves[max(0, bisect.bisect_right(self._switch_t, float(t_sim)) - 1)].kind

    def set_movement(self, kind: str, t_sim: float | None = None) -> float:
        """From simulated time t_sim (default: now) the hand performs `kind` (TRIAL_KINDS), blending
        into it over 0.5 s (or "check:<sensor>", the glove check's single movement of that sensor's
        joint, `movements.CheckMovement`). Returns t_sim. The whole schedule is kept: a block emitted late still shows
        the movement of its own time. A switch before the last one scheduled is moved to it."""
        if not is_check_kind(kind):
            check_choice(kind, TRIAL_KINDS, what="unknown trial kind ")
        t = self.now() if t_sim is None else float(t_sim)
        with self._lock:
            move = self._make(kind)
            t = max(t, self._switch_t[-1])
            if t == self._switch_t[-1] and len(self._switch_t) > 1:     # replaces a switch at that instant
                self._moves[-1] = move
            else:
                self._switch_t.append(t)
                self._moves.append(move)
        return t

    @staticmethod
    def _eval(start: float, move: Movement, t: np.ndarray) -> np.ndarray:
        local = np.clip(t - start, 0.0, None)
        return move.angles(np.mod(local, move.duration_s))

    def angles(self, t_sim) -> np.ndarray:
        """q (N, 21) rad at simulated times (any times, past or future: the schedule decides)."""
        t = np.asarray(t_sim, dtype=float).reshape(-1)
        with self._lock:
            starts, moves = list(self._switch_t), list(self._moves)
        idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, None)
        q = None
        for i in np.unique(idx):
            sel = idx == i
            ts = t[sel]
            qi = self._eval(starts[i], moves[i], ts)
            if i > 0:
                w = smoothstep((ts - starts[i]) / BLEND_S)[:, None]
                if np.any(w < 1.0):
                    qi = self._eval(starts[i - 1], moves[i - 1], ts) * (1.0 - w) + qi * w
            if q is None:
                q = np.empty((t.size, qi.shape[1]))
            q[sel] = qi
        return q if q is not None else np.zeros((0, 21))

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
        """Switch the shared hand's movement from now on (both sources follow)."""
        self.hand.set_movement(kind)

    @property
    def speed(self) -> float:
        return self.hand.speed

    def _running_status(self) -> str:
        pace = "as fast as possible" if math.isinf(self.hand.speed) else f"{self.hand.speed:g}x"
        return f"{self.description}: running (simulated, {pace})"

    def _starting(self, stop) -> None:
        self._t_start = self.hand.clock.join(stop, self.description)     # this run's key: its stop event

    def _thread_main(self, stop) -> None:
        try:
            super()._thread_main(stop)
        finally:
            self.hand.clock.leave(stop)

    def _block_end(self, stop, t_next: float):
        """Simulated time up to which to emit the next block (from t_next), or None if stopped.

        Waits until at least one sample is due; while it is behind, takes at most MAX_BLOCK_S."""
        clock = self.hand.clock
        while not stop.is_set():
            limit = clock.allowed(stop)
            if limit >= t_next:
                return min(limit, t_next + MAX_BLOCK_S)
            if clock.wait(stop, stop, t_next):
                return None
        return None

    def _after_block(self, stop, t_end: float, t_next: float) -> bool:
        """Hand the block's end (and the next sample's time) to the clock; True if stopped. Caught up
        with the pacing: wait a while (frames come in blocks), else go on at once (yielding the GIL)."""
        clock = self.hand.clock
        clock.emitted(stop, t_end, t_next)
        if clock.pacing_lead(t_end) < 1.0 / self.rate_hz:
            return stop.wait(MIN_WAIT_S)
        time.sleep(0)
        return stop.is_set()


class SimulatedTracker(_SimulatedSource):
    """Simulated optical tracker: full marker set (`SPEC_LABELS`), 60 Hz, 0.1 mm noise, optional gaps."""

    def __init__(self, hand: SimulatedHand | None = None, *, speed: float = 1.0, seed: int = 0,
                 occlusion: float = 0.0, rate_hz: float = RATE_HZ):
        super().__init__("markers", SPEC_LABELS, rate_hz, hand, speed, seed, "simulated tracker")
        self.occlusion = float(occlusion)

    def _run(self, stop) -> None:
        self._set_state("running", self._running_status())
        k = int(np.floor(self._t_start * self.rate_hz + 1e-9)) + 1     # the next frame after the start
        while True:
            t_end = self._block_end(stop, k / self.rate_hz)
            if t_end is None:
                return
            k_end = int(np.floor(t_end * self.rate_hz + 1e-9))
            if k_end < k:
                continue
            t = np.arange(k, k_end + 1) / self.rate_hz
            pts = self.hand.markers_lab(t) + self._rng.normal(0.0, NOISE_MM, (t.size, len(SPEC_LABELS), 3))
            if self.occlusion > 0:
                pts[occlusion_mask(t.size, SPEC_LABELS, self.occlusion, self._rng, mean_gap_s=0.1)] = np.nan
            self._emit(self.hand.stamp(t), pts)
            k = k_end + 1
            if self._after_block(stop, t[-1], k / self.rate_hz):
                return


WIRINGS = ("swapped", "mirrored", "reversed")


def draw_wiring(seed: int, kinds=WIRINGS) -> dict[str, str]:
    """A glove whose values do not come in the SDK's order, drawn: read name -> the sensor it really is.

    swapped: one pair of neighbouring sensors of one kind (two knuckles, two middle joints, two spreads);
    mirrored: the fingers in the other order (index <-> little, middle <-> ring, their spreads), the
    thumb's as they are, as a left glove numbered like a right one might be; reversed: the 14 values in
    the opposite order."""
    rng = np.random.default_rng([int(seed), 4403])
    kind = kinds[int(rng.integers(len(kinds)))]
    names = SENSORS_5DT14
    if kind == "swapped":
        groups = [[f"{f}_near" for f in ("index", "middle", "ring", "little")],
                  [f"{f}_far" for f in ("index", "middle", "ring", "little")],
                  ["index_middle", "middle_ring", "ring_little"], ["thumb_near", "thumb_far"]]
        g = groups[int(rng.integers(len(groups)))]
        i = int(rng.integers(len(g) - 1))
        return {g[i]: g[i + 1], g[i + 1]: g[i]}
    if kind == "mirrored":
        swap = {"index": "little", "little": "index", "middle": "ring", "ring": "middle"}
        out = {}
        for n in names:
            a, b = n.split("_")
            if b in ("near", "far") and a in swap:
                out[n] = f"{swap[a]}_{b}"
        out.update({"index_middle": "ring_little", "ring_little": "index_middle"})
        return out
    return {n: names[len(names) - 1 - i] for i, n in enumerate(names) if names[len(names) - 1 - i] != n}


class SimulatedGlove(_SimulatedSource):
    """Simulated 5DT Data Glove 14 Ultra: raw counts of `SENSORS_5DT14`, ~75 Hz uneven, lagging by lag_s.

    wiring: read name -> the sensor whose value really comes under it (`draw_wiring`; {} = the SDK's order):
    the glove's hardware order, which the glove check must find (its sensor map is then this wiring)."""

    def __init__(self, hand: SimulatedHand | None = None, *, speed: float = 1.0, seed: int = 0,
                 side: str | None = None, wiring=None):
        hand = hand if hand is not None else SimulatedHand(seed=seed, speed=speed)
        super().__init__("glove", SENSORS_5DT14, hand.glove.rate_hz, hand, speed, seed, "simulated 5DT glove")
        self._hyst = None
        self.side = side or hand.subject.side      # the hand the glove is made for (settable: a wrong glove)
        self.set_wiring(wiring)

    def set_wiring(self, wiring) -> None:
        """The glove's hardware order from now on (read name -> real sensor, a permutation; None: the SDK's)."""
        from handcal.devices.sensor_map import check_sensor_map
        self.wiring = check_sensor_map(wiring, self.names, "wiring")
        self._hw = np.array([self.names.index(self.wiring.get(n, n)) for n in self.names])

    @property
    def lag_s(self) -> float:
        return self.hand.glove.lag_s

    def _run(self, stop) -> None:
        self._set_state("running", self._running_status())
        glove = self.hand.glove
        t_next = self._t_start + 1e-6        # strictly after the newest sample emitted
        while True:
            t_end = self._block_end(stop, t_next)
            if t_end is None:
                return
            times = glove.sample_times(t_end - t_next + 1e-9, self._rng, start=0.0) + t_next
            t_next = times[-1] + (1.0 / glove.rate_hz) * float(np.clip(1.0 + 0.1 * self._rng.standard_normal(), 0.5, 1.8))
            q = self.hand.angles(times - glove.lag_s)
            counts, self._hyst = glove.raw(kin.spec_angles(q), self._rng, self._hyst, t_session=times)
            self._emit(self.hand.stamp(times), counts[:, self._hw].astype(float))
            if self._after_block(stop, times[-1], t_next):
                return


def simulated_devices(seed: int = 0, speed: float = 1.0, subject: VirtualSubject | None = None,
                      donning_seed: int | None = None, occlusion: float = 0.0, glove_drift: float | None = None):
    """(SimulatedTracker, SimulatedGlove) sharing one SimulatedHand (one subject, schedule and clock;
    glove_drift: the glove's warm-up, see SimulatedHand)."""
    hand = SimulatedHand(subject, seed=seed, donning_seed=donning_seed, speed=speed, glove_drift=glove_drift)
    return SimulatedTracker(hand, occlusion=occlusion), SimulatedGlove(hand)
