"""One joint's live plot (`JointPlot`): its angle from the markers and its glove sensor's raw counts, 10-s
window; the short note saying why an angle is not shown (`short_reason`)."""
from __future__ import annotations

import numpy as np
import pyqtgraph as pg

from handcal.app.live_plots.items import PathCurve, device_pixel, quiet_view
from handcal.app.live_plots.small_plot import SmallPlot, SteadyRange, small_axis
from handcal.app.live_plots.style import DIGIT_COLOURS, MIN_SPAN, SENSOR_COLOUR, digit_of
from handcal.calibration.vocabulary import angle_name, angle_short


def short_reason(why: str) -> str:
    """A few words for a small plot from the estimator's reason an angle is not shown."""
    if "thumb circle" in why:
        return "not shown before the thumb circles"       # the step list's words; short: a small plot
    if "too close" in why:
        return "not shown: markers too close to read it"
    return "not shown"


class JointPlot(SmallPlot):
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
        small_axis(left, 30)
        left.setTextPen(pg.mkPen(colour))
        small_axis(p.getAxis("bottom"))
        self.angle_curve = PathCurve(pg.mkPen(colour, width=2))
        p.vb.addItem(self.angle_curve, ignoreBounds=True)
        quiet_view(p.vb)
        self.angle_range = SteadyRange(MIN_SPAN["angle"])
        self._has_angle = self._has_sensor = False
        self.note, self.note_text = None, ""
        self.sensor_curve = self.vb2 = None
        p.showAxis("right")
        right = p.getAxis("right")
        small_axis(right, 34, values=sensor is not None)
        self._no_sensor_label = None
        if sensor is None:                            # said on the axis the sensor would have
            self.fit_labels(1000.0)
        if sensor is not None:
            self.vb2 = pg.ViewBox(enableMouse=False, enableMenu=False)
            quiet_view(self.vb2)
            self.vb2.setParentItem(p)                 # drawn over the plot's own view, in its geometry
            right.linkToView(self.vb2)
            right.setTextPen(pg.mkPen(SENSOR_COLOUR))
            self.vb2.setXLink(p.vb)
            self.vb2.disableAutoRange()
            self.sensor_curve = PathCurve(pg.mkPen(SENSOR_COLOUR, width=1))
            self.vb2.addItem(self.sensor_curve, ignoreBounds=True)
            self.sensor_range = SteadyRange(MIN_SPAN["raw"])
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
            # over the sensor's view (drawn over the angle's) on a light ground: readable over the grey line
            self.note = pg.TextItem("", color=(110, 110, 110), anchor=(0, 0), fill=pg.mkBrush(255, 255, 255, 215))
            self.note.setParentItem(self.top_view())
            self.note.setPos(4, 2)
            self.plot.vb.sigResized.connect(self._fit_note)
        self.note.setHtml(f"<span style='font-size:8pt; color:#6e6e6e'>{text}</span>" if text else "")
        self._fit_note()

    def top_view(self):
        """The view drawn last over this plot: the sensor's if the glove measures the joint, else the angle's."""
        return self.vb2 if self.vb2 is not None else self.plot.vb

    def _fit_note(self, *_) -> None:
        """The note wrapped to its plot's width: it stays inside the plot, off its neighbour's axis."""
        self.note.setTextWidth(max(self.plot.vb.width() - 8, 40))

    def set_bottom(self, values: bool) -> None:
        """Time values, the unit on the 0 s tick, on the bottom axis (where no row below has this width)."""
        ax = self.plot.getAxis("bottom")
        ax.setStyle(showValues=values)
        ax.setHeight(None if values else 4)

    def has_data(self) -> bool:
        """Something to show: a sensor line, an angle somewhere in the window, or why the angle is not drawn
        (a DIP its markers cannot give has no sensor either: left out, the page would not say why)."""
        return self._has_sensor or self._has_angle or bool(self.note_text)

    def set_angle(self, x, y, span=None) -> None:
        """span: (min, max) of y if known (NaN: none)."""
        r = self.angle_range.fit(y) if span is None else self.angle_range.fit_span(*span)
        if r is not None:
            self.plot.setYRange(*r, padding=0)
        self._has_angle = bool(span[0] == span[0]) if span is not None else bool(np.isfinite(y).any())
        self.angle_curve.set_data(x, y, device_pixel(self.plot.vb))

    def set_sensor(self, x, y, span=None) -> None:
        if self.sensor_curve is None:
            return
        r = self.sensor_range.fit(y) if span is None else self.sensor_range.fit_span(*span)
        if r is not None:
            self.vb2.setYRange(*r, padding=0)
        self._has_sensor = bool(span[0] == span[0]) if span is not None else bool(np.isfinite(y).any())
        self.sensor_curve.set_data(x, y)
