"""Review on a session whose glove drifted as it warmed: the verdict says so, with the wait to advise, under its
coloured headline; on the same session without drift it says nothing of it. The drift's long words squeeze
nothing: at 1024 x 700, and back there after a resize, every plot keeps a readable height and no widget is
clipped."""
from __future__ import annotations

import pytest

pytest.importorskip("pytestqt")

from handcal.calibration.pipeline import process_session  # noqa: E402
from handcal.devices.simulator import VirtualSubject, simulate_session  # noqa: E402
from PySide6 import QtCore, QtGui, QtWidgets  # noqa: E402

from handcal.app.pages.review_page import PLOT_MIN_PX  # noqa: E402
from tests.helpers_sim_clock import WAIT_MS  # noqa: E402
from tests.helpers_wizard import open_review, review_wizard, save_shot  # noqa: E402
from tests.test_app_ui import clipped  # noqa: E402


@pytest.fixture
def wizard(qtbot, tmp_path, qapp):
    w = review_wizard(qtbot, qapp, tmp_path)
    yield w
    w.controller.shutdown()


@pytest.mark.parametrize("drift", [45.0, 0.0])
def test_review_says_the_drift_and_nothing_for_a_steady_glove(wizard, tmp_path, qapp, drift):
    folder = tmp_path / "s"
    simulate_session(folder, seed=4, subject=VirtualSubject(4, nominal=True), duration_scale=0.4, drift=drift,
                     drift_tau_s=240.0)
    review = open_review(wizard, process_session(folder))
    text = review.verdict_text()
    if drift:
        assert "The glove's readings moved as it warmed" in text and "Let the glove warm on the hand for" in text
        assert "warm" not in review.verdict.text() and "warm" in review.verdict_notes.text()   # under the headline
        for size in ((1280, 800), (1024, 700)):
            wizard.resize(*size)
            for _ in range(3):
                qapp.processEvents()
            save_shot(wizard, f"review_drift_{size[0]}", tmp_path)
    else:
        assert "warm" not in text and review.notes_area.isHidden()


def _plot_heights(review) -> list:
    """The data area's height (px) of every plot of the Review page."""
    return [round(p.vb.sceneBoundingRect().height()) for p in (review.fit_plot, review.err_time, review.err_raw)]


def test_review_of_a_drifting_glove_is_readable_at_1024_by_700_and_after_a_resize(wizard, tmp_path, qapp, qtbot):
    folder = tmp_path / "s"
    simulate_session(folder, seed=4, subject=VirtualSubject(4, nominal=True), duration_scale=0.4, drift=45.0,
                     drift_tau_s=240.0)
    review = open_review(wizard, process_session(folder))
    assert "Let the glove warm on the hand for" in review.verdict_notes.text()
    problems = {}
    for step, size in enumerate(((1024, 700), (1600, 1000), (1024, 700), (1280, 800))):
        wizard.resize(*size)
        qtbot.waitUntil(lambda s=QtCore.QSize(*size): wizard.size() == s, timeout=WAIT_MS)      # not forced larger
        for tab in range(review.main_tabs.count()):
            review.main_tabs.setCurrentIndex(tab)
            for _ in range(3):
                qapp.processEvents()
            found = clipped(wizard)
            if tab == 1:                                # the fits and errors: no plot squeezed flat
                heights = _plot_heights(review)
                found += [f"a plot {h} px high" for h in heights if h < PLOT_MIN_PX]
                save_shot(wizard, f"review_drift_plots_{step}_{size[0]}", tmp_path)
            if found:
                problems[f"{size} tab {tab}"] = found
    assert not problems, "\n".join(f"{k}: {v}" for k, v in problems.items())
    review.main_tabs.setCurrentIndex(1)             # 1280 x 800: the plots scroll; the wheel scrolls, not zooms
    qapp.processEvents()
    bar, view = review.plots_area.verticalScrollBar(), review.plots.viewport()
    assert bar.isVisible() and bar.value() == 0
    before = review.fit_plot.vb.viewRange()
    pos = QtCore.QPointF(view.rect().center())
    wheel = QtGui.QWheelEvent(pos, view.mapToGlobal(pos), QtCore.QPoint(), QtCore.QPoint(0, -120), QtCore.Qt.NoButton,
                              QtCore.Qt.NoModifier, QtCore.Qt.NoScrollPhase, False)
    QtWidgets.QApplication.sendEvent(view, wheel)
    assert bar.value() > 0 and review.fit_plot.vb.viewRange() == before
