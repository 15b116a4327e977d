"""The wizard a clinician can trust (issue 12): the glove check, live angles joint by joint, the quality gate's
duration, the review verdict, quitting safely, Space, the step list, and every page usable at 1024 x 700.

Simulated devices run unpaced on a clock the tests step (tests/helpers_sim_clock.py); the fake 5DT glove
(handcal.devices.live.fake_hid) runs the real USB back-end on scripted counts.
"""
from __future__ import annotations

import copy
import re
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("pytestqt")

from PySide6 import QtCore, QtWidgets  # noqa: E402

import handcal.app.pages.trial_page as trial_page  # noqa: E402
from handcal.app import sound  # noqa: E402
from tests.helpers_sim_clock import WAIT_MS, step  # noqa: E402
from tests.helpers_wizard import next_page, open_wizard, simulator_session, to_devices, walk_to_trials  # noqa: E402
from tests.helpers_wizard import open_review, save_shot  # noqa: E402

INTERNAL = ("_fe", "_abad", "_near", "_far", "thumb_index", "mcp_fe", "pip_dip")


def _fake_glove(dead=None, product_id=0x0000, monkeypatch=None):
    """A fake 5DT glove worn on the wizard's simulated hand (tests/helpers_fake_glove.py), at 4x the wall clock."""
    from tests.helpers_fake_glove import WornFakeGlove, fast_glove_clock
    fast_glove_clock(monkeypatch, 4.0)
    box = {}

    def movement():
        c = box.get("c")
        hand = c.devices.simulated_hand if c is not None else None
        return hand.movement_kind if hand is not None else "static"
    glove = WornFakeGlove(movement, dead=dead, product_id=product_id, rate_hz=300.0)
    glove.box = box
    return glove


def _through_devices_with_5dt(w, qtbot):
    c = w.controller
    dp = to_devices(w, qtbot, tracker="simulated", side="right")
    qtbot.waitUntil(dp.isComplete, timeout=WAIT_MS)
    assert c.devices.glove_choice == "5dt"
    next_page(w, qtbot)
    assert w.currentPage() is w.glove_check_page


# ----------------------------------------------------------------- 3. the glove check
def test_glove_check_names_a_dead_sensor_and_passes_only_when_the_operator_accepts_it(qtbot, qapp, tmp_path,
                                                                                      monkeypatch):
    from handcal.devices.live.fake_hid import FakeHidModule
    fake = _fake_glove(dead="middle_far", monkeypatch=monkeypatch)
    w = open_wizard(qtbot, qapp, tmp_path, simulate=None, hid_module=FakeHidModule([fake]))
    c = fake.box["c"] = w.controller
    nxt = w.button(QtWidgets.QWizard.NextButton)
    try:
        _through_devices_with_5dt(w, qtbot)
        page = w.glove_check_page
        qtbot.waitUntil(lambda: c.glove_checks.report is not None and any(
            s.state == "dead" for s in c.glove_checks.report.sensors), timeout=WAIT_MS)
        page.poll()
        dead = [s for s in c.glove_checks.report.sensors if s.state == "dead"]
        assert [s.sensor for s in dead] == ["middle_far"]
        text = page.status.text()
        assert "Middle finger middle-joint sensor: no response" in text, text
        assert not any(word in text for word in INTERNAL), text
        assert not page.isComplete() and not nxt.isEnabled()
        assert "right hand" in page.side.text()                      # the fake glove's product ID: right
        assert not page.accept_box.isHidden() and page.accept_list.count() == 1
        save_shot(w, "ui_glove_check_dead_sensor", tmp_path)
        item = page.accept_list.item(0)                              # the operator accepts it as broken
        item.setCheckState(QtCore.Qt.Checked)
        assert c.glove_checks.accepted_broken.keys() == {"middle_far"}
        qtbot.waitUntil(nxt.isEnabled, timeout=WAIT_MS)
        assert "1 accepted as broken" in page.status.text()
        record = c.glove_checks.record()
        assert record["passed"] and record["sensors"]["middle_far"]["state"] == "dead"
        assert record["accepted_broken"][0]["sensor"] == "middle_far"
        item = next(page.accept_list.item(i) for i in range(page.accept_list.count())   # the list may have been
                    if page.accept_list.item(i).data(QtCore.Qt.UserRole) == "middle_far")  # redrawn meanwhile
        item.setCheckState(QtCore.Qt.Unchecked)                      # taken back: blocked again
        assert not page.isComplete()
        with pytest.raises(Exception, match="no finding"):
            c.accept_broken_sensor("index_near")                    # a sensor that works cannot be "accepted"
    finally:
        c.shutdown()


