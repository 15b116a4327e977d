"""Wizard pages on synthetic sources: subject validation, device status, marker gate, worker, review."""
from __future__ import annotations

import os
from dataclasses import replace
import threading
import time

import numpy as np
import pytest

pytest.importorskip("pytestqt")

from PySide6 import QtWidgets  # noqa: E402

from handcal.app.style import apply_style  # noqa: E402
from tests.helpers_sim_clock import WAIT_MS  # noqa: E402
from tests.helpers_wizard import save_shot  # noqa: E402
from tests.test_app_fakes import FakeStream, fake_result  # noqa: E402


@pytest.fixture
def wizard(qtbot, tmp_path, qapp):
    from handcal.app.main import build_wizard
    apply_style(qapp)
    w = build_wizard(simulate=True, data_root=tmp_path / "data", glove_enumerator=lambda: [])
    markers, glove = FakeStream("markers", speed=1.0), FakeStream("glove", rate_hz=75.0, speed=8.0)
    markers.partner = glove                  # one hand: the glove does what the tracker's subject is asked
    w.controller.devices._simulation = (markers, glove)
    qtbot.addWidget(w, before_close_func=lambda w: w.controller.shutdown())   # closing then asks nothing
    w.show()
    yield w
    w.controller.shutdown()


def _fill_subject(w, sid="S01", length="190", width="85"):
    p = w.subject_page
    p.id_edit.setEditText(sid)
    p.length_edit.setText(length)
    p.width_edit.setText(width)


@pytest.mark.parametrize("sid,length,width,field,words", [
    ("", "190", "85", "id", "Required"),
    ("bad id/x", "190", "85", "id", "no spaces"),
    ("S01", "abc", "85", "hand_length_mm", "number"),
    ("S01", "190", "", "palm_width_mm", "Required"),
    ("S01", "19", "85", "hand_length_mm", "outside"),
    ("S01", "190", "400", "palm_width_mm", "outside"),
    ("S01", "120", "121", "palm_width_mm", "smaller"),
])
def test_subject_page_refuses_bad_input_beside_the_field(wizard, sid, length, width, field, words, tmp_path):
    _fill_subject(wizard, sid, length, width)
    wizard.next()
    assert wizard.currentPage() is wizard.subject_page
    errors = wizard.subject_page.errors_text()
    assert list(errors) == [field] and words in errors[field]
    assert wizard.controller.sessions.subject is None
    assert not (tmp_path / "data").exists() or not wizard.controller.sessions.known_subjects()
    if field == "hand_length_mm" and words == "number":
        save_shot(wizard, "subject_bad_input", tmp_path)


def test_existing_subject_loads_and_devices_show_simulated(wizard, qtbot, tmp_path):
    wizard.controller.sessions.data.save_subject(__import__("handcal.core.records", fromlist=["Subject"]).Subject(
        "P7", "left", 201.0, 88.0))
    wizard.subject_page.on_enter()
    wizard.subject_page.id_edit.setEditText("P7")
    assert wizard.subject_page.left.isChecked()
    assert wizard.subject_page.length_edit.text() == "201"
    assert "Existing subject" in wizard.subject_page.info.text()
    wizard.next()
    assert wizard.currentPage() is wizard.devices_page
    qtbot.waitUntil(wizard.devices_page.isComplete, timeout=WAIT_MS)
    qtbot.waitUntil(lambda: "Hz measured" in wizard.devices_page.glove_box.rate.text(), timeout=WAIT_MS)
    assert "SIMULATED" in wizard.devices_page.glove_box.status.text()
    assert wizard.banner.isVisible() and "SIMULATED" in wizard.windowTitle()
    save_shot(wizard, "devices", tmp_path)
    # reconnect keeps the page working
    wizard.devices_page.glove_box.reconnect.click()
    qtbot.waitUntil(wizard.devices_page.isComplete, timeout=WAIT_MS)


