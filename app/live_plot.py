"""Live plots of a recording page, joint by joint (10-s window), and the calibration curves forming.

`JointPlots(columns)` shows, for each joint the page's movement exercises (`vocabulary.MOVEMENT_ANGLES`),
one small plot with the joint's angle from the markers (left axis, degrees, the digit's colour) and, on a
second axis, the raw counts of the glove sensor that measures it (`vocabulary.ANGLE_SENSOR`, dark grey).
Beside them, for each of those sensors, its raw counts against its joint's angle over the take so far:
the calibration curve forming as the subject moves, with the range covered written in the corner.

Cost (a GUI QTimer calls `poll()` at ~30 Hz): each call reads the glove's new samples
(`RingBuffer.read_since`) into a preallocated rolling array (`Rolling`, one slice shift); every
`angle_every`-th call (15 Hz) the tracker's new frames go through the live angle estimator in one block
and the joint plots are redrawn: one `PathCurve` (a QGraphicsPathItem, painted in C++) per line, hairline
pens only (a wide line = shifted hairline copies), the 10-s window subsampled to `max_points`, NaN gaps
broken, the y range moved only when the data leaves it, the axes cached as pixmaps until their range
moves, the lines kept clear of the views' edges so that a repaint touches no axis; that redraw comes in
the call after the estimator's, not in the same one. Every `scatter_every`-th call (5 Hz) each scatter
takes its new points, half of the scatters at a time in the estimator's calls: 3x3-px dots added to an
image per sensor (`_Dots`), at most `SCATTER_POINTS` per sensor (thinned evenly when the take is
longer). The part behind the compact tab bar is not drawn until shown. No per-sample Python loop.
`benchmarks/live_plot.py` measures it.
"""
from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

from handcal.calibration.vocabulary import ANGLE_SENSOR, angle_name, angle_short, sensor_name, sensor_short

from handcal.hand_model.digits import DIGITS

pg.setConfigOptions(antialias=False, background="w", foreground="k")

DIGIT_COLOURS = {"thumb": (200, 40, 40), "index": (230, 130, 0), "middle": (40, 150, 60),
                 "ring": (30, 90, 200), "little": (140, 60, 170), "other": (90, 90, 90)}
SENSOR_COLOUR = (70, 70, 70)
SCATTER_POINTS = 900            # per sensor: a 15-s take at 60 Hz
MIN_SPAN = {"angle": 20.0, "raw": 60.0}   # a still joint looks still, not like noise filling the plot
TITLE_PT = 9
TITLE_ROW_PX = 18


def _title_width(text: str) -> int:
    font = QtGui.QFont()
    font.setPointSize(TITLE_PT)
    return QtGui.QFontMetrics(font).horizontalAdvance(text)


def _set_title(plot, text: str) -> None:
    plot.setTitle(text, size=f"{TITLE_PT}pt", justify="left")
    plot.layout.setRowFixedHeight(0, TITLE_ROW_PX)
    plot.titleLabel.setMaximumHeight(TITLE_ROW_PX)


def short_reason(why: str) -> str:
    """A few words for a small plot from the estimator's reason an angle is not shown."""
    if "thumb circle" in why:
        return "not shown until the thumb circle is recorded"
    if "too close" in why:
        return "not shown: markers too close to read it"
    return "not shown"


def digit_of(name: str) -> str:
    d = name.split("_", 1)[0]
    return d if d in DIGITS else "other"


