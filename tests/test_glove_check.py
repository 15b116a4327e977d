"""The glove check: every sensor responds and moves, none dead, stuck, noisy or saturated; the glove's side."""
import numpy as np
import pytest

from handcal.calibration.checks.glove_check import GloveCheck, glove_side
from handcal.devices.glove_5dt import SENSORS_5DT14


@pytest.fixture(scope="module")
def fist_and_spread():
    """Glove counts (n, 14) of a subject making fists, opening and spreading the hand (simulated glove)."""
    from handcal.devices.simulator.glove_model import GloveModel
    from handcal.devices.simulator.session import simulate_trial
    from handcal.devices.simulator.subject import VirtualSubject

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
    from handcal.devices.live.fake_hid import FakeGlove, FakeHidModule
    from handcal.devices.live.hid_5dt import Glove5DT
    from handcal.devices.simulator.live import SimulatedGlove, SimulatedHand
    from handcal.devices.simulator.subject import VirtualSubject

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


# ----------------------------------------------------------------- repetitions, usual span, sensor order
def test_count_reps_counts_full_repetitions_only():
    from handcal.calibration.checks.glove_check import count_reps
    t = np.linspace(0, 1, 600)
    x = np.stack([500 + 400 * (1 - np.cos(2 * np.pi * 3 * t)) / 2,          # three bends and back
                  500 - 400 * (1 - np.cos(2 * np.pi * 2 * t)) / 2,          # two, straightening first
                  500 + 400 * np.clip(t * 1.5, 0, 1)], axis=1)              # bent once, never back
    np.testing.assert_array_equal(count_reps(x), [3, 2, 0])
    np.testing.assert_array_equal(count_reps(x[: int(600 * 2.5 / 3)]), [2, 1, 0])   # a half-made one: not yet


def test_moves_is_judged_against_the_usual_span_not_a_small_number(fist_and_spread):
    from handcal.calibration.checks.glove_check import MOVES_SHARE, usual_span
    raw = fist_and_spread.copy()
    i = SENSORS_5DT14.index("ring_far")
    for span in (55.0, 85.0):                  # issue 21: spans of 55 and 85 counts counted as "moves"
        col = raw[:, i]
        raw[:, i] = 1500 + span * (col - col.min()) / (col.max() - col.min())
        s = _run(raw).sensors[i]
        assert s.state == "stuck" and s.range <= span + 1e-9, s
        assert f"{s.minimum:.0f}-{s.maximum:.0f}" in s.message and f"{usual_span('ring_far'):.0f}" in s.message
    assert MOVES_SHARE * usual_span("ring_far") > 85 and MOVES_SHARE * usual_span("ring_little") > 85


def test_window_reps_waits_for_the_repetitions_asked_for(fist_and_spread):
    from handcal.calibration.checks.glove_check import SPREAD_SENSORS
    check = GloveCheck(SENSORS_5DT14)
    t = np.arange(fist_and_spread.shape[0]) / 75.0
    n8 = int(8.0 * 75)                                    # the fixture: 8 s of fists, then 8 s of spreading
    bend = [s for s in SENSORS_5DT14 if s not in SPREAD_SENSORS]
    check.start_window()
    reps = []
    for k in range(0, n8, 15):
        check.feed(t[k:k + 15], fist_and_spread[k:k + 15])
        reps.append(check.window_reps(bend))
    assert reps[0] == 0 and reps[-1] >= 1 and np.all(np.diff(reps) >= 0)   # counted up as they are made
    assert reps[int(2.75 * 75 / 15)] < 3                 # 2.75 s: three fists cannot have been made


def _simulated_check(seed, wiring, skip=(), dead=None):
    """The order check on a live simulated glove (stepped clock), one movement at a time."""
    from handcal.calibration.checks.glove_check import OrderCheck
    from handcal.devices.simulator.live import SimulatedGlove, SimulatedHand
    hand = SimulatedHand(seed=seed, speed=float("inf"))
    if dead is not None:
        i = SENSORS_5DT14.index(dead)
        hand.glove.gain[i] = 0.0
    g = SimulatedGlove(hand, wiring=wiring)
    hand.clock.pause_at(0.0)
    g.start()
    try:
        oc = OrderCheck(SENSORS_5DT14, skip=skip)
        hand.set_movement(f"check:{oc.current.sensor}")
        oc.start(float(hand.stamp(0.0)))
        seq, t = 0, 0.0
        while not oc.finished:
            assert t < 300
            hand.clock.step(0.25)
            t += 0.25
            seq, tt, raw, _ = g.buffer.read_since(seq)
            oc.feed(tt, raw.reshape(tt.size, -1))
            if oc.progress().done:
                oc.next(g.newest_time)
                if oc.current is not None:
                    hand.set_movement(f"check:{oc.current.sensor}")
        return oc, t
    finally:
        g.stop()


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 6, 7, 11])
def test_the_order_check_finds_a_drawn_glove_order(seed):
    """Drawn over seeds: the SDK order (even seeds 0, 6), a swapped pair, the mirrored fingers, the reversed
    14: the map found is the simulator's wiring (its ground truth), named in plain words."""
    from handcal.calibration.checks.glove_check import REPS_SINGLE, order_finding
    from handcal.devices.simulator.live import draw_wiring
    wiring = {} if seed in (0, 6) else draw_wiring(seed)
    oc, t = _simulated_check(seed, wiring)
    r = oc.result()
    assert r.complete and not r.unanswered
    assert r.sensor_map == wiring and r.confirmed == (not wiring)
    assert set(r.findings) == {order_finding(a, b) for a, b in wiring.items()}
    assert t >= len(oc.prompts) * REPS_SINGLE * 1.0       # each movement made twice (about 2 s a repetition)


def test_order_finding_in_plain_words():
    from handcal.calibration.checks.glove_check import order_finding
    assert order_finding("index_far", "middle_far") == \
        "The sensor read as index middle-joint answers to the middle finger's middle joint."


def test_a_sensor_accepted_as_broken_is_left_out_of_the_order():
    oc, _ = _simulated_check(4, {}, skip=("ring_far",), dead="ring_far")
    r = oc.result()
    assert r.confirmed and "ring_far" not in r.answers and len(oc.prompts) == 13


def test_a_movement_nothing_answers_to_is_said_and_can_be_asked_again():
    from handcal.calibration.checks.glove_check import PROMPT_TIMEOUT_S, OrderCheck
    oc = OrderCheck(SENSORS_5DT14)
    rng = np.random.default_rng(0)
    t = 0.0
    oc.start(t)
    while not oc.progress().done:                           # the subject keeps still: nothing answers
        tt = t + np.arange(15) / 75.0
        oc.feed(tt, 1000 + rng.normal(0, 1.5, (15, 14)))
        t = tt[-1] + 1 / 75.0
    assert oc.progress().timed_out and oc.progress().elapsed_s >= PROMPT_TIMEOUT_S
    oc.next(t)
    oc.index = len(oc.prompts)
    r = oc.result()
    assert "index_near" in r.unanswered and not r.confirmed
    assert any(f.startswith("Nothing answered to: bend the index finger at the knuckle") for f in r.findings)
    oc.redo("index_near", t)
    assert oc.current.sensor == "index_near" and oc.progress().reps == 0
