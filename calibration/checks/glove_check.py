"""The glove check before the first take: does every sensor respond, move, stay clear of its limits, and is
it the right hand's glove? A plain object fed the live glove blocks (no Qt, no device).

    check = GloveCheck(sensors, subject_side="right", glove_side=glove_side(source))
    check.feed(t (k,), raw (k, n_sensors) counts)          # from the page's timer, every block
    r = check.report() -> GloveCheckReport                 # per sensor live min / max / range, state, words
    r.ok, r.all_moved, r.side_ok, r.messages, r.sensors[i].state ('ok'|'waiting'|'dead'|'stuck'|'noisy'|'saturated')
    check.reset()                                          # start again (e.g. after re-seating the glove)

The operator asks the subject to make a fist and open the hand wide, spreading the fingers, a few times.
Rules (counts of the 12-bit A/D, 0-4095; see docs/wizard.md, "Glove check"):
- saturated: more than SATURATED_SHARE of the samples at 0 or at 4095 (or at the sensor's own limit, when
  `limits` says it), i.e. the fibre reads nothing or is clipped;
- noisy: the sample-to-sample noise (robust SD of the second differences, which a smooth movement
  hardly moves) above NOISE_MAX_COUNTS;
- dead: once the hand has moved (MOVED_SHARE of the sensors moved their minimum) a sensor whose reading
  never changed by more than DEAD_RANGE_COUNTS (one or two quantisation steps), or no sample;
- stuck: once the hand has moved, a sensor that changed by more than that but less than MOVES_SHARE of
  its usual span over its joint's range (USUAL_SPAN_COUNTS, measured on simulated subjects and gloves
  drawn over the realistic range: benchmarks/glove_check_spans.py);
- waiting: the hand has not moved enough yet to tell.
The check is ok when every sensor is ok and the glove's side (from the 5DT USB product ID, or the
simulated glove's `side`) is the subject's or unknown; `side_ok` is None when the glove cannot tell.
`start_window()` / `window_reps(sensors)` count the repetitions of the movement asked for since then.

The sensor order (`OrderCheck`): one movement at a time (ORDER_PROMPTS), each repeated REPS_SINGLE times;
per movement the span of every value read; then one sensor per movement (a one-to-one assignment on the
spans, each value's spans scaled by its largest), so a value that answers to another sensor's movement
is named ("The sensor read as index middle joint answers to the middle finger's middle joint") and the
correction proposed as a sensor map (read name -> real sensor, `handcal.devices.sensor_map`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handcal.calibration.vocabulary import join_names, sensor_name
from handcal.devices.glove_5dt import COUNTS_MAX, SENSORS_5DT14

# A sensor's usual span (counts) over the full range of its joint: the median over simulated subjects and
# gloves drawn over the realistic range of the largest span each sensor showed in a fist and open hand, a
# spread, or its own single movement of the glove check (benchmarks/glove_check_spans.py, 60 subjects:
# the 5th percentile is 0.70 of it, the 1st 0.55, the smallest 0.30).
USUAL_SPAN_COUNTS = {"thumb_near": 590.0, "thumb_far": 900.0, "thumb_index": 1120.0, "index_near": 1210.0,
                     "index_far": 1470.0, "index_middle": 440.0, "middle_near": 1230.0, "middle_far": 1450.0,
                     "middle_ring": 340.0, "ring_near": 1190.0, "ring_far": 1470.0, "ring_little": 330.0,
                     "little_near": 1170.0, "little_far": 1390.0}
USUAL_SPAN_BEND, USUAL_SPAN_SPREAD = 1200.0, 330.0      # another glove's sensors, by kind
MOVES_SHARE = 0.3            # a sensor "moves" once its span reaches this share of its usual span
SPREAD_SENSORS = ("thumb_index", "index_middle", "middle_ring", "ring_little")
MIN_RANGE_COUNTS = MOVES_SHARE * USUAL_SPAN_BEND          # kept for other glove names (bend sensors)
MIN_RANGE_SPREAD_COUNTS = MOVES_SHARE * USUAL_SPAN_SPREAD
REPS_RANGE = 3               # "repeat it slowly three times": the fist and the spread
REPS_SINGLE = 2              # each single movement of the order check
REP_LOW, REP_HIGH = 0.3, 0.7  # a repetition: from below 30 % of the span to above 70 % and back
SETTLE_S = 0.6               # after a new instruction: the subject's reaction, the last movement's end
ANSWER_MIN_COUNTS = 60.0     # a single movement's answer must move at least this (far above the noise)
PROMPT_TIMEOUT_S = 20.0      # a single movement nothing answered to after this long is left unanswered


def usual_span(sensor: str) -> float:
    """The usual span (counts) of a sensor over its joint's full range (USUAL_SPAN_COUNTS)."""
    return USUAL_SPAN_COUNTS.get(sensor, USUAL_SPAN_SPREAD if sensor in SPREAD_SENSORS else USUAL_SPAN_BEND)


