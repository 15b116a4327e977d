"""LslMarkerSource on real liblsl outlets and inlets (kept on 127.0.0.1 by tests/lsl_loopback.cfg):
discovery, layout, units, missing markers, clock mapping, and a whole recorded take from a fake
tracker bridge in a child process (TrialRecorder -> C3D, read back and compared with what was sent)."""
import json
import os
import socket
import sys
import threading
import time
import uuid

import numpy as np
import pytest

pylsl = pytest.importorskip("pylsl")

from handcal.core.errors import InputError  # noqa: E402
from handcal.devices.live.lsl_clock import LslClockMap  # noqa: E402
from handcal.devices.live.lsl_markers import LslMarkerSource, LslStreamNotFound, list_marker_streams  # noqa: E402
from handcal.devices.live.lsl_outlets import marker_stream_info  # noqa: E402
from handcal.hand_model.marker_labels import SPEC_LABELS  # noqa: E402
from tests.helpers_lsl import lsl_bridge  # noqa: E402

HANG = 60.0          # hang guards only: every wait below ends as soon as its condition holds


def _sid(tag):
    return f"handcal-test-{tag}-{os.getpid()}-{uuid.uuid4().hex[:8]}"


def _wait(cond, what, timeout=HANG):
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            raise AssertionError(f"hang guard: {what} did not happen within {timeout:g} s")
        time.sleep(0.01)


@pytest.fixture
def outlet_cm():
    sid = _sid("cm")
    info = marker_stream_info(f"handcal test markers {sid[-8:]}", ("hand_top", "TIP2", "pillow"), 100.0, sid,
                              unit="cm")
    outlet = pylsl.StreamOutlet(info)
    yield sid, outlet
    del outlet


def _listed(source_id, **kw):
    """The records of `source_id` in list_marker_streams(**kw), once it lists any (a busy machine may
    answer a search late: searched again until the hang guard)."""
    found = []

    def listed():
        found[:] = [r for r in list_marker_streams(**kw) if r.source_id == source_id]
        return bool(found)
    _wait(listed, f"stream {source_id} listed")
    return found


def test_list_marker_streams_describes_the_stream_and_skips_event_streams(outlet_cm):
    sid, _ = outlet_cm
    ev_sid = _sid("ev")
    events = pylsl.StreamOutlet(pylsl.StreamInfo("handcal test events", "Markers", 1, 0, "string", ev_sid))
    recs = _listed(sid, timeout=1.0)
    assert len(recs) == 1
    r = recs[0]
    assert (r.name, r.type, r.channel_count, r.rate_hz, r.channel_format) == (f"handcal test markers {sid[-8:]}",
                                                                               "MoCap", 9, 100.0, "float32")
    assert r.host == socket.gethostname() and r.marker_labels == ("hand_top", "TIP2", "pillow")
    assert r.unit == "centimeters" and r.problem == "" and "3 markers / 9 channels, 100 Hz" in r.label
    (ev,) = _listed(ev_sid, timeout=0.5, include_unusable=True)
    assert ev.name == "handcal test events" and "string channels" in ev.problem
    assert not [x for x in list_marker_streams(timeout=0.5) if x.source_id == ev_sid]
    del events


def test_source_converts_units_maps_labels_and_marks_missing(outlet_cm):
    sid, outlet = outlet_cm
    src = LslMarkerSource(source_id=sid, labels_map={"CAP": "hand_top"}, timeout=HANG)
    assert src.names == ("CAP", "TIP2", "pillow") and src.stream_labels == ("hand_top", "TIP2", "pillow")
    assert src.rate_hz == 100.0 and src.kind == "markers"
    src.start()
    try:
        assert src.wait_connected(HANG)
        n = 50
        k = np.arange(n, dtype=float)
        sent = np.stack([np.stack([k, k * 0 + j, k / 2 + 1], axis=1) for j in range(3)], axis=1)   # (n, 3, 3) cm
        sent[3, 1] = 0.0                   # an occluded marker sent as (0, 0, 0)
        sent[5, 2, 0] = np.nan             # ... or as NaN
        stamps = pylsl.local_clock() + k / 100.0
        outlet.push_chunk(sent.reshape(n, 9).astype(np.float32), stamps.tolist())
        assert src.wait_samples(n, HANG)
        t, pts = src.buffer.latest(n)
    finally:
        src.stop()
    expect = sent * 10.0
    expect[3, 1] = np.nan
    expect[5, 2] = np.nan
    np.testing.assert_allclose(pts, expect, rtol=0, atol=1e-4)
    assert np.array_equal(np.isnan(pts), np.isnan(expect))
    tc = src.clock_offset_s
    assert np.isfinite(tc) and abs(tc) < 0.05            # one machine: the clocks agree (loopback round trip)
    np.testing.assert_allclose(t - stamps, tc, atol=1e-6)   # stamps + time_correction, nothing else
    assert src.state == "stopped"
    info = src.clock_info()
    assert info["source_id"] == sid and info["lsl_minus_source_s"] == 0.0 and info["stream_labels"][0] == "hand_top"


