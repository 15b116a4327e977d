"""Live simulated devices: real-time-ish streams on one clock, the glove lagging by the true lag."""
import time

import numpy as np
import pytest

from devices.glove_5dt import SENSORS_5DT14
from devices.markers import SPEC_LABELS
from devices.simulator import kinematics as kin
from devices.simulator.live import SimulatedGlove, SimulatedHand, SimulatedTracker, simulated_devices


def test_streams_rates_shapes_and_shared_clock():
    tracker, glove = simulated_devices(seed=2, speed=20.0)
    assert tracker.hand is glove.hand and tracker.simulated and glove.simulated
    assert tracker.names == SPEC_LABELS and glove.names == SENSORS_5DT14
    tracker.start(); glove.start()
    try:
        assert tracker.wait_samples(600, timeout=10) and glove.wait_samples(750, timeout=10)
        tracker.set_movement("flexion")
        assert tracker.hand.movement_kind == "flexion"
        assert glove.wait_samples(glove.buffer.seq + 300, timeout=10)
    finally:
        tracker.stop(); glove.stop()
    assert tracker.state == "stopped" and glove.state == "stopped"
    t, pts = tracker.buffer.latest(10000)
    assert pts.shape[1:] == (len(SPEC_LABELS), 3) and np.isfinite(pts).all()
    assert np.allclose(np.diff(t), 1 / 60.0, atol=1e-9)
    tg, raw = glove.buffer.latest(10000)
    assert raw.shape[1] == 14 and np.all(raw == np.round(raw)) and raw.min() >= 0 and raw.max() <= 4095
    assert np.all(np.diff(tg) > 0) and 70 < 1 / np.median(np.diff(tg)) < 80 and np.std(np.diff(tg)) > 1e-4
    # both on one monotonic-based clock: overlapping spans
    assert abs(t[-1] - tg[-1]) < 1.0 and t[0] > time.monotonic() - 1e4


def test_live_glove_lags_by_true_lag():
    hand = SimulatedHand(seed=5, speed=30.0, kind="mcp_fe")
    glove = SimulatedGlove(hand)
    glove.start()
    try:
        assert glove.wait_samples(1500, timeout=15)
    finally:
        glove.stop()
    tg, raw = glove.buffer.latest(100000)
    ts = tg - hand.stamp(0.0)            # simulated seconds
    g = hand.glove
    col = SENSORS_5DT14.index("index_near")
    errs = []
    shifts = np.arange(0.0, 0.1, 0.004)
    for s in shifts:
        b = g.counts_of_bend(g.hysteresis(g.bend(kin.spec_angles(hand.angles(ts - s))))[0])[:, col]
        errs.append(np.mean((b - raw[:, col]) ** 2))
    assert abs(shifts[int(np.argmin(errs))] - g.lag_s) <= 0.006
    assert glove.lag_s == g.lag_s


def test_movement_switch_is_blended_and_validated():
    hand = SimulatedHand(seed=1, speed=1.0, kind="static")
    with pytest.raises(ValueError):
        hand.set_movement("juggling")
    t_sw = hand.now()
    hand.set_movement("flexion")
    t = t_sw + np.linspace(0, 0.6, 61)
    q = hand.angles(t)
    assert np.max(np.abs(np.diff(q, axis=0))) < np.radians(3.0)      # no jump at the switch
    tracker = SimulatedTracker(hand, occlusion=0.05)
    assert tracker.hand is hand and tracker.description.startswith("simulated")