def count_reps(x) -> np.ndarray:
    """x (k, n) counts -> (n,) completed repetitions per column: each column scaled to its own min-max
    over the window, a repetition is a pass from below REP_LOW to above REP_HIGH and back (either
    direction of bending: a spread sensor may straighten as the fingers spread)."""
    x = np.asarray(x, float)
    if x.ndim != 2 or x.shape[0] < 3:
        return np.zeros(x.shape[1] if x.ndim == 2 else 0, int)
    lo, hi = np.nanmin(x, axis=0), np.nanmax(x, axis=0)
    z = (x - lo) / np.where(hi > lo, hi - lo, 1.0)
    code = np.where(z < REP_LOW, -1, np.where(z > REP_HIGH, 1, 0))
    k = np.arange(code.shape[0])[:, None]
    idx = np.maximum.accumulate(np.where(code != 0, k, 0), axis=0)
    held = np.take_along_axis(code, idx, axis=0)            # the last low/high state reached
    change = (held[1:] != held[:-1]) & (held[:-1] != 0) & (held[1:] != 0)
    first = held[np.argmax(held != 0, axis=0), np.arange(code.shape[1])]
    # transitions back to the state the column started in end a repetition
    back = change & (held[1:] == first[None, :])
    return back.sum(axis=0).astype(int)
DEAD_RANGE_COUNTS = 12.0     # one or two quantisation steps (usable resolution below 10 bits): no response
NOISE_MAX_COUNTS = 25.0      # robust SD of the sample-to-sample noise (the glove's own is a few counts)
SATURATED_SHARE = 0.05       # of the samples at a limit
MOVED_SHARE = 0.5            # this share of the sensors moving MIN_RANGE_COUNTS shows that the hand moved
MIN_SAMPLES = 30             # before this many samples nothing is judged
_NOISE_WINDOW = 600          # second differences kept for the noise estimate (~8 s at 75 Hz)
_WINDOW_MAX = 6000           # samples kept for counting repetitions (~80 s at 75 Hz)


@dataclass(frozen=True)
class SensorCheck:
    """One sensor: live min / max / range (counts), noise (counts, robust SD), share of samples at a limit,
    state and a plain-words line for the operator."""

    sensor: str
    name: str
    minimum: float
    maximum: float
    range: float
    noise: float
    at_limit: float
    state: str
    message: str

    @property
    def ok(self) -> bool:
        return self.state == "ok"


@dataclass(frozen=True)
class GloveCheckReport:
    """ok: every sensor ok and the side right; all_moved: every sensor moved enough; side_ok: True, False or
    None (the glove cannot tell); messages: plain words, problems first; n_samples fed so far."""

    ok: bool
    all_moved: bool
    side_ok: bool | None
    sensors: tuple
    messages: tuple
    n_samples: int

    def problems(self) -> tuple:
        """The sensors that are not ok (waiting ones excluded)."""
        return tuple(s for s in self.sensors if s.state not in ("ok", "waiting"))


