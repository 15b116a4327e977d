"""Live scrolling plots: the 14 raw glove signals beside the angles from the markers (10-s window).

A GUI QTimer (~30 Hz) calls `LivePlots.poll()`: it reads each source's ring buffer with
`read_since`, appends the block to a preallocated rolling numpy array (one slice copy, no per-sample
loop) and calls `setData` on one PlotCurveItem per digit (no antialias, skipFiniteCheck, no auto-range).
The marker angles (the live angle estimator costs ~1.2 ms a call, mostly fixed overhead) are
updated every `angle_every`-th poll (default 2: 15 Hz) with all the frames since the last one.
"""
from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtWidgets

from hand_model.digits import DIGITS

pg.setConfigOptions(antialias=False, background="w", foreground="k")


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


DIGIT_COLOURS = {"thumb": (200, 40, 40), "index": (230, 130, 0), "middle": (40, 150, 60),
                 "ring": (30, 90, 200), "little": (140, 60, 170), "other": (90, 90, 90)}


def digit_groups(names) -> dict[str, list[int]]:
    """Column indices per digit (by the name's first word: thumb_near, index_mcp_fe, ...), in DIGITS order."""
    groups: dict[str, list[int]] = {}
    for i, n in enumerate(names):
        d = n.split("_", 1)[0]
        groups.setdefault(d if d in DIGITS else "other", []).append(i)
    return {d: groups[d] for d in (*DIGITS, "other") if d in groups}