class Rolling:
    """Preallocated rolling window: t (cap,), y (cap, C); the newest `n` rows are at the end."""

    def __init__(self, capacity: int, width: int):
        self.capacity = int(capacity)
        self.t = np.full(self.capacity, np.nan)
        self.y = np.full((self.capacity, int(width)), np.nan)
        self.n = 0

    def append(self, t: np.ndarray, y: np.ndarray) -> None:
        k = t.shape[0]
        if k == 0:
            return
        if k >= self.capacity:
            self.t[:] = t[-self.capacity:]
            self.y[:] = y[-self.capacity:]
        else:
            self.t[:-k] = self.t[k:]
            self.y[:-k] = self.y[k:]
            self.t[-k:] = t
            self.y[-k:] = y
        self.n = min(self.capacity, self.n + k)

    def clear(self) -> None:
        self.t[:] = np.nan
        self.y[:] = np.nan
        self.n = 0

    @property
    def newest(self) -> float | None:
        return float(self.t[-1]) if self.n else None

    def window(self, t_ref: float, window_s: float, max_points: int):
        """(x (m,) s relative to t_ref, y (m, C)) of the last `window_s`, subsampled to <= max_points rows
        (the newest row always kept)."""
        if self.n == 0:
            return np.empty(0), np.empty((0, self.y.shape[1]))
        start = self.capacity - self.n
        x = self.t[start:] - t_ref
        first = int(np.searchsorted(x, -window_s))
        step = max(1, int(np.ceil((x.size - first) / max_points)))
        sl = slice(x.size - 1 - ((x.size - 1 - first) // step) * step, None, step)
        return x[sl], self.y[start:][sl]

    def at(self, t: np.ndarray) -> np.ndarray:
        """(k, C): the rows linearly interpolated at times t (NaN outside the stored span)."""
        out = np.full((t.size, self.y.shape[1]), np.nan)
        if self.n < 2 or t.size == 0:
            return out
        start = self.capacity - self.n
        ts, ys = self.t[start:], self.y[start:]
        j = np.clip(np.searchsorted(ts, t), 1, ts.size - 1)
        t0, t1 = ts[j - 1], ts[j]
        w = np.where(t1 > t0, (t - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0)[:, None]
        inside = (t >= ts[0]) & (t <= ts[-1])
        out[inside] = ((1.0 - w) * ys[j - 1] + w * ys[j])[inside]
        return out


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


def _pixel(vb) -> tuple[float, float]:
    """One device pixel of a ViewBox in its data units (x, y: y down the screen is negative)."""
    (x0, x1), (y0, y1) = vb.viewRange()
    return (x1 - x0) / max(vb.width(), 1.0), -(y1 - y0) / max(vb.height(), 1.0)


def _col_span(a):
    """(min (C,), max (C,)) of each column of a (m, C), NaN ignored (NaN: nothing finite)."""
    if a.shape[0] == 0:
        return np.full(a.shape[1], np.nan), np.full(a.shape[1], np.nan)
    return np.fmin.reduce(a, axis=0), np.fmax.reduce(a, axis=0)


def scatter_stats(raw, angle):
    """Per column of raw, angle (m, k): (raw min, raw max, angle min, angle max (k,), NaN: no finite pair;
    rising (k,) bool: the angle grows with the counts (covariance >= 0)), finite pairs only."""
    ok = np.isfinite(raw) & np.isfinite(angle)
    r, a = np.where(ok, raw, np.nan), np.where(ok, angle, np.nan)
    rlo, rhi = _col_span(r)
    alo, ahi = _col_span(a)
    n = ok.sum(0)
    with np.errstate(invalid="ignore", divide="ignore"):
        dr = np.where(ok, raw - np.nansum(r, 0) / n, 0.0)
        da = np.where(ok, angle - np.nansum(a, 0) / n, 0.0)
    rising = (n < 2) | ((dr * da).sum(0) >= 0)
    return rlo, rhi, alo, ahi, rising


def _quiet(vb) -> None:
    """A ViewBox with nothing of its own to paint and no clipping (its items stay inside its range): Qt
    then calls no Python (paint, shape) for it on a repaint."""
    vb.setFlag(QtWidgets.QGraphicsItem.GraphicsItemFlag.ItemHasNoContents, True)
    vb.setFlag(QtWidgets.QGraphicsItem.GraphicsItemFlag.ItemClipsChildrenToShape, False)


class _Range:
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


def _small_axis(axis, width: int | None = None, values: bool = True) -> None:
    """Compact axis for small plots: 8-pt ticks inward, few labels (they must not crowd), fixed width."""
    from PySide6 import QtGui
    font = QtGui.QFont()
    font.setPointSize(8)
    axis.setStyle(tickLength=3, tickFont=font, maxTextLevel=0, showValues=values,
                  textFillLimits=[(0, 0.5), (2, 0.3)], tickTextOffset=2)
    axis.setTickDensity(0.45)                 # fewer ticks: the plots are small
    axis.setCacheMode(QtWidgets.QGraphicsItem.DeviceCoordinateCache)   # repainted only when its range moves
    if width is not None:
        axis.setWidth(width)


class _UncrowdedAxis(pg.AxisItem):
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


class _SmallPlot:
    """A small, fixed plot (no menu, no mouse, no buttons) with a long and a short title (`titles`)."""

    def __init__(self, titles: tuple[str, str], time_axis: bool = False):
        self.titles = titles
        axes = {"left": _UncrowdedAxis("left"), "right": _UncrowdedAxis("right")}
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


class JointPlot(_SmallPlot):
    """One joint: its angle (left axis, degrees) and, if the glove measures it, its sensor's raw counts on a
    second ViewBox (right axis)."""

    def __init__(self, column: str, sensor: str | None):
        self.column, self.sensor = column, sensor
        colour = DIGIT_COLOURS[digit_of(column)]
        super().__init__((angle_name(column), angle_short(column)), time_axis=True)
        p = self.plot
        p.setXRange(-10.2, 0.25, padding=0)       # the lines stay clear of the view's edges: no axis repainted with them
        p.disableAutoRange()
        p.setYRange(-5.0, MIN_SPAN["angle"] - 5.0, padding=0)   # before any angle: degrees, not 0-1
        left = p.getAxis("left")
        _small_axis(left, 30)
        left.setTextPen(pg.mkPen(colour))
        _small_axis(p.getAxis("bottom"))
        self.angle_curve = PathCurve(pg.mkPen(colour, width=2))
        p.vb.addItem(self.angle_curve, ignoreBounds=True)
        _quiet(p.vb)
        self.angle_range = _Range(MIN_SPAN["angle"])
        self._has_angle = self._has_sensor = False
        self.note, self.note_text = None, ""
        self.sensor_curve = self.vb2 = None
        p.showAxis("right")
        right = p.getAxis("right")
        _small_axis(right, 34, values=sensor is not None)
        self._no_sensor_label = None
        if sensor is None:                            # said on the axis the sensor would have
            self.fit_labels(1000.0)
        if sensor is not None:
            self.vb2 = pg.ViewBox(enableMouse=False, enableMenu=False)
            _quiet(self.vb2)
            self.vb2.setParentItem(p)                 # drawn over the plot's own view, in its geometry
            right.linkToView(self.vb2)
            right.setTextPen(pg.mkPen(SENSOR_COLOUR))
            self.vb2.setXLink(p.vb)
            self.vb2.disableAutoRange()
            self.sensor_curve = PathCurve(pg.mkPen(SENSOR_COLOUR, width=1))
            self.vb2.addItem(self.sensor_curve, ignoreBounds=True)
            self.sensor_range = _Range(MIN_SPAN["raw"])
            p.vb.sigResized.connect(self._sync)
            self._sync()

    NO_SENSOR_PX = 72             # "no sensor" runs up its axis: a row lower than this leaves it out

    def fit_labels(self, row_px: float) -> None:
        """"no sensor" on the right axis where the row is high enough for it (else it would run into the
        next row's); the title's tooltip says it in any case."""
        if self.sensor is not None:
            return
        show = row_px >= self.NO_SENSOR_PX
        if show != self._no_sensor_label:
            self._no_sensor_label = show
            right = self.plot.getAxis("right")
            if show:
                right.setLabel("no sensor", color="#777", **{"font-size": "8pt"})
            else:
                right.setLabel(None)
                right.showLabel(False)
            self.plot.setToolTip("no glove sensor measures this joint")

    def _sync(self, *_):
        self.vb2.setGeometry(self.plot.vb.geometry())

    def set_note(self, text: str) -> None:
        """A short grey note over the plot (why its angle is not drawn); '' removes it."""
        if text == self.note_text:
            return
        self.note_text = text
        if self.note is None:
            self.note = pg.TextItem("", color=(110, 110, 110), anchor=(0, 0))
            self.note.setParentItem(self.plot.vb)
            self.note.setPos(4, 2)
        self.note.setHtml(f"<span style='font-size:8pt; color:#6e6e6e'>{text}</span>" if text else "")

    def set_bottom(self, values: bool) -> None:
        """Time values, the unit on the 0 s tick, on the bottom axis (where no row below has this width)."""
        ax = self.plot.getAxis("bottom")
        ax.setStyle(showValues=values)
        ax.setHeight(None if values else 4)

    def has_data(self) -> bool:
        """Something to show: a sensor line, or an angle somewhere in the window."""
        return self._has_sensor or self._has_angle

    def set_angle(self, x, y, span=None) -> None:
        """span: (min, max) of y if known (NaN: none)."""
        r = self.angle_range.fit(y) if span is None else self.angle_range.fit_span(*span)
        if r is not None:
            self.plot.setYRange(*r, padding=0)
        self._has_angle = bool(span[0] == span[0]) if span is not None else bool(np.isfinite(y).any())
        self.angle_curve.set_data(x, y, _pixel(self.plot.vb))

    def set_sensor(self, x, y, span=None) -> None:
        if self.sensor_curve is None:
            return
        r = self.sensor_range.fit(y) if span is None else self.sensor_range.fit_span(*span)
        if r is not None:
            self.vb2.setYRange(*r, padding=0)
        self._has_sensor = bool(span[0] == span[0]) if span is not None else bool(np.isfinite(y).any())
        self.sensor_curve.set_data(x, y)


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


class SensorScatter(_SmallPlot):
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
        _small_axis(p.getAxis("left"), 30)
        _small_axis(p.getAxis("bottom"))
        _quiet(p.vb)
        self.argb = np.uint32(0xFF000000 | (colour[0] << 16) | (colour[1] << 8) | colour[2])
        self.dots = _Dots(p.vb, self.MARGIN)          # in the view's pixels, not the data's
        self.text = pg.TextItem("", color=(60, 60, 60), anchor=(0, 0))
        self.text.setParentItem(p.vb)
        self.text.setPos(2, 0)
        self._rising = True
        self.x_range, self.y_range = _Range(MIN_SPAN["raw"]), _Range(MIN_SPAN["angle"], top=0.35)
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


class JointPlots(QtWidgets.QWidget):
    """Joint by joint (left) and the sensors' raw-vs-angle scatters (right) of one recording page.

    Narrower than `SIDE_BY_SIDE_PX` (a 1024-px screen) the two share the space by a tab bar ("Joint by
    joint" / "Calibration curves forming"), so neither is squeezed below a readable size. Each grid takes
    the fewest columns (at most `MAX_COLUMNS`) that give every row `MIN_ROW_PX`, as long as a cell keeps
    `MIN_CELL_PX`;
    a row's titles are the plain names where they fit their cells, else the short ones ("Index MCP"); laid
    out again on resize."""

    SIDE_BY_SIDE_PX = 900
    MIN_ROW_PX = 78
    MIN_CELL_PX = {"joints": 180, "scatter": 150}
    MAX_COLUMNS = 4

    def __init__(self, columns, parent=None, window_s: float = 10.0, angle_every: int = 2,
                 scatter_every: int = 6, max_points: int = 120):
        super().__init__(parent)
        self.columns = tuple(columns)
        self.window_s = float(window_s)
        self.angle_every = max(1, int(angle_every))
        self.scatter_every = max(self.angle_every, int(scatter_every) // self.angle_every * self.angle_every)
        self.max_points = int(max_points)
        self.sensors = tuple(dict.fromkeys(ANGLE_SENSOR[c] for c in self.columns if ANGLE_SENSOR.get(c)))
        self._polls = 0
        self.legend = QtWidgets.QLabel(self.legend_text(True))
        self.scatter_legend = QtWidgets.QLabel(
            "<span style='font-size:9pt'><b>Calibration curves forming</b>: each sensor's raw counts "
            "against its joint's angle in this take; the range covered is in the corner.</span>")
        for lab in (self.legend, self.scatter_legend):
            lab.setWordWrap(True)
            lab.setAlignment(QtCore.Qt.AlignLeft | QtCore.Qt.AlignTop)
        self.joints_view = self._view()
        self.scatter_view = self._view()
        self.joint_plots = [JointPlot(c, ANGLE_SENSOR.get(c)) for c in self.columns]
        self.scatters = [SensorScatter(s, next(c for c in self.columns if ANGLE_SENSOR.get(c) == s))
                         for s in self.sensors]
        self._ncols = {"joints": None, "scatter": None}
        self._shown = {"joints": None, "scatter": None}   # the plots in each grid (None: all, before any data)
        self.scatter_empty = QtWidgets.QLabel(
            "<span style='font-size:9pt; color:#555'>No points yet: each sensor's curve appears here as soon "
            "as its joint's angle is known and the joint moves.</span>")
        self.scatter_empty.setWordWrap(True)
        self.scatter_empty.setAlignment(QtCore.Qt.AlignLeft | QtCore.Qt.AlignTop)
        self.scatter_empty.setVisible(False)
        left = QtWidgets.QVBoxLayout()
        left.setContentsMargins(0, 0, 0, 0)
        left.addWidget(self.legend)
        left.addWidget(self.joints_view, 1)
        right = QtWidgets.QVBoxLayout()
        right.setContentsMargins(0, 0, 0, 0)
        right.addWidget(self.scatter_legend)
        right.addWidget(self.scatter_empty)
        right.addWidget(self.scatter_view, 1)
        self.switch = QtWidgets.QTabBar()          # compact mode only: one of the two at a time
        self.switch.addTab("Joint by joint")
        self.switch.addTab("Calibration curves forming")
        self.switch.setExpanding(False)
        self.switch.setDrawBase(False)
        self.switch.currentChanged.connect(lambda _i: self._show_parts())
        row = QtWidgets.QHBoxLayout()
        row.setContentsMargins(0, 0, 0, 0)
        self._left = QtWidgets.QWidget()
        self._left.setLayout(left)
        self._right = QtWidgets.QWidget()
        self._right.setLayout(right)
        row.addWidget(self._left, 3)
        row.addWidget(self._right, 2)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.setSpacing(0)
        lay.addWidget(self.switch)
        lay.addLayout(row, 1)
        self.compact = None
        self._has_angles = True
        self._show_parts()
        self._arrange()
        self.joints_view.installEventFilter(self)
        self.scatter_view.installEventFilter(self)
        self.glove = self.angles = None
        self._glove_src = self._tracker_src = self._est = None
        self._glove_idx = {}
        self._angle_idx = {}
        self._sc_raw = self._sc_ang = None
        self._sc_t = None
        self._sc_cols = (np.empty(0, int), np.empty(0, int))
        self._sc_n = 0
        self._sc_gen = 0                               # changes when the points start afresh or are thinned
        self._sc_stride = 1
        self._sc_skip = 0
        self._sc_dirty = False                         # some scatter has points not drawn yet
        self._sc_pending = set()                       # which halves of them (0: even index, 1: odd)
        self.dropped = 0
        self._built = True

    @staticmethod
    def legend_text(angles: bool) -> str:
        """What the joint plots' lines are (without marker angles: the glove's lines only)."""
        if not angles:
            return ("<span style='font-size:9pt'><b>Joint by joint</b>: the glove sensor of each joint (raw counts, "
                    "right axis).</span>")
        return ("<span style='font-size:9pt'><b>Joint by joint</b>: coloured line = the joint's angle from the "
                "markers (degrees, left axis); <span style='color:#464646'>grey line = the glove sensor that "
                "measures it (raw counts, right axis)</span>.</span>")

    @staticmethod
    def _view() -> pg.GraphicsLayoutWidget:
        v = pg.GraphicsLayoutWidget()
        v.ci.setContentsMargins(0, 0, 0, 0)
        v.ci.setSpacing(2)
        v.setMinimumSize(100, 100)
        # repaint only what changed: the curves stay inside their views, so no axis is repainted with them
        v.setOptimizationFlag(QtWidgets.QGraphicsView.OptimizationFlag.DontAdjustForAntialiasing, True)
        v.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarAlwaysOff)
        v.setVerticalScrollBarPolicy(QtCore.Qt.ScrollBarAlwaysOff)
        return v

    def eventFilter(self, obj, event):
        if event.type() == QtCore.QEvent.Type.Resize and obj in (self.joints_view, self.scatter_view):
            self._arrange()
            QtCore.QTimer.singleShot(0, self, self._fit_grids)      # after the view's own resize handling
        return False

    def resizeEvent(self, event):
        super().resizeEvent(event)
        compact = self.width() < self.SIDE_BY_SIDE_PX
        if compact != self.compact:
            self.compact = compact
            self._show_parts()

    def _show_parts(self) -> None:
        """Side by side, or (compact) the part the tab bar chose; no scatter part without angles."""
        scatter = bool(self.scatters) and self._has_angles
        compact = bool(self.compact) and scatter
        self.switch.setVisible(compact)
        joints_was_hidden, scatter_was_hidden = self._left.isHidden(), self._right.isHidden()
        self._left.setVisible(not compact or self.switch.currentIndex() == 0)
        self._right.setVisible(scatter and (not compact or self.switch.currentIndex() == 1))
        if not getattr(self, "_built", False):
            return
        if joints_was_hidden and not self._left.isHidden():
            self._draw_joints()
        if scatter_was_hidden and not self._right.isHidden() and self._sc_raw is not None:
            self._draw_scatter()

    def _arrange(self) -> None:
        """Grids and titles for the current size (the plots are placed again only when the grid changes).

        One row per digit (its joints side by side: "Index MCP | Index PIP", a row of two as wide as a row of
        three) when every row keeps `MIN_DIGIT_ROW_PX`; otherwise packed row by row in the fewest columns (at
        most `MAX_COLUMNS`) that give every row `MIN_ROW_PX` while a cell keeps `MIN_CELL_PX`. A row's titles are the plain
        names when every one of the row fits its cell, else the short ones (one style per row)."""
        for key, view, plots in (("joints", self.joints_view, self.joint_plots),
                                 ("scatter", self.scatter_view, self.scatters)):
            shown = self._shown[key]
            if shown is not None:
                plots = [p for p in plots if p in shown]
            if not plots:
                if self._ncols[key]:
                    self._ncols[key] = []
                    view.ci.clear()
                continue
            width, height = max(view.width(), 1), max(view.height(), 1)
            min_cell = max(self.MIN_CELL_PX[key], max(_title_width(p.titles[1]) for p in plots) + 80)
            cells, ncols = self._cells(plots, width, height, min_cell, self.MIN_DIGIT_ROW_PX[key])
            if cells != self._ncols[key]:
                self._ncols[key] = cells
                view.ci.clear()
                covered = {}                          # row -> the grid columns its plots cover
                for r, c, span in cells:
                    covered.setdefault(r, set()).update(range(c, c + span))
                for item, (r, c, span) in zip(plots, cells):
                    view.ci.addItem(item.plot, row=r, col=c, colspan=span)
                    if key == "joints":               # a time axis serves the plots above it of the same span
                        item.set_bottom((r + 1, c, span) not in cells)
                    else:
                        item.set_bottom(not covered.get(r + 1, set()) & set(range(c, c + span)))
                for c in range(ncols):
                    view.ci.layout.setColumnStretchFactor(c, 1)
            fits = {}                                 # row -> every plain name of the row fits its cell
            for item, (r, _, span) in zip(plots, cells):
                ok = _title_width(item.titles[0]) <= width * span / ncols - 70         # less the two axes
                fits[r] = fits.get(r, True) and ok
            for item, (r, _, _) in zip(plots, cells):
                item.set_title(item.titles[0 if fits[r] else 1])
            row_px = height / max(1 + max(r for r, _, _ in cells), 1)
            for item in plots:
                if isinstance(item, JointPlot):
                    item.fit_labels(row_px)
        self._fit_grids()

    def _fit_grids(self) -> None:
        """Each grid as large as its view: a grid laid out while its titles were longer, or before its view
        had its new size, keeps a geometry wider than the view (cut off at the right) until something sets
        it again."""
        for view in (self.joints_view, self.scatter_view):
            vp = view.viewport().rect()
            g = view.ci.geometry()
            if abs(g.width() - vp.width()) > 1 or abs(g.height() - vp.height()) > 1:
                view.ci.setGeometry(QtCore.QRectF(0, 0, vp.width(), vp.height()))

    def _update_shown(self, key: str) -> None:
        """Only the plots with something to show go in the grid (laid out again when that set changes)."""
        plots = self.joint_plots if key == "joints" else self.scatters
        shown = frozenset(p for p in plots if p.has_data())
        if key == "scatter":
            empty = bool(plots) and not shown
            if empty != (not self.scatter_empty.isHidden()):
                self.scatter_empty.setVisible(empty)
                self.scatter_view.setVisible(not empty)
        if shown != self._shown[key]:
            self._shown[key] = shown
            self._ncols[key] = None
            self._arrange()

    MIN_DIGIT_ROW_PX = {"joints": 60, "scatter": 84}   # a scatter row has its own counts axis under it

    def _cells(self, plots, width, height, min_cell, min_digit_row):
        """([(row, col, colspan)] of each plot, the grid's number of columns)."""
        import math
        digits = list(dict.fromkeys(digit_of(p.column) for p in plots))
        per = [sum(1 for p in plots if digit_of(p.column) == d) for d in digits]
        if len(digits) > 1 and len(digits) * min_digit_row <= height and max(per) * min_cell <= width:
            ncols = math.lcm(*per)
            seen = {d: 0 for d in digits}
            out = []
            for p in plots:
                d = digit_of(p.column)
                span = ncols // per[digits.index(d)]
                out.append((digits.index(d), seen[d] * span, span))
                seen[d] += 1
            return out, ncols
        n = len(plots)
        fit_w = max(1, min(self.MAX_COLUMNS, n, int(width // min_cell)))
        ncols = next((k for k in range(1, fit_w + 1) if np.ceil(n / k) * self.MIN_ROW_PX <= height), fit_w)
        return [divmod(i, ncols) + (1,) for i in range(n)], ncols

    # ------------------------------------------------------------------ sources
    def attach(self, glove_source, tracker_source, estimator=None) -> None:
        """Plot these sources from their last `window_s` on. estimator: LiveAngleEstimator (None: no angles,
        e.g. marker files from the lab's tracker)."""
        self._glove_src, self._tracker_src, self._est = glove_source, tracker_source, estimator
        self.glove = self.angles = None
        if glove_source is not None:
            self.glove = Rolling(int(np.ceil(self.window_s * max(glove_source.rate_hz, 1.0) * 1.5)) + 16,
                                 len(glove_source.names))
            self._glove_idx = {s: i for i, s in enumerate(glove_source.names)}
            self._glove_seq = max(0, glove_source.buffer.seq - int(self.window_s * glove_source.rate_hz))
        self._raw = None
        self._geo_seen = getattr(estimator, "geometry", None)      # a test's stand-in may have none
        self.zero_changes = []                                     # source times the zero changed at
        if tracker_source is not None and estimator is not None:
            self.angles = Rolling(int(np.ceil(self.window_s * max(tracker_source.rate_hz, 1.0) * 1.5)) + 16,
                                  len(estimator.columns))
            if hasattr(estimator, "redraw"):                       # the markers of the window, to redraw it
                self._raw = Rolling(self.angles.capacity, 3 * len(tracker_source.names))
            self._angle_idx = {c: i for i, c in enumerate(estimator.columns)}
            self._angle_seq = max(0, tracker_source.buffer.seq - int(self.window_s * tracker_source.rate_hz))
        self._has_angles = self.angles is not None
        self.legend.setText(self.legend_text(self._has_angles))
        self._show_parts()
        targets = [next(c for c in self.columns if ANGLE_SENSOR.get(c) == s) for s in self.sensors]
        self._sc_cols = (np.array([self._glove_idx.get(s, -1) for s in self.sensors], dtype=int),
                         np.array([self._angle_idx.get(c, -1) for c in targets], dtype=int))
        self.clear_scatter(from_now=False)
        for jp in self.joint_plots:
            jp.set_angle(np.empty(0), np.empty(0))
            jp.set_sensor(np.empty(0), np.empty(0))
            jp.plot.getAxis("left").setStyle(showValues=self._has_angles)   # no degrees without angles

    def clear_scatter(self, from_now: bool = True, since: float | None = None) -> None:
        """Start the scatters afresh (a new take): with the frames after `since` (s, the sources' clock: the
        take's start), else from now on (else, from_now=False, the whole window)."""
        k = len(self.sensors)
        self._sc_raw = np.full((SCATTER_POINTS, k), np.nan)
        self._sc_ang = np.full((SCATTER_POINTS, k), np.nan)
        self._sc_n, self._sc_stride, self._sc_skip = 0, 1, 0
        self._sc_gen += 1
        self._sc_t = (float(since) if since is not None else
                      self.angles.newest if self.angles is not None and from_now else None)
        self._sc_dirty, self._sc_pending = True, {0, 1}
        self._draw_scatter()

    # ------------------------------------------------------------------ updates
    def poll(self) -> int:
        """Read the new samples; the angles every `angle_every`-th call and the joint plots in the call after
        it; each scatter every `scatter_every`-th call (half of them at a time, in the angles' calls), so
        that no call does two of these. Returns the number of new samples read."""
        self._polls += 1
        n = 0
        if self.glove is not None:
            self._glove_seq, t, data, dropped = self._glove_src.buffer.read_since(self._glove_seq)
            self.dropped += dropped
            if t.size:
                self.glove.append(t, data.reshape(t.size, -1))
                n += t.size
        every, sc_every = self.angle_every, self.scatter_every
        if self._polls % every == 0 and self.angles is not None:
            n += self._read_angles()
        if self._polls % every == 1 % every:
            # the poll after the estimator's (the same one when every == 1): the two never add up in one poll
            self._draw_joints()
        if self._sc_dirty:
            if sc_every < 2 * every:
                if self._polls % sc_every == 0:
                    self._draw_scatter()
            else:                                      # half of the sensors at a time, with the estimator
                step = sc_every // 2 // every * every
                for half in (0, 1):
                    if self._polls % sc_every == half * step:
                        self._draw_scatter(half)
        return n

    def _read_angles(self) -> int:
        self._angle_seq, t, pts, dropped = self._tracker_src.buffer.read_since(self._angle_seq)
        self.dropped += dropped
        if t.size == 0:
            return 0
        labels = tuple(self._tracker_src.names)
        a = np.asarray(self._est.update(pts, labels), dtype=float)
        self.angles.append(t, a)
        if self._raw is not None:
            self._raw.append(t, pts.reshape(t.size, -1))
            if self._est.geometry is not self._geo_seen:
                self._geo_seen = self._est.geometry
                self._redraw_window(labels)
        self._show_trust()
        if self.sensors and self.glove is not None:
            self._add_pairs()
        return int(t.size)

    def _redraw_window(self, labels) -> None:
        """The zero (the estimator's geometry) changed: the window's angles computed again on it from the
        markers kept, so that no line steps where it changed."""
        A, R = self.angles, self._raw
        n = min(A.n, R.n)
        if n == 0:
            return
        pts = R.y[R.capacity - n:].reshape(n, -1, 3)
        A.y[A.capacity - n:] = np.asarray(self._est.redraw(pts, labels), dtype=float)
        self.zero_changes.append(float(A.t[-1]))

    def _show_trust(self) -> None:
        """Each joint plot says when its angle is not shown, and why in short (the estimator's `untrusted`)."""
        why = getattr(self._est, "untrusted", None) or {}
        for jp in self.joint_plots:
            jp.set_note(short_reason(why[jp.column]) if jp.column in why else "")

    def _add_pairs(self) -> None:
        """Pair the angle frames not paired yet, up to the newest glove sample, with the glove's counts
        interpolated at their times (frames newer than the glove wait for its next block)."""
        A, G = self.angles, self.glove
        if A.n == 0 or G.n < 2:
            return
        start = A.capacity - A.n
        ta = A.t[start:]
        lo = int(np.searchsorted(ta, self._sc_t, side="right")) if self._sc_t is not None else 0
        hi = int(np.searchsorted(ta, G.newest, side="right"))
        if hi <= lo:
            return
        t, a = ta[lo:hi], A.y[start:][lo:hi]
        self._sc_t = float(t[-1])
        raw = G.at(t)
        gi, ai = self._sc_cols
        r = np.where(gi >= 0, raw[:, np.maximum(gi, 0)], np.nan)
        y = np.where(ai >= 0, a[:, np.maximum(ai, 0)], np.nan)
        keep = (self._sc_skip + np.arange(t.size)) % self._sc_stride == 0
        self._sc_skip = (self._sc_skip + t.size) % self._sc_stride
        r, y = r[keep], y[keep]
        while r.shape[0]:
            room = SCATTER_POINTS - self._sc_n
            if room == 0:                              # full: keep every 2nd point, take half as many from now
                half = self._sc_n // 2
                self._sc_raw[:half] = self._sc_raw[:self._sc_n:2][:half]
                self._sc_ang[:half] = self._sc_ang[:self._sc_n:2][:half]
                self._sc_raw[half:] = np.nan
                self._sc_ang[half:] = np.nan
                self._sc_n, self._sc_stride = half, 2 * self._sc_stride
                self._sc_gen += 1
                r, y = r[::2], y[::2]
                continue
            k = min(room, r.shape[0])
            self._sc_raw[self._sc_n:self._sc_n + k] = r[:k]
            self._sc_ang[self._sc_n:self._sc_n + k] = y[:k]
            self._sc_n += k
            r, y = r[k:], y[k:]
        self._sc_dirty, self._sc_pending = True, {0, 1}

    def _t_ref(self) -> float | None:
        ts = [r.newest for r in (self.glove, self.angles) if r is not None and r.n]
        return max(ts) if ts else None

    def _draw_joints(self) -> None:
        if self._left.isHidden():                      # the other tab: drawn when shown (_show_parts)
            return
        t_ref = self._t_ref()
        if t_ref is None:
            return
        if self.angles is not None and self.angles.n:
            xa, ya = self.angles.window(t_ref, self.window_s, self.max_points)
        else:
            xa = ya = None
        if self.glove is not None and self.glove.n:
            xg, yg = self.glove.window(t_ref, self.window_s, self.max_points)
        else:
            xg = yg = None
        if xa is not None:                             # every column's range at once
            alo, ahi = _col_span(ya)
        if xg is not None:
            glo, ghi = _col_span(yg)
        for jp in self.joint_plots:
            j = self._angle_idx.get(jp.column)
            if xa is not None and j is not None:
                jp.set_angle(xa, ya[:, j], (float(alo[j]), float(ahi[j])))
            k = self._glove_idx.get(jp.sensor) if jp.sensor else None
            if xg is not None and k is not None:
                jp.set_sensor(xg, yg[:, k], (float(glo[k]), float(ghi[k])))
        self._update_shown("joints")

    def _draw_scatter(self, half: int | None = None) -> None:
        """The scatters (half: only those of even (0) or odd (1) index) with the points not drawn yet."""
        if self._right.isHidden():                     # the other tab: drawn when shown (_show_parts)
            return
        halves = (0, 1) if half is None else (half,)
        self._sc_pending.difference_update(halves)
        self._sc_dirty = bool(self._sc_pending)
        n = self._sc_n
        cols = [j for j in range(len(self.scatters)) if j % 2 in halves]
        raw, ang = self._sc_raw[:n][:, cols], self._sc_ang[:n][:, cols]
        stats = scatter_stats(raw, ang)                # those sensors at once
        for i, j in enumerate(cols):
            self.scatters[j].set_points(raw[:, i], ang[:, i], self._sc_gen, tuple(v[i] for v in stats))
        self._update_shown("scatter")

    # ------------------------------------------------------------------ for the page
    def latest_angles(self):
        """(angle columns, newest row in degrees) or None (the 3-D hand view)."""
        if self.angles is None or not self.angles.n:
            return None
        return tuple(self._est.columns), self.angles.y[-1]

    def scatter_points(self, sensor: str):
        """(raw (m,), angle (m,)) collected so far for one sensor (tests)."""
        j = self.sensors.index(sensor)
        return self._sc_raw[:self._sc_n, j].copy(), self._sc_ang[:self._sc_n, j].copy()
