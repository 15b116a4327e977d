"""TrialRecorder in-process: record from replay and live-like sources, grid placement, recovery."""
import json
import threading
import time

import numpy as np
import pytest

from handcal.core.errors import InputError
from handcal.devices.glove import GloveData
from handcal.devices.markers import MarkerData
from handcal.devices.live.recorder import (JOURNAL_DIR, RecordingError, TrialRecorder, build_trial_data, list_journals,
                              place_on_grid, read_journal_rows, recover)
from handcal.devices.live.replay import ReplayClock, ReplayGlove, ReplayMarkers
from handcal.devices.live.sources import StreamSource

SENSORS = tuple(f"s{i}" for i in range(14))


def make_session(folder):
    folder.mkdir(parents=True, exist_ok=True)
    doc = {"format": "handcal-session", "version": 1,
           "subject": {"id": "S01", "side": "right", "hand_length_mm": 190.0, "palm_width_mm": 85.0},
           "glove": {"model": "5DT Data Glove 14 Ultra", "sensors": list(SENSORS)},
           "tracker": {"model": "test", "rate_hz": 100.0}, "trials": []}
    (folder / "session.json").write_text(json.dumps(doc))
    return folder


def _markers(n=150, rate=100.0):
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(n, 4, 3)) * 50
    pts[7, 2] = np.nan
    pts[40:45, 0] = np.nan
    return MarkerData(("CAP", "MCP2", "MCP3", "TIP2"), pts, rate, source="t")


def _glove(n=110, rate=75.0):
    t = 0.002 + np.arange(n) / rate + np.random.default_rng(4).uniform(0, 0.002, n)
    raw = (np.arange(n)[:, None] * 11 + np.arange(14)[None] * 50) % 4096
    return GloveData(t, SENSORS, raw, source="g")


def _read_back(folder, name):
    from handcal.devices.files.c3d_io import read_c3d
    from handcal.devices.files.glove_csv import read_glove_csv
    from handcal.devices.files.session_io import load_session

    session = load_session(folder)
    trial = session.trial(name)
    m = read_c3d(folder / trial.markers) if trial.markers else None
    g = read_glove_csv(folder / trial.glove) if trial.glove else None
    return session, trial, m, g


def _record_replay(folder, name, md, gd, kind="flexion", **kw):
    clock = ReplayClock(float("inf"))
    ms = ReplayMarkers(md, clock=clock) if md is not None else None
    gs = ReplayGlove(gd, clock=clock) if gd is not None else None
    rec = TrialRecorder(folder, name, kind, marker_source=ms, glove_source=gs, **kw)
    rec.start()
    for s in (ms, gs):
        if s is not None:
            s.start()
    for s in (ms, gs):
        if s is not None:
            assert s.wait(10)
    return rec, rec.stop()


def test_record_replay_roundtrip(tmp_path):
    folder = make_session(tmp_path / "sess")
    md, gd = _markers(), _glove()
    rec, trial = _record_replay(folder, "flex1", md, gd, validation=True)
    assert trial.name == "flex1" and trial.markers == "flex1.c3d" and trial.glove == "flex1.glove.csv"
    assert not (folder / JOURNAL_DIR / "flex1").exists()
    session, trial2, m, g = _read_back(folder, "flex1")
    assert trial2.validation and trial2.kind == "flexion"
    assert m.labels == md.labels and m.rate_hz == 100.0 and m.n_frames == md.n_frames
    np.testing.assert_array_equal(np.isnan(m.points), np.isnan(md.points))
    np.testing.assert_allclose(m.points, md.points, atol=1e-3, equal_nan=True)
    assert g.sensors == SENSORS
    np.testing.assert_allclose(g.time_s, gd.time_s, atol=1e-6)   # replay: origin = frame 0 at t = 0
    np.testing.assert_array_equal(g.raw, gd.raw)
    info = session.extra["recordings"]["flex1"]
    assert info["recovered"] is False and info["missing_frames"] == 0 and info["glove_samples"] == 110


