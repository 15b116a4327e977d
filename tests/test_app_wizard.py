"""The whole wizard on the simulator, Subject page to an exported, schema-valid calibration file.

The simulator runs unpaced and the test steps its clock (tests/helpers_sim_clock.py): each take holds
exactly its page's movement and duration on any machine. Every page's screenshot is saved (tmp
folder, and $HANDCAL_SCREENSHOTS if set). A 3-D view test runs only with a real display.
"""
from __future__ import annotations

import datetime as dt
import json
import os

import pytest

pytest.importorskip("pytestqt")

from PySide6 import QtWidgets  # noqa: E402

from tests.helpers_sim_clock import WAIT_MS, pass_glove_check, record_take, step, take_window  # noqa: E402
from tests.helpers_wizard import enter_subject, next_page, open_wizard, run_paused  # noqa: E402
from tests.helpers_wizard import save_shot  # noqa: E402

SPEED = float("inf")


@pytest.mark.slow
def test_whole_wizard_on_the_simulator(qtbot, qapp, tmp_path, monkeypatch):
    from handcal.calibration.output.calibration_file import load_calibration
    from handcal.devices.files.session_io import load_session

    opened = []
    monkeypatch.setattr("PySide6.QtGui.QDesktopServices.openUrl", lambda url: opened.append(url) or True)
    w = open_wizard(qtbot, qapp, tmp_path, simulate=None, speed=SPEED,
                    duration_scale=0.6)                            # no glove on USB: simulated by default
    c = w.controller
    try:
        # 1 subject
        enter_subject(w)
        save_shot(w, "01_subject", tmp_path)
        next_page(w, qtbot)
        # 2 devices: simulated by default, said plainly
        run_paused(w, qtbot)
        qtbot.waitUntil(w.devices_page.isComplete, timeout=WAIT_MS)
        qtbot.waitUntil(lambda: "Hz measured" in w.devices_page.tracker_box.rate.text(), timeout=WAIT_MS)
        assert c.devices.simulated and w.banner.isVisible() and "SIMULATED" in w.windowTitle()
        save_shot(w, "02_devices", tmp_path)
        next_page(w, qtbot)
        # 3 glove check: fists, then spreading (the page asks the simulated subject for both)
        assert c.devices.simulated_hand.movement_kind == "flexion"
        pass_glove_check(w, qtbot)
        assert w.glove_check_page.phase == "done" and c.glove_checks.order_result().confirmed
        assert all(s.ok for s in c.glove_checks.report.sensors) and c.glove_checks.report.side_ok
        save_shot(w, "03_glove_check", tmp_path)
        next_page(w, qtbot)
        # 4 markers
        step(c, 1.0)
        qtbot.waitUntil(w.markers_page.isComplete, timeout=WAIT_MS)
        save_shot(w, "04_markers", tmp_path)
        next_page(w, qtbot)
        # 5 recordings
        from handcal.devices.simulator.live import BLEND_S
        hand = c.devices.simulated_hand
        for i, st_ in enumerate(c.steps):
            page = w.trial_pages[st_.name]
            assert w.currentPage() is page
            assert hand.movement_kind == st_.kind                     # the simulator follows the page
            during = (lambda: save_shot(w, f"05_{i:02d}_{st_.name}_recording", tmp_path)) if i == 1 else None  # noqa: B023  (called at once, in this iteration)
            st = record_take(page, c, qtbot, during)
            assert st.report is not None, st.error
            # the take is this page's movement and lasts the step's duration, on the subject's clock
            t0, t1 = take_window(c, st_.name)
            assert t1 - t0 == pytest.approx(st_.duration_s, abs=1e-6)
            assert hand.movement_at(t0 - BLEND_S) == st_.kind and st.problems == ()
            # the virtual subject keeps the protocol, so the gate must pass every take
            assert st.report.ok, f"quality gate refused {st_.name}: {st.report.messages}"
            save_shot(w, f"05_{i:02d}_{st_.name}", tmp_path)
            assert w.step_mark(st_.name) == "done"                      # ticked in the step list
            next_page(w, qtbot)
        session = load_session(c.sessions.folder)
        assert [t.kind for t in session.trials] == [s.kind for s in c.steps]
        assert sum(t.validation for t in session.trials) == 2
        # each take's start on the subject's clock, the one its glove warms on (drift.md), not the wall's
        started = [dt.datetime.fromisoformat(t.started) for t in session.trials]
        windows = [take_window(c, s.name)[0] for s in c.steps]
        assert [(t - started[0]).total_seconds() for t in started] == pytest.approx(
            [t - windows[0] for t in windows], abs=2e-3)
        check = session.extra["wizard"]["glove_check"]                 # the glove check is on record
        assert check["passed"] and check["glove_side"] == "right" and check["accepted_broken"] == []
        # 6 processing, in a worker thread; the GUI keeps running meanwhile
        page = w.processing_page
        assert page.running or c.processing.state.result is not None
        ticks = []
        timer_id = page.startTimer(20)
        page.timerEvent = lambda ev: ticks.append(1)
        t_proc = __import__("time").monotonic()
        qtbot.waitUntil(page.isComplete, timeout=WAIT_MS)
        print(f"processing took {__import__('time').monotonic() - t_proc:.1f} s")
        page.killTimer(timer_id)
        assert "failed" not in page.message.text(), page.message.text()
        assert len(ticks) > 3                                    # the event loop ran during processing
        save_shot(w, "06_processing", tmp_path)
        next_page(w, qtbot)
        # 7 review: the verdict of every sensor at once, in plain names
        review = w.review_page
        rows = review.overview_rows()
        assert len(rows) == 14 and all(word in ("PASS", "CHECK", "FAIL") for _, word, _ in rows)
        assert ("Index knuckle sensor", "PASS") in [r[:2] for r in rows]
        assert review.sensor.count() == 14 and review.tables.count() > 0
        save_shot(w, "07_review", tmp_path)
        next_page(w, qtbot)
        # 8 export
        export = w.export_page
        assert not w.button(QtWidgets.QWizard.FinishButton).isEnabled()
        export.save_btn.click()
        cal_path, report_path = c.processing.state.exported
        assert cal_path.parent == c.sessions.folder and cal_path.is_file() and report_path.is_file()
        cal = load_calibration(cal_path)                          # schema-validated
        assert cal["subject"]["id"] == "S01" if isinstance(cal, dict) else True
        json.loads(cal_path.read_text())
        export.open_btn.click()
        assert opened and opened[0].toLocalFile() == str(c.sessions.folder)
        export.report_btn.click()
        assert opened[1].toLocalFile() == str(report_path)
        save_shot(w, "08_export", tmp_path)
        assert w.button(QtWidgets.QWizard.FinishButton).isEnabled()
        # redo one trial from the review page: back to its page, the old take is kept on disk
        w.back()
        w.review_page.redo_choice.setCurrentIndex(1)
        w.review_page.redo_other_btn.click()
        assert w.currentPage() is w.trial_pages[c.steps[1].name]
        assert c.processing.state.result is not None
    finally:
        c.shutdown()


