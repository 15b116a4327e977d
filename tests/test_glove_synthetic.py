"""Synthetic glove/tracker trials for the glove tests (plus checks of the generator itself).

A trial: tracker frames at 60 Hz with true angles (uneven speed, pauses), glove samples at ~75 Hz
(jittered stamps) whose counts follow a chosen sensor curve of the angle at (glove time - lag),
plus noise and 12-bit rounding.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handcal.devices.glove import GloveData
from handcal.devices.glove_5dt import SENSOR_TARGET, SENSORS_5DT14

try:
    from handcal.calibration.angles.angle_table import AngleTable
except ImportError:          # H5's module not there yet: a minimal stand-in, tests only
    @dataclass(frozen=True)
    class AngleTable:
        time_s: np.ndarray
        columns: tuple
        values: np.ndarray
        filled_fraction: np.ndarray


def make_table(time_s, columns, values):
    values = np.asarray(values, dtype=float)
    return AngleTable(time_s=np.asarray(time_s, float), columns=tuple(columns), values=values,
                      filled_fraction=np.zeros(values.shape[1]))


def eq10(R, k):
    return k[0] + k[1] * R + k[2] * np.log(R - k[3])


def invert(curve, angle, r_lo=300.0, r_hi=4000.0):
    """Raw counts giving `angle` under the increasing `curve(R)` (dense-grid inversion)."""
    grid = np.linspace(r_lo, r_hi, 20000)
    with np.errstate(invalid="ignore", divide="ignore"):
        phi = curve(grid)
    grid, phi = grid[np.isfinite(phi)], phi[np.isfinite(phi)]
    assert np.all(np.diff(phi) > 0)
    return np.interp(angle, phi, grid)


def movement(t, lo, hi, rng, period=3.0):
    """Open/close cycles with uneven speed and pauses at the ends: angle (n,) in [lo, hi]."""
    phase = np.cumsum(np.r_[0, np.diff(t)] * rng.uniform(0.6, 1.4, t.size).clip(0.6, 1.4))
    phase = phase / period + rng.uniform(0, 1)
    s = 0.5 - 0.5 * np.cos(2 * np.pi * phase)
    s = np.clip((s - 0.1) / 0.8, 0, 1)                   # lingering at both ends
    return lo + (hi - lo) * s


def make_trial(rng, curves, lag_s=0.035, duration=20.0, tracker_hz=60.0, glove_hz=75.0,
               noise_counts=4.0, angle_ranges=None, period=3.0, nan_fraction=0.0):
    """curves: sensor -> increasing angle(R) curve. Returns (GloveData, AngleTable, true angles fn)."""
    tt = np.arange(0, duration, 1.0 / tracker_hz)
    tg = np.arange(0.05, duration - 0.2, 1.0 / glove_hz)
    tg = np.sort(tg + rng.uniform(-0.002, 0.002, tg.size))
    sensors = tuple(curves)
    cols = tuple(SENSOR_TARGET.get(s, s) for s in sensors)
    fine = np.arange(-1.0, duration + 1.0, 0.001)
    vals, raws = [], []
    for s, _c in zip(sensors, cols):
        lo, hi = (angle_ranges or {}).get(s, (0.0, 80.0))
        a_fine = movement(fine, lo, hi, rng, period=period * rng.uniform(0.8, 1.2))
        vals.append(np.interp(tt, fine, a_fine))
        a_glove = np.interp(tg - lag_s, fine, a_fine)
        raws.append(np.round(invert(curves[s], a_glove) + rng.normal(0, noise_counts, tg.size)))
    values = np.column_stack(vals)
    if nan_fraction:
        values[rng.random(values.shape) < nan_fraction] = np.nan
    glove = GloveData(time_s=tg, sensors=sensors, raw=np.column_stack(raws), source="synthetic.glove.csv")
    return glove, make_table(tt, cols, values)


K_TRUE = (-300.0, 0.05, 40.0, 1200.0)


def test_generator_is_monotone_and_lagged():
    rng = np.random.default_rng(1)
    glove, table = make_trial(rng, {"index_near": lambda R: eq10(R, K_TRUE)}, lag_s=0.04)
    assert glove.raw.shape[1] == 1 and table.values.shape[1] == 1
    a = np.interp(glove.time_s - 0.04, table.time_s, table.values[:, 0])
    assert np.corrcoef(a, glove.raw[:, 0])[0, 1] > 0.95
    assert set(SENSORS_5DT14) >= {"index_near"}
