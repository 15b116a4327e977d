"""A recording page's live plots (`JointPlots`): the joint plots and the scatters in two grids, fed from the
live sources' ring buffers by `poll()`."""
from __future__ import annotations

import math

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from handcal.app.live_plots.joint import JointPlot, short_reason
from handcal.app.live_plots.rolling import Rolling, col_span
from handcal.app.live_plots.scatter import SensorScatter, scatter_stats
from handcal.app.live_plots.style import digit_of, title_width
from handcal.calibration.vocabulary import ANGLE_SENSOR


SCATTER_POINTS = 900            # per sensor: a 15-s take at 60 Hz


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
        row.setSpacing(self.COLUMN_GAP_PX)             # the two legends side by side did not run into each other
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
            min_cell = max(self.MIN_CELL_PX[key], max(title_width(p.titles[1]) for p in plots) + 80)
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
                ok = title_width(item.titles[0]) <= width * span / ncols - 70         # less the two axes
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

    MIN_DIGIT_ROW_PX = {"joints": 60, "scatter": 84}
    COLUMN_GAP_PX = 10                                 # between the joint plots and the scatters   # a scatter row has its own counts axis under it

    def _cells(self, plots, width, height, min_cell, min_digit_row):
        """([(row, col, colspan)] of each plot, the grid's number of columns)."""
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
        self._raw = self._geo_seen = None
        self.zero_changes = []                                     # source times the zero changed at
        if tracker_source is not None and estimator is not None:
            self.angles = Rolling(int(np.ceil(self.window_s * max(tracker_source.rate_hz, 1.0) * 1.5)) + 16,
                                  len(estimator.columns))
            self._raw = Rolling(self.angles.capacity, 3 * len(tracker_source.names))   # to redraw the window
            self._geo_seen = estimator.geometry                    # the zero the window is drawn on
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
        a = np.asarray(self._est.update(pts, labels, t), dtype=float)
        self.angles.append(t, a)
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
        why = self._est.untrusted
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
            alo, ahi = col_span(ya)
        if xg is not None:
            glo, ghi = col_span(yg)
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
