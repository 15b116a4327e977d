"""Takes whose marker file came from a lab's own tracker software (the wizard's "files" mode).

Such a file starts when the operator started the lab's tracker, not with the glove take, so each take
has its own glove-to-tracker offset (start offset + the glove's lag) instead of the session's one lag:
glove time t shows the hand the file shows at t - offset.

imported_takes(session) -> names whose session.json entry has `markers_imported_from`.
take_offsets(pairs) -> {trial: TakeOffset}: the lag estimator on each take alone (rank-mapped sensors,
    every sensor, no sensor model).
shift_glove(glove, shift_s) -> the GloveData with time_s - shift_s.

A take whose angles moved but whose glove does not follow them (or the other way round) most likely
carries another take's marker file: it is `mismatched` (left out) or `doubtful` (named). Measured on
three simulated sessions (two full, one half-length), every take against every other take's angles:
the right file 33 of 33 kept (correlation 0.85-1.0; 0.80 once on a short circumduction, doubtful);
a wrong one (330) left out 285 times, doubtful 33, unnoticed 12 (all on the half-length session,
where short periodic takes can line up by chance).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Sequence

import numpy as np

MAX_OFFSET_S = 0.5       # how far apart the operator may start the lab's tracker and the glove take
LEFT_OUT_BELOW = 0.6     # peak correlation below which the file is taken for another take's
DOUBTFUL_BELOW = 0.85    # ... and below which the file is kept but named as doubtful
MOVED_DEG = 10.0         # a take's angles moved if one sensor's target spans this much
GLOVE_MOVED_X = 40.0     # a sensor moved if it spans this many times its sample-to-sample noise
EDGE_S = 0.002           # a best offset this close to +-MAX_OFFSET_S is the search's edge, not a peak


@dataclass(frozen=True)
class TakeOffset:
    """offset_s (None: not found), peak_correlation (None: no sensor followed its angle), moved: the
    take's target angles moved; glove_moved: its bend sensors did."""

    offset_s: float | None
    peak_correlation: float | None
    moved: bool
    glove_moved: bool

    @property
    def mismatched(self) -> bool:
        if self.peak_correlation is None:
            return self.moved or self.glove_moved       # one moved and the other did not follow
        return self.peak_correlation < LEFT_OUT_BELOW

    @property
    def doubtful(self) -> bool:
        return not self.mismatched and self.peak_correlation is not None and self.peak_correlation < DOUBTFUL_BELOW


def imported_takes(session) -> set[str]:
    return {t.name for t in session.trials if t.extra.get("markers_imported_from")}


def _moved(glove, table) -> bool:
    from handcal.devices.glove_5dt import SENSOR_TARGET
    cols = list(table.columns)
    values = np.asarray(table.values, dtype=float)
    for sensor, angle in SENSOR_TARGET.items():
        if sensor in glove.sensors and angle in cols:
            a = values[:, cols.index(angle)]
            a = a[np.isfinite(a)]
            if a.size >= 10 and np.ptp(a) >= MOVED_DEG:
                return True
    return False


def _glove_moved(glove) -> bool:
    """A sensor spans GLOVE_MOVED_X times its sample-to-sample noise (and at least that many counts)."""
    raw = np.asarray(glove.raw, dtype=float)
    if raw.shape[0] < 10:
        return False
    span = np.nanpercentile(raw, 98, axis=0) - np.nanpercentile(raw, 2, axis=0)
    noise = np.maximum(np.nanmedian(np.abs(np.diff(raw, axis=0)), axis=0), 1.0)
    return bool(np.any(span > GLOVE_MOVED_X * noise))


def take_offsets(pairs: Sequence, max_offset_s: float = MAX_OFFSET_S) -> dict:
    """pairs [(trial, GloveData, AngleTable)] -> {trial: TakeOffset}."""
    from handcal.calibration.glove.lag import estimate_lag_full
    out = {}
    for name, glove, table in pairs:
        try:                                     # every sensor: one take may move few of them
            est = estimate_lag_full([(name, glove, table)], max_lag_s=max_offset_s, flexion_only=False,
                                    min_range_deg=MOVED_DEG)
            if abs(est.lag_s) >= max_offset_s - EDGE_S:
                raise ValueError("the best offset is the edge of the search: no peak")
            out[name] = TakeOffset(float(est.lag_s), float(est.peak_correlation), True, True)
        except ValueError:
            out[name] = TakeOffset(None, None, _moved(glove, table), _glove_moved(glove))
    return out


def shift_glove(glove, shift_s: float):
    """GloveData with its clock moved back by shift_s (s): sample t becomes t - shift_s."""
    return dataclasses.replace(glove, time_s=glove.time_s - float(shift_s))
