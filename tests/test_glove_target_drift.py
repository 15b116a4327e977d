"""fit_sensor(target_drift=True): the target's slow drift per take as a nuisance of the glove fit (known answers)."""
import numpy as np
import pytest

from handcal.calibration.glove.fit import (fit_sensor, lingering_weights, movement_frequency, paired_samples,
                                            slow_drift, take_drift_basis)
from test_glove_synthetic import K_TRUE, eq10, make_table, make_trial

SENSOR, ANGLE = "index_far", "index_pip_fe"
LAG = 0.03
# per take: (angle range deg, drift offset deg, drift slope deg/s): the takes that reach high bends read low,
# the one that stays low reads high, so a plain fit's gain takes the drift
TAKES = (((0.0, 90.0), -2.5, 0.10), ((0.0, 35.0), 3.0, -0.08), ((20.0, 70.0), 0.5, 0.12), ((0.0, 90.0), -1.0, -0.10))


def _curve(R):
    return eq10(R, K_TRUE)


def _pairs(seed, takes=TAKES, period=5.0, duration=20.0):
    """Takes whose target angle is the true angle plus a slow drift (offset + slope x t) of its own."""
    rng = np.random.default_rng(seed)
    pairs = []
    for i, (rng_deg, off, slope) in enumerate(takes):
        glove, table = make_trial(rng, {SENSOR: _curve}, lag_s=LAG, duration=duration, period=period,
                                  angle_ranges={SENSOR: rng_deg})
        drift = off + slope * (table.time_s - table.time_s.mean())
        pairs.append((f"t{i}", glove, make_table(table.time_s, table.columns, table.values + drift[:, None])))
    return pairs


def _gauge(pairs, takes=TAKES):
    """The constant the drift leaves in the curve: the lingering-weighted mean of the drift over the samples
    (``slow_drift``'s gauge), the drift taken at the glove samples the fit pairs."""
    _, y, _, _, t = paired_samples(pairs, SENSOR, ANGLE, LAG, (SENSOR,), times=True)
    drift = []
    for (_, glove, table), (_, off, slope) in zip(pairs, takes):
        tt = glove.time_s - LAG
        ok = (tt >= table.time_s[0]) & (tt <= table.time_s[-1])
        drift.append(off + slope * (tt[ok] - table.time_s.mean()))
    drift = np.concatenate(drift)
    assert drift.size == y.size
    w = lingering_weights(y)
    return float(np.sum(w * drift) / np.sum(w))


def _curve_error(sc, pairs):
    """RMS (deg) of the fitted curve less the true one over the counts the takes span."""
    R = np.concatenate([g.raw[:, 0] for _, g, _ in pairs])
    grid = np.linspace(np.percentile(R, 2), np.percentile(R, 98), 200)
    return sc.model.predict(grid)[0] - _curve(grid)


def test_the_fit_recovers_the_curve_under_a_slow_drift_per_take_and_the_plain_fit_does_not():
    pairs = _pairs(3)
    c = _gauge(pairs)
    plain = fit_sensor(pairs, SENSOR, ANGLE, LAG, candidates=("loglinear",), neighbours=())
    drift = fit_sensor(pairs, SENSOR, ANGLE, LAG, candidates=("loglinear",), neighbours=(), target_drift=True)
    e_plain, e_drift = _curve_error(plain, pairs), _curve_error(drift, pairs)
    # the drift's weighted mean stays in the curve (the gauge), everything else is taken out
    assert np.sqrt(np.mean((e_drift - c) ** 2)) < 0.35       # 0.09 measured
    assert np.sqrt(np.mean((e_plain - c) ** 2)) > 0.8        # 1.02 measured
    assert np.ptp(e_plain) > 3.0 * np.ptp(e_drift)
    # the CV scores the curve alone against the left-out take's (drifting) target: not below the drift it keeps
    assert drift.cv_rms_deg > 1.0


def test_without_a_drift_slow_takes_cost_the_curve_nothing():
    """A take moving slowly (one cycle per take) gets a constant only: it cannot take the curve's gain."""
    still = tuple((r, 0.0, 0.0) for r, _, _ in TAKES)
    for period in (5.0, 20.0):
        pairs = _pairs(4, still, period=period)
        plain = fit_sensor(pairs, SENSOR, ANGLE, LAG, candidates=("loglinear",), neighbours=())
        drift = fit_sensor(pairs, SENSOR, ANGLE, LAG, candidates=("loglinear",), neighbours=(), target_drift=True)
        e_plain, e_drift = _curve_error(plain, pairs), _curve_error(drift, pairs)
        assert np.sqrt(np.mean(e_drift ** 2)) < np.sqrt(np.mean(e_plain ** 2)) + 0.1
        assert np.sqrt(np.mean(e_drift ** 2)) < 0.3


def test_movement_frequency_and_the_knots_it_allows():
    t = np.arange(0, 20, 1 / 75)
    fast, slow = 40 + 40 * np.sin(2 * np.pi * 0.55 * t), 40 + 40 * np.sin(2 * np.pi * 0.05 * t)
    assert movement_frequency(t, fast) == pytest.approx(0.55, abs=0.05)
    assert np.isnan(movement_frequency(t, np.full(t.size, 3.0)))
    groups = np.r_[np.zeros(t.size, int), np.ones(t.size, int), np.full(t.size, 2)]
    y = np.r_[fast, slow, np.full(t.size, 1.0)]                       # the third take holds the angle
    B = take_drift_basis(np.r_[t, t, t], groups, y)
    # fast: 1 + floor(20 s x 0.55 Hz / 2.5) = 5 knots; slow (one cycle in 50 s): a constant; held: none
    assert B.shape[1] == 6
    assert B[:t.size].any(axis=0).sum() == 5 and B[t.size:2 * t.size].any(axis=0).sum() == 1
    assert not B[2 * t.size:].any()
    np.testing.assert_allclose(B[:2 * t.size].sum(axis=1), 1.0)       # hat functions: a partition of unity
    # the gauge: the fitted drift's weighted mean over the samples it covers is zero
    r = np.r_[np.full(t.size, 2.0) + 0.1 * t, np.full(t.size, -1.0), np.zeros(t.size)]
    w = np.linspace(0.5, 1.5, r.size)
    d = slow_drift(B, r, w)
    on = B.any(axis=1)
    assert np.sum(w[on] * d[on]) == pytest.approx(0.0, abs=1e-9) and not d[~on].any()
    np.testing.assert_allclose(np.diff(d[:t.size]), 0.1 / 75, atol=1e-9)   # the slope within a take is kept