def test_stamps_are_mapped_onto_the_sources_clock(outlet_cm, monkeypatch):
    # where the LSL clock is not time.monotonic (Windows before Python 3.13), stamps are shifted onto it
    import handcal.devices.live.lsl_markers as lm

    fake = LslClockMap.measure(source_clock=time.monotonic, lsl_clock=lambda: time.monotonic() + 100.0)
    assert not fake.same_clock and fake.lsl_minus_source_s == pytest.approx(100.0, abs=1e-3)
    monkeypatch.setattr(lm, "clock_map", lambda: fake)
    sid, outlet = outlet_cm
    src = LslMarkerSource(source_id=sid, timeout=HANG)
    src.start()
    try:
        assert src.wait_connected(HANG)
        stamps = pylsl.local_clock() + np.arange(5) / 100.0
        outlet.push_chunk(np.ones((5, 9), np.float32), stamps.tolist())
        assert src.wait_samples(5, HANG)
        t, _ = src.buffer.latest(5)
    finally:
        src.stop()
    np.testing.assert_allclose(t, stamps + src.clock_offset_s - fake.lsl_minus_source_s, atol=1e-6)


def test_the_real_clocks_are_one_clock_on_this_machine():
    m = LslClockMap.measure()
    if sys.platform.startswith("linux"):
        assert m.same_clock and m.lsl_minus_source_s == 0.0     # both CLOCK_MONOTONIC
    assert abs(m.lsl_minus_source_s) < 1e6


def test_missing_and_ambiguous_streams_are_clear_errors(outlet_cm):
    sid, _ = outlet_cm
    name = f"handcal test markers {sid[-8:]}"
    with pytest.raises(LslStreamNotFound, match=rf"no LSL stream with name 'no such tracker' found within 0.5 s "
                                                rf"\(streams seen: .*'{name}'"):
        LslMarkerSource("no such tracker", timeout=0.5)
    twin = pylsl.StreamOutlet(marker_stream_info(name, ("a",), 100.0, _sid("twin")))
    _wait(lambda: len(pylsl.resolve_byprop("name", name, 2, 1.0)) >= 2, "both streams visible")
    with pytest.raises(InputError, match="2 streams have this name .*choose one by source_id"):
        LslMarkerSource(name, timeout=HANG, ambiguity_wait_s=HANG)   # returns as soon as it sees the second
    assert LslMarkerSource(name, source_id=sid, timeout=HANG).names == ("TIP2", "hand_top", "pillow")  # spec first
    del twin


# --------------------------------------------------------------- a whole take
def _make_session(folder):
    folder.mkdir(parents=True)
    doc = {"format": "handcal-session", "version": 1,
           "subject": {"id": "S01", "side": "right", "hand_length_mm": 190.0, "palm_width_mm": 85.0},
           "glove": {"model": "5DT Data Glove 14 Ultra", "sensors": []},
           "tracker": {"model": "LSL", "rate_hz": 60.0}, "trials": []}
    (folder / "session.json").write_text(json.dumps(doc))
    return folder


@pytest.fixture
def fake_tracker(tmp_path):
    sid = _sid("bridge")
    log = tmp_path / "sent.bin"
    with lsl_bridge(sid, log, "--name", "handcal test bridge", "--unit", "m", "--occlusion", "0.3",
                    "--rename", "CAP=hand_top", hang_s=HANG):
        yield sid, log


