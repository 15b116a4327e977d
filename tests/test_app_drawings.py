"""The wizard's pictures (app/drawings.py) drawn whole: the side views of the movements keep the whole hand, its
palm included, inside the picture at every size the trial pages give them."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pytestqt")

SIDE_VIEWS = ("mcp_fe", "pip_dip_fe", "flexion", "fist", "grasp_cylinder")
SIZES = ((360, 420), (160, 140), (120, 100), (300, 120), (120, 260))    # the PNGs, the trial page's max and min


def _painted(kind, size):
    from PySide6 import QtCore, QtGui
    from handcal.app.drawings import paint_movement

    img = QtGui.QImage(size[0], size[1], QtGui.QImage.Format_RGB32)
    img.fill(QtGui.QColor("white"))
    p = QtGui.QPainter(img)
    paint_movement(p, QtCore.QRectF(0, 0, size[0], size[1]), kind)
    p.end()
    a = np.frombuffer(img.constBits(), np.uint8).reshape(size[1], img.bytesPerLine() // 4, 4)[:, :size[0], :3]
    return (a < 250).any(axis=2)            # drawn pixels


@pytest.mark.parametrize("kind", SIDE_VIEWS)
def test_a_side_view_shows_the_whole_hand(qapp, kind):
    for size in SIZES:
        drawn = _painted(kind, size)
        edge = np.concatenate([drawn[:2].ravel(), drawn[-2:].ravel(), drawn[:, :2].ravel(), drawn[:, -2:].ravel()])
        assert not edge.any(), (kind, size)          # nothing cut at the picture's edges
        rows, cols = np.nonzero(drawn)
        # the hand fills the picture: not a corner of it
        assert cols.max() - cols.min() > 0.6 * size[0] or rows.max() - rows.min() > 0.6 * size[1], (kind, size)