def test_record_glove_only_and_marker_only(tmp_path):
    folder = make_session(tmp_path / "sess")
    _, t1 = _record_replay(folder, "g_only", None, _glove(), kind="abad")
    _, t2 = _record_replay(folder, "m_only", _markers(), None, kind="static")
    assert t1.markers is None and t1.glove == "g_only.glove.csv"
    assert t2.glove is None and t2.markers == "m_only.c3d"
    _, _, _, g = _read_back(folder, "g_only")
    assert g.time_s[0] == pytest.approx(0.0)                       # glove only: first sample is t = 0


def test_bad_names_and_existing_trial(tmp_path):
    folder = make_session(tmp_path / "sess")
    ms = ReplayMarkers(_markers(), speed=float("inf"))
    with pytest.raises(InputError, match="trial name"):
        TrialRecorder(folder, "../evil", "static", marker_source=ms)
    with pytest.raises(InputError, match="unknown trial kind"):
        TrialRecorder(folder, "a", "nonsense", marker_source=ms)
    _record_replay(folder, "static", _markers(), None, kind="static")
    with pytest.raises(InputError, match="already exists"):
        TrialRecorder(folder, "static", "static", marker_source=ReplayMarkers(_markers())).start()


class LiveTracker(StreamSource):
    """Emits frames k at base + k / rate + jitter, with chosen frames missing / duplicated."""

    def __init__(self, n, rate, skip=(), backwards=(), jitter=0.0, t_base=1000.0, lag=0.0):
        super().__init__("markers", ("A", "B"), rate, description="live test tracker")
        self.n, self.skip, self.backwards, self.jitter, self.t_base, self.lag = n, set(skip), set(backwards), jitter, t_base, lag
        self.done = threading.Event()

    def frame(self, k):
        return np.array([[k, 0, 0], [0, k, 1.0]], float)

    def _run(self, stop):
        rng = np.random.default_rng(0)
        for k in range(self.n):
            if k in self.skip:
                continue
            t = self.t_base + self.lag + k / self.rate_hz + (rng.uniform(-self.jitter, self.jitter) if k else 0.0)
            if k in self.backwards:
                t = self.t_base + (k - 5) / self.rate_hz        # a stale frame arriving late
            self._emit([t], self.frame(k)[None])
        self.done.set()


class LiveGlove(StreamSource):
    def __init__(self, n, rate, t_base=1000.0):
        super().__init__("glove", SENSORS, rate, description="live test glove")
        self.n, self.t_base = n, t_base

    def _run(self, stop):
        for i in range(self.n):
            self._emit([self.t_base + i / self.rate_hz], np.full((1, 14), i % 4096))


def test_live_frames_on_grid_missing_become_nan_rows(tmp_path):
    folder = make_session(tmp_path / "sess")
    ms = LiveTracker(200, 100.0, skip=(10, 11, 12, 150), backwards=(60,), jitter=0.003, lag=0.0163)
    gs = LiveGlove(150, 75.0)                     # glove starts 16 ms before the first marker frame
    rec = TrialRecorder(folder, "live", "mcp_fe", marker_source=ms, glove_source=gs)
    rec.start()
    ms.start()
    gs.start()
    assert ms.wait(5) and gs.wait(5)
    assert rec.n_marker_frames == 196 and rec.n_glove_samples == 150
    assert any("non-increasing" in w for w in rec.warnings)
    trial = rec.stop()
    session, _, m, g = _read_back(folder, trial.name)
    pre = 2                                        # ceil(16.3 ms * 100 Hz) NaN frames before frame 0
    assert m.n_frames == 200 + pre
    x = m.points[:, 0, 0]
    missing = {k + pre for k in (10, 11, 12, 150, 60)} | set(range(pre))
    for k in range(m.n_frames):
        if k in missing:
            assert np.all(np.isnan(m.points[k])), k
        else:
            assert x[k] == pytest.approx(k - pre, abs=1e-3), k  # frame k of the stream in row k + pre
    assert g.time_s[0] == pytest.approx(pre / 100.0 - 0.0163)     # 3.7 ms: no negative glove time
    # shared clock: glove sample i at t_base + i/75; marker row r at origin + r/100
    origin = 1000.0 + 0.0163 - pre / 100.0
    np.testing.assert_allclose(g.time_s, 1000.0 + np.arange(150) / 75.0 - origin, atol=1e-6)
    info = session.extra["recordings"]["live"]
    assert info["markers_dropped_out_of_order"] == 1 and info["missing_frames"] == 4 + 1 + pre
    assert any("stall" in w for w in info["warnings"])