def glove_side(source) -> str | None:
    """'right' | 'left' | None: the side a live glove source says it is (5DT: USB product ID; simulated
    glove: its `side`); None when it cannot tell (replay, unknown)."""
    side = source.side                      # StreamSource.side
    return side if side in ("right", "left") else None


def side_message(glove: str | None, subject: str | None) -> str | None:
    """Plain words when the glove is for the other hand, else None."""
    if glove is None or subject is None or glove == subject:
        return None
    return (f"This is a {glove} glove, but the subject's {subject} hand is being calibrated: put on a "
            f"{subject} glove, or correct the side on the Subject page.")


class GloveCheck:
    """Accumulates live glove blocks; `report()` judges them (see the module doc for the rules)."""

    def __init__(self, sensors=SENSORS_5DT14, subject_side: str | None = None, glove_side: str | None = None,
                 limits=(0.0, float(COUNTS_MAX))):
        """limits: (low, high) counts for every sensor, or {sensor: (low, high)}."""
        self.sensors = tuple(sensors)
        self.subject_side = subject_side
        self.glove_side = glove_side
        n = len(self.sensors)
        self._need = np.array([MOVES_SHARE * usual_span(s) for s in self.sensors])
        lim = np.array([limits.get(s, (0.0, float(COUNTS_MAX))) for s in self.sensors], float) \
            if isinstance(limits, dict) else np.tile(np.asarray(limits, float), (n, 1))
        self._lo, self._hi = lim[:, 0], lim[:, 1]
        self.reset()

    def reset(self) -> None:
        n = len(self.sensors)
        self._n = 0
        self._min = np.full(n, np.inf)
        self._max = np.full(n, -np.inf)
        self._at_low = np.zeros(n)
        self._at_high = np.zeros(n)
        self._seen = np.zeros(n)
        self._tail = np.zeros((0, n))
        self._d2 = np.zeros((0, n))
        self._win: list = []

    def start_window(self) -> None:
        """Count repetitions in the samples fed from now on (a new instruction: `window_reps`). By samples,
        not time stamps: a replay's clock starts again with every trial it switches to."""
        self._win = []

    def window_reps(self, sensors) -> int:
        """Repetitions made since `start_window` by these sensors (`count_reps`): the median over those of
        them that moved (0 while fewer than half of them moved)."""
        if not self._win:
            return 0
        x = np.vstack(self._win)
        cols = [self.sensors.index(s) for s in sensors if s in self.sensors]
        if not cols:
            return 0
        x = x[:, cols]
        with np.errstate(invalid="ignore"):
            moved = (np.nanmax(x, 0) - np.nanmin(x, 0)) >= self._need[cols]
        if moved.sum() < max(1, 0.5 * len(cols)):
            return 0
        return int(np.median(count_reps(x[:, moved])))

    def remap(self, order) -> None:
        """The source now applies a sensor order (`handcal.devices.sensor_map.sensor_order`): what was fed so far is
        reordered the same way, so nothing is asked again."""
        o = np.asarray(order, int)
        for name in ("_min", "_max", "_at_low", "_at_high", "_seen"):
            setattr(self, name, getattr(self, name)[o])
        self._tail, self._d2 = self._tail[:, o], self._d2[:, o]
        self._win = [w[:, o] for w in self._win]

    def feed(self, t, raw) -> None:
        """A block of glove samples: t (k,) s (unused but kept for symmetry with the sources), raw (k, n)."""
        x = np.asarray(raw, float)
        if x.ndim == 1:
            x = x[None]
        if x.shape[0] == 0:
            return
        if x.shape[1] != len(self.sensors):
            raise ValueError(f"raw has {x.shape[1]} sensors (expected {len(self.sensors)})")
        fin = np.isfinite(x)
        self._n += x.shape[0]
        self._seen += fin.sum(0)
        with np.errstate(invalid="ignore"):
            self._min = np.fmin(self._min, np.nanmin(np.where(fin, x, np.inf), axis=0))
            self._max = np.fmax(self._max, np.nanmax(np.where(fin, x, -np.inf), axis=0))
            self._at_low += (x <= self._lo).sum(0)
            self._at_high += (x >= self._hi).sum(0)
        self._win.append(x)
        if sum(w.shape[0] for w in self._win) > _WINDOW_MAX:
            self._win = [np.vstack(self._win)[-_WINDOW_MAX:]]
        joined = np.vstack([self._tail, x])
        if joined.shape[0] >= 3:
            d2 = joined[2:] - 2 * joined[1:-1] + joined[:-2]
            self._d2 = np.vstack([self._d2, d2])[-_NOISE_WINDOW:]
        self._tail = joined[-2:]

    def report(self) -> GloveCheckReport:
        n = len(self.sensors)
        seen = self._seen
        rng = np.where(seen > 0, self._max - self._min, 0.0)
        share = np.where(seen > 0, (self._at_low + self._at_high) / np.maximum(seen, 1), 0.0)
        if self._d2.shape[0] >= 10:
            d2 = self._d2
            med = np.nanmedian(d2, axis=0)
            noise = 1.4826 * np.nanmedian(np.abs(d2 - med), axis=0) / np.sqrt(6.0)
        else:
            noise = np.zeros(n)
        moved = rng >= self._need
        hand_moved = self._n >= MIN_SAMPLES and moved.mean() >= MOVED_SHARE
        out = []
        for i, s in enumerate(self.sensors):
            name = sensor_name(s)
            lo, hi = (self._min[i], self._max[i]) if seen[i] else (np.nan, np.nan)
            if self._n < MIN_SAMPLES:
                state, msg = "waiting", f"{name}: waiting for the glove's data."
            elif seen[i] == 0:
                state, msg = "dead", f"{name}: no data at all. Check the glove's cable and that it is worn."
            elif share[i] > SATURATED_SHARE:
                where = ("at its lowest reading" if self._at_low[i] >= self._at_high[i] else
                         "at its highest reading")
                state = "saturated"
                msg = (f"{name}: {100 * share[i]:.0f}% of the readings are stuck {where} "
                       f"({lo:.0f}-{hi:.0f}). The sensor may be damaged or pinched: re-seat the glove.")
            elif noise[i] > NOISE_MAX_COUNTS:
                state, msg = "noisy", (f"{name}: the signal is noisy (it jumps by about {noise[i]:.0f} "
                                       "counts between readings). Check the connector; the sensor may be damaged.")
            elif not hand_moved:
                state, msg = ("ok" if moved[i] else "waiting",
                              f"{name}: moved {rng[i]:.0f} counts ({lo:.0f}-{hi:.0f})." if moved[i] else
                              f"{name}: make a fist, then open the hand wide.")
            elif rng[i] <= DEAD_RANGE_COUNTS:
                state, msg = "dead", (f"{name}: no response: its reading did not change ({lo:.0f}-{hi:.0f}) while the "
                                      "hand moved. The sensor may be broken or not in its pocket.")
            elif not moved[i]:
                state, msg = "stuck", (f"{name}: hardly moved ({rng[i]:.0f} counts, {lo:.0f}-{hi:.0f}; a "
                                       f"sensor usually spans about {usual_span(s):.0f} over its joint's range, "
                                       f"at least {self._need[i]:.0f} expected). Make the movements fully; "
                                       "if it stays, re-seat that finger of the glove.")
            else:
                state, msg = "ok", f"{name}: moved {rng[i]:.0f} counts ({lo:.0f}-{hi:.0f})."
            out.append(SensorCheck(s, name, float(lo), float(hi), float(rng[i]), float(noise[i]),
                                   float(share[i]), state, msg))
        side_ok = None if self.glove_side is None or self.subject_side is None else \
            self.glove_side == self.subject_side
        all_moved = bool(self._n >= MIN_SAMPLES and moved.all())
        msgs = []
        side = side_message(self.glove_side, self.subject_side)
        if side:
            msgs.append(side)
        bad = [c for c in out if c.state not in ("ok", "waiting")]
        msgs += [c.message for c in bad]
        waiting = [c for c in out if c.state == "waiting"]
        if self._n < MIN_SAMPLES:
            msgs.append("Waiting for the glove's data.")
        elif waiting:
            msgs.append("Make a fist, then open the hand wide with the fingers spread; repeat until every "
                        "sensor has moved. Still waiting for: "
                        + join_names(c.name for c in waiting) + ".")
        ok = bool(not bad and not waiting and side_ok is not False and self._n >= MIN_SAMPLES)
        if ok:
            msgs.append("Every sensor responds and moved" + (", and the glove is for the "
                                                             f"{self.subject_side} hand." if side_ok else "."))
            if side_ok is None:
                msgs.append("The glove does not say which hand it is for: check it is a "
                            f"{self.subject_side or 'matching'}-hand glove.")
        return GloveCheckReport(ok, all_moved, side_ok, tuple(out), tuple(msgs), int(self._n))


