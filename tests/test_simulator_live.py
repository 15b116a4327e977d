"""Live simulated devices: one simulated clock that cannot fall behind, the hand's whole movement
schedule, streams on one clock, the glove lagging by the true lag.

Every check here runs on simulated time (a fake wall clock, or a clock the test steps): none depends
on how fast the machine is. How fast the sources run in real time is `benchmarks/sim_clock.py`'s.
"""
import math

import numpy as np
import pytest

from handcal.devices.glove_5dt import SENSORS_5DT14
from handcal.devices.simulator import kinematics as kin
from handcal.devices.simulator.live import (BLEND_S, LOCKSTEP_S, MAX_LAG_WALL_S, SimClock, SimulatedGlove, SimulatedHand,
                                    SimulatedTracker, simulated_devices)
from handcal.devices.simulator.movements import DEFAULT_DURATIONS, Movement
from handcal.hand_model.marker_labels import SPEC_LABELS


class FakeWall:
    def __init__(self, t=100.0):
        self.t = t

    def __call__(self):
        return self.t


def test_clock_follows_the_wall_at_its_speed_and_skips_what_it_cannot_catch_up():
    wall = FakeWall()
    clock = SimClock(25.0, wall=wall)
    a, b = "tracker", "glove"
    assert clock.join(a) == 0.0 and clock.join(b) == 0.0
    wall.t += 0.01
    assert clock.allowed(a) == pytest.approx(0.25)                 # 0.01 s of wall = 0.25 s at 25x
    clock.emitted(a, 0.25, 0.26)
    clock.emitted(b, 0.25, 0.26)
    assert clock.now() == 0.25
    wall.t += 10.0                                                  # the machine stalled 10 s
    lim = clock.allowed(a)
    assert lim == pytest.approx(0.25 + LOCKSTEP_S)                  # a block, not 250 s of catching up
    assert clock.skipped_s == pytest.approx(250.25 - 0.25 - MAX_LAG_WALL_S * 25.0)
    for _ in range(30):                                             # the sources emit what they may
        clock.emitted(a, clock.allowed(a), 0.0)
        clock.emitted(b, clock.allowed(b), 0.0)
    assert clock.now() == pytest.approx(0.25 + MAX_LAG_WALL_S * 25.0)   # then they wait for the wall
    assert clock.allowed(a) == pytest.approx(clock.now())
    wall.t += 0.01
    assert clock.allowed(a) == pytest.approx(clock.now() + 0.25)


def test_clock_keeps_the_sources_in_lockstep_and_stands_still_without_them():
    wall = FakeWall()
    clock = SimClock(2.0, wall=wall)
    clock.join("tracker")
    clock.join("glove")
    wall.t += 0.4                                                   # the pacing is at 0.8 s
    clock.emitted("tracker", 0.5, 0.51)                             # the glove has not emitted yet
    assert clock.allowed("tracker") == pytest.approx(LOCKSTEP_S)    # no further ahead of the glove
    assert clock.allowed("glove") == pytest.approx(LOCKSTEP_S)
    clock.emitted("glove", 0.5, 0.51)
    clock.leave("tracker")
    clock.leave("glove")
    assert clock.now() == 0.5 and clock.skipped_s == 0.0
    wall.t += 60.0
    assert clock.now() == 0.5                                       # nothing runs: time stands still
    with clock.hold():
        assert clock.join("glove") == pytest.approx(120.8)         # started again: the unobserved time is skipped
        wall.t += 1.0
        assert clock.allowed("glove") == pytest.approx(120.8)       # held: not a sample more
    wall.t += 0.1
    assert clock.allowed("glove") == pytest.approx(121.0)           # paced again from where it stood


def test_unpaced_clock_is_limited_only_by_lockstep_and_pauses():
    clock = SimClock(math.inf, wall=FakeWall())
    clock.join("tracker")
    clock.join("glove")
    assert clock.allowed("tracker") == LOCKSTEP_S
    clock.pause_at(0.2)
    assert clock.allowed("glove") == 0.2
    clock.resume()
    with pytest.raises(ValueError):
        SimClock(0.0)


def test_the_hand_remembers_its_whole_movement_schedule():
    hand = SimulatedHand(seed=1, kind="static")
    late_block = np.linspace(11.0, 12.0, 7)                         # emitted after later switches
    assert hand.set_movement("flexion", 10.0) == 10.0
    before = hand.angles(late_block)
    hand.set_movement("abad", 20.0)
    hand.set_movement("mcp_fe", 30.0)
    np.testing.assert_array_equal(hand.angles(late_block), before)  # still the flexion of its own time
    assert [hand.movement_at(t) for t in (5.0, 10.2, 19.9, 25.0, 99.0)] == [
        "static", "flexion", "flexion", "abad", "mcp_fe"]
    assert hand.movement_kind == "mcp_fe"
    ref = Movement("flexion", DEFAULT_DURATIONS["flexion"], 1000 + 500 + 2, hand.subject)   # its 2nd movement
    np.testing.assert_allclose(before, ref.angles(late_block - 10.0))  # beyond the blend: flexion itself
    t = 20.0 + np.linspace(0, BLEND_S + 0.1, 61)
    assert np.max(np.abs(np.diff(hand.angles(t), axis=0))) < np.radians(3.0)   # blended, no jump
    with pytest.raises(ValueError):
        hand.set_movement("juggling")
    assert hand.set_movement("static", 25.0) == 30.0                # never before the last switch


