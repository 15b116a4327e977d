"""One sensor's calibration curve forming (`SensorScatter`): raw counts against its joint's angle over the
take so far, as dots in an image (`_Dots`), with the range covered (`scatter_stats`)."""
from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

from handcal.app.live_plots.items import quiet_view
from handcal.app.live_plots.rolling import col_span
from handcal.app.live_plots.small_plot import SmallPlot, SteadyRange, small_axis
from handcal.app.live_plots.style import DIGIT_COLOURS, MIN_SPAN, digit_of
from handcal.calibration.vocabulary import sensor_name, sensor_short


def scatter_stats(raw, angle):
    """Per column of raw, angle (m, k): (raw min, raw max, angle min, angle max (k,), NaN: no finite pair;
    rising (k,) bool: the angle grows with the counts (covariance >= 0)), finite pairs only."""
    ok = np.isfinite(raw) & np.isfinite(angle)
    r, a = np.where(ok, raw, np.nan), np.where(ok, angle, np.nan)
    rlo, rhi = col_span(r)
    alo, ahi = col_span(a)
    n = ok.sum(0)
    with np.errstate(invalid="ignore", divide="ignore"):
        dr = np.where(ok, raw - np.nansum(r, 0) / n, 0.0)
        da = np.where(ok, angle - np.nansum(a, 0) / n, 0.0)
    rising = (n < 2) | ((dr * da).sum(0) >= 0)
    return rlo, rhi, alo, ahi, rising


class _Dots(QtWidgets.QGraphicsItem):
    """An ARGB image (numpy (H, W) uint32, 0 = transparent) drawn 1:1 over its ViewBox, `margin` px of the
    edges left out (no dot is there: the ranges' margins), so no axis is repainted with it."""

    def __init__(self, parent, margin: int):
        super().__init__(parent)
        self.margin = int(margin)
        self.img = np.zeros((1, 1), np.uint32)
        self.qimg = None
        self._rect = QtCore.QRectF()

    def reset(self, w: int, h: int) -> None:
        self.prepareGeometryChange()
        self.img = np.zeros((max(h, 1), max(w, 1)), np.uint32)
        self.qimg = QtGui.QImage(self.img.data, self.img.shape[1], self.img.shape[0], 4 * self.img.shape[1],
                                 QtGui.QImage.Format.Format_ARGB32_Premultiplied)
        m = self.margin
        self._rect = QtCore.QRectF(m, m, max(w - 2 * m, 0), max(h - 2 * m, 0))
        self.update()

    def boundingRect(self):
        return self._rect

    def paint(self, painter, option, widget=None):
        if self.qimg is not None and not self._rect.isEmpty():
            painter.drawImage(self._rect, self.qimg, self._rect)