def test_glove_check_refuses_a_glove_for_the_other_hand(qtbot, qapp, tmp_path, monkeypatch):
    from handcal.devices.live.fake_hid import FakeHidModule
    from handcal.devices.live.hid_5dt import PID_LEFT
    fake = _fake_glove(product_id=PID_LEFT, monkeypatch=monkeypatch)
    w = open_wizard(qtbot, qapp, tmp_path, simulate=None, hid_module=FakeHidModule([fake]))
    c = fake.box["c"] = w.controller
    try:
        _through_devices_with_5dt(w, qtbot)
        page = w.glove_check_page
        qtbot.waitUntil(lambda: c.glove_checks.report is not None and c.glove_checks.report.all_moved, timeout=WAIT_MS)
        page.poll()
        r = c.glove_checks.report
        assert r.side_ok is False and all(s.ok for s in r.sensors)   # every sensor fine, the hand wrong
        assert "This is a left glove, but the subject's right hand" in page.side.text()
        assert "left glove" in page.status.text() and page.accept_box.isHidden()   # nothing to accept
        assert not page.isComplete() and not w.button(QtWidgets.QWizard.NextButton).isEnabled()
        save_shot(w, "ui_glove_check_wrong_side", tmp_path)
    finally:
        c.shutdown()


# ----------------------------------------------------------------- 1, 2, 5: recording pages
def test_recording_pages_joint_by_joint_space_sounds_and_a_too_short_take(qtbot, qapp, tmp_path, monkeypatch):
    from handcal.calibration.vocabulary import ANGLE_SENSOR, MOVEMENT_ANGLES
    monkeypatch.setattr(sound, "played", [])
    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"), duration_scale=0.6)
    c = w.controller
    try:
        walk_to_trials(w, qtbot, side="right")
        page = w.trial_pages["static"]
        assert "No zero yet" in page.angles_note.text() or "provisional" in page.angles_note.text()
        # Space records (after the countdown) and the take ends by itself; a sound at start and stop
        w.activateWindow()
        qtbot.waitUntil(w.isActiveWindow, timeout=5000)
        _space(qtbot, w)
        assert page._countdown_end is not None
        step(c, trial_page.COUNTDOWN_S + 0.05)
        qtbot.waitUntil(lambda: c.takes.recording, timeout=WAIT_MS)
        step(c, page.step.duration_s + 0.05)
        qtbot.waitUntil(lambda: c.takes.recorded("static") and not c.takes.recording, timeout=WAIT_MS)
        assert sound.played == ["start", "stop"]
        assert c.takes.trials["static"].report.ok and page.progress.value() >= 990
        for _ in range(page.plots.angle_every):              # the frames not read yet (angles every 2nd poll)
            page.poll()
        raw, _ = page.plots.scatter_points("index_near")     # this take's frames only, not the 10-s window
        rate, dur = c.devices.tracker.rate_hz, page.step.duration_s
        assert 0.8 * rate * dur <= raw.size <= rate * (dur + 0.3), (raw.size, rate, dur)
        # the live angles rest on the static take now (worker thread, then one swap)
        assert c.live.wait(60)
        est = c.live.estimator()
        assert est.marker_set == "reference" and est.geometry.has_static
        page.poll()
        assert page.angles_note.text().startswith("Live angles: Zero: the static pose")
        assert "Joints from 1 take so far" in page.angles_note.text()
        assert w.step_mark("static") == "done" and "href='static'" not in w.steps.text()
        next_page(w, qtbot)
        # knuckle bending: its four joints, each with the sensor that measures it, and their scatters
        page = w.trial_pages["mcp_fe"]
        assert w.currentPage() is page
        plots = page.plots
        assert tuple(p.column for p in plots.joint_plots) == MOVEMENT_ANGLES["mcp_fe"]
        assert [p.sensor for p in plots.joint_plots] == [ANGLE_SENSOR[a] for a in MOVEMENT_ANGLES["mcp_fe"]]
        assert [p.plot.titleLabel.text for p in plots.joint_plots][0] == "Index knuckle (MCP) flexion"
        assert plots.scatters[0].plot.titleLabel.text == "Index knuckle sensor"
        assert "href='static'" in w.steps.text()                     # a done step is a link back
        # a take stopped after 1 s: too short, not "bend further", and the bar is not full
        _space(qtbot, w)
        step(c, trial_page.COUNTDOWN_S + 0.05)
        qtbot.waitUntil(lambda: c.takes.recording, timeout=WAIT_MS)
        step(c, 1.0)
        qtbot.waitUntil(lambda: c.takes.recording_elapsed_s() >= 0.95, timeout=WAIT_MS)
        page.poll()
        raw, ang = plots.scatter_points("index_near")                 # the curve forming, from this take
        assert raw.size >= 30 and np.isfinite(raw).all() and np.isfinite(ang).all()
        _space(qtbot, w)                                              # Space stops
        qtbot.waitUntil(lambda: c.takes.recorded("mcp_fe") and not c.takes.recording, timeout=WAIT_MS)
        st = c.takes.trials["mcp_fe"]
        text = page.quality.text()
        assert not st.report.ok and re.search(r"Too short: 1\.[01] s of the 9 s this movement needs", text), text
        assert "further" not in text and "bend" not in text.lower()
        assert 50 <= page.progress.value() <= 150                     # 1 s of 9: about 11 %
        assert not any(word in text for word in INTERNAL), text
        assert sound.played == ["start", "stop", "start", "stop"]
        save_shot(w, "ui_too_short_take", tmp_path)
        w.go_to_done_step("static")                                   # the step list's link: back
        assert w.currentPage() is w.trial_pages["static"]
        w.go_to_done_step("mcp_fe")                                   # and forward again over done steps
        assert w.currentPage() is page
    finally:
        c.shutdown()


