"""Review on a session whose glove drifted as it warmed: the verdict line says so, with the wait to advise;
on the same session without drift it says nothing of it."""
from __future__ import annotations

import pytest

pytest.importorskip("pytestqt")

from handcal.app.style import apply_style  # noqa: E402
from handcal.calibration.pipeline import process_session  # noqa: E402
from handcal.devices.simulator import VirtualSubject, simulate_session  # noqa: E402
from tests.helpers_wizard import save_shot  # noqa: E402
from tests.test_app_fakes import FakeStream  # noqa: E402


@pytest.fixture
def wizard(qtbot, tmp_path, qapp):
    from handcal.app.main import build_wizard
    apply_style(qapp)
    w = build_wizard(simulate=True, data_root=tmp_path / "data", glove_enumerator=lambda: [])
    w.controller.devices._simulation = (FakeStream("markers", speed=1.0), FakeStream("glove", rate_hz=75.0))
    qtbot.addWidget(w, before_close_func=lambda w: w.controller.shutdown())
    w.show()
    yield w
    w.controller.shutdown()


def _review(wizard, res):
    c = wizard.controller
    c.set_subject("S01", "right", 190, 85)
    c.processing.state.result, c.processing.state.stale = res, False
    wizard.setStartId(wizard.page_ids["review"])
    wizard.restart()
    assert wizard.currentPage() is wizard.review_page
    return wizard.review_page


@pytest.mark.parametrize("drift", [45.0, 0.0])
def test_review_says_the_drift_and_nothing_for_a_steady_glove(wizard, tmp_path, drift):
    folder = tmp_path / "s"
    simulate_session(folder, seed=4, subject=VirtualSubject(4, nominal=True), duration_scale=0.4, drift=drift,
                     drift_tau_s=240.0)
    review = _review(wizard, process_session(folder))
    text = review.verdict.text()
    if drift:
        assert "The glove's readings moved as it warmed" in text and "Let the glove warm on the hand for" in text
        for size in ((1280, 800), (1024, 700)):
            wizard.resize(*size)
            save_shot(wizard, f"review_drift_{size[0]}", tmp_path)
    else:
        assert "warm" not in text
