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
- stuck: once the hand has moved, a sensor that changed by more than that but less than its minimum
  (MIN_RANGE_COUNTS for a bend sensor, MIN_RANGE_SPREAD_COUNTS for a spread sensor);
- waiting: the hand has not moved enough yet to tell.
The check is ok when every sensor is ok and the glove's side (from the 5DT USB product ID, or the
simulated glove's `side`) is the subject's or unknown; `side_ok` is None when the glove cannot tell.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibration.vocabulary import join_names, sensor_name
from devices.glove_5dt import COUNTS_MAX, SENSORS_5DT14

MIN_RANGE_COUNTS = 80.0      # a fist and an open hand move every bend sensor of a worn 5DT glove by far more
MIN_RANGE_SPREAD_COUNTS = 40.0   # the spread (abduction) sensors move less: fingers spread wide and together
SPREAD_SENSORS = ("thumb_index", "index_middle", "middle_ring", "ring_little")
DEAD_RANGE_COUNTS = 12.0     # one or two quantisation steps (usable resolution below 10 bits): no response
NOISE_MAX_COUNTS = 25.0      # robust SD of the sample-to-sample noise (the glove's own is a few counts)
SATURATED_SHARE = 0.05       # of the samples at a limit
MOVED_SHARE = 0.5            # this share of the sensors moving MIN_RANGE_COUNTS shows that the hand moved
MIN_SAMPLES = 30             # before this many samples nothing is judged
_NOISE_WINDOW = 600          # second differences kept for the noise estimate (~8 s at 75 Hz)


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
    side = getattr(source, "side", None)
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
        self._need = np.array([MIN_RANGE_SPREAD_COUNTS if s in SPREAD_SENSORS else MIN_RANGE_COUNTS
                               for s in self.sensors])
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
                              f"{name}: moved {rng[i]:.0f} counts." if moved[i] else
                              f"{name}: make a fist, then open the hand wide.")
            elif rng[i] <= DEAD_RANGE_COUNTS:
                state, msg = "dead", (f"{name}: no response: its reading did not change ({lo:.0f}) while the "
                                      "hand moved. The sensor may be broken or not in its pocket.")
            elif not moved[i]:
                state, msg = "stuck", (f"{name}: hardly moved ({rng[i]:.0f} counts; at least "
                                       f"{self._need[i]:.0f} expected). Make a full fist and open the hand "
                                       "wide with the fingers spread; if it stays, re-seat that finger of the glove.")
            else:
                state, msg = "ok", f"{name}: moved {rng[i]:.0f} counts."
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
