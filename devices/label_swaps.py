"""Labelling errors: two neighbouring finger markers that trade labels for a while, found and undone.

A tracker's auto-labelling sometimes gives a marker its neighbour's label (PIP3 <-> PIP4, TIP2 <-> TIP3, ...)
for a fraction of a second. Two things show it:
  - the jump: at the frame the labels trade, each trajectory lands where the *other* one was heading
    (its constant-velocity prediction from the two frames before), and at the frame they trade back again;
  - the chain: while swapped, the segment lengths between each marker and its own digit's neighbours
    (MCP-PIP, PIP-DIP, DIP-TIP) break: they are the lengths to the neighbouring digit's markers.

    unswap_labels(markers) -> (MarkerData, SwapFindings)
    unswap_session({take: MarkerData}, warnings) -> {take: MarkerData}   one warning per take with findings

Per pair of neighbouring labels (same joint row, adjacent fingers) and vectorised over frames: the frames
where both are seen split into islands at every frame whose prediction is missing (a gap); inside an island
the label state toggles at each jump. Which of the island's two states is the right one is decided by the
chain lengths summed over the island (against each segment's median length in the take). Where that is
certain (MEAN_MM per frame and TOTAL_MM in all) the swapped stretches are swapped back; where an island
holds a jump but the chain cannot tell which state is right, or a stretch's own chain lengths clearly
contradict its state, both markers are NaN there (missing, never guessed). An island without a jump is kept
as labelled unless its chain says otherwise beyond doubt (ALONE_CERTAIN_MM: swapped back; ALONE_UNSURE_MM:
NaN): a swap made while one of the two was hidden for long. Findings are frame ranges, one per stretch, to be said per take.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handcal.devices.gapfill import true_runs
from handcal.devices.markers import MarkerData
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.marker_labels import FINGER_LABELS

ROWS = (1, 2, 3)               # PIP, DIP, TIP (index into FINGER_LABELS): the markers trackers confuse
EVENT_MIN_MM = 4.0             # a jump: both markers at least this far off their own predictions, together
BRIDGE_S = 0.1                 # a gap up to this long still ties the frames either side of it
EVENT_RATIO = 0.35             # and each within this fraction of that of the other's prediction
MEAN_MM = 1.0                  # chain evidence (mm of summed distance) per frame of an island, at least,
TOTAL_MM = 60.0                # and summed over it, to say which of its two states is right
ALONE_CERTAIN_MM = 20.0        # an island without a jump: swapped back only when the chain says so by this
ALONE_UNSURE_MM = 8.0          # per frame; set NaN when it leans that way by this
ALONE_MAX_S = 2.0              # and only in islands up to this long


@dataclass(frozen=True)
class SwapRun:
    """Labels a and b carried each other's marker over frames [start, end); action 'undone' (swapped back)
    or 'missing' (both set NaN: which was which could not be told)."""

    a: str
    b: str
    start: int
    end: int
    action: str


@dataclass(frozen=True)
class SwapFindings:
    runs: tuple[SwapRun, ...]
    rate_hz: float

    @property
    def undone(self) -> tuple[SwapRun, ...]:
        return tuple(r for r in self.runs if r.action == "undone")

    @property
    def missing(self) -> tuple[SwapRun, ...]:
        return tuple(r for r in self.runs if r.action == "missing")

    def frames(self, action: str) -> int:
        return int(sum(r.end - r.start for r in self.runs if r.action == action))

    def describe(self) -> str:
        """'' when nothing was found, else one phrase: what was swapped, for how long, what was done."""
        if not self.runs:
            return ""
        parts = []
        for action, verb in (("undone", "swapped back"), ("missing", "set missing (which was which is not certain)")):
            runs = [r for r in self.runs if r.action == action]
            if not runs:
                continue
            pairs: dict[tuple, list] = {}
            for r in runs:
                pairs.setdefault((r.a, r.b), []).append(r)
            said = ", ".join(f"{a}<->{b} in {len(rs)} stretch{'es' if len(rs) > 1 else ''} from "
                             f"{', '.join(f'{r.start / self.rate_hz:.2f}' for r in rs)} s "
                             f"({sum(r.end - r.start for r in rs) / self.rate_hz:.2f} s)"
                             for (a, b), rs in pairs.items())
            parts.append(f"{said}: {verb}")
        return "labels swapped by the tracker: " + "; ".join(parts)


def neighbour_pairs(labels) -> list[tuple[str, str, tuple, tuple]]:
    """[(a, b, chain neighbours of a, of b)] for the labels present: same row, adjacent fingers."""
    have = {lab.upper() for lab in labels}
    out = []
    for j in ROWS:
        for f, g in zip(FINGERS[:-1], FINGERS[1:]):
            a, b = FINGER_LABELS[f][j], FINGER_LABELS[g][j]
            if a not in have or b not in have:
                continue
            na = tuple(FINGER_LABELS[f][k] for k in (j - 1, j + 1) if 0 <= k < 4 and FINGER_LABELS[f][k] in have)
            nb = tuple(FINGER_LABELS[g][k] for k in (j - 1, j + 1) if 0 <= k < 4 and FINGER_LABELS[g][k] in have)
            if na and nb:
                out.append((a, b, na, nb))
    return out


def _predict(p, ok):
    """((F, 3), (F,)): where a marker should be at frame t, from the last frame s < t in which `ok` (both
    markers of the pair seen): constant velocity from s-1 and s when both are ok, else standing at s; and
    t - s in frames (F + 1 where no such s). From the pair's last common frame, so that a swap made while
    one of them was hidden shows as a jump when both are seen again."""
    F = p.shape[0]
    last = np.maximum.accumulate(np.where(ok, np.arange(F), -1))
    s = np.full(F, -1)
    s[1:] = last[:-1]
    have = s >= 0
    si = np.maximum(s, 0)
    vel = np.zeros_like(p)
    vel[1:] = np.where((ok[1:] & ok[:-1])[:, None], p[1:] - p[:-1], 0.0)
    step = np.arange(F) - s
    pred = np.where(have[:, None], p[si] + vel[si] * step[:, None], np.nan)
    return pred, np.where(have, step, F + 1)


def _jumps(pa, pb, bridge_frames: int = 6):
    """(valid (F,), event (F,)): frame t tied to the pair's last common frame before it (at most
    bridge_frames back), labels traded since (each marker where the other one was heading, and far from
    where it was heading itself)."""
    ok = np.isfinite(pa).all(axis=1) & np.isfinite(pb).all(axis=1)
    pred_a, gap = _predict(pa, ok)
    pred_b, _ = _predict(pb, ok)
    same = np.linalg.norm(pa - pred_a, axis=1) + np.linalg.norm(pb - pred_b, axis=1)
    cross = np.linalg.norm(pa - pred_b, axis=1) + np.linalg.norm(pb - pred_a, axis=1)
    valid = ok & np.isfinite(same) & np.isfinite(cross) & (gap <= bridge_frames)
    with np.errstate(invalid="ignore"):
        event = valid & (same > 2 * EVENT_MIN_MM) & (cross < EVENT_RATIO * same)
    return valid, event


def _chain_costs(pa, pb, na, nb):
    """(as labelled, swapped) (F,): the summed distances, mm, from each marker to its own digit's chain
    neighbours, and to the other digit's (the assignment a tracker should have made is the shorter one;
    flexion moves both digits alike, so no reference length is needed). NaN where a or b or every
    neighbour is missing."""
    F = pa.shape[0]
    as_is, swapped, n_used = np.zeros(F), np.zeros(F), np.zeros(F)
    for p, q, ns in ((pa, pb, na), (pb, pa, nb)):
        for n in ns:
            d_own = np.linalg.norm(p - n, axis=1)
            d_other = np.linalg.norm(q - n, axis=1)
            ok = np.isfinite(d_own) & np.isfinite(d_other)
            as_is += np.where(ok, d_own, 0.0)
            swapped += np.where(ok, d_other, 0.0)
            n_used += ok
    seen = np.isfinite(pa).all(axis=1) & np.isfinite(pb).all(axis=1) & (n_used > 0)
    return np.where(seen, as_is, np.nan), np.where(seen, swapped, np.nan)


def pair_state(pa, pb, na, nb, rate_hz: float = 60.0):
    """(swapped (F,) bool, missing (F,) bool) for one pair: frames to swap back, frames to set NaN."""
    F = pa.shape[0]
    seen = np.isfinite(pa).all(axis=1) & np.isfinite(pb).all(axis=1)
    valid, event = _jumps(pa, pb, max(1, int(round(BRIDGE_S * rate_hz))))
    c_as, c_sw = _chain_costs(pa, pb, na, nb)
    # islands: a new one wherever the frame cannot be tied to the one before
    start = seen & ~valid
    island = np.cumsum(start) - 1
    cum = np.cumsum(event)
    idx = np.where(start, np.arange(F), 0)
    first = np.maximum.accumulate(idx)
    parity = ((cum - cum[first]) % 2).astype(bool) & seen
    island = np.where(seen, island, -1)
    n_isl = int(island.max()) + 1 if seen.any() else 0
    if n_isl == 0:
        return np.zeros(F, bool), np.zeros(F, bool)
    use = seen & np.isfinite(c_as)
    isl = island[use]
    # H0: state = parity; H1: state = not parity. Cost of each, summed per island.
    h0 = np.bincount(isl, np.where(parity[use], c_sw[use], c_as[use]), n_isl)
    h1 = np.bincount(isl, np.where(parity[use], c_as[use], c_sw[use]), n_isl)
    count = np.maximum(np.bincount(isl, minlength=n_isl), 1)
    margin = (h1 - h0) / count                      # > 0: H0 fits the chain better
    jumps = np.bincount(island[seen], event[seen].astype(float), n_isl) > 0
    pick_h0 = margin >= 0
    total = np.abs(h1 - h0)
    certain = (np.abs(margin) >= MEAN_MM) & (total >= TOTAL_MM)
    state = np.where(pick_h0[np.maximum(island, 0)], parity, ~parity) & seen
    unsure_isl = ~certain & jumps
    # no jump in the island (a swap made and undone while one of the two was hidden for long): the chain
    # alone decides, and only when it is beyond doubt; where it merely leans toward a swap, both are NaN
    # (an island longer than ALONE_MAX_S is not a tracker's swap but labels mixed up for the take:
    # kept, for `handcal.calibration.checks.plausibility.knuckle_order` to say)
    alone = (margin < 0) & (count <= ALONE_MAX_S * rate_hz)   # with no jump, H0 is 'as labelled'
    keep_isl = ~jumps & ~(alone & (-margin >= ALONE_UNSURE_MM))
    unsure_isl |= ~jumps & alone & (-margin >= ALONE_UNSURE_MM) & ~((-margin >= ALONE_CERTAIN_MM) &
                                                                    (total >= 2 * TOTAL_MM))
    missing = seen & unsure_isl[np.maximum(island, 0)]
    state &= ~missing & ~keep_isl[np.maximum(island, 0)]
    # a stretch between jumps whose own chain lengths clearly contradict its state: not certain
    stretch = np.cumsum(start | event) - 1
    st = stretch[use]
    n_st = int(stretch.max()) + 1
    own_total = np.bincount(st, np.where(state[use], c_as[use] - c_sw[use], c_sw[use] - c_as[use]), n_st)
    own = own_total / np.maximum(np.bincount(st, minlength=n_st), 1)
    wrong = (own < -2 * MEAN_MM) & (own_total < -TOTAL_MM / 2)
    contradict = seen & wrong[np.maximum(stretch, 0)] & jumps[np.maximum(island, 0)]
    missing |= contradict
    state &= ~missing
    return _across_gaps(seen, state, missing, np.isfinite(pa).all(axis=1) | np.isfinite(pb).all(axis=1))


def _across_gaps(seen, state, missing, either):
    """The frames where only one of the two is seen carry the state of the common frames either side when
    those agree (a swapped marker stays swapped while its partner is hidden), else are missing."""
    F = seen.size
    code = np.where(missing, 2, state.astype(int))
    idx = np.where(seen, np.arange(F), -1)
    prev_i = np.maximum.accumulate(idx)
    next_i = np.where(seen, np.arange(F), F)[::-1]
    next_i = np.minimum.accumulate(next_i)[::-1]
    prev = np.where(prev_i >= 0, code[np.maximum(prev_i, 0)], -1)
    nxt = np.where(next_i < F, code[np.minimum(next_i, F - 1)], -1)
    prev = np.where(prev < 0, nxt, prev)
    nxt = np.where(nxt < 0, prev, nxt)
    one = either & ~seen & (prev >= 0)
    agree = prev == nxt
    state = state | (one & agree & (prev == 1))
    missing = missing | (one & (~agree | (prev == 2)))
    return state, missing


def unswap_labels(markers: MarkerData) -> tuple[MarkerData, SwapFindings]:
    """The markers with swapped stretches swapped back (and unsure ones NaN), and what was found."""
    pts = markers.points.copy()
    filled = markers.filled.copy()
    runs: list[SwapRun] = []
    pairs = neighbour_pairs(markers.labels)
    for _ in range(2):                # a second look once the neighbouring pairs' swaps are undone
        for a, b, na, nb in pairs:
            i, j = markers.index(a), markers.index(b)
            swapped, missing = pair_state(pts[:, i], pts[:, j], [pts[:, markers.index(n)] for n in na],
                                          [pts[:, markers.index(n)] for n in nb], float(markers.rate_hz))
            sel = np.flatnonzero(swapped)
            pts[sel[:, None], [i, j]] = pts[sel[:, None], [j, i]]
            filled[sel[:, None], [i, j]] = filled[sel[:, None], [j, i]]
            pts[np.flatnonzero(missing)[:, None], [i, j]] = np.nan
            runs += [SwapRun(a, b, int(s), int(e), "undone") for s, e in zip(*true_runs(swapped))]
            runs += [SwapRun(a, b, int(s), int(e), "missing") for s, e in zip(*true_runs(missing))]
    runs.sort(key=lambda r: (r.start, r.a))
    return markers.with_points(pts, filled), SwapFindings(tuple(runs), float(markers.rate_hz))


def unswap_session(markers: dict, warnings=None) -> dict:
    """{take: MarkerData} with every take's swaps undone (`unswap_labels`); one warning per take that had
    any (topic 'label_swaps', fraction = share of its frames touched), nothing for a clean take."""
    from handcal.core.notices import sink

    w = sink(warnings)
    out = {}
    for name, m in markers.items():
        fixed, found = unswap_labels(m)
        out[name] = fixed
        if found.runs:
            touched = (found.frames("undone") + found.frames("missing")) / max(m.n_frames, 1)
            w.warn(f"{name}: {found.describe()}", topic="label_swaps", fraction=touched)
            fixed.extra["label_swaps"] = found
    return out