def _space(qtbot, w):
    """Press Space as the operator would (wherever the focus is in the window, e.g. on Next)."""
    w.button(QtWidgets.QWizard.NextButton).setFocus()
    qtbot.keyClick(w.focusWidget() or w, QtCore.Qt.Key_Space)


# ----------------------------------------------------------------- 5. quitting safely
def _answer(w, qtbot, text):
    """Answer the Quit question with the button `text` as soon as it shows."""
    def click():
        box = w.quit_box
        if box is None:
            QtCore.QTimer.singleShot(20, click)
            return
        seen["text"] = box.text() + "\n" + box.informativeText()
        next(b for b in box.buttons() if b.text() == text).click()
    seen = {}
    QtCore.QTimer.singleShot(0, click)
    return seen


def test_esc_and_quit_ask_first_once_something_is_recorded_and_say_nothing_is_lost(qtbot, qapp, tmp_path):
    from PySide6 import QtGui
    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"), duration_scale=0.6)
    c = w.controller
    esc = QtGui.QKeyEvent(QtCore.QEvent.KeyPress, QtCore.Qt.Key_Escape, QtCore.Qt.NoModifier)
    try:
        assert c.quit_warning() is None                               # nothing recorded: no question
        walk_to_trials(w, qtbot, side="right")
        page = w.trial_pages["static"]
        page.record_btn.click()
        step(c, trial_page.COUNTDOWN_S + 0.05)
        qtbot.waitUntil(lambda: c.takes.recording, timeout=WAIT_MS)
        step(c, 1.0)
        seen = _answer(w, qtbot, "Keep working")                      # Esc during the recording
        QtWidgets.QApplication.sendEvent(w, esc)
        assert w.isVisible() and c.takes.recording
        assert "Stop the recording and quit?" in seen["text"] and "samples recorded so far are saved" in seen["text"]
        seen = _answer(w, qtbot, "Keep working")                      # the window's close button
        w.close()
        assert w.isVisible() and c.takes.recording and "Stop the recording" in seen["text"]
        step(c, page.step.duration_s)
        qtbot.waitUntil(lambda: c.takes.recorded("static") and not c.takes.recording, timeout=WAIT_MS)
        seen = _answer(w, qtbot, "Keep working")                      # Quit after the take
        w.button(QtWidgets.QWizard.CancelButton).click()
        assert w.isVisible() and "Nothing is lost" in seen["text"] and str(c.sessions.folder) in seen["text"]
        seen = _answer(w, qtbot, "Quit")
        QtWidgets.QApplication.sendEvent(w, esc)
        qtbot.waitUntil(lambda: not w.isVisible(), timeout=WAIT_MS)
        from handcal.devices.files.session_io import load_session
        assert [t.name for t in load_session(c.sessions.folder).trials] == ["static"]   # the take is on disk
    finally:
        c.shutdown()


