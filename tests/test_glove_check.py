"""The glove check: every sensor responds and moves, none dead, stuck, noisy or saturated; the glove's side."""
import numpy as np
import pytest

from calibration.glove_check import GloveCheck, glove_side
from devices.glove_5dt import SENSORS_5DT14


@pytest.fixture(scope="module")
def fist_and_spread():
    """Glove counts (n, 14) of a subject making fists, opening and spreading the hand (simulated glove)."""
    from devices.simulator.glove_model import GloveModel
    from devices.simulator.session import simulate_trial
    from devices.simulator.subject import VirtualSubject

    subj, glove = VirtualSubject(5, nominal=True), GloveModel(5, 5)
    rng = np.random.default_rng(2)
    parts = [simulate_trial(subj, glove, kind, 8.0, 40 + i, rng, occlusion=0.0).glove
             for i, kind in enumerate(("flexion", "abad"))]
    return np.concatenate([g.raw for g in parts])


def _run(raw, block=6, **kw):
    check = GloveCheck(SENSORS_5DT14, **kw)
    t = np.arange(raw.shape[0]) / 75.0
    for i in range(0, raw.shape[0], block):
        check.feed(t[i:i + block], raw[i:i + block])
    return check.report()


def test_a_good_glove_passes(fist_and_spread):
    r = _run(fist_and_spread, subject_side="right", glove_side="right")
    assert r.ok and r.all_moved and r.side_ok is True, r.messages
    assert all(s.state == "ok" and s.range > 80 for s in r.sensors)
    assert r.messages[-1] == "Every sensor responds and moved, and the glove is for the right hand."
    idx = SENSORS_5DT14.index("index_near")
    assert r.sensors[idx].minimum == fist_and_spread[:, idx].min()
    assert r.sensors[idx].maximum == fist_and_spread[:, idx].max()


def test_waits_until_the_hand_has_moved(fist_and_spread):
    still = np.repeat(fist_and_spread[:1], 200, axis=0)
    r = _run(still, subject_side="right", glove_side="right")
    assert not r.ok and not r.all_moved
    assert all(s.state == "waiting" for s in r.sensors)          # not "dead": nobody moved yet
    assert "Make a fist" in r.messages[-1]


def test_dead_stuck_noisy_and_saturated_sensors_are_named(fist_and_spread):
    raw = fist_and_spread.copy()
    n = raw.shape[0]
    j = {s: SENSORS_5DT14.index(s) for s in ("middle_far", "ring_near", "index_middle", "little_far")}
    raw[:, j["middle_far"]] = 640.0                                          # dead: never changes
    raw[:, j["ring_near"]] = raw[0, j["ring_near"]] + np.round(
        np.linspace(0, 40, n) / 8) * 8                                       # stuck: creeps 40 counts
    raw[:, j["index_middle"]] += np.random.default_rng(3).normal(0, 80, n)   # noisy
    raw[n // 4:, j["little_far"]] = 4095.0                                   # saturated (clipped)
    r = _run(raw, subject_side="right", glove_side="right")
    assert not r.ok
    state = {s.sensor: s.state for s in r.sensors}
    assert state["middle_far"] == "dead" and state["ring_near"] == "stuck"
    assert state["index_middle"] == "noisy" and state["little_far"] == "saturated"
    assert sum(v != "ok" for v in state.values()) == 4
    text = " ".join(r.messages)
    assert "Middle finger middle-joint sensor: no response" in text
    assert "Ring knuckle sensor: hardly moved (40 counts" in text
    assert "Index–middle spread sensor: the signal is noisy" in text
    assert "Little middle-joint sensor: 75% of the readings are stuck at its highest reading" in text
    assert {s.sensor for s in r.problems()} == set(j)


def test_a_sensor_at_zero_is_saturated_low(fist_and_spread):
    raw = fist_and_spread.copy()
    raw[:, SENSORS_5DT14.index("thumb_near")] = 0.0
    r = _run(raw)
    s = r.sensors[SENSORS_5DT14.index("thumb_near")]
    assert s.state == "saturated" and "lowest reading" in s.message


def test_wrong_side_glove_is_refused(fist_and_spread):
    r = _run(fist_and_spread, subject_side="right", glove_side="left")
    assert not r.ok and r.side_ok is False and r.all_moved
    assert r.messages[0].startswith("This is a left glove, but the subject's right hand is being calibrated")
    unknown = _run(fist_and_spread, subject_side="right", glove_side=None)
    assert unknown.ok and unknown.side_ok is None
    assert any("does not say which hand" in m for m in unknown.messages)


def test_glove_sources_know_their_side():
    from devices.fake_hid import FakeGlove, FakeHidModule
    from devices.hid_5dt import Glove5DT
    from devices.simulator.live import SimulatedGlove, SimulatedHand
    from devices.simulator.subject import VirtualSubject

    hand = SimulatedHand(VirtualSubject(0, side="left"))
    assert glove_side(SimulatedGlove(hand)) == "left"                        # default: the subject's
    assert glove_side(SimulatedGlove(hand, side="right")) == "right"         # a wrong glove, for tests
    counts = np.full((10, 14), 500)
    for pid, side in ((0x0000, "right"), (0x0001, "left")):
        fake = FakeHidModule([FakeGlove(counts, product_id=pid)])
        src = Glove5DT(hid_module=fake)
        assert glove_side(src) is None                                       # not opened: cannot tell yet
        src._find_path()
        assert glove_side(src) == side


def test_feed_checks_the_width():
    with pytest.raises(ValueError, match="13 sensors"):
        GloveCheck().feed(np.zeros(3), np.zeros((3, 13)))
