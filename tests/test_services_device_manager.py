"""DeviceManager on its own (no Qt, no controller): simulator, replay, files and back; reconnect; problems."""
import math

import pytest

from handcal.app.services.device_manager import DeviceManager
from handcal.core.errors import InputError
from handcal.core.records import Subject
from handcal.devices.simulator.session import simulate_session


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rec") / "session"
    simulate_session(folder, duration_scale=0.3, validation_repeats=0)
    return folder


@pytest.fixture()
def dev():
    changed = []
    d = DeviceManager(math.inf, glove_enumerator=lambda: [], subject=lambda: Subject("S01", "left", 170.0, 80.0),
                      settings_changed=lambda: changed.append(1))
    d.changed = changed
    yield d
    d.stop_all()


def test_simulated_pair_shares_one_subject(dev):
    dev.set_glove("simulated")
    dev.set_tracker("simulated")
    assert (dev.glove_choice, dev.tracker_choice) == ("simulated", "simulated")
    assert dev.simulated and dev.simulated_hand is not None
    assert dev.simulated_hand.subject.side == "left"            # sized and sided as the subject
    assert dev._simulation == (dev.tracker, dev.glove)
    assert dev.wizard_record()["simulated"] is True
    assert dev.glove_info().model.endswith("(simulated)")
    with pytest.raises(InputError, match="expected one of"):
        dev.set_glove("webcam")


def test_replay_then_files_then_simulated(dev, recorded):
    dev.set_glove("simulated")
    dev.set_tracker("simulated")
    sim = dev._simulation
    dev.set_tracker("replay", replay_folder=recorded)
    assert (dev.glove_choice, dev.tracker_choice) == ("replay", "replay")       # one session drives both
    assert dev.glove not in sim and dev.tracker not in sim
    assert dev.replay_folder == recorded
    dev.set_movement("flexion")                                     # replay: that trial of the session
    assert dev.source_message is None and "flexion" in dev.tracker.description
    dev.set_tracker("files", labels_preset=None)
    assert dev.files_mode and dev.tracker is None
    assert dev.glove_choice == "simulated" and dev.glove is sim[1]    # leaving replay: the glove is simulated
    assert all(not p.startswith("Tracker") for p in dev.source_problems())   # markers come as files
    assert dev.tracker_info().model == "lab tracker (marker files imported)"
    dev.set_files_reading("cm", 120)
    assert (dev.files_units, dev.files_csv_rate_hz) == ("cm", 120.0) and dev.changed
    assert dev.wizard_record()["files_units"] == "cm"
    with pytest.raises(InputError, match="units"):
        dev.set_files_reading("inch")
    dev.set_tracker("simulated")
    assert not dev.files_mode and dev.tracker is sim[0]
    with pytest.raises(InputError, match="replay"):
        DeviceManager(glove_enumerator=lambda: []).set_glove("replay")       # no folder chosen


def test_reconnect_restarts_a_stopped_source(dev):
    dev.set_glove("simulated")
    dev.set_tracker("simulated")
    dev.glove.stop()
    assert dev.glove.state == "stopped"
    assert any(p.startswith("Glove stopped") for p in dev.source_problems())
    dev.reconnect("glove")
    assert dev.glove.state != "stopped"
    assert not any(p.startswith("Glove") for p in dev.source_problems())


def test_no_sources_said_plainly(dev):
    assert dev.source_problems() == ["Glove: none chosen (Devices page)", "Tracker: none chosen (Devices page)"]
    assert dev.markers_seen(("D2",)) == {"D2": False}
    assert dev.source_time() is None