# ----------------------------------------------------------------- 4. review with a verdict
@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    """A simulated session processed by the real pipeline (small: 0.3 of the protocol's durations)."""
    from handcal.calibration.pipeline import process_session
    folder = simulator_session(tmp_path_factory, "review", seed=1, duration_scale=0.3, occlusion=0.02,
                               validation_repeats=1)
    return folder, process_session(folder)


def test_review_shows_every_sensor_at_once_with_a_verdict_flags_and_the_redo(processed, qtbot, qapp, tmp_path):
    from handcal.calibration.checks.verdict import PAPER_TITLES, review_verdict
    from handcal.core.notices import Warnings
    folder, result = processed
    # one sensor used beyond its calibrated range, warnings from the run
    cal = copy.deepcopy(result.calibration)
    lo, hi = cal["sensors"]["index_near"]["raw_range"]
    cal["sensors"]["index_near"]["raw_range"] = [lo, lo + 0.4 * (hi - lo)]     # ~20 % of the validation past it
    notices = Warnings()
    notices.warn("flexion.c3d: index_dip_fe: NaN in 1.0 s (4 % of the trial): TIP2 missing", topic="angle")
    res = replace(result, calibration=cal, warnings=notices)
    w = open_wizard(qtbot, qapp, tmp_path)
    c = w.controller
    try:
        page = open_review(w, res)
        v = review_verdict(res)
        rows = page.overview_rows()
        assert len(rows) == 14 == len(v.sensors)
        words = {"green": "PASS", "amber": "CHECK", "red": "FAIL"}
        assert [(r[0], r[1]) for r in rows] == [(s.name, words[s.colour]) for s in v.sensors]
        assert all(not any(x in r[0] for x in INTERNAL) for r in rows)
        index = rows[[s.sensor for s in v.sensors].index("index_near")]
        assert index[0] == "Index knuckle sensor" and index[1] != "PASS"
        assert page.verdict.text().startswith(words[v.colour])
        # the redo proposal: the take that feeds the worst sensor, as a step of this wizard
        assert v.redo is not None and v.redo.kind != "static"
        assert page.redo_btn.text() == f"Redo: {c.takes.step(v.redo.kind).title}"
        # the per-sensor plot: the calibrated range shaded, the extrapolation said
        page.open_sensor_row([s.sensor for s in v.sensors].index("index_near"))
        assert page.main_tabs.currentIndex() == 1 and page.sensor.currentData() == "index_near"
        assert "Used beyond its calibrated range" in page.flags.text()
        import pyqtgraph as pg
        bands = [i for i in page.fit_plot.items if isinstance(i, pg.LinearRegionItem)]
        assert len(bands) == 1 and np.allclose(bands[0].getRegion(), (lo, lo + 0.4 * (hi - lo)))
        save_shot(page, "ui_review_extrapolated", tmp_path)
        # tables titled as in the paper, warnings listed
        titles = page.table_titles()
        caption = dict(titles)
        assert any(t.startswith("Table 4") for t, _ in titles)
        t4 = next(cap for t, cap in titles if t.startswith("Table 4"))
        assert t4 == PAPER_TITLES["table4"].format(method="reference")
        assert "Table 2. Lengths of finger segments" in next(cap for t, cap in titles if t.startswith("Table 2"))
        assert "Summary" in caption
        assert page.main_tabs.tabText(3) == "Warnings (1)"
        shown = page.warnings.item(0).text()
        assert "TIP2 missing" in shown and "Index DIP" in shown and "index_dip_fe" not in shown, shown
        page.main_tabs.setCurrentIndex(0)
        save_shot(w, "ui_review_overview", tmp_path)
    finally:
        c.shutdown()


