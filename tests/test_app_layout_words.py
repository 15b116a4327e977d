"""Layout and words at 1024 x 700 and 1280 x 800: marker labels that do not overlap, live plots without empty
panels or unitless axes, the plot grid that follows a resize, Review's reasons readable in full."""
from __future__ import annotations

import pytest

pytest.importorskip("pytestqt")

from PySide6 import QtCore, QtWidgets  # noqa: E402

from tests.helpers_sim_clock import WAIT_MS  # noqa: E402
from tests.helpers_wizard import open_wizard, save_shot  # noqa: E402

SIZES = ((1280, 800), (1024, 700))


def _settle(qapp, n=4):
    for _ in range(n):
        qapp.processEvents()


def _resize(w, qtbot, qapp, size):
    w.resize(*size)
    qtbot.waitUntil(lambda: w.size() == QtCore.QSize(*size), timeout=WAIT_MS)
    _settle(qapp)


def _on_page(w, qtbot, qapp, key):
    w.setStartId(w.page_ids[key])
    w.restart()
    _settle(qapp)
    return w.currentPage()


@pytest.fixture
def wizard(qtbot, qapp, tmp_path):
    w = open_wizard(qtbot, qapp, tmp_path)
    c = w.controller
    c.set_subject("S01", "right", 190, 85)
    c.set_glove("simulated")
    c.set_tracker("simulated")
    yield w
    c.shutdown()


def _overlaps(rects: dict) -> list:
    names = list(rects)
    return [(a, b) for i, a in enumerate(names) for b in names[i + 1:] if rects[a].intersects(rects[b])]


def test_marker_labels_do_not_overlap_in_the_picture_or_the_tracker_view(wizard, qtbot, qapp, tmp_path):
    page = _on_page(wizard, qtbot, qapp, "markers")
    assert page is wizard.markers_page
    qtbot.waitUntil(lambda: len([t for t in page.texts.values() if t.isVisible()]) >= 21, timeout=WAIT_MS)
    for size in SIZES + ((1100, 760), (1024, 700)):
        _resize(wizard, qtbot, qapp, size)
        page.poll()
        _settle(qapp)
        pic = page.picture_label_rects()
        assert len(pic) == 21
        assert not _overlaps(pic), (size, _overlaps(pic))
        dots = page.picture_marker_rects()
        hit = [(lab, m) for lab, r in pic.items() for m, d in dots.items() if r.intersects(d)]
        assert not hit, (size, hit)                      # no label over a marker
        view = page.view_label_rects()
        assert len(view) >= 21
        assert not _overlaps(view), (size, _overlaps(view))
        save_shot(wizard, f"markers_{size[0]}x{size[1]}", tmp_path)
