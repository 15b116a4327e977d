"""Safety of a take (issue 21, point 3): Back during a take asks first; a take cut short by quitting is kept
as its step's take (marked interrupted), and the next start offers to continue that session, by default
and in the wizard's own words, and Next continues it.

The simulated subject's clock is stepped by hand (tests/helpers_sim_clock.py)."""
from __future__ import annotations

import pytest

pytest.importorskip("pytestqt")
from PySide6 import QtCore, QtWidgets  # noqa: E402

import handcal.app.pages.trial_page as trial_page  # noqa: E402
from tests.helpers_sim_clock import WAIT_MS, record_take, step  # noqa: E402
from tests.helpers_wizard import enter_subject, next_page, open_wizard, save_shot, shots_at_sizes  # noqa: E402
from tests.helpers_wizard import walk_to_trials  # noqa: E402


def _answer(w, attr, text, shot=None):
    """Answer the wizard's open question (`w.<attr>`: quit_box, back_box) with button `text` once it shows;
    shot: (name, tmp_path) to grab the question first."""
    seen = {}

    def click():
        box = getattr(w, attr)
        if box is None:
            QtCore.QTimer.singleShot(20, click)
            return
        seen["text"] = box.text() + "\n" + box.informativeText()
        if shot is not None:
            save_shot(box, *shot)
        next(b for b in box.buttons() if b.text() == text).click()
    QtCore.QTimer.singleShot(0, click)
    return seen


def _start_take(page, c, qtbot, seconds):
    page.record_btn.click() if not page.record_btn.isHidden() else page.redo_btn.click()
    step(c, trial_page.COUNTDOWN_S + 0.05)
    qtbot.waitUntil(lambda: c.takes.recording, timeout=WAIT_MS)
    step(c, seconds)
    qtbot.waitUntil(lambda: c.takes.recording_elapsed_s() >= seconds - 0.05, timeout=WAIT_MS)



def test_back_during_a_take_asks_first(qtbot, qapp, tmp_path):
    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"), duration_scale=0.6)
    c = w.controller
    try:
        walk_to_trials(w, qtbot)
        page = w.trial_pages["static"]
        back = w.button(QtWidgets.QWizard.BackButton)
        _start_take(page, c, qtbot, 1.0)
        seen = _answer(w, "back_box", "Keep recording", ("safety_back_question", tmp_path))
        back.click()                                   # one click: a question, not a stopped take
        assert "Stop the recording and go back?" in seen["text"] and "saved as this step's take" in seen["text"]
        assert w.currentPage() is page and c.takes.recording and not c.takes.recorded("static")
        seen = _answer(w, "back_box", "Keep recording")
        w.go_to_done_step("markers")                   # the step list's link asks too
        assert "Stop the recording" in seen["text"] and w.currentPage() is page and c.takes.recording
        step(c, 0.5)
        seen = _answer(w, "back_box", "Stop and go back")
        back.click()
        assert w.currentPage() is w.markers_page and not c.takes.recording
        assert c.takes.recorded("static")                    # the samples so far are this step's take
        assert c.takes.trials["static"].report is not None   # and the quality gate judged them
        seen = {}
        back.click()                                   # no take running: Back asks nothing
        assert w.currentPage() is w.glove_check_page and w.back_box is None
    finally:
        c.shutdown()


def test_quit_during_a_take_keeps_it_and_the_next_start_continues_the_session(qtbot, qapp, tmp_path):
    from handcal.devices.files.session_io import load_session

    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"), duration_scale=0.6)
    c = w.controller
    try:
        walk_to_trials(w, qtbot)
        record_take(w.trial_pages["static"], c, qtbot)
        next_page(w, qtbot)
        page = w.trial_pages["mcp_fe"]
        _start_take(page, c, qtbot, 2.0)
        folder = c.sessions.folder
        seen = _answer(w, "quit_box", "Quit", ("safety_quit_question", tmp_path))
        w.button(QtWidgets.QWizard.CancelButton).click()
        qtbot.waitUntil(lambda: not w.isVisible(), timeout=WAIT_MS)
        assert "the samples recorded so far are saved" in seen["text"]
    finally:
        c.shutdown()
    # what the box called saved is a real trial of the session, marked interrupted, not a discarded take
    session = load_session(folder)
    assert [t.name for t in session.trials] == ["static", "mcp_fe"]
    cut = session.trial("mcp_fe").extra["interrupted"]
    assert cut["recorded_s"] == pytest.approx(2.0, abs=0.1) and cut["suggested_s"] == pytest.approx(9.0)
    assert "mcp_fe" not in [d["name"] for d in session.extra.get("discarded_takes", ())]
    assert (folder / "mcp_fe.glove.csv").is_file() and (folder / "mcp_fe.c3d").is_file()

    # the next start: continuing is offered by default, in the wizard's words, and Next continues it
    w2 = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"), duration_scale=0.6)
    c2 = w2.controller
    try:
        enter_subject(w2)
        p = w2.subject_page
        assert not p.resume.isHidden() and p.resume.isChecked() and not p.start_new.isChecked()
        words = p.resume.text() + " " + p.resume_detail.text()
        assert "Static pose" in words and "Knuckles (MCP) (interrupted)" in words, words
        assert "mcp_fe" not in words and "static," not in words and folder.name not in p.resume.text(), words
        shots_at_sizes(w2, "safety_subject_resume", tmp_path)
        next_page(w2, qtbot)
        assert c2.sessions.folder == folder
        assert c2.takes.recorded("static") and c2.takes.trials["mcp_fe"].trial.name == "mcp_fe"
        mp = w2.trial_pages["mcp_fe"]
        mp._show_state()
        assert f"cut short after {cut['recorded_s']:.1f} s of 9 s" in mp.quality.text(), mp.quality.text()   # as recorded: 2.0 s give or take a poll
        assert "Too short" in mp.quality.text()        # the gate judges it: 2 s of a 9-s movement
        assert w2.step_mark("static") == "done" and w2.step_mark("mcp_fe") == "recorded"
    finally:
        c2.shutdown()


def test_start_new_session_instead(qtbot, qapp, tmp_path):
    """The other choice, said beside it: a new session folder; the interrupted one stays on disk."""
    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"), duration_scale=0.6)
    c = w.controller
    try:
        walk_to_trials(w, qtbot)
        record_take(w.trial_pages["static"], c, qtbot)
        first = c.sessions.folder
    finally:
        c.shutdown()
    w.close()
    w2 = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"), duration_scale=0.6)
    c2 = w2.controller
    try:
        enter_subject(w2)
        p = w2.subject_page
        assert p.resume.isChecked() and "1 recording kept: Static pose" in p.resume_detail.text()
        p.start_new.setChecked(True)
        next_page(w2, qtbot)
        assert c2.sessions.folder is None and not c2.takes.recorded("static")
        assert (first / "static.c3d").is_file()
    finally:
        c2.shutdown()