# ------------------------------------------------------------------------------------ the sensor order
@dataclass(frozen=True)
class Prompt:
    """One movement of the order check: the sensor it moves, what the subject is told, and the movement in
    a few words (for "answers to the ...")."""

    sensor: str
    instruction: str
    movement: str


ORDER_PROMPTS = (
    Prompt("index_near", "Bend the index finger at the knuckle only, keeping it straight, then straighten it.",
           "index finger's knuckle"),
    Prompt("middle_near", "Bend the middle finger at the knuckle only, then straighten it.", "middle finger's knuckle"),
    Prompt("ring_near", "Bend the ring finger at the knuckle only, then straighten it.", "ring finger's knuckle"),
    Prompt("little_near", "Bend the little finger at the knuckle only, then straighten it.", "little finger's knuckle"),
    Prompt("index_far", "Bend the index finger's middle joint (the knuckle still), then straighten it.",
           "index finger's middle joint"),
    Prompt("middle_far", "Bend the middle finger's middle joint, then straighten it.", "middle finger's middle joint"),
    Prompt("ring_far", "Bend the ring finger's middle joint, then straighten it.", "ring finger's middle joint"),
    Prompt("little_far", "Bend the little finger's middle joint, then straighten it.", "little finger's middle joint"),
    Prompt("index_middle", "Spread the index finger away from the middle finger, then bring it back.",
           "spread between index and middle finger"),
    Prompt("middle_ring", "Spread the middle and ring fingers apart, then bring them together.",
           "spread between middle and ring finger"),
    Prompt("ring_little", "Spread the little finger away from the ring finger, then bring it back.",
           "spread between ring and little finger"),
    Prompt("thumb_near", "Bend the thumb across the palm at its base, then bring it back.", "thumb's base"),
    Prompt("thumb_far", "Bend the thumb's end joint only, then straighten it.", "thumb's end joint"),
    Prompt("thumb_index", "Bring the thumb against the side of the index finger, then away from it.",
           "spread between thumb and index finger"),
)