def test_review_flags_a_curve_that_turns_back(processed, qtbot, qapp, tmp_path):
    from handcal.calibration.checks.verdict import review_verdict
    folder, result = processed
    v = review_verdict(result)
    hooked = [s for s in v.sensors if not s.monotonic]
    if not hooked:                                    # make one: a curve that turns back by ~6 deg
        plots = {k: dict(p) for k, p in result.sensor_plots.items()}
        ca = np.asarray(plots["ring_near"]["curve_angle"], float).copy()
        ca[-len(ca) // 4:] = ca[-len(ca) // 4] - np.linspace(0, 6, len(ca[-len(ca) // 4:]))
        plots["ring_near"]["curve_angle"] = ca
        cal = copy.deepcopy(result.calibration)
        cal["sensors"]["ring_near"]["model"] = {"type": "unknown"}       # the verdict reads the plotted curve
        result = replace(result, calibration=cal, sensor_plots=plots)
        v = review_verdict(result)
        hooked = [s for s in v.sensors if not s.monotonic]
    w = open_wizard(qtbot, qapp, tmp_path)
    try:
        page = open_review(w, result)
        page.open_sensor_row([s.sensor for s in v.sensors].index(hooked[0].sensor))
        assert "turns back" in page.flags.text() and "not monotonic" in page.flags.text()
        row = [s.sensor for s in v.sensors].index(hooked[0].sensor)
        assert page.overview_rows()[row][1] != "PASS"
    finally:
        w.controller.shutdown()


# ----------------------------------------------------------------- 5. every page at 1024 x 700
_CONTAINERS = (QtWidgets.QAbstractScrollArea, QtWidgets.QStackedWidget, QtWidgets.QTabWidget, QtWidgets.QSplitter,
               QtWidgets.QScrollBar, QtWidgets.QGroupBox, QtWidgets.QDialogButtonBox)


def _is_leaf(w) -> bool:
    """A widget that shows something itself (text, a field, a button, a drawing), not one that lays others out."""
    parent = w.parentWidget()
    return (w.layout() is None and not isinstance(w, _CONTAINERS)
            and not isinstance(parent, (QtWidgets.QAbstractScrollArea,      # a viewport, a corner widget
                                        QtWidgets.QComboBox)))              # an editable combo's own field


def clipped(root) -> list:
    """Visible widgets that do not fit: outside their parent; a leaf (label, field, button, drawing) smaller
    than it needs (minimumSizeHint, or heightForWidth for wrapped text), also inside a scroll area; a container
    smaller than its minimumSizeHint (inside a scroll area only its width: the content scrolls); tabs that do
    not fit their bar; a horizontal scroll bar, or content wider than a scroll area without one; a plot grid
    wider or taller than its view. A container's
    heightForWidth is its preferred height, not a minimum: its wrapped labels are checked themselves."""
    import pyqtgraph as pg
    out = []

    def in_scroll(w):
        p = w.parentWidget()
        while p is not None and p is not root:
            if isinstance(p, QtWidgets.QScrollArea):
                return True
            p = p.parentWidget()
        return False

    for w in [root] + root.findChildren(QtWidgets.QWidget):
        if not w.isVisible() or w.window() is not root.window() or isinstance(w, QtWidgets.QMenu):
            continue
        parent = w.parentWidget()
        name = f"{type(w).__name__}({w.objectName() or getattr(w, 'text', lambda: '')()!r:.40})"
        scrolled = in_scroll(w)
        if parent is not None and w is not root and not isinstance(parent, QtWidgets.QAbstractScrollArea):
            g, r = w.geometry(), parent.rect()
            if g.left() < -1 or g.right() > r.right() + 1 or (not scrolled and (g.top() < -1 or g.bottom() > r.bottom() + 1)):
                if not isinstance(parent.parentWidget(), QtWidgets.QAbstractScrollArea):
                    out.append(f"{name} outside its parent: {g} in {r}")
        hint = w.minimumSizeHint()
        if hint.isValid() and not isinstance(w, (QtWidgets.QAbstractScrollArea, QtWidgets.QScrollBar)) \
                and not isinstance(parent, QtWidgets.QComboBox):
            if w.width() + 1 < hint.width():
                out.append(f"{name} narrower than it needs: {w.width()} < {hint.width()}")
            leaf = _is_leaf(w)
            need = w.heightForWidth(w.width()) if leaf and w.hasHeightForWidth() else hint.height()
            if (leaf or not scrolled) and w.height() + 1 < need:
                out.append(f"{name} lower than it needs: {w.height()} < {need}")
        if isinstance(w, QtWidgets.QScrollArea) and w.widget() is not None and w.widget().isVisible() \
                and not w.horizontalScrollBar().isVisible() and w.widget().width() > w.viewport().width() + 1:
            out.append(f"{name}'s content cut at the right: {w.widget().width()} wide in {w.viewport().width()}")
        if isinstance(w, QtWidgets.QAbstractScrollArea) and w.horizontalScrollBar().isVisible() \
                and not isinstance(w, (QtWidgets.QTableView, QtWidgets.QPlainTextEdit, QtWidgets.QListView)):
            out.append(f"{name} scrolls sideways")
        if isinstance(w, QtWidgets.QTabBar):
            for i in range(w.count()):
                if not w.rect().contains(w.tabRect(i).adjusted(1, 1, -1, -1)):
                    out.append(f"tab {w.tabText(i)!r} does not fit its bar")
        if isinstance(w, pg.GraphicsView) and hasattr(w, "ci"):
            g, vp = w.ci.geometry(), w.viewport().rect()
            if g.width() > vp.width() + 1 or g.height() > vp.height() + 1:
                out.append(f"{name} plot grid {g.width():.0f}x{g.height():.0f} in a {vp.width()}x{vp.height()} view")
    return out


def test_every_page_fits_1024_by_700_with_no_widget_clipped(processed, qtbot, qapp, tmp_path):
    from handcal.calibration.checks.trial_quality import QualityReport
    from handcal.core.records import Trial
    from tests.test_app_fakes import FakeStream
    folder, result = processed
    w = open_wizard(qtbot, qapp, tmp_path)
    c = w.controller
    c.devices._simulation = (FakeStream("markers", speed=1.0), FakeStream("glove", rate_hz=75.0))
    c.set_subject("S01", "right", 190, 85)
    c.devices.set_glove("simulated")
    c.devices.set_tracker("simulated")
    w.resize(1024, 700)
    qtbot.waitUntil(lambda: w.size() == QtCore.QSize(1024, 700), timeout=WAIT_MS)   # not forced larger
    problems = {}

    def check(key, prepare=None, name=None):
        w.setStartId(w.page_ids[key])
        w.restart()
        if prepare is not None:
            prepare()
        w.resize(1024, 700)
        for _ in range(3):
            qapp.processEvents()
        w.currentPage().poll()
        qapp.processEvents()
        found = clipped(w)
        if found:
            problems[name or key] = found
        save_shot(w, f"ui_1024_{name or key}", tmp_path)

    for key in ("subject", "devices", "glove_check", "markers"):
        check(key)

    def failed_take(name, files=False):
        def prepare():
            st = c.takes.trials[name]
            st.trial = Trial(f"{name}_2", st.step.kind, None if files else f"{name}_2.c3d", f"{name}_2.glove.csv")
            st.report = QualityReport(False, (
                "Redo: too short: 1.0 s of the 15 s this movement needs. Record until the progress bar is full "
                "(at least 8 s).", "Redo: marker(s) PIP3 (35% missing), TIP3 (28% missing) were hidden too often; "
                "turn the hand so the cameras see them."), {"duration_s": 1.0})
            st.problems = ("the tracker sent nothing for the first 2.3 s of the take",)
            w.currentPage()._show_state()
        return prepare
    for name in c.takes.trials:
        check(name)
    check("flexion", failed_take("flexion"))

    def labels_problem():                  # files mode: a take whose marker file's labels do not map
        st = c.takes.trials["static"]
        st.trial = Trial("static", "static", None, "static.glove.csv")
        st.marker_path = str(tmp_path / "lab" / "a lab export with a long name, take 01.csv")
        st.labels_problem = (f"{st.marker_path}: marker labels CAP, MCP2, MCP3, MCP4, MCP5 not in the file "
                             "(its labels: R_Index_PIP, R_Index_DIP, ...); map them in the label table")
        st.marker_notes = ("the file's markers look like a left hand (the subject's is right): a mirrored "
                           "export? Check the side in the lab's software.",)
        w.currentPage()._show_state()
    c.devices.set_tracker("files")
    assert c.devices.files_mode and c.takes.trials["static"].trial is None
    check("static", lambda: w.currentPage()._show_state(), name="files static before")
    assert not w.trial_pages["static"].files_box.note.isHidden()
    check("static", labels_problem, name="files static")
    assert not w.trial_pages["static"].files_box.fix_labels_btn.isHidden()
    c.devices.set_tracker("simulated")
    c.processing.state.result, c.processing.state.stale = result, False
    c.sessions.folder = folder
    check("processing")
    check("review")
    for i in range(w.review_page.main_tabs.count()):
        w.review_page.main_tabs.setCurrentIndex(i)
        qapp.processEvents()
        found = clipped(w)
        if found:
            problems[f"review tab {i}"] = found
    c.processing.state.exported = (folder / "calibration.json", folder / "report.html")
    check("export")
    c.shutdown()
    assert not problems, "\n".join(f"{k}: {v}" for k, v in problems.items())