def test_stepped_sources_emit_exactly_the_schedule_on_one_clock():
    tracker, glove = simulated_devices(seed=2, speed=math.inf)
    hand = tracker.hand
    assert glove.hand is hand and tracker.simulated and glove.simulated
    assert tracker.names == SPEC_LABELS and glove.names == SENSORS_5DT14
    hand.clock.pause_at(0.0)
    tracker.start()
    glove.start()
    try:
        assert hand.clock.step(2.0) == 2.0
        t_sw = hand.set_movement("flexion")
        hand.clock.step(3.0)
        assert hand.now() <= 5.0
    finally:
        tracker.stop()
        glove.stop()
    assert tracker.state == "stopped" and glove.state == "stopped"
    t, pts = tracker.buffer.latest(10000)
    ts = hand.sim_time(t)
    np.testing.assert_allclose(ts, np.arange(1, 301) / 60.0, atol=1e-9)     # every frame to 5 s, once
    assert pts.shape[1:] == (len(SPEC_LABELS), 3) and np.isfinite(pts).all()
    np.testing.assert_allclose(pts, hand.markers_lab(ts), atol=1.0)        # 0.1 mm noise around the truth
    assert hand.movement_at(ts[-1]) == "flexion" and hand.movement_at(t_sw - 0.01) == "static"
    tg, raw = glove.buffer.latest(10000)
    tgs = hand.sim_time(tg)
    assert 0 < tgs[0] < 0.05 and 4.95 < tgs[-1] <= 5.0
    assert raw.shape[1] == 14 and np.all(raw == np.round(raw)) and raw.min() >= 0 and raw.max() <= 4095
    assert np.all(np.diff(tg) > 0) and 70 < 1 / np.median(np.diff(tg)) < 80 and np.std(np.diff(tg)) > 1e-4


def test_paced_streams_share_one_clock():
    tracker, glove = simulated_devices(seed=2, speed=20.0)
    tracker.start()
    glove.start()
    try:
        assert tracker.wait_samples(300, timeout=60) and glove.wait_samples(375, timeout=60)
    finally:
        tracker.stop()
        glove.stop()
    t, _ = tracker.buffer.latest(100000)
    tg, _ = glove.buffer.latest(100000)
    assert np.allclose(np.diff(t), 1 / 60.0, atol=1e-9) and np.all(np.diff(tg) > 0)
    assert abs(t[-1] - tg[-1]) <= LOCKSTEP_S + 0.1                  # in lockstep on one clock


def test_live_glove_lags_by_true_lag():
    hand = SimulatedHand(seed=5, speed=math.inf, kind="mcp_fe")
    glove = SimulatedGlove(hand)
    hand.clock.pause_at(0.0)
    glove.start()
    try:
        hand.clock.step(20.0)
    finally:
        glove.stop()
    tg, raw = glove.buffer.latest(100000)
    assert raw.shape[0] >= 1400
    ts = hand.sim_time(tg)               # simulated seconds
    g = hand.glove
    col = SENSORS_5DT14.index("index_near")
    errs = []
    shifts = np.arange(0.0, 0.1, 0.004)
    for s in shifts:
        b = g.counts_of_bend(g.hysteresis(g.bend(kin.spec_angles(hand.angles(ts - s))))[0])[:, col]
        errs.append(np.mean((b - raw[:, col]) ** 2))
    assert abs(shifts[int(np.argmin(errs))] - g.lag_s) <= 0.006
    assert glove.lag_s == g.lag_s
    tracker = SimulatedTracker(hand, occlusion=0.05)
    assert tracker.hand is hand and tracker.description.startswith("simulated")


@pytest.mark.parametrize("drift", [40.0, 0.0])
def test_live_glove_warms_to_the_skin_over_simulated_time(drift):
    """The wizard's simulated glove drifts as a real one warming up does (warmup.WarmupDrift over the time
    since the hand was created, the donning); 0: a glove that was warm already stays put at a held pose."""
    hand = SimulatedHand(seed=2, speed=math.inf, kind="static", glove_drift=drift)
    glove = SimulatedGlove(hand)
    hand.clock.pause_at(0.0)
    g = hand.glove
    i = int(np.argmax(np.abs(g.warmup.d)))
    glove.start()
    try:
        hand.clock.step(10.0)
        tg, raw = glove.buffer.latest(100000)
        early = raw[hand.sim_time(tg) < 10.0, i].mean()
        hand.clock.step(290.0)
    finally:
        glove.stop()
    tg, raw = glove.buffer.latest(100000)
    late = raw[hand.sim_time(tg) > 290.0, i].mean()
    expected = g.warmup.offset(np.array([295.0]))[0, i] - g.warmup.offset(np.array([5.0]))[0, i]
    assert abs(g.warmup.d[i]) == drift
    assert abs((late - early) - expected) < 2.0         # counts; the pose is held, so only the warm-up moves it
    if drift:
        assert abs(expected) > 10.0
