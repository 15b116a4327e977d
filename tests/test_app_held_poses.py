"""The protocol's optional held poses (`handcal wizard --held-poses`, docs/redon.md): offered after the
calibration movements, the wizard goes on without them, and a take of them is an ordinary trial."""
from __future__ import annotations

import pytest

pytest.importorskip("pytestqt")

from PySide6 import QtWidgets  # noqa: E402

from handcal.app.protocol import make_protocol  # noqa: E402
from tests.helpers_wizard import save_shot  # noqa: E402


def test_protocol_offers_the_held_poses_only_when_asked():
    plain = make_protocol(1)
    held = make_protocol(1, held_poses=True)
    assert [s.kind for s in plain if s.optional] == []
    assert [s.name for s in held if s.optional] == ["fist", "grasp_cylinder"]
    kinds = [s.kind for s in held]
    assert kinds.index("grasp_cylinder") < kinds.index("flexion", kinds.index("flexion") + 1)   # before validation
    assert [s for s in held if not s.optional] == list(plain)


def test_wizard_goes_on_without_the_held_poses(qtbot, qapp, tmp_path):
    from handcal.app.controller import WizardController
    from handcal.app.style import apply_style
    from handcal.app.wizard import CalibrationWizard

    apply_style(qapp)
    c = WizardController(tmp_path / "data", simulate=True, speed=float("inf"), validation_repeats=1,
                         glove_enumerator=lambda: [], recover=False, held_poses=True)
    c.set_subject("SIM000", "right", 190.0, 85.0)
    w = CalibrationWizard(c)
    qtbot.addWidget(w, before_close_func=lambda w: w.controller.shutdown())
    page = w.trial_pages["fist"]
    assert page.isComplete() and not w.trial_pages["static"].isComplete()
    assert not c.takes.all_recorded()             # the movements are still to record; the held poses never block
    w.resize(1280, 800)
    w.setStartId(w.page_ids["fist"])
    w.show()
    for size, tag in (((1280, 800), "1280"), ((1024, 700), "1024")):
        w.resize(*size)
        QtWidgets.QApplication.processEvents()
        save_shot(w, f"held_pose_fist_{tag}", tmp_path)
    c.shutdown()