class StreamPlot:
    """One source -> one plot; columns drawn as ONE curve item per digit (colour = digit).

    Each digit's columns are concatenated into a single path with breaks between columns and at NaN
    samples (`connect` mask), so a repaint draws ~5 items instead of one per column; the window is
    subsampled to at most `max_points` per column. `transform(t, data)` -> (t, y (k, C)) optional.
    """

    def __init__(self, plot: pg.PlotItem, names, rate_hz: float, window_s: float, transform=None,
                 legend: pg.LegendItem | None = None, max_points: int = 150):
        self.plot = plot
        self.names = tuple(names)
        self.window_s = float(window_s)
        self.transform = transform
        self.max_points = int(max_points)
        self.rolling = Rolling(int(np.ceil(window_s * max(rate_hz, 1.0) * 1.5)) + 16, len(self.names))
        self.seq = 0
        self.dropped = 0
        plot.setClipToView(False)                 # the window is already exactly what is shown
        plot.setXRange(-window_s, 0.0, padding=0)
        plot.disableAutoRange()                   # y range moves only when the data leaves it (fewer
        self._yrange = None                       # axis redraws than auto-ranging every frame)
        plot.showGrid(x=False, y=True, alpha=0.2)
        self.groups = digit_groups(self.names)
        self.curves = []
        for d, cols in self.groups.items():         # bare curve items: lighter setData than PlotDataItem
            pen = pg.mkPen(DIGIT_COLOURS[d], width=1)
            curve = pg.PlotCurveItem(pen=pen, skipFiniteCheck=True, antialias=False)
            plot.addItem(curve)
            self.curves.append(curve)
        self._conn = {}                           # (n columns, m) -> the column-break connect mask
        if legend is not None:                    # beside the plot, never over the data
            legend.clear()
            for c, (d, cols) in zip(self.curves, self.groups.items()):
                legend.addItem(c, f"{d} ({len(cols)})")

    def reset(self, seq: int = 0) -> None:
        self.rolling.clear()
        self.seq = seq

    def _fit_y(self, ys) -> None:
        fin = ys[np.isfinite(ys)]
        if fin.size == 0:
            return
        lo, hi = float(fin.min()), float(fin.max())
        span = max(hi - lo, 1.0)
        cur = self._yrange
        if cur is None or lo < cur[0] or hi > cur[1] or (cur[1] - cur[0]) > 3.0 * span:
            self._yrange = (lo - 0.15 * span, hi + 0.15 * span)
            self.plot.setYRange(*self._yrange, padding=0)

    def window(self):
        """(x (m,) s relative to the newest sample, y (m, C)) of the visible, subsampled window."""
        r = self.rolling
        start = r.capacity - r.n
        x = r.t[start:] - r.t[-1]
        first = int(np.searchsorted(x, -self.window_s - 0.2))
        step = max(1, int(np.ceil((x.size - first) / self.max_points)))
        sl = slice(x.size - 1 - ((x.size - 1 - first) // step) * step, None, step)   # keeps the newest
        return x[sl], r.y[start:][sl]

    def poll(self, buffer) -> int:
        """Read what is new in `buffer`, append it, redraw. Returns the number of new samples."""
        self.seq, t, data, dropped = buffer.read_since(self.seq)
        self.dropped += dropped
        if t.size == 0:
            return 0
        if self.transform is not None:
            t, data = self.transform(t, data)
        else:
            data = data.reshape(t.size, -1)
        self.rolling.append(t, data)
        x, ys = self.window()
        self._fit_y(ys)
        m = x.size
        for curve, cols in zip(self.curves, self.groups.values()):
            Y = ys[:, cols].T.reshape(-1)                       # column after column
            X = np.tile(x, len(cols))
            bad = ~np.isfinite(Y)
            conn = self._conn.get((len(cols), m))
            if conn is None:
                conn = np.ones(Y.size, dtype=bool)
                conn[m - 1::m] = False                          # no line from one column to the next
                self._conn[(len(cols), m)] = conn
            if bad.any():
                conn = conn & ~bad
                conn[:-1] &= ~bad[1:]
                Y = Y.copy()
                Y[bad] = np.nanmin(Y) if not bad.all() else 0.0  # never drawn (no line touches them)
            curve.setData(X, Y, connect=conn, skipFiniteCheck=True)
        return int(t.size)


class LivePlots(QtWidgets.QWidget):
    """Glove raw counts (left) and marker angles in degrees (right), side by side, scrolling."""

    def __init__(self, parent=None, window_s: float = 10.0, angle_every: int = 2):
        super().__init__(parent)
        self.window_s = window_s
        self.angle_every = max(1, int(angle_every))
        self._polls = 0
        self.view = pg.GraphicsLayoutWidget()
        self.view.ci.setContentsMargins(2, 2, 2, 2)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(self.view)
        self.glove_plot = self.view.addPlot(row=0, col=0, title="Glove (raw counts)")
        self.glove_legend = pg.LegendItem(labelTextSize="8pt")
        self.view.addItem(self.glove_legend, row=0, col=1)
        self.angle_plot = self.view.addPlot(row=0, col=2, title="Marker angles (deg)")
        self.angle_legend = pg.LegendItem(labelTextSize="8pt")
        self.view.addItem(self.angle_legend, row=0, col=3)
        for p in (self.glove_plot, self.angle_plot):
            p.setLabel("bottom", "time (s)")
            p.setMenuEnabled(False)
            p.setMouseEnabled(x=False, y=True)
        self.glove_stream: StreamPlot | None = None
        self.angle_stream: StreamPlot | None = None
        self._glove_src = None
        self._tracker_src = None

    def attach(self, glove_source, tracker_source, estimator=None) -> None:
        """Plot these sources (from their current position on). estimator: LiveAngleEstimator or None."""
        for item in (self.glove_plot, self.angle_plot):
            item.clear()
        self._glove_src, self._tracker_src = glove_source, tracker_source
        self.glove_stream = self.angle_stream = None
        if glove_source is not None:
            self.glove_stream = StreamPlot(self.glove_plot, glove_source.names, glove_source.rate_hz, self.window_s,
                                           legend=self.glove_legend)
            self.glove_stream.reset(max(0, glove_source.buffer.seq - int(self.window_s * glove_source.rate_hz)))
        if tracker_source is not None and estimator is not None:
            labels = tuple(tracker_source.names)
            columns = tuple(estimator.columns)

            def to_angles(t, pts, _est=estimator, _labels=labels):
                return t, np.asarray(_est.update(pts, _labels), dtype=float)

            self.angle_stream = StreamPlot(self.angle_plot, columns, tracker_source.rate_hz, self.window_s,
                                           transform=to_angles, legend=self.angle_legend)
            self.angle_stream.reset(max(0, tracker_source.buffer.seq - int(self.window_s * tracker_source.rate_hz)))

    def poll(self) -> int:
        """Glove plot every call; angle plot every `angle_every`-th call (all frames since the last)."""
        n = 0
        self._polls += 1
        if self.glove_stream is not None:
            n += self.glove_stream.poll(self._glove_src.buffer)
        if self.angle_stream is not None and self._polls % self.angle_every == 0:
            n += self.angle_stream.poll(self._tracker_src.buffer)
        return n

    @property
    def dropped(self) -> int:
        return sum(s.dropped for s in (self.glove_stream, self.angle_stream) if s is not None)