def test_markers_page_gates_on_every_required_marker(wizard, qtbot, tmp_path):
    c = wizard.controller
    tracker = c.devices._simulation[0]
    tracker.hidden = {"TIP1", "PIP3"}
    _fill_subject(wizard)
    wizard.next()
    qtbot.waitUntil(wizard.devices_page.isComplete, timeout=WAIT_MS)
    wizard.next()
    assert wizard.currentPage() is wizard.glove_check_page       # every fake sensor swings 600 counts
    qtbot.waitUntil(wizard.glove_check_page.isComplete, timeout=WAIT_MS)
    wizard.next()
    page = wizard.markers_page
    assert wizard.currentPage() is page
    assert tracker.movement == "static"
    qtbot.wait(300)
    assert not page.isComplete()
    assert "PIP3" in page.status.text() and "TIP1" in page.status.text()
    assert not wizard.button(QtWidgets.QWizard.NextButton).isEnabled()
    save_shot(wizard, "markers_missing", tmp_path)
    page.reduced.setChecked(True)           # the IK set needs TIP1 but not PIP3
    qtbot.wait(100)
    assert "PIP3" not in page.status.text() and "TIP1" in page.status.text()
    tracker.hidden = set()
    qtbot.waitUntil(page.isComplete, timeout=WAIT_MS)
    qtbot.waitUntil(lambda: wizard.button(QtWidgets.QWizard.NextButton).isEnabled(), timeout=WAIT_MS)
    save_shot(wizard, "markers_ok", tmp_path)
    wizard.back()                            # Back always works and keeps the choices
    assert wizard.currentPage() is wizard.glove_check_page and wizard.glove_check_page.isComplete()
    wizard.back()
    assert wizard.currentPage() is wizard.devices_page
    wizard.next()
    wizard.next()                            # the glove check stays passed for the same glove
    assert wizard.currentPage() is page
    assert c.marker_set == "ik" and page.reduced.isChecked()


def test_worker_catches_the_cancelled_class_not_its_name(qtbot, qapp):
    from handcal.app.worker import ProcessWorker
    from handcal.core.progress import Cancelled

    def cancelled_by_backend(progress, cancel):
        raise Cancelled()

    w = ProcessWorker(cancelled_by_backend)
    with qtbot.waitSignal(w.cancelled, timeout=WAIT_MS):
        w.start()
    w.wait()

    class Other(Exception):
        pass
    Other.__name__ = "Cancelled"          # only the name alike: a failure, not a cancellation

    def fails(progress, cancel):
        raise Other("boom")

    w2 = ProcessWorker(fails)
    with qtbot.waitSignal(w2.failed, timeout=WAIT_MS) as blocker:
        w2.start()
    w2.wait()
    assert "boom" in blocker.args[0]


def test_worker_reports_progress_and_cancels_without_blocking(qtbot, qapp):
    from handcal.app.worker import ProcessWorker

    from handcal.core.progress import check_cancel

    seen_threads = []

    def slow(progress, cancel):
        seen_threads.append(threading.current_thread())
        for i in range(200):
            check_cancel(cancel)
            progress(i / 200, f"step {i}")
            time.sleep(0.01)
        return "done"

    w = ProcessWorker(slow)
    got = []
    w.progressed.connect(lambda f, m: got.append((f, m, threading.current_thread())))
    with qtbot.waitSignal(w.cancelled, timeout=WAIT_MS):
        w.start()
        qtbot.waitUntil(lambda: len(got) > 3, timeout=WAIT_MS)
        w.cancel()
    assert seen_threads[0] is not threading.main_thread()
    assert all(th is threading.main_thread() for _, _, th in got)     # signals arrive on the GUI thread
    w2 = ProcessWorker(lambda progress, cancel: 42)
    with qtbot.waitSignal(w2.succeeded, timeout=WAIT_MS) as blocker:
        w2.start()
    assert blocker.args == [42]
    w3 = ProcessWorker(lambda progress, cancel: 1 / 0)
    with qtbot.waitSignal(w3.failed, timeout=WAIT_MS) as blocker:
        w3.start()
    assert "ZeroDivisionError" in blocker.args[0]
    for x in (w, w2, w3):
        x.wait(2000)