class SensorScatter(SmallPlot):
    """One sensor: raw counts (x) against its joint's angle (y) over the take so far, and the range covered.

    The points are 3x3-pixel dots in an image the size of the view (`_Dots`): each update adds only the new
    points to it, so its cost does not grow with the take; it is drawn afresh from all the points kept only
    when a range moves, the view is resized or the points start afresh or are thinned (a new `generation`)."""

    DOT = 3                                           # px
    MARGIN = 2                                        # px of the view's edges the image leaves out

    def __init__(self, sensor: str, column: str):
        self.sensor, self.column = sensor, column
        colour = DIGIT_COLOURS[digit_of(column)]
        super().__init__((sensor_name(sensor), sensor_short(sensor)))
        p = self.plot
        p.disableAutoRange()
        small_axis(p.getAxis("left"), 30)
        small_axis(p.getAxis("bottom"))
        quiet_view(p.vb)
        self.argb = np.uint32(0xFF000000 | (colour[0] << 16) | (colour[1] << 8) | colour[2])
        self.dots = _Dots(p.vb, self.MARGIN)          # in the view's pixels, not the data's
        self.text = pg.TextItem("", color=(60, 60, 60), anchor=(0, 0))
        self.text.setParentItem(p.vb)
        self.text.setPos(2, 0)
        self._rising = True
        self.x_range, self.y_range = SteadyRange(MIN_SPAN["raw"]), SteadyRange(MIN_SPAN["angle"], top=0.35)
        self._shown = None
        self._key = None                              # what the image was drawn for: size, ranges
        self._n = 0                                   # points (of those given) already in the image
        self._gen = None
        self._pts = (np.empty(0), np.empty(0))
        p.vb.sigResized.connect(self._resized)

    def set_bottom(self, values: bool) -> None:
        ax = self.plot.getAxis("bottom")
        ax.setHeight(None)
        if values != bool(ax.labelText):
            self.plot.setLabel("bottom", "raw (counts)" if values else None, **{"font-size": "8pt"})

    def has_data(self) -> bool:
        """Some point to show (an empty scatter is not put in the grid: no 0-1 axes)."""
        raw, angle = self._pts
        return bool((np.isfinite(raw) & np.isfinite(angle)).any())

    def getData(self):
        """(raw, angle) of the points shown (finite pairs)."""
        raw, angle = self._pts
        ok = np.isfinite(raw) & np.isfinite(angle)
        return raw[ok], angle[ok]

    def _resized(self, *_):
        self._key = None
        self._redraw()
        if self._shown:
            self._place_text(self.getData()[1].max() if self.has_data() else float("nan"))

    def set_points(self, raw, angle, generation: int = 0, stats=None) -> None:
        """raw, angle (m,): every point kept so far (NaN: none). A call with the same `generation` as the last
        one has the same first points and maybe more: only the new ones are added to the image (the caller
        changes it when it starts afresh or thins the points). stats: (raw min, raw max, angle min, angle
        max, rising) of the finite pairs if known (`scatter_stats`)."""
        if stats is None:
            stats = tuple(v[0] for v in scatter_stats(raw[:, None], angle[:, None]))
        rlo, rhi, alo, ahi, rising = stats
        n_old = self._n if generation == self._gen and raw.size >= self._n else 0
        self._gen = generation
        self._pts = (raw, angle)
        rx, ry = self.x_range.fit_span(rlo, rhi), self.y_range.fit_span(alo, ahi)
        if rx is not None:
            self.plot.setXRange(*rx, padding=0)
        if ry is not None:
            self.plot.setYRange(*ry, padding=0)
        self._n = n_old
        self._redraw()
        if not rlo == rlo:                            # no finite pair
            self._set_text("")
            return
        self._rising = rising
        def deg(v):
            return f"{int(round(v))}".replace("-", "\u2212")      # never "-0"
        self._set_text(f"{rlo:.0f}\u2013{rhi:.0f} counts\n{deg(alo)}\u2013{deg(ahi)}\u00b0")
        self._place_text(ahi)

    def _pixels(self):
        """(x, y) view pixels of the finite points (y down)."""
        vb = self.plot.vb
        (x0, x1), (y0, y1) = vb.viewRange()
        raw, angle = self.getData()
        return (raw - x0) * (vb.width() / (x1 - x0)), (y1 - angle) * (vb.height() / (y1 - y0))

    def text_rect(self) -> QtCore.QRectF:
        """The range text's rectangle in view pixels (empty when not shown)."""
        if not self._shown or not self.text.isVisible():
            return QtCore.QRectF()
        br = self.text.textItem.boundingRect()
        w, h = br.width(), br.height()
        x = self.text.pos().x() - (w if self.text.anchor[0] else 0.0)
        return QtCore.QRectF(x, self.text.pos().y(), w, h).adjusted(2, 2, -2, -2)

    def _place_text(self, ahi: float) -> None:
        """The range text in a top corner with no point under it: the corner the points leave free (top left
        for a rising curve), else the other, else the view's top is raised until the band under the text
        is free (hidden when the view is too low for that)."""
        vb = self.plot.vb
        w, h = vb.width(), vb.height()
        br = self.text.textItem.boundingRect()
        tw, th = br.width() - 4, br.height() - 4
        corners = ((0.0, (2.0, 0.0)), (1.0, (w - 2.0, 0.0)))
        if not self._rising:
            corners = corners[::-1]
        px, py = self._pixels()
        for ax, (x, y) in corners:
            left = x - tw - 2 if ax else x
            hit = (px + self.DOT >= left) & (px - self.DOT <= left + tw + 4) & (py - self.DOT <= th + 2)
            if not hit.any():
                self.text.setVisible(True)
                self.text.setAnchor((ax, 0))
                self.text.setPos(x, y)
                return
        f = (th + 2 + self.DOT) / max(h, 1.0)
        if f > 0.6 or not ahi == ahi:
            self.text.setVisible(False)                   # no room: the range is in the tooltip
            self.plot.setToolTip(self._shown.replace("\n", ", "))
            return
        (y0, y1) = vb.viewRange()[1]
        top = (ahi - f * y0) / (1.0 - f) + 1e-6
        if top > y1:
            self.plot.setYRange(y0, top, padding=0)
            self.y_range.cur = (y0, top)
            self._redraw()
        ax, (x, y) = corners[0]
        self.text.setVisible(True)
        self.text.setAnchor((ax, 0))
        self.text.setPos(x, y)

    def _redraw(self) -> None:
        """Add the points not in the image yet (all of them when the image is stale)."""
        vb = self.plot.vb
        w, h = int(vb.width()), int(vb.height())
        (x0, x1), (y0, y1) = vb.viewRange()
        key = (w, h, x0, x1, y0, y1)
        if key != self._key:
            self._key = key
            self.dots.reset(w, h)
            self._n = 0
        raw, angle = self._pts
        new_r, new_a = raw[self._n:], angle[self._n:]
        self._n = raw.size
        if new_r.size == 0 or w < 2 or h < 2:
            return
        ok = np.isfinite(new_r) & np.isfinite(new_a)
        px = np.floor((new_r[ok] - x0) * (w / (x1 - x0))).astype(int)
        py = np.floor((y1 - new_a[ok]) * (h / (y1 - y0))).astype(int)
        d = np.arange(self.DOT) - self.DOT // 2
        X = (px[:, None] + d[None, :]).repeat(self.DOT, 0).ravel()          # each dot's DOT x DOT pixels
        Y = (py[:, None] + d[None, :]).repeat(self.DOT, 1).ravel()
        inside = (X >= 0) & (X < w) & (Y >= 0) & (Y < h)
        self.dots.img[Y[inside], X[inside]] = self.argb
        self.dots.update()

    def _set_text(self, text: str) -> None:
        """The range covered, two short lines in 8 pt (a small plot's corner)."""
        if text != self._shown:
            self._shown = text
            html = text.replace("\n", "<br>")
            self.text.setHtml(f"<span style='font-size:8pt; color:#3c3c3c'>{html}</span>" if text else "")

    def range_text(self) -> str:
        """The range covered as shown, one line per row ('' before any point)."""
        return self._shown or ""