def test_place_on_grid_jitter_collisions():
    t = np.array([0.0, 0.0104, 0.0149, 0.031, 0.07])   # 0, 1, 1 (collision -> 2), 3, 7
    grid, info = place_on_grid(t, np.arange(5.0)[:, None], 100.0, 0.0)
    assert grid.shape == (8, 1)
    np.testing.assert_array_equal(grid[:, 0], [0, 1, 2, 3, np.nan, np.nan, np.nan, 4])
    assert info == {"missing_frames": 3, "shifted_frames": 1}


def test_recover_torn_record_and_names(tmp_path):
    folder = make_session(tmp_path / "sess")
    _record_replay(folder, "flex", _markers(), _glove())      # the name "flex" is now taken
    md, gd = _markers(), _glove()
    clock = ReplayClock(float("inf"))
    ms, gs = ReplayMarkers(md, clock=clock), ReplayGlove(gd, clock=clock)
    rec = TrialRecorder(folder, "flex_b", "flexion", marker_source=ms, glove_source=gs)
    rec.start()
    ms.start(), gs.start()
    ms.wait(5), gs.wait(5)
    rec.abort()                                             # like a crash: journal left behind
    journal = folder / JOURNAL_DIR / "flex_b"
    with open(journal / "markers.bin", "ab") as f:
        f.write(b"\x01\x02\x03\x04\x05")                    # torn last record
    rows, torn = read_journal_rows(journal / "markers.bin", 13)
    assert rows.shape == (150, 13) and torn == 5
    # a second journal whose trial name is already in the session
    (folder / JOURNAL_DIR / "flex").mkdir()
    hdr = json.loads((journal / "header.json").read_text())
    hdr["trial"] = "flex"
    (folder / JOURNAL_DIR / "flex" / "header.json").write_text(json.dumps(hdr))
    (folder / JOURNAL_DIR / "flex" / "glove.bin").write_bytes((journal / "glove.bin").read_bytes()[:-7])
    (folder / JOURNAL_DIR / "empty").mkdir()                # no header: not a journal, left alone
    names = recover(folder)
    assert names == ["flex", "flex_b"] or sorted(names) == ["flex_b", "flex_recovered"]
    assert sorted(names) == ["flex_b", "flex_recovered"]
    session, _, m, g = _read_back(folder, "flex_b")
    np.testing.assert_allclose(m.points, md.points, atol=1e-3, equal_nan=True)
    np.testing.assert_array_equal(g.raw, gd.raw)
    assert session.extra["recordings"]["flex_b"]["recovered"] is True
    assert session.extra["recordings"]["flex_b"]["torn_bytes_ignored"] == {"markers": 5}
    _, t, m2, g2 = _read_back(folder, "flex_recovered")
    assert t.markers is None and g2.n_samples == 109         # 110 rows, the last one torn
    assert session.extra["recordings"]["flex_recovered"]["recorded_as"] == "flex"
    assert list_journals(folder) == [] and (folder / JOURNAL_DIR / "empty").is_dir()
    assert recover(folder) == []


def test_recover_skips_journal_being_recorded(tmp_path):
    folder = make_session(tmp_path / "sess")
    ms = LiveTracker(10_000, 100.0)
    rec = TrialRecorder(folder, "busy", "static", marker_source=ms)
    rec.start()
    ms.start()
    assert ms.wait_samples(50, 5)
    assert recover(folder) == []                            # active in this process: not touched
    ms.stop()
    trial = rec.stop()
    assert trial.name == "busy"


