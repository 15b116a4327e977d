"""The wizard's LSL tracker source through a whole take, on real liblsl outlets and inlets (kept on 127.0.0.1
by tests/lsl_loopback.cfg, which tests/conftest.py sets).

A fake tracker bridge (the simulator's tracker published as an LSL outlet by `handcal.devices.live.lsl_fake_tracker` in a
child process, in metres, with two markers under other labels) is found on the Devices page, opened, its
labels mapped in the mapping table, checked on the markers page and recorded on the static page; the C3D
read back is what the child sent, frame for frame, on the glove's clock. The bridge runs in real time, so
the simulated glove does too (speed 1); every wait is a hang guard that ends as soon as its condition holds.
"""
from __future__ import annotations

import os
import sys
import uuid

import numpy as np
import pytest

pylsl = pytest.importorskip("pylsl")
pytest.importorskip("pytestqt")

from PySide6 import QtWidgets  # noqa: E402

import handcal.app.pages.trial_page as trial_page  # noqa: E402
from tests.helpers_lsl import fake_tracker, lsl_bridge  # noqa: E402
from tests.helpers_sim_clock import WAIT_MS, pass_glove_check  # noqa: E402
from tests.helpers_wizard import next_page, open_wizard, to_devices  # noqa: E402
from tests.helpers_wizard import save_shot, use_lsl_stream  # noqa: E402

HANG_S = 60.0


@pytest.fixture
def bridge(tmp_path):
    sid = f"handcal-test-wizard-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    log = tmp_path / "sent.bin"
    with lsl_bridge(sid, log, "--name", "lab hand markers", "--unit", "m", "--occlusion", "0.02",
                    "--movement", "static", "--rename", "CAP=hand_top", "--rename", "PIP2=R_Index_PIP",
                    hang_s=HANG_S):
        yield sid, log