def test_a_recorded_take_from_an_lsl_bridge_is_what_the_bridge_sent(tmp_path, fake_tracker):
    from handcal.devices.files.c3d_io import read_c3d
    from handcal.devices.files.glove_csv import read_glove_csv
    from handcal.devices.live.recorder import TrialRecorder
    from handcal.devices.files.session_io import load_session
    from handcal.devices.simulator.live import SimulatedGlove

    sid, log = fake_tracker
    folder = _make_session(tmp_path / "session")
    markers = LslMarkerSource(source_id=sid, labels_map={"CAP": "hand_top"}, timeout=HANG)
    glove = SimulatedGlove(seed=3)
    markers.start()
    glove.start()
    try:
        assert markers.wait_connected(HANG) and markers.wait_samples(5, HANG) and glove.wait_samples(5, HANG)
        rec = TrialRecorder(folder, "lsl_take", "flexion", marker_source=markers, glove_source=glove)
        rec.start()
        _wait(lambda: rec.n_marker_frames >= 90 and rec.n_glove_samples >= 60, "90 frames recorded")
        trial = rec.stop()
        tc = markers.clock_offset_s
    finally:
        markers.stop()
        glove.stop()
    session = load_session(folder)
    info = session.extra["recordings"]["lsl_take"]
    m = read_c3d(folder / trial.markers)
    g = read_glove_csv(folder / trial.glove)
    assert m.labels == SPEC_LABELS and m.rate_hz == 60.0          # CAP came as hand_top, through the map
    assert info["markers_dropped_out_of_order"] == 0
    # the trial may start with empty frames, so that a glove sample that came first has time >= 0
    lead = int(np.argmax(~np.isnan(m.points).all(axis=(1, 2))))
    assert info["missing_frames"] == lead and lead <= 60 and np.isnan(m.points[:lead]).all()

    rows = np.frombuffer(log.read_bytes(), dtype="<f8")
    rows = rows[: rows.size // 64 * 64].reshape(-1, 64)
    t_sent = rows[:, 0] + tc                                       # on this side's clock
    sent_mm = rows[:, 1:].reshape(-1, 21, 3) * 1000.0              # metres -> mm
    origin = info["origin_source_clock_s"]
    t_frames = (origin + np.arange(m.n_frames) / m.rate_hz)[lead:]
    pts = m.points[lead:]
    idx = np.searchsorted(t_sent, t_frames - 0.25 / 60)
    assert np.all(np.abs(t_sent[idx] - t_frames) < 0.25 / 60)     # every frame is one the bridge sent, in order
    inside = (t_sent >= t_frames[0] - 1e-6) & (t_sent <= t_frames[-1] + 1e-6)
    assert inside.sum() == len(t_frames)                           # ... and none it sent in the take is missing
    np.testing.assert_allclose(pts, sent_mm[idx], rtol=0, atol=1e-3)
    assert np.array_equal(np.isnan(pts), np.isnan(sent_mm[idx]))
    assert np.isnan(pts).any()                                     # occlusions came through as gaps
    # the glove was recorded on the same clock: its samples fall in the take's span
    span = m.n_frames / m.rate_hz
    assert g.n_samples >= 60 and -1.0 < g.time_s[0] < 1.0 and span - 1.0 < g.time_s[-1] < span + 1.0


def test_a_stream_without_nominal_rate_gets_its_rate_measured_from_the_stamps():
    sid = _sid("irregular")
    outlet = pylsl.StreamOutlet(marker_stream_info("handcal test irregular", ("CAP",), 0.0, sid))
    stop = threading.Event()
    t0 = pylsl.local_clock()

    def pusher():                   # 120 Hz by the stamps, pushed in bursts at whatever pace the machine allows
        k = 0
        while not stop.is_set():
            outlet.push_chunk(np.ones((12, 3), np.float32), (t0 + (k + np.arange(12)) / 120.0).tolist())
            k += 12
            stop.wait(0.02)

    th = threading.Thread(target=pusher, daemon=True)
    th.start()
    try:
        (rec,) = _listed(sid, timeout=1.0)
        assert rec.rate_hz == 0.0 and "irregular rate" in rec.label
        src = LslMarkerSource(stream=rec, timeout=HANG)
        assert src.rate_hz == pytest.approx(120.0, rel=1e-6) and src.names == ("CAP",)
    finally:
        stop.set()
        th.join(HANG)


def test_a_bridge_that_goes_away_before_the_source_connects_leaves_it_disconnected():
    from handcal.devices.live.lsl_clock import lsl_errors

    timeout_error, lost_error = lsl_errors(pylsl)
    assert issubclass(timeout_error, RuntimeError) and issubclass(lost_error, RuntimeError)
    sid = _sid("gone")
    outlet = pylsl.StreamOutlet(marker_stream_info("handcal test gone", ("CAP",), 60.0, sid))
    src = LslMarkerSource(source_id=sid, timeout=1.0, auto_reconnect=False)
    del outlet
    src.start()
    assert src.wait(HANG)
    assert src.state == "disconnected" and "cannot connect to 'handcal test gone'" in src.status_text
    src.stop()
