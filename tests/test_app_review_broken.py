"""Review on a processed session with a sensor accepted as broken: the overview names it "left out", the
verdict judges the other thirteen and the suggested redo is never for it."""
from __future__ import annotations

import json
import shutil

import pytest

pytest.importorskip("pytestqt")

from handcal.app.style import apply_style  # noqa: E402
from handcal.calibration.pipeline import process_session  # noqa: E402
from handcal.devices.simulator import VirtualSubject, simulate_session  # noqa: E402
from tests.helpers_wizard import save_shot  # noqa: E402
from tests.test_app_fakes import FakeStream  # noqa: E402
from tests.test_app_ui import clipped  # noqa: E402
from tests.test_broken_sensors import REASON, _flatten_ring_far  # noqa: E402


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


def test_review_lists_the_broken_sensor_as_left_out(wizard, tmp_path, qapp):
    folder = tmp_path / "s"
    simulate_session(folder, seed=4, subject=VirtualSubject(4, nominal=True), duration_scale=0.4)
    _flatten_ring_far(folder)
    meta = json.loads((folder / "session.json").read_text())
    meta["glove"]["broken_sensors"] = {"ring_far": REASON}
    (folder / "session.json").write_text(json.dumps(meta))
    res = process_session(folder)
    c = wizard.controller
    c.set_subject("S01", "right", 190, 85)
    c.processing.state.result, c.processing.state.stale = res, False
    wizard.setStartId(wizard.page_ids["review"])
    wizard.restart()                                   # enters the review page (its on_enter fills it)
    review = wizard.review_page
    assert wizard.currentPage() is review
    rows = review.overview_rows()
    assert len(rows) == 14
    assert rows[-1][:2] == ("Ring middle-joint sensor", "LEFT OUT")
    assert "Ring middle-joint sensor" not in [r[0] for r in rows[:-1]]
    why = review.overview.item(13, 4).text()
    assert why.startswith("Left out: broken (accepted at the glove check): flat at 1234 counts")
    assert "left out: broken (accepted at the glove check)" in review.verdict_text()
    assert "Ring middle-joint" not in review.redo_text.text()
    for size in ((1280, 800), (1024, 700)):
        wizard.resize(*size)
        review.overview.scrollToBottom()
        for _ in range(3):
            qapp.processEvents()
        save_shot(wizard, f"review_broken_{size[0]}", tmp_path)
        assert not clipped(wizard), size          # the long notes (drift, left out) scroll in their area
    notes = review.verdict_notes
    assert review.notes_area.verticalScrollBar().isVisible() and notes.height() >= notes.heightForWidth(notes.width())
    shutil.rmtree(folder)
