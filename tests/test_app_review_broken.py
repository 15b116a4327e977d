"""Review on a processed session with a sensor accepted as broken: the overview names it "left out", the
verdict judges the other thirteen and the suggested redo is never for it."""
from __future__ import annotations

import json
import shutil

import pytest

pytest.importorskip("pytestqt")

from handcal.calibration.pipeline import process_session  # noqa: E402
from handcal.devices.simulator import VirtualSubject, simulate_session  # noqa: E402
from tests.helpers_wizard import open_review, review_wizard, save_shot  # noqa: E402
from tests.test_app_ui import clipped  # noqa: E402
from tests.test_broken_sensors import REASON, _flatten_ring_far  # noqa: E402


@pytest.fixture
def wizard(qtbot, tmp_path, qapp):
    w = review_wizard(qtbot, qapp, tmp_path)
    yield w
    w.controller.shutdown()


def test_review_lists_the_broken_sensor_as_left_out(wizard, tmp_path, qapp):
    folder = tmp_path / "s"
    simulate_session(folder, seed=4, subject=VirtualSubject(4, nominal=True), duration_scale=0.4)
    _flatten_ring_far(folder)
    meta = json.loads((folder / "session.json").read_text())
    meta["glove"]["broken_sensors"] = {"ring_far": REASON}
    (folder / "session.json").write_text(json.dumps(meta))
    review = open_review(wizard, process_session(folder))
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
