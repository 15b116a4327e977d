"""A small fixed plot of the live plots (`SmallPlot`): compact uncrowded axes, a one-row title, a y range
that moves only when the data leaves it (`SteadyRange`)."""
from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtGui, QtWidgets

from handcal.app.live_plots.style import TITLE_PT, TITLE_ROW_PX


class SteadyRange:
    """A y (or x) range that moves only when the data leaves it or shrinks to a third of it."""

    def __init__(self, min_span: float, top: float = 0.12):
        self.min_span = float(min_span)
        self.top = float(top)                 # headroom above the data (share of the span)
        self.cur = None

    def fit(self, values) -> tuple | None:
        v = values[np.isfinite(values)]
        if v.size == 0:
            return None
        return self.fit_span(float(v.min()), float(v.max()))

    def fit_span(self, lo: float, hi: float) -> tuple | None:
        """As fit, given the data's min and max (NaN: no data)."""
        if not (lo == lo and hi == hi):
            return None
        span = max(hi - lo, self.min_span)
        mid = 0.5 * (lo + hi)
        lo, hi = min(lo, mid - span / 2), max(hi, mid + span / 2)
        cur = self.cur
        if cur is None or lo < cur[0] or hi > cur[1] or (cur[1] - cur[0]) > 3.0 * span:
            self.cur = (lo - 0.12 * span, hi + self.top * span)
            return self.cur
        return None


def small_axis(axis, width: int | None = None, values: bool = True) -> None:
    """Compact axis for small plots: 8-pt ticks inward, few labels (they must not crowd), fixed width."""
    font = QtGui.QFont()
    font.setPointSize(8)
    axis.setStyle(tickLength=3, tickFont=font, maxTextLevel=0, showValues=values,
                  textFillLimits=[(0, 0.5), (2, 0.3)], tickTextOffset=2)
    axis.setTickDensity(0.45)                 # fewer ticks: the plots are small
    axis.setCacheMode(QtWidgets.QGraphicsItem.DeviceCoordinateCache)   # repainted only when its range moves
    if width is not None:
        axis.setWidth(width)


class UncrowdedAxis(pg.AxisItem):
    """A vertical axis of a small plot: one level of round ticks (1, 2, 5 x 10^k), at least LABEL_PX pixels
    apart, so the labels of a 40-px plot do not run into each other (pyqtgraph keeps at least 2.25
    intervals whatever the axis length: five labels in 40 px)."""

    LABEL_PX = 14.0                  # an 8-pt label is about 11 px tall

    def tickSpacing(self, minVal, maxVal, size):
        dif = abs(maxVal - minVal)
        if not (dif > 0 and size > 0):
            return []
        want = dif / max(1.0, size / self.LABEL_PX)
        p10 = 10.0 ** np.floor(np.log10(want))
        step = next(m * p10 for m in (1.0, 2.0, 5.0, 10.0) if m * p10 >= want * (1 - 1e-9))
        return [(step, 0.0)]


class _TimeAxis(pg.AxisItem):
    """The joint plots' time axis: seconds before now, the unit on the "0 s" tick (no axis label: it would
    cost a small plot a text row)."""

    def tickStrings(self, values, scale, spacing):
        strings = super().tickStrings(values, scale, spacing)
        return [f"{s} s" if abs(v) < 1e-9 else s for v, s in zip(values, strings)]

    def boundingRect(self):
        """The axis' rectangle and, at its right end, half of "0 s": that label is centred a few pixels from
        the view's right edge, and pyqtgraph drops a label leaving the rectangle (a narrow plot lost its
        unit). It runs into the corner under the right axis, which the plots always show and leave empty."""
        font = self.style["tickFont"] or QtGui.QFont()
        half = QtGui.QFontMetricsF(font).horizontalAdvance("0 s") / 2 + 2
        return super().boundingRect().adjusted(0, 0, half, 0)


def _set_title(plot, text: str) -> None:
    plot.setTitle(text, size=f"{TITLE_PT}pt", justify="left")
    plot.layout.setRowFixedHeight(0, TITLE_ROW_PX)
    plot.titleLabel.setMaximumHeight(TITLE_ROW_PX)


class SmallPlot:
    """A small, fixed plot (no menu, no mouse, no buttons) with a long and a short title (`titles`)."""

    def __init__(self, titles: tuple[str, str], time_axis: bool = False):
        self.titles = titles
        axes = {"left": UncrowdedAxis("left"), "right": UncrowdedAxis("right")}
        if time_axis:
            axes["bottom"] = _TimeAxis("bottom")
        self.plot = p = pg.PlotItem(axisItems=axes)
        p.hideAxis("right")                       # given axes are shown: a plot shows its right one itself
        self.title = None
        self.set_title(titles[0])
        p.setMenuEnabled(False)
        p.setMouseEnabled(x=False, y=False)
        p.hideButtons()

    def set_title(self, text: str) -> None:
        if text != self.title:
            self.title = text
            _set_title(self.plot, text)