def test_build_trial_data_empty_and_nan_timestamps():
    hdr = {"trial": "x", "markers": {"labels": ["A"], "rate_hz": 100.0}, "glove": None}
    m, g, info = build_trial_data(hdr, np.zeros((0, 4)), None)
    assert m is None and g is None
    rows = np.array([[0.0, 1, 2, 3], [np.nan, 9, 9, 9], [0.01, 4, 5, 6]])
    m, g, info = build_trial_data(hdr, rows, None)
    assert m.n_frames == 2 and info["markers_dropped_out_of_order"] == 1
    np.testing.assert_array_equal(m.points[:, 0, 0], [1, 4])


def test_stop_with_no_samples_raises_and_keeps_nothing_half(tmp_path):
    folder = make_session(tmp_path / "sess")
    before = (folder / "session.json").read_bytes()
    rec = TrialRecorder(folder, "empty", "static", marker_source=LiveTracker(0, 100.0))
    rec.start()
    with pytest.raises(RecordingError, match="no samples"):
        rec.stop()
    assert (folder / "session.json").read_bytes() == before
    assert not (folder / "empty.c3d").exists()
    assert recover(folder) == [] and list_journals(folder) == []


def test_flusher_puts_samples_on_disk_while_recording(tmp_path):
    """200 frames (20 kB) stay in the journal's 1 MB user-space buffer unless the flusher writes them out:
    they must reach the disk while the file is still open (how soon is the flush interval, 0.25 s)."""
    folder = make_session(tmp_path / "sess")
    ms = PushSource("markers", 100.0, names=("CAP", "MCP2", "MCP3", "TIP2"))
    rec = TrialRecorder(folder, "fl", "static", marker_source=ms)
    rec.start()
    ms.push(0.0, 1.99)
    assert rec.n_marker_frames == 200
    path = folder / JOURNAL_DIR / "fl" / "markers.bin"
    deadline = time.monotonic() + 60                          # a guard against a hang, not a speed bound
    while len(read_journal_rows(path, 13)[0]) < 200:
        assert time.monotonic() < deadline, "the flusher never wrote the journal out"
        time.sleep(0.01)
    rows, torn = read_journal_rows(path, 13)
    assert torn == 0 and np.allclose(rows[:, 0], np.arange(200) / 100.0)
    rec.stop()


# ------------------------------------------------------------ the recording window (source clock)
class PushSource(StreamSource):
    """A source the test feeds by hand (`push`), on the test's thread: no timing involved."""

    def __init__(self, kind, rate, names=None):
        names = names or (("A", "B") if kind == "markers" else SENSORS)
        super().__init__(kind, names, rate, description=f"pushed {kind}")

    def push(self, t0, t1):
        """Samples at t0, t0 + 1/rate, ... <= t1 (frame value = its time stamp)."""
        t = np.arange(t0, t1 + 1e-9, 1.0 / self.rate_hz)
        shape = (t.size, *self.width)
        self._emit(t, np.broadcast_to(t.reshape((-1,) + (1,) * len(self.width)), shape))
        return t


