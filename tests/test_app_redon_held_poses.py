"""The protocol's held poses as the operator's choice on the Subject page (docs/redon.md, docs/wizard.md): the box
rebuilds the controller's steps (the side panel lists them, the pages count them, Next passes over them when left
out), session.json keeps the choice, and continuing the interrupted session keeps it."""
from __future__ import annotations

import pytest

pytest.importorskip("pytestqt")

from PySide6 import QtWidgets  # noqa: E402

from tests.helpers_sim_clock import step  # noqa: E402
from tests.helpers_wizard import enter_subject, next_page, open_wizard, run_paused, save_shot  # noqa: E402


def _wizard_record(c):
    from handcal.devices.files.session_io import load_session
    return load_session(c.sessions.folder).extra["wizard"]


def test_the_box_changes_the_protocol_and_is_kept_on_resume(qtbot, qapp, tmp_path):
    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"))
    c = w.controller
    page = w.subject_page
    try:
        enter_subject(w)
        assert not page.held_box.isChecked() and not c.held_poses          # a new subject: off by default
        assert "fist" not in [s.name for s in c.steps] and "Fist" not in w.steps.text()
        assert "fist" not in w.trial_pages and "fist" not in w.page_ids       # no page: Next passes over it
        n_plain = len(c.steps)
        for size, tag in (((1024, 700), "1024"), ((1280, 800), "1280")):
            w.resize(*size)
            QtWidgets.QApplication.processEvents()
            save_shot(w, f"subject_held_poses_{tag}", tmp_path)
        page.held_box.setChecked(True)                                    # the steps follow the tick at once
        assert c.held_poses and "fist" in w.trial_pages
        w.refresh_steps()
        assert "Fist (optional)" in w.steps.text()
        next_page(w, qtbot)                                               # Subject -> Devices
        assert c.held_poses and [s.name for s in c.steps if s.optional] == ["fist", "grasp_cylinder"]
        assert len(c.steps) == n_plain + 2
        w.refresh_steps()
        assert "Fist (optional)" in w.steps.text() and "Bottle (optional)" in w.steps.text()
        assert w.trial_pages["static"].title() == f"Recording 1 of {n_plain + 2}: Static pose"
        assert w.trial_pages["fist"].title().startswith(f"Recording 8 of {n_plain + 2}: ")
        keys = list(w.page_ids)
        assert keys.index("flexion") + 1 == keys.index("fist") and keys.index("grasp_cylinder") + 1 == keys.index(
            "flexion_v1")
        run_paused(w, qtbot)
        c.start_recording("static")                                       # one take: the session is resumable
        step(c, 3.0)
        c.stop_recording()
        assert _wizard_record(c)["held_poses"] is True
        folder = c.sessions.folder
        # Back to the Subject page: the box off -> the held poses leave the protocol, session.json says so
        w.back()
        assert w.currentPage() is page
        page.held_box.setChecked(False)
        next_page(w, qtbot)
        assert not c.held_poses and "fist" not in [s.name for s in c.steps] and c.takes.recorded("static")
        assert _wizard_record(c)["held_poses"] is False
        w.refresh_steps()
        assert "Fist" not in w.steps.text() and "fist" not in w.trial_pages
        w.back()
        page.held_box.setChecked(True)                                    # and on again, for the resume below
        next_page(w, qtbot)
        assert _wizard_record(c)["held_poses"] is True
    finally:
        c.shutdown()
        w.close()

    # a new run, the same data folder: continuing the interrupted session presets the box and keeps the choice
    w2 = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"))
    c2 = w2.controller
    try:
        page2 = w2.subject_page
        enter_subject(w2)
        assert not page2.resume.isHidden() and page2.resume.isChecked()
        assert page2.held_box.isChecked() and "as in the interrupted session" in page2.held_hint.text()
        w2.resize(1024, 700)
        QtWidgets.QApplication.processEvents()
        save_shot(w2, "subject_held_poses_resume_1024", tmp_path)
        next_page(w2, qtbot)
        assert c2.sessions.folder == folder and c2.held_poses and "fist" in [s.name for s in c2.steps]
        assert c2.takes.recorded("static")
        w2.refresh_steps()
        assert "Fist (optional)" in w2.steps.text()
    finally:
        c2.shutdown()


def test_a_subject_with_a_calibration_gets_the_box_ticked_and_the_start_up_flag_presets_it(qtbot, qapp, tmp_path):
    from handcal.devices.files.storage import DataFolder
    from handcal.core.records import Subject
    data = DataFolder(tmp_path / "data")
    data.save_subject(Subject("S02", "right", 190.0, 85.0))
    cal = data.new_session_folder("S02")
    (cal / "calibration.json").write_text("{}")                     # the history counts calibration files
    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"))
    try:
        page = w.subject_page
        enter_subject(w, "S02")
        assert page.held_box.isChecked() and "S02 already has a calibration" in page.held_hint.text()
        enter_subject(w, "S03")                                          # a new subject: off again
        assert not page.held_box.isChecked()
    finally:
        w.controller.shutdown()
    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"), held_poses=True)
    try:
        page = w.subject_page
        enter_subject(w, "S04")
        assert page.held_box.isChecked() and "--held-poses" in page.held_hint.text()
        assert "fist" in [s.name for s in w.controller.steps]
    finally:
        w.controller.shutdown()
