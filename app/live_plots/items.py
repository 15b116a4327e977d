"""Graphics items painted in C++ for the live plots: a line as one QPainterPath (`PathCurve`), and the
ViewBox helpers that keep a repaint free of Python (`quiet_view`, `device_pixel`)."""
from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtGui, QtWidgets


class PathCurve(QtWidgets.QGraphicsPathItem):
    """A line drawn as one QPainterPath: Qt paints it and computes its bounds in C++, where a PlotCurveItem
    runs Python on every repaint (its bounds, its paint), which dominated the cost with 20-30 lines in small
    plots. NaN samples break the line.

    The pen is a hairline (width 0: one device pixel, bounds = the points' box, no stroked outline to
    compute); a wider pen's look is made of that many hairline copies shifted by one device pixel (right,
    down; `pixel` in set_data), which Qt's raster engine draws ~15 times faster than one wide stroke. x is
    finite; a NaN in y breaks the line."""

    def __init__(self, pen):
        super().__init__()
        pen = QtGui.QPen(pen)
        w = max(1, int(round(pen.widthF())))
        self.passes = ((0, 0), (1, 0), (0, 1)) if w == 2 else tuple((i, j) for i in range(w) for j in range(w))
        pen.setWidth(0)
        pen.setCosmetic(True)
        self.setPen(pen)
        self.x = self.y = np.empty(0)

    def set_data(self, x, y, pixel=(0.0, 0.0)) -> None:
        """x, y (m,) data units; pixel: one device pixel in data units (x, y), the copies' shift."""
        self.x, self.y = x, y
        path = QtGui.QPainterPath()
        fin = np.isfinite(y)
        if fin.all():
            runs = ((0, x.size),) if x.size > 1 else ()
        else:                                     # the finite stretches, NaN gaps between them
            edges = np.flatnonzero(np.diff(np.concatenate(([0], fin.view(np.int8), [0]))))
            runs = tuple((int(a), int(b)) for a, b in zip(edges[::2], edges[1::2]) if b - a > 1)
        for a, b in runs:
            m = b - a
            # the copies in one polyline, there and back: the 1-px steps between them are inside the line
            poly = pg.functions.create_qpolygonf(m * len(self.passes))
            pts = pg.functions.ndarray_from_qpolygonf(poly).reshape(len(self.passes), m, 2)
            for i, (dx, dy) in enumerate(self.passes):
                sl = slice(a, b) if i % 2 == 0 else slice(b - 1, a - 1 if a else None, -1)
                pts[i, :, 0] = x[sl] + dx * pixel[0] if dx else x[sl]
                pts[i, :, 1] = y[sl] + dy * pixel[1] if dy else y[sl]
            path.addPolygon(poly)
        self.setPath(path)

    def getData(self):
        return self.x, self.y


def device_pixel(vb) -> tuple[float, float]:
    """One device pixel of a ViewBox in its data units (x, y: y down the screen is negative)."""
    (x0, x1), (y0, y1) = vb.viewRange()
    return (x1 - x0) / max(vb.width(), 1.0), -(y1 - y0) / max(vb.height(), 1.0)


def quiet_view(vb) -> None:
    """A ViewBox with nothing of its own to paint and no clipping (its items stay inside its range): Qt
    then calls no Python (paint, shape) for it on a repaint."""
    vb.setFlag(QtWidgets.QGraphicsItem.GraphicsItemFlag.ItemHasNoContents, True)
    vb.setFlag(QtWidgets.QGraphicsItem.GraphicsItemFlag.ItemClipsChildrenToShape, False)