def test_window_on_source_time_trims_both_streams_and_takes_what_was_emitted_before_start(tmp_path):
    folder = make_session(tmp_path / "sess")
    ms, gs = PushSource("markers", 100.0), PushSource("glove", 50.0)
    ms.push(1000.0, 1002.5)                        # already in the ring buffers when Record comes
    gs.push(1000.0, 1002.5)
    rec = TrialRecorder(folder, "w", "flexion", marker_source=ms, glove_source=gs)
    assert rec.start(t_start=1002.0) == 1002.0     # the take began 0.5 s ago on the sources' clock
    assert rec.elapsed_s == pytest.approx(0.5)
    ms.push(1002.51, 1006.0)
    gs.push(1002.52, 1006.0)
    assert rec.elapsed_s == pytest.approx(4.0)     # source time, whatever the wall clock did
    trial = rec.stop(t_stop=1005.0)                # pushed sources are not running: no waiting
    assert rec.problems == []
    session, _, m, g = _read_back(folder, trial.name)
    assert m.n_frames == 301                       # 1002.00 ... 1005.00 at 100 Hz, nothing before or after
    np.testing.assert_allclose(m.points[[0, -1], 0, 0], [1002.0, 1005.0], atol=1e-6)
    assert np.isfinite(m.points).all()
    assert g.time_s[0] >= 0 and g.time_s[-1] <= 3.0 + 1e-6 and g.raw[0, 0] == 1002     # counts are integers
    window = session.extra["recordings"]["w"]["window"]
    assert window["start_s"] == 1002.0 and window["stop_s"] == 1005.0 and window["problems"] == []


def test_a_silent_tracker_is_reported_and_the_take_cut_not_padded(tmp_path):
    folder = make_session(tmp_path / "sess")
    ms, gs = PushSource("markers", 100.0), PushSource("glove", 50.0)
    gs.push(1000.0, 1000.0)
    rec = TrialRecorder(folder, "late", "flexion", marker_source=ms, glove_source=gs)
    rec.start()                                    # the newest stamp: the glove's 1000.0
    gs.push(1000.02, 1005.0)
    ms.push(1002.3, 1005.0)                        # the tracker sent nothing for 2.3 s
    trial = rec.stop()
    assert rec.problems == ["the tracker sent nothing for the first 2.3 s of the take",
                            "the take was cut to the 2.7 s both streams cover"]
    session, _, m, g = _read_back(folder, trial.name)
    assert m.n_frames == 271 and np.isfinite(m.points).all()      # no NaN rows for the silent part
    assert 0 <= g.time_s[0] < 0.02 and g.n_samples == 136                  # 1002.30 ... 1005.00 at 50 Hz
    info = session.extra["recordings"]["late"]
    assert info["window"]["kept_s"] == [pytest.approx(1002.3), pytest.approx(1005.0)]
    assert "the tracker sent nothing for the first 2.3 s of the take" in info["warnings"]


def test_stop_waits_for_a_late_source_and_says_how_late(tmp_path):
    folder = make_session(tmp_path / "sess")
    ms, gs = PushSource("markers", 100.0), PushSource("glove", 50.0)
    rec = TrialRecorder(folder, "slow", "abad", marker_source=ms, glove_source=gs)
    rec.start(t_start=10.0)
    ms.push(10.0, 13.0)
    gs.push(10.0, 15.0)
    ms._set_state("running")                       # streaming, but stuck 2 s behind the glove
    late = rec.wait_until(15.0, timeout_s=0.0)
    assert set(late) == {"markers"} and late["markers"] == pytest.approx(2.0)
    trial = rec.stop(timeout_s=0.05)               # ends at the newest stamp: the glove's 15.0
    assert rec.t_stop == pytest.approx(15.0)
    assert rec.problems[0] == "the tracker was 2.0 s late at Stop: its last 2.0 s of the take are missing"
    assert rec.problems[1] == "the take was cut to the 3.0 s both streams cover"
    _, _, m, g = _read_back(folder, trial.name)
    assert m.n_frames == 301 and g.time_s[-1] <= 3.0 + 1e-6


def test_a_stream_that_sent_nothing_is_said_and_the_other_kept(tmp_path):
    folder = make_session(tmp_path / "sess")
    ms, gs = PushSource("markers", 100.0), PushSource("glove", 50.0)
    rec = TrialRecorder(folder, "none", "static", marker_source=ms, glove_source=gs)
    rec.start()                                    # nothing emitted yet: the window opens at the first sample
    assert rec.t_start is None and rec.elapsed_s == 0.0
    gs.push(5.0, 8.0)
    assert rec.elapsed_s == pytest.approx(3.0)
    trial = rec.stop()
    assert rec.problems == ["the tracker sent nothing during the take"]
    assert trial.markers is None and trial.glove is not None