def test_lsl_stream_drives_the_wizard_through_a_recorded_take(qtbot, qapp, tmp_path, bridge, monkeypatch):
    from handcal.devices.files.c3d_io import read_c3d
    from handcal.devices.files.glove_csv import read_glove_csv
    from handcal.hand_model.marker_labels import SPEC_LABELS
    from handcal.devices.files.session_io import load_session

    sid, log = bridge
    monkeypatch.setattr(trial_page, "COUNTDOWN_S", 0.3)
    w = open_wizard(qtbot, qapp, tmp_path, speed=1.0, duration_scale=0.3)      # the static take: 1.5 s
    c = w.controller
    try:
        dp = to_devices(w, qtbot)
        qtbot.waitUntil(dp.isComplete, timeout=WAIT_MS)                    # the simulator first
        # the LSL tracker: the search runs in a worker and lists the bridge
        dp.tracker_box.buttons["lsl"].setChecked(True)
        assert c.devices.lsl_mode and c.devices.tracker is None and not dp.isComplete() and dp.lsl.isVisible()
        qtbot.waitUntil(lambda: not dp.lsl_busy, timeout=WAIT_MS)
        assert dp.select_stream(sid), [s.source_id for s in dp.streams]
        rec = dp.selected_stream()
        assert (rec.name, rec.type, rec.channel_count, rec.rate_hz) == ("lab hand markers", "MoCap", 63, 60.0)
        row = dp.lsl.table.currentRow()
        assert [dp.lsl.table.item(row, k).text() for k in range(5)] == [
            "lab hand markers", "MoCap", "21 (63 ch)", "60 Hz", rec.host]
        dp.use_selected_stream()
        qtbot.waitUntil(lambda: c.devices.tracker is not None and c.devices.tracker.state == "running", timeout=WAIT_MS)
        assert "hand_top" in c.devices.tracker.names and "CAP" not in c.devices.tracker.names
        qtbot.waitUntil(lambda: "CAP, PIP2" in dp.lsl.labels.text(), timeout=WAIT_MS)
        # the mapping table on the stream's labels: the words suggest PIP2, CAP is chosen by hand
        dlg = dp.open_lsl_label_map()
        assert dlg.choice("R_Index_PIP") == "PIP2" and dlg.choice("hand_top") is None
        assert dlg.choice("MCP3") == "MCP3" and "needs CAP" in dlg.summary.text()
        dlg.set_choice("hand_top", "CAP")
        assert dlg.use_btn.isEnabled() and "21 of handcal's 21" in dlg.summary.text()
        save_shot(dlg, "lsl_label_map", tmp_path)
        dlg.use_btn.click()
        assert c.devices.lsl_label_map() == {"CAP": "hand_top", "PIP2": "R_Index_PIP"}
        qtbot.waitUntil(lambda: c.devices.tracker is not None and c.devices.tracker.names == SPEC_LABELS
                        and c.devices.tracker.state == "running", timeout=WAIT_MS)  # reopened with the map
        qtbot.waitUntil(lambda: "all 21" in dp.lsl.labels.text() and " ms (jitter " in dp.lsl.clock.text()
                        and "Hz measured" in dp.tracker_box.rate.text(), timeout=WAIT_MS)
        assert "same clock" in dp.lsl.clock.text() and "running" in dp.tracker_box.status.text()
        assert w.banner.text().endswith("simulated glove, real tracker")
        dp.poll()
        QtWidgets.QApplication.processEvents()
        save_shot(w, "lsl_02_devices", tmp_path)
        w.resize(1024, 700)
        QtWidgets.QApplication.processEvents()
        save_shot(w, "lsl_02_devices_1024", tmp_path)
        w.resize(1280, 800)
        next_page(w, qtbot)
        pass_glove_check(w, qtbot, stepped=False)       # the simulated glove makes fists, then spreads
        next_page(w, qtbot)
        # the markers page checks the stream's markers live, as with the simulator
        qtbot.waitUntil(w.markers_page.isComplete, timeout=WAIT_MS)
        w.markers_page.poll()
        QtWidgets.QApplication.processEvents()
        save_shot(w, "lsl_03_markers", tmp_path)
        next_page(w, qtbot)
        page = w.trial_pages["static"]
        assert w.currentPage() is page
        page.record_btn.click()
        qtbot.waitUntil(lambda: c.takes.recording, timeout=WAIT_MS)
        qtbot.waitUntil(lambda: not c.takes.recording and c.takes.trials["static"].trial is not None, timeout=WAIT_MS)
        st = c.takes.trials["static"]
        assert st.report is not None and st.problems == (), (st.error, st.problems)
        # the live marker-angle plot ran on the stream's frames, as with the simulator
        a = page.plots.angles                              # the joint plots' rolling angles
        assert a is not None and a.n > 30 and np.isfinite(a.y[-a.n:]).any()
        tc = c.devices.tracker.clock_offset_s
        QtWidgets.QApplication.processEvents()
        save_shot(w, "lsl_04_static", tmp_path)
    finally:
        c.shutdown()

    session = load_session(c.sessions.folder)
    info = session.extra["recordings"][st.trial.name]
    wiz = session.extra["wizard"]
    assert wiz["tracker_source"] == "lsl" and wiz["lsl_stream"]["source_id"] == sid
    assert wiz["lsl_label_map"] == {"CAP": "hand_top", "PIP2": "R_Index_PIP"}
    assert "LSL lab hand markers" in session.tracker.model and session.tracker.rate_hz == 60.0
    lsl = info["lsl"]
    assert lsl["source_id"] == sid and lsl["stream_labels"][0] == "hand_top"
    assert info["lsl_minus_source_s"] == lsl["lsl_minus_source_s"]
    if sys.platform.startswith("linux"):
        assert info["lsl_minus_source_s"] == 0.0                        # both CLOCK_MONOTONIC
    assert lsl["lsl_time_origin_s"] == pytest.approx(info["origin_source_clock_s"] + info["lsl_minus_source_s"])
    assert abs(lsl["clock_offset_s"]) < 0.05

    m = read_c3d(c.sessions.folder / st.trial.markers)
    g = read_glove_csv(c.sessions.folder / st.trial.glove)
    assert m.labels == SPEC_LABELS and m.rate_hz == 60.0 and m.n_frames >= 60
    rows = np.frombuffer(log.read_bytes(), dtype="<f8")
    rows = rows[: rows.size // 64 * 64].reshape(-1, 64)
    t_sent = rows[:, 0] + tc                                  # the bridge's stamps on this side's LSL clock
    half = 0.25 / 60                                          # (tc is re-measured every second: microseconds)
    sent_mm = rows[:, 1:].reshape(-1, 21, 3) * 1000.0         # metres -> mm, in the bridge's label order
    origin = lsl["lsl_time_origin_s"]
    lead = int(np.argmax(~np.isnan(m.points).all(axis=(1, 2))))
    t_frames = origin + np.arange(m.n_frames)[lead:] / m.rate_hz
    pts = m.points[lead:]
    idx = np.clip(np.searchsorted(t_sent, t_frames - half), 0, len(t_sent) - 1)
    assert np.all(np.abs(t_sent[idx] - t_frames) < half)          # every frame is one the bridge sent ...
    inside = (t_sent >= t_frames[0] - half) & (t_sent <= t_frames[-1] + half)
    assert inside.sum() == len(t_frames)                          # ... and none it sent in the take is missing
    np.testing.assert_allclose(pts, sent_mm[idx], rtol=0, atol=1e-3)
    assert np.array_equal(np.isnan(pts), np.isnan(sent_mm[idx]))  # occlusions arrive as gaps, nothing filled
    # the glove was recorded on the same (LSL-corrected) clock: its samples lie inside the take's span
    t_glove = g.time_s + origin
    period = 1.0 / 75.0
    assert g.n_samples >= 60
    assert t_frames[0] - 3 * period <= t_glove[0] and t_glove[-1] <= t_frames[-1] + 3 * period


def test_default_marker_names_send_the_operator_to_the_label_map(qtbot, qapp, tmp_path):
    # PhaseSpace with no names typed into its bridge: Marker0, Marker1, ... (and its _Conf, rigid body, TriggerTTL)
    sid = f"handcal-test-phasespace-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    with fake_tracker(sid, "--bridge", "phasespace", "--default-names", ready_s=HANG_S):
        w = open_wizard(qtbot, qapp, tmp_path, speed=1.0, duration_scale=0.3)
        c = w.controller
        try:
            dp = use_lsl_stream(w, qtbot, sid)
            qtbot.waitUntil(lambda: "default names (Marker0, Marker1" in dp.lsl.notes.text(), timeout=WAIT_MS)
            assert "Map labels" in dp.lsl.notes.text() and "not in the stream" in dp.lsl.labels.text()
            assert "9 channels that are not marker positions are set aside" in dp.lsl.notes.text()
            dp.poll()
            QtWidgets.QApplication.processEvents()
            save_shot(w, "lsl_default_names", tmp_path)
            w.resize(1024, 700)
            QtWidgets.QApplication.processEvents()
            save_shot(w, "lsl_default_names_1024", tmp_path)
        finally:
            c.shutdown()
