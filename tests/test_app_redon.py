"""The wizard's re-donning (Subject page, "Re-don without markers..."; docs/redon.md): a subject with a
calibration; the glove check first, where a swapped sensor order on the simulated glove is found, said against the
earlier calibration's and corrected before the takes; the glove-only takes recorded on the paused simulator with the
calibrated angles live, the verdict, the export into a new session folder of the subject (then listed with its
donnings, on the Subject page too), and Try it live."""
from __future__ import annotations

import json

import pytest

pytest.importorskip("pytestqt")

from PySide6 import QtWidgets  # noqa: E402

from handcal.app.style import apply_style  # noqa: E402
from tests.helpers_sim_clock import pause, step  # noqa: E402
from tests.helpers_wizard import save_shot  # noqa: E402


def test_subject_page_redons_a_subject_with_a_calibration(qtbot, qapp, tmp_path):
    from handcal.app.controller import WizardController
    from handcal.app.wizard import CalibrationWizard
    from handcal.app.cli.main import main
    from handcal.devices.files.storage import DataFolder
    from handcal.core.records import Subject

    # an earlier calibration of SIM000 in the data folder: the simulated subject's own session, processed
    data = DataFolder(tmp_path / "data")
    data.save_subject(Subject("SIM000", "right", 190.0, 85.0))
    first = data.new_session_folder("SIM000")
    first.rmdir()
    assert main(["simulate", str(first), "--seed", "0", "--held-poses", "--duration-scale", "0.4"]) == 0
    meta = json.loads((first / "session.json").read_text())
    meta["subject"]["id"] = "SIM000"
    (first / "session.json").write_text(json.dumps(meta))
    assert main(["process", str(first), "-o", str(first)]) == 0

    apply_style(qapp)
    c = WizardController(tmp_path / "data", simulate=True, speed=float("inf"), validation_repeats=1,
                         glove_enumerator=lambda: [], recover=False)
    w = CalibrationWizard(c)
    qtbot.addWidget(w, before_close_func=lambda w: w.controller.shutdown())
    w.resize(1280, 800)
    w.show()
    page = w.subject_page
    page.id_edit.setEditText("SIM000")
    assert not page.redon_btn.isHidden()
    page.redon_btn.click()
    dlg = page.redon
    assert dlg.pick.count() == 1
    c.devices.set_glove("simulated")
    pause(c)
    step(c, 0.3)
    sizes = (((1024, 700), "1024"), ((1400, 900), "1400"))

    def shots(name):
        for size, tag in sizes:
            dlg.resize(*size)
            QtWidgets.QApplication.processEvents()
            save_shot(dlg, f"redon_dialog_{name}_{tag}", tmp_path)
    shots("start")
    swap = {"index_near": "middle_near", "middle_near": "index_near"}
    c.devices.glove.set_wiring(swap)                 # the glove's values come in another order than it was calibrated in
    dlg.begin()
    assert dlg.stage_index == 0 and dlg.stack.currentIndex() == 1, dlg.message.text()
    assert "<b>\u25b6 1. Glove check</b>" in dlg.stages.text()
    assert not dlg.to_takes_btn.isEnabled()
    t, t_order = 0.0, None
    while c.glove_checks.phase != "done":
        assert t < 200, f"check not through in 200 s: {c.glove_checks.phase}"
        step(c, 0.5)
        t += 0.5
        dlg.poll()
        if t_order is None and c.glove_checks.phase == "order":
            t_order = t
        if t == 5.0:
            shots("glove_check")
    res = c.glove_checks.order_result()
    assert t_order is not None and t > t_order    # measured: 96 s, the order step from 24.5 s (docs/wizard.md)
    assert res.sensor_map == swap
    text = dlg.check.order_text.text()
    assert ("In the earlier calibration this glove's values came in its driver's order: the order has changed "
            "since") in text, text
    from handcal.app.services.redon import order_note
    names = c.devices.glove.names
    earlier = {"index_near": "middle_near", "middle_near": "index_near", "ring_near": "little_near",
               "little_near": "ring_near"}
    lines, state = order_note(res, {}, earlier, names)        # another order than an earlier non-driver one
    assert state == "bad" and lines[0] == "The glove's values come in another order than in the earlier calibration:"
    assert lines[1:] == ["the value read as ring knuckle answered to the little finger's knuckle then, and answers "
                         "to the ring finger's knuckle now.",
                         "the value read as little knuckle answered to the ring finger's knuckle then, and answers "
                         "to the little finger's knuckle now."]
    assert order_note(res, {}, swap, names)[1] == "warn"       # the calibration's own order: use it
    assert not dlg.check.use_order_btn.isHidden() and not dlg.to_takes_btn.isEnabled()
    shots("order_found")
    dlg.check.use_order()                            # the same button as on the Glove check page
    dlg.poll()
    assert c.devices.glove.sensor_map == swap and c.glove_checks.passed() and dlg.to_takes_btn.isEnabled()
    assert "The order found is in use" in dlg.check.order_text.text()
    assert dlg.check.status.text().endswith("Press 'Go on to the takes'.")
    shots("order_corrected")
    dlg.to_takes_btn.click()
    assert dlg.run is not None, dlg.message.text()
    assert dlg.stage_index == 1 and dlg.stack.currentIndex() == 2
    from handcal.devices.files.session_io import load_session
    redon_session = load_session(dlg.run.folder)
    assert dict(redon_session.glove.sensor_map) == swap                      # the session keeps the order in use
    assert redon_session.extra["wizard"]["glove_check"]["order"]["corrected"] == swap
    shot = 0
    while dlg.next_step() is not None:
        s = dlg.next_step()
        step(c, 0.8)
        dlg.record_btn.click()
        step(c, s.seconds)
        dlg.record_btn.click()
        step(c, 0.3)
        dlg.poll()
        if shot == 0:
            assert dlg.stage.text() == "Angles from: re-zeroed on the static take."
            shots("after_static")
            shot += 1
    assert dlg.finish_btn.isEnabled()
    dlg.finish_btn.click()
    text = dlg.verdict.text()
    assert text.startswith("Usable"), text                    # the corrected order: the takes hold the right columns
    assert (dlg.run.folder / "calibration.json").is_file() and (dlg.run.folder / "report.html").is_file()
    new = json.loads((dlg.run.folder / "calibration.json").read_text())
    assert new["glove"]["sensor_map"] == swap                 # a live 5DT reads the new donning in the order found
    assert dlg.stage_index == 3 and not dlg.rezero_btn.isHidden()
    assert dlg.stage.text() == "Angles from: the re-donned calibration as exported."
    step(c, 0.5)
    dlg.poll()
    assert any(dlg.table.item(r, 1).text() != "\u2013" for r in range(dlg.table.rowCount()))   # live
    shots("try_live")
    assert len(data.calibrations("SIM000")) == 2              # the subject's history lists both donnings
    what = [w for _, w in c.sessions.donnings("SIM000")]
    assert what[0] == "markers" and what[1].startswith("re-donned, ")
    page.id_edit.setEditText("")
    page.id_edit.setEditText("SIM000")
    assert "Donnings: " in page.info.text() and "(re-donned, usable)" in page.info.text()
    assert page.held_box.isChecked()                           # a subject with a calibration: held poses on
    for size, tag in (((1280, 800), "1280"), ((1024, 700), "1024")):
        w.resize(*size)
        QtWidgets.QApplication.processEvents()
        save_shot(w, f"subject_donnings_{tag}", tmp_path)
    dlg.accept()
    c.shutdown()
