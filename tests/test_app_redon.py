"""The wizard's re-donning (Subject page, "Re-don without markers..."; docs/redon.md): a subject with a
calibration, the glove-only takes recorded on the paused simulator with the calibrated angles live, the verdict
and the export into a new session folder of the subject (then listed with its donnings)."""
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
    dlg.begin()
    assert dlg.run is not None, dlg.verdict.text()
    assert "glove check has not passed" in dlg.verdict.text()
    shots = 0
    while dlg.next_step() is not None:
        s = dlg.next_step()
        step(c, 0.8)
        dlg.record_btn.click()
        step(c, s.seconds)
        dlg.record_btn.click()
        step(c, 0.3)
        dlg.poll()
        if shots == 0:
            assert dlg.stage.text() == "Angles from: re-zeroed on the static take."
            save_shot(dlg, "redon_dialog_after_static", tmp_path)
            shots += 1
    assert dlg.finish_btn.isEnabled()
    dlg.finish_btn.click()
    text = dlg.verdict.text()
    assert text.startswith(("Usable", "Recalibrate")), text
    assert (dlg.run.folder / "calibration.json").is_file() and (dlg.run.folder / "report.html").is_file()
    assert len(data.calibrations("SIM000")) == 2              # the subject's history lists both donnings
    what = [w for _, w in c.sessions.donnings("SIM000")]
    assert what[0] == "markers" and what[1].startswith("re-donned, ")
    page.id_edit.setEditText("")
    page.id_edit.setEditText("SIM000")
    assert "Donnings: " in page.info.text() and "(re-donned, " in page.info.text()
    for size, tag in (((1280, 800), "1280"), ((1024, 700), "1024")):
        w.resize(*size)
        QtWidgets.QApplication.processEvents()
        save_shot(w, f"subject_donnings_{tag}", tmp_path)
    for size, tag in (((760, 620), "760"), ((1024, 700), "1024")):
        dlg.resize(*size)
        QtWidgets.QApplication.processEvents()
        save_shot(dlg, f"redon_dialog_verdict_{tag}", tmp_path)
    dlg.accept()
    c.shutdown()