def test_processing_and_review_pages_with_a_fake_result(wizard, qtbot, tmp_path, monkeypatch):
    c = wizard.controller
    res = fake_result()

    def fake_run(progress, cancel):
        for i in range(5):
            progress(i / 5, f"stage {i}")
            time.sleep(0.02)
        c.processing.state.result, c.processing.state.stale = res, False
        return res
    monkeypatch.setattr(c.processing, "run", fake_run)
    page = wizard.processing_page
    page.on_enter()
    qtbot.waitUntil(page.isComplete, timeout=WAIT_MS)
    assert "Done" in page.message.text() and "index" in page.summary.toPlainText()
    save_shot(page, "processing_fake", tmp_path)
    review = wizard.review_page
    review.on_enter()
    assert review.sensor.count() == 3
    assert review.tables.count() == 2 and "33 ms" in review.lag.text()
    curves = review.fit_plot.listDataItems()
    assert len(curves) == 3
    x, y = curves[2].getData()
    np.testing.assert_allclose(y, res.sensor_plots[review.sensor.currentData()]["curve_angle"])
    assert review.sensor.currentText() == "Thumb base sensor"      # plain names, the code is the item's data
    review.resize(1100, 700)
    save_shot(review, "review_fake", tmp_path)
    # marker files imported: the page shows the range of the per-take offsets, not the session lag
    res = replace(res, calibration={"format": "x", "lag": {"take_offsets_s": {"static": 0.04, "mcp_fe": 0.21,
                                                                           "abad": -0.05}}})
    c.processing.state.result = res
    review.on_enter()
    assert "offset per take" in review.lag.text() and "-50 to 210 ms" in review.lag.text()


def test_no_opengl_offscreen_and_lazy_plots(wizard):
    from handcal.app.gl_view import gl_available
    if os.environ.get("QT_QPA_PLATFORM") == "offscreen":
        assert gl_available() is False
        assert all(p.tabs.count() == 1 for p in wizard.trial_pages.values())   # no 3-D tab, no GL made
    assert all(p.plots is None for p in wizard.trial_pages.values())           # plots made on first show
    assert "pyqtgraph.opengl" not in __import__("sys").modules or gl_available()


def test_replay_of_a_recorded_session_drives_both_streams(wizard, qtbot, tmp_path):
    from handcal.devices.simulator.session import simulate_session
    rec = tmp_path / "recorded"
    simulate_session(rec, seed=3, duration_scale=0.1, validation_repeats=1, occlusion=0.0)
    c = wizard.controller
    _fill_subject(wizard)
    wizard.next()
    box = wizard.devices_page.glove_box
    box.folder.setText(str(rec))
    box.buttons["replay"].setChecked(True)
    qtbot.waitUntil(wizard.devices_page.isComplete, timeout=WAIT_MS)
    assert c.devices.glove_choice == c.devices.tracker_choice == "replay"
    assert wizard.devices_page.tracker_box.buttons["replay"].isChecked()
    assert "replay of static" in c.devices.tracker.description
    c.devices.set_movement("abad")                               # the replay follows the page's trial kind
    assert "replay of abad" in c.devices.tracker.description and "replay of abad" in c.devices.glove.description
    qtbot.waitUntil(wizard.devices_page.isComplete, timeout=WAIT_MS)
    wizard.devices_page.tracker_box.buttons["simulated"].setChecked(True)   # back to the simulator
    qtbot.waitUntil(lambda: c.devices.tracker_choice == "simulated" and c.devices.glove_choice == "simulated",
                    timeout=WAIT_MS)
    box.folder.setText(str(tmp_path / "nothing-here"))
    box.buttons["replay"].setChecked(True)
    assert "session.json" in box.message.text()          # a bad folder is said beside the choice


def test_data_folder_can_be_changed_on_the_subject_page(wizard, tmp_path):
    from handcal.core.records import Subject
    from handcal.devices.files.storage import DataFolder

    other = tmp_path / "other_lab_folder"
    DataFolder(other).save_subject(Subject("Q9", "right", 195.0, 86.0))
    page = wizard.subject_page
    page.on_enter()
    assert "Q9" not in wizard.controller.sessions.known_subjects()
    page.set_data_folder(other)
    assert str(other) in page.folder_label.text()
    assert [page.id_edit.itemText(i) for i in range(page.id_edit.count())] == ["Q9"]
    page.id_edit.setEditText("Q9")
    assert page.length_edit.text() == "195" and "Existing subject" in page.info.text()