def test_recovery_trims_to_the_take_start_and_keeps_the_rest(tmp_path):
    folder = make_session(tmp_path / "sess")
    ms, gs = PushSource("markers", 100.0), PushSource("glove", 50.0)
    rec = TrialRecorder(folder, "crash", "flexion", marker_source=ms, glove_source=gs)
    rec.start(t_start=20.0)
    ms.push(19.0, 23.0)                            # a late tracker's backlog from before the take
    gs.push(20.0, 24.0)
    for s in rec._streams.values():
        s.flush()
    rec.abort()                                    # like a crash: the journal has everything as it came
    rows, _ = read_journal_rows(folder / JOURNAL_DIR / "crash" / "markers.bin", 7)
    assert rows[0, 0] == pytest.approx(19.0)
    assert recover(folder) == ["crash"]
    session, _, m, g = _read_back(folder, "crash")
    assert m.n_frames == 301 and m.points[0, 0, 0] == pytest.approx(20.0)
    assert g.raw[-1, 0] == pytest.approx(24.0)     # no stop time known: everything after the start is kept
    assert session.extra["recordings"]["crash"]["window"]["start_s"] == 20.0


def test_add_sink_since_hands_over_the_buffered_samples_once_in_order():
    src = PushSource("glove", 10.0)
    src.push(0.0, 1.0)
    got = []
    src.add_sink(lambda t, d: got.append(np.array(t)), since_t=0.45)
    src.push(1.1, 1.5)
    t = np.concatenate(got)
    np.testing.assert_allclose(t, np.r_[np.arange(5, 11), np.arange(11, 16)] / 10.0)


# ------------------------------------------------------------ trials[].started: on the sources' clock
def test_started_is_the_take_start_on_the_sources_clock_not_the_wall(tmp_path):
    """The simulator unpaced: two takes 120 simulated seconds apart, recorded within a second of wall time.
    `started` is each window's start on the sources' clock (the glove warms along it, docs/drift.md), so the
    takes lie 120 s apart; a replay (data time, no wall clock behind it) gets the wall time of Record."""
    import datetime as dt
    import math
    from handcal.devices.simulator.live import simulated_devices
    from handcal.devices.files.session_io import load_session

    folder = make_session(tmp_path / "sess")
    before = dt.datetime.now(dt.timezone.utc)
    tracker, glove = simulated_devices(seed=1, speed=math.inf, glove_drift=0.0)
    after = dt.datetime.now(dt.timezone.utc)
    hand = tracker.hand
    hand.clock.pause_at(0.0)
    tracker.start()
    glove.start()
    windows = {}
    try:
        hand.clock.step(1.0)
        for name, rest in (("a", 0.0), ("b", 120.0)):
            hand.clock.step(rest)
            rec = TrialRecorder(folder, name, "flexion", marker_source=tracker, glove_source=glove)
            t0 = rec.start()
            hand.clock.step(2.0)
            rec.stop()
            windows[name] = float(hand.sim_time(t0))
    finally:
        tracker.stop()
        glove.stop()
    session = load_session(folder)
    started = {n: dt.datetime.fromisoformat(session.trial(n).started) for n in "ab"}
    assert (started["b"] - started["a"]).total_seconds() == pytest.approx(windows["b"] - windows["a"], abs=2e-3)
    assert windows["b"] - windows["a"] == pytest.approx(122.0, abs=0.05)
    born = started["a"] - dt.timedelta(seconds=windows["a"])                 # the hand's creation on its clock
    assert before - dt.timedelta(milliseconds=2) <= born <= after + dt.timedelta(milliseconds=2)
    _, trial = _record_replay(folder, "c", _markers(), _glove())
    now = dt.datetime.now(dt.timezone.utc)
    assert abs((dt.datetime.fromisoformat(trial.started) - now).total_seconds()) < 5.0