@dataclass(frozen=True)
class PromptProgress:
    """The movement asked for now: its prompt, repetitions seen, the value answering most (read name) and
    its span (counts), seconds since it was asked; done once REPS_SINGLE repetitions were seen (or timed out)."""

    prompt: Prompt
    index: int
    n_prompts: int
    reps: int
    answering: str | None
    span: float
    elapsed_s: float
    done: bool
    timed_out: bool


@dataclass(frozen=True)
class OrderResult:
    """The order check's outcome: complete (every movement made), confirmed (every value answered to its
    own sensor), sensor_map (read name -> real sensor, {} when confirmed), unanswered (sensors whose
    movement nothing answered to), findings (plain words, one a value that answers to another sensor)."""

    complete: bool
    confirmed: bool
    sensor_map: dict
    unanswered: tuple
    findings: tuple
    answers: dict              # sensor of each movement -> the read name that answered (None: nothing)


def order_finding(read: str, real: str) -> str:
    """'The sensor read as index middle joint answers to the middle finger's middle joint.'"""
    words = {p.sensor: p.movement for p in ORDER_PROMPTS}
    plain = sensor_name(read)
    for suffix in (" sensor",):
        plain = plain[: -len(suffix)] if plain.endswith(suffix) else plain
    return f"The sensor read as {plain.lower()} answers to the {words.get(real, sensor_name(real))}."