@pytest.mark.display
@pytest.mark.skipif(os.environ.get("QT_QPA_PLATFORM", "") in ("offscreen", "minimal")
                    or not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")),
                    reason="needs a real display with OpenGL")
def test_3d_hand_view_with_a_real_display(qtbot, qapp, tmp_path):
    """The shaded hand is lit (not dark), skin-coloured, fills a fair part of the view and is
    wholly inside it, for both sides, flat and as a fist."""
    from types import SimpleNamespace

    import numpy as np
    from PySide6 import QtGui

    from handcal.app.gl_view import HandView3D, gl_available
    from handcal.core.records import Subject
    from handcal.hand_model.angles import ANGLE_COLUMNS
    if not gl_available():
        pytest.skip("no OpenGL context")

    fist = {c: (85.0 if c.endswith("mcp_fe") else 100.0 if c.endswith("pip_fe") else
                60.0 if c.endswith("dip_fe") else 0.0) for c in ANGLE_COLUMNS}
    fist.update(thumb_cmc_fe=30.0, thumb_cmc_abad=30.0, thumb_mcp_fe=40.0, thumb_ip_fe=30.0)
    window = QtWidgets.QWidget()         # both views in one window, as on the wizard's pages (one
    lay = QtWidgets.QHBoxLayout(window)  # window: shared GL contexts, which pyqtgraph's shaders need)
    qtbot.addWidget(window)
    views = {}
    for side in ("right", "left"):
        controller = SimpleNamespace(sessions=SimpleNamespace(subject=Subject("S1", side, 190.0, 85.0)))
        views[side] = HandView3D(controller)
        views[side].setFixedSize(500, 400)
        lay.addWidget(views[side])
    window.show()
    for side, view in views.items():
        for pose, row in (("flat", [0.0] * len(ANGLE_COLUMNS)), ("fist", [fist[c] for c in ANGLE_COLUMNS])):
            view.refresh(ANGLE_COLUMNS, row)
            assert view.mesh is not None
            qtbot.wait(100)
            img = view.view.grabFramebuffer().convertToFormat(QtGui.QImage.Format.Format_RGB888)
            path = tmp_path / f"3d_hand_{side}_{pose}.png"
            img.save(str(path))
            if os.environ.get("HANDCAL_SCREENSHOTS"):
                img.save(os.path.join(os.environ["HANDCAL_SCREENSHOTS"], path.name))
            rgb = np.frombuffer(img.constBits(), np.uint8).reshape(img.height(), img.bytesPerLine())
            rgb = rgb[:, :3 * img.width()].reshape(img.height(), img.width(), 3).astype(int)
            r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
            hand = (r > g) & (g > b) & (r - b > 25)          # skin; background and grid are grey-blue
            assert 0.04 < hand.mean() < 0.6, (side, pose, hand.mean())
            assert rgb[hand].mean() > 110, (side, pose, rgb[hand].mean())     # lit, not the dark back faces
            edge = np.zeros_like(hand)
            edge[:3], edge[-3:], edge[:, :3], edge[:, -3:] = True, True, True, True
            assert not (hand & edge).any(), (side, pose)     # the whole hand is in the frame
        n = view.mesh.opts["meshdata"].vertexes().shape[0]
        view.refresh(ANGLE_COLUMNS, [40.0] * len(ANGLE_COLUMNS))
        assert view.mesh.opts["meshdata"].vertexes().shape[0] == n
