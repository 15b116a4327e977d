"""TakeRecorder on its own (no Qt, no controller): takes cut on the sources' clock, named, checked.

The simulated sources run unpaced and paused (`SimClock.step`): simulated time moves only when the test
steps it, so each take holds exactly the subject time given, however busy the machine is."""
import math

import numpy as np
import pytest

from handcal.app.protocol import make_protocol
from handcal.app.services.device_manager import DeviceManager
from handcal.app.services.session_store import SessionStore
from handcal.app.services.take_recorder import TakeRecorder
from handcal.core.records import Subject


@pytest.fixture()
def rig(tmp_path):
    store = SessionStore(tmp_path / "data", recover=False)
    store.set_subject(Subject("S01", "right", 185.0, 85.0))
    takes = None
    devices = DeviceManager(math.inf, glove_enumerator=lambda: [], subject=lambda: store.subject,
                            recording=lambda: takes.recording)
    saved, changed = [], []

    def save():
        saved.append(1)
        store.save(takes.current_trials(), devices.glove_info(), devices.tracker_info(), devices.wizard_record())

    takes = TakeRecorder(make_protocol(0, 0.2), store, devices, ensure_folder=lambda: store.ensure_folder(save),
                         save_session=save, take_changed=lambda: changed.append(1))
    devices.set_glove("simulated")
    devices.set_tracker("simulated")
    clock = devices.simulated_hand.clock
    clock.pause_at(devices.simulated_hand.now())
    yield store, devices, takes, clock, saved, changed
    takes.cancel_recording()
    devices.stop_all()


def _record(takes, devices, clock, name, run_s, keep_s):
    clock.step(0.2)                                  # the sources have emitted something
    t0 = devices.source_time()
    takes.start_recording(name, t0)
    assert takes.recording
    clock.step(run_s)
    return t0, takes.stop_recording(duration_s=keep_s)


def test_take_is_cut_to_its_window_on_source_time(rig):
    store, devices, takes, clock, saved, changed = rig
    t0, state = _record(takes, devices, clock, "static", run_s=1.5, keep_s=1.0)
    assert not takes.recording and state.trial.name == "static"
    markers = store.take_markers("static")
    glove = store.take_glove("static")
    window = store.load().extra["recordings"]["static"]["window"]
    start, stop = window["start_s"], window["stop_s"]
    assert (start, stop) == pytest.approx((t0, t0 + 1.0), abs=1e-9)     # on the sources' clock
    # 1.5 s were emitted, 1.0 s kept: the glove file holds exactly the samples the glove stamped inside
    # the window (the simulated glove is uneven, ~75 Hz, so the count comes from what it emitted)
    stamps, _ = devices.glove.buffer.latest(devices.glove.buffer.capacity)
    assert stamps.max() > stop + 0.1                               # it emitted beyond the window
    assert glove.time_s.size == np.count_nonzero((stamps >= start - 1e-9) & (stamps <= stop + 1e-9))
    assert markers.points.shape[0] == pytest.approx(1.0 * devices.tracker.rate_hz + 1, abs=1)   # frames on a grid
    assert state.report is not None and state.error is None   # the quality gate ran on it
    assert changed == [1] and saved


def test_redo_gets_a_new_name_and_cancel_keeps_the_files(rig):
    store, devices, takes, clock, saved, changed = rig
    _record(takes, devices, clock, "static", run_s=0.8, keep_s=0.6)
    _, state = _record(takes, devices, clock, "static", run_s=0.8, keep_s=0.6)
    assert state.trial.name == "static_2"
    s = store.load()
    assert [t.name for t in s.trials] == ["static_2"]
    assert [d["name"] for d in s.extra["discarded_takes"]] == ["static"]
    assert (store.folder / "static.c3d").is_file()            # the earlier take stays on disk
    clock.step(0.2)
    takes.start_recording("mcp_fe", devices.source_time())
    clock.step(0.5)
    takes.cancel_recording()
    assert not takes.recording and takes.trials["mcp_fe"].trial is None
    assert (store.folder / "mcp_fe.glove.csv").is_file()       # nothing recorded is lost
    assert "mcp_fe" in [d["name"] for d in store.load().extra["discarded_takes"]]
    assert store.take_name("mcp_fe") == "mcp_fe_2"


def test_adopt_takes_the_latest_take_of_each_step(rig):
    store, devices, takes, clock, saved, changed = rig
    _record(takes, devices, clock, "static", run_s=0.8, keep_s=0.6)
    _record(takes, devices, clock, "static", run_s=0.8, keep_s=0.6)
    session = store.load()
    takes.reset()
    assert not takes.recorded("static")
    assert takes.adopt(session) == ["static"]
    assert takes.trials["static"].trial.name == "static_2"
    assert takes.trials["static"].report is not None
    assert takes.failed_trial(f"{store.folder}/static_2.glove.csv: row 5: bad") == "static"
    assert takes.failed_trial("nothing here") is None


def test_start_needs_both_sources(rig):
    store, devices, takes, clock, saved, changed = rig
    tracker, devices.tracker = devices.tracker, None
    from handcal.core.errors import InputError
    with pytest.raises(InputError, match="tracker"):
        takes.start_recording("static")
    assert not takes.recording and store.folder is None       # refused before any folder was made
    devices.tracker = tracker