class OrderCheck:
    """The glove's sensor order, one movement at a time (see the module doc).

        oc = OrderCheck(sensors, skip=accepted_broken)
        oc.start(t_now)                 # the current prompt (oc.current) is asked from t_now on
        oc.feed(t, raw)                 # every block; oc.progress() -> PromptProgress
        oc.next(t_now)                  # once progress().done: store it, ask the next one
        oc.result() -> OrderResult
    """

    def __init__(self, sensors=SENSORS_5DT14, skip=()):
        self.sensors = tuple(sensors)
        self.skip = tuple(skip)
        self.prompts = tuple(p for p in ORDER_PROMPTS if p.sensor in self.sensors and p.sensor not in self.skip)
        self._cols = np.array([i for i, s in enumerate(self.sensors) if s not in self.skip], int)
        self._usual = np.array([usual_span(self.sensors[i]) for i in self._cols])
        self.spans = np.full((len(self.prompts), self._cols.size), np.nan)    # (prompt, value read) counts
        self.timed_out = np.zeros(len(self.prompts), bool)
        self.index = 0
        self._t0 = None
        self._x: list = []
        self._t_last = None

    @property
    def current(self) -> Prompt | None:
        return self.prompts[self.index] if self.index < len(self.prompts) else None

    @property
    def finished(self) -> bool:
        return self.index >= len(self.prompts)

    def start(self, t_now: float, index: int | None = None) -> None:
        """Ask the prompt `index` (default: the current one) from source time t_now on (anew)."""
        if index is not None:
            self.index = int(index)
        self._t0 = float(t_now)
        self._x = []
        self._t_last = float(t_now)

    def feed(self, t, raw) -> None:
        if self._t0 is None or self.finished:
            return
        t = np.asarray(t, float).reshape(-1)
        x = np.asarray(raw, float).reshape(t.size, -1)
        keep = t >= self._t0 + SETTLE_S
        if keep.any():
            self._x.append(x[keep][:, self._cols])
        if t.size:
            self._t_last = max(self._t_last, float(t[-1]))

    def _window(self) -> np.ndarray:
        return np.vstack(self._x) if self._x else np.zeros((0, self._cols.size))

    def progress(self) -> PromptProgress | None:
        p = self.current
        if p is None:
            return None
        x = self._window()
        elapsed = (self._t_last - self._t0) if self._t0 is not None else 0.0
        if x.shape[0] < 3:
            return PromptProgress(p, self.index, len(self.prompts), 0, None, 0.0, elapsed, False, False)
        span = np.nanmax(x, 0) - np.nanmin(x, 0)
        j = int(np.nanargmax(span / self._usual))
        reps = int(count_reps(x[:, [j]])[0]) if span[j] >= ANSWER_MIN_COUNTS else 0
        timed_out = elapsed >= PROMPT_TIMEOUT_S
        done = reps >= REPS_SINGLE or timed_out
        return PromptProgress(p, self.index, len(self.prompts), reps, self.sensors[self._cols[j]], float(span[j]),
                              elapsed, done, timed_out and reps < REPS_SINGLE)

    def next(self, t_now: float) -> None:
        """Keep what the current movement showed and ask the next one (the first not yet made)."""
        pr = self.progress()
        if pr is None:
            return
        x = self._window()
        self.spans[self.index] = (np.nanmax(x, 0) - np.nanmin(x, 0)) if x.shape[0] >= 3 else 0.0
        self.timed_out[self.index] = pr.timed_out
        if pr.timed_out:
            self.spans[self.index] = 0.0
        undone = [i for i in range(len(self.prompts)) if np.isnan(self.spans[i, 0])]
        self.index = undone[0] if undone else len(self.prompts)
        self.start(t_now)

    def pass_over(self, t_now: float) -> None:
        """Leave the current movement out (its sensor was accepted as broken) and ask the next one."""
        if self.finished:
            return
        self.spans[self.index] = 0.0
        self.timed_out[self.index] = True
        undone = [i for i in range(len(self.prompts)) if np.isnan(self.spans[i, 0])]
        self.index = undone[0] if undone else len(self.prompts)
        self.start(t_now)

    def redo(self, sensor: str, t_now: float) -> None:
        """Ask the movement of `sensor` again (its earlier answer is forgotten)."""
        i = [p.sensor for p in self.prompts].index(sensor)
        self.spans[i] = np.nan
        self.timed_out[i] = False
        self.start(t_now, i)

    def remap(self, order) -> None:
        """The source now applies a sensor order (`handcal.devices.sensor_map.sensor_order`, over all sensors):
        the spans seen so far are reordered the same way."""
        o = np.asarray(order, int)
        full = np.full((self.spans.shape[0], len(self.sensors)), np.nan)
        full[:, self._cols] = self.spans
        full = full[:, o]
        self.spans = full[:, self._cols]
        self._x = []
        if self._t0 is not None:
            self.start(self._t_last)

    def result(self, ignore=()) -> OrderResult:
        """ignore: sensors left out (accepted as broken after the check began): their movements are not
        needed and their values not assigned."""
        from scipy.optimize import linear_sum_assignment
        keep_p = np.array([p.sensor not in ignore for p in self.prompts], bool)
        keep_c = np.array([self.sensors[i] not in ignore for i in self._cols], bool)
        if not keep_p.all() or not keep_c.all():
            sub = OrderCheck.__new__(OrderCheck)
            sub.sensors, sub.skip = self.sensors, self.skip + tuple(ignore)
            sub.prompts = tuple(p for p, k in zip(self.prompts, keep_p) if k)
            sub._cols = self._cols[keep_c]
            sub.spans = self.spans[keep_p][:, keep_c]
            sub.timed_out = self.timed_out[keep_p]
            return sub.result()
        done = ~np.isnan(self.spans[:, 0]) if self.spans.size else np.zeros(0, bool)
        answered = done & ~self.timed_out & (np.nan_to_num(self.spans).max(axis=1) >= ANSWER_MIN_COUNTS) \
            if self.spans.size else done
        unanswered = tuple(p.sensor for p, a, d in zip(self.prompts, answered, done) if d and not a)
        complete = bool(done.all())
        answers: dict = {p.sensor: None for p in self.prompts}
        rows = np.flatnonzero(answered)
        if rows.size:
            S = self.spans[rows]
            R = S / np.maximum(S.max(axis=0), ANSWER_MIN_COUNTS)        # each value scaled by its largest span
            r, c = linear_sum_assignment(-R)
            for ri, ci in zip(r, c):
                answers[self.prompts[rows[ri]].sensor] = self.sensors[self._cols[ci]]
        mismatched = {read: real for real, read in answers.items() if read is not None and read != real}
        sensor_map = {}
        if complete and not unanswered and mismatched:
            sensor_map = dict(mismatched)
            covered = set(sensor_map)
            if covered != set(sensor_map.values()):          # not a reordering of the values (cannot be: guard)
                sensor_map = {}
        findings = tuple(order_finding(read, real) for read, real in mismatched.items())
        findings += tuple(f"Nothing answered to: {p.instruction[0].lower() + p.instruction[1:]}"
                          for p in self.prompts if p.sensor in unanswered)
        confirmed = bool(complete and not unanswered and not mismatched)
        return OrderResult(complete, confirmed, sensor_map, unanswered, findings, answers)
