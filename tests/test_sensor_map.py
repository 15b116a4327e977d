"""glove.sensor_map: validated as a reordering, applied once in the glove source (so the ring buffer, every
sink and the recorded glove CSV hold the corrected columns), carried in calibration.json and applied by
`handcal stream --glove 5dt` and by Try it live on a real glove; the simulator's drawn wiring."""
import json

import numpy as np
import pytest

from handcal.core.errors import InputError
from handcal.devices.glove_5dt import SENSORS_5DT14 as S
from handcal.devices.sensor_map import check_sensor_map, compose, invert, sensor_order

SWAP = {"index_far": "middle_far", "middle_far": "index_far"}


def test_a_sensor_map_must_be_a_reordering_of_the_glove_sensors():
    assert check_sensor_map(SWAP, S) == SWAP
    assert check_sensor_map({"index_far": "index_far"}, S) == {}            # identity entries dropped
    with pytest.raises(InputError, match="not a reordering"):
        check_sensor_map({"index_far": "middle_far"}, S)
    with pytest.raises(InputError, match="glove.sensor_map.pinky"):
        check_sensor_map({"pinky": "index_far", "index_far": "pinky"}, S)
    with pytest.raises(InputError, match="expected an object"):
        check_sensor_map(["index_far"], S)


def test_order_compose_and_invert():
    x = np.arange(14)[None, :] * np.ones((3, 1))
    order = sensor_order(SWAP, S)
    y = x[:, order]
    assert y[0, S.index("index_far")] == S.index("middle_far")             # read as index_far: the middle's
    other = {"ring_near": "little_near", "little_near": "ring_near"}
    both = compose(SWAP, other, S)
    np.testing.assert_array_equal(x[:, order][:, sensor_order(other, S)], x[:, sensor_order(both, S)])
    assert compose(SWAP, invert(SWAP), S) == {}


def _sink(src):
    got = []
    src.add_sink(lambda t, d: got.append(np.array(d)))
    return got


def test_the_glove_source_applies_the_map_once_for_buffer_and_sinks():
    from handcal.devices.simulator.live import SimulatedGlove, SimulatedHand, draw_wiring
    wiring = draw_wiring(3)
    hand = SimulatedHand(seed=3, speed=float("inf"))
    plain = SimulatedGlove(SimulatedHand(seed=3, speed=float("inf")))       # the same glove, SDK order
    wired = SimulatedGlove(hand, wiring=wiring)
    wired.set_sensor_map(wiring)
    assert wired.sensor_map == wiring
    got, ref = _sink(wired), _sink(plain)
    for g in (plain, wired):
        g.hand.clock.pause_at(0.0)
        g.start()
        g.hand.set_movement("flexion")
        g.hand.clock.step(4.0)
        g.stop()
    a, b = np.vstack(got), np.vstack(ref)
    n = min(len(a), len(b))
    np.testing.assert_array_equal(a[:n], b[:n])            # corrected = as if the glove were in the SDK order
    _, _, buf, _ = wired.buffer.read_since(0)
    np.testing.assert_array_equal(buf[:n], b[:n])
    with pytest.raises(ValueError):
        from handcal.devices.simulator.live import SimulatedTracker
        SimulatedTracker(hand).set_sensor_map(SWAP)


def test_draw_wiring_draws_each_kind_and_every_one_is_a_reordering():
    from handcal.devices.simulator.live import draw_wiring
    kinds = set()
    for seed in range(40):
        w = draw_wiring(seed)
        assert check_sensor_map(w, S) == w and w
        kinds.add("reversed" if len(w) == 14 else "mirrored" if len(w) == 10 else "swapped" if len(w) == 2 else "?")
    assert kinds == {"swapped", "mirrored", "reversed"}


def test_the_recorded_glove_csv_holds_the_corrected_columns(tmp_path):
    from handcal.devices.glove import GloveData
    from handcal.devices.files.glove_csv import read_glove_csv
    from handcal.devices.live.recorder import TrialRecorder
    from handcal.devices.live.replay import ReplayClock, ReplayGlove
    from tests.test_recorder import make_session
    folder = make_session(tmp_path / "sess")
    t = 0.002 + np.arange(120) / 75.0
    raw = (np.arange(120)[:, None] * 11 + np.arange(14)[None] * 50) % 4096
    src = ReplayGlove(GloveData(t, S, raw), clock=ReplayClock(float("inf")))
    src.set_sensor_map(SWAP)                         # as the glove check sets it on the live glove
    rec = TrialRecorder(folder, "flexion", "flexion", glove_source=src)
    rec.start()
    src.start()
    assert src.wait(10)
    trial = rec.stop()
    g = read_glove_csv(folder / trial.glove)
    np.testing.assert_array_equal(g.column("index_far"), raw[:, S.index("middle_far")])
    np.testing.assert_array_equal(g.column("middle_far"), raw[:, S.index("index_far")])
    np.testing.assert_array_equal(g.column("ring_far"), raw[:, S.index("ring_far")])


def test_calibration_json_carries_the_map_and_stream_5dt_applies_it(tmp_path):
    from handcal.calibration.output.calibration_file import validate_calibration
    from handcal.app.cli.stream import open_glove
    from handcal.devices.live.fake_hid import FakeGlove, FakeHidModule
    from handcal.devices.sensor_map import use_calibration_order
    from handcal.devices.simulator.session import simulate_session
    from handcal.calibration.pipeline import process_session
    folder = tmp_path / "s"
    simulate_session(folder, seed=1, duration_scale=0.25, validation_repeats=1, occlusion=0.0)
    doc = json.loads((folder / "session.json").read_text())
    doc["glove"]["sensor_map"] = SWAP                 # the glove files hold the corrected columns already
    (folder / "session.json").write_text(json.dumps(doc))
    cal = process_session(folder).calibration
    assert cal["glove"]["sensor_map"] == SWAP
    validate_calibration(cal)
    bad = json.loads(json.dumps(cal))
    bad["glove"]["sensor_map"] = {"index_far": "middle_far"}
    with pytest.raises(InputError, match="sensor_map"):
        validate_calibration(bad)
    hid = FakeHidModule([FakeGlove(np.full((10, 14), 1000) + np.arange(14), 1000.0, loop=True)])
    src, replay = open_glove("5dt", cal, hid_module=hid)
    assert not replay and src.sensor_map == SWAP
    src.set_sensor_map(None)                          # Try it live: the running glove takes the calibration's order
    assert use_calibration_order(src, cal["glove"]) and src.sensor_map == SWAP
    assert not use_calibration_order(src, cal["glove"])
    from handcal.devices.simulator.live import SimulatedGlove
    sim = SimulatedGlove()
    assert not use_calibration_order(sim, cal["glove"]) and sim.sensor_map == {}    # a simulated glove: as it is
