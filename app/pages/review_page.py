"""Review: the verdict first, then the evidence.

- The verdict (`handcal.calibration.checks.verdict.review_verdict` through the controller): its headline coloured
  green / amber / red, its notes (drift, sensors left out) and what processing skipped in full below, bounded
  (more scrolls).
- Overview: every sensor at once in plain names: PASS / CHECK / FAIL, the validation RMS, the mean and SD
  drawn against the paper's +-5 deg band, the calibrated range, and why it is not green.
- Sensor fits and errors (the paper's Figs. 7-9): the fitted curve over its calibration points with the
  validation reference (angle vs raw), the calibrated range shaded, validation readings beyond it in red
  (extrapolation flagged), a curve that turns back flagged; the validation error vs time and vs raw. Each
  plot's data area at least PLOT_MIN_PX high: a low window scrolls the plots (1024 x 700 is the smallest).
- Accuracy tables, titled as in the paper, and the summary text.
- Warnings: what processing found (angles the markers could not determine, out-of-range values, ...).
- Redo: the take that feeds the worst sensor (`verdict.redo`), or any other; run processing again.
"""
from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

from handcal.app.fit_table import fill_table_tabs, fit_tab_titles, page_tables, summary_notes, summary_view
from handcal.app.pages.base import BasePage
from handcal.app.style import BoundedScrollArea, set_state_label, text_label
from handcal.calibration.checks.validator import validated_short
from handcal.calibration.checks.verdict import GREEN_RMS_DEG
from handcal.calibration.vocabulary import (ERROR_AXIS, NO_SD, SIGN_CONVENTION, bias_words, counts_words,
                                            error_axis, method_name, plain_words, sign_convention, validator_words)

_GREY, _BLACK, _BLUE, _RED = (150, 150, 150), (20, 20, 20), (30, 90, 200), (200, 30, 40)
_DARK_GREY = (90, 90, 90)       # the reference error drawn over the blue best error
VERDICT_WORDS = {"green": "PASS", "amber": "CHECK", "red": "FAIL"}
VERDICT_COLOURS = {"green": QtGui.QColor(30, 122, 60), "amber": QtGui.QColor(199, 120, 0),
                   "red": QtGui.QColor(176, 0, 32)}
BAND_DEG = 10.0             # the overview's mean +- SD bars run over -10..+10 deg (the +-5 deg band shaded)
SCALE_TEXT = f"\u2212{BAND_DEG:g}\u00b0     0     +{BAND_DEG:g}\u00b0"     # the glyph's scale, under its header
PLOT_MIN_PX = 120           # each plot's data area at least this high: a lower page scrolls the plots
NOTES_MAX_LINES = 5         # the verdict's notes (drift, left out) up to this many lines; more scrolls


def _arr(d, key):
    a = d.get(key)
    return np.asarray(a, dtype=float).ravel() if a is not None else np.empty(0)


def _num(x, fmt="{:.1f}"):
    return fmt.format(x) if x is not None and np.isfinite(x) else "\u2013"


def _error_words(s) -> str:
    """'mean error −11.7° (reads 11.7° high), SD 1.1°' of a SensorVerdict (reference − glove); an SD that
    could not be computed said as such."""
    from handcal.calibration.checks.validation import sd_text

    if s.mean_deg is None or not np.isfinite(s.mean_deg):
        return "no validation error to show"
    sd = sd_text(s.sd_deg, s.n)
    words = bias_words(s.mean_deg)
    mean = f"{s.mean_deg:+.1f}" if words else "0.0"          # no '-0.0' for a bias that rounds to nothing
    return (f"mean error {mean}\u00b0" + (f" ({words}), " if words else ", ")
            + (sd if sd.startswith(NO_SD) else f"SD {sd}\u00b0"))


class BandDelegate(QtWidgets.QStyledItemDelegate):
    """The overview's accuracy cell: mean +- SD (deg; reference - glove) as a bar over -10..+10 with the
    +-5 deg band shaded and ticks at -10, -5, 0, +5, +10 (the header gives the scale); an SD that could not
    be computed draws no bar, only the mean."""

    def paint(self, painter, option, index):
        data = index.data(QtCore.Qt.UserRole)
        super().paint(painter, option, index)
        if not data:
            return
        mean, sd, colour = data
        r = QtCore.QRectF(option.rect).adjusted(6, 5, -6, -5)
        painter.save()

        def x(v):
            return r.left() + r.width() * (np.clip(v, -BAND_DEG, BAND_DEG) + BAND_DEG) / (2 * BAND_DEG)
        painter.fillRect(QtCore.QRectF(x(-GREEN_RMS_DEG), r.top(), x(GREEN_RMS_DEG) - x(-GREEN_RMS_DEG), r.height()),
                         QtGui.QColor(220, 240, 225))
        painter.setPen(QtGui.QPen(QtGui.QColor(150, 150, 150), 1))
        painter.drawLine(QtCore.QPointF(x(0), r.top()), QtCore.QPointF(x(0), r.bottom()))
        for v in (-BAND_DEG, -GREEN_RMS_DEG, GREEN_RMS_DEG, BAND_DEG):
            painter.drawLine(QtCore.QPointF(x(v), r.bottom() - 3), QtCore.QPointF(x(v), r.bottom()))
        if np.isfinite(mean):
            c = VERDICT_COLOURS.get(colour, QtGui.QColor(60, 60, 60))
            y = r.center().y()
            painter.setPen(QtGui.QPen(c, 2))
            if sd is not None and np.isfinite(sd):
                painter.drawLine(QtCore.QPointF(x(mean - sd), y), QtCore.QPointF(x(mean + sd), y))
            painter.setBrush(c)
            painter.drawEllipse(QtCore.QPointF(x(mean), y), 4, 4)
        painter.restore()


class ReviewPage(BasePage):
    def __init__(self, controller):
        super().__init__(controller, "Review", "The verdict of this calibration, sensor by sensor, and the evidence "
                                               "behind it, before you export.")
        self.verdict = text_label("", "pageText")          # the headline, coloured: the counts
        self.lag = text_label("", "hint")
        self.verdict_notes = text_label("", "pageText")    # the verdict's other sentences, what was skipped
        notes = QtWidgets.QWidget()
        QtWidgets.QVBoxLayout(notes).setContentsMargins(0, 0, 0, 0)
        notes.layout().addWidget(self.verdict_notes)
        self.notes_area = BoundedScrollArea(notes)
        self.notes_area.setSizePolicy(QtWidgets.QSizePolicy.Preferred, QtWidgets.QSizePolicy.Fixed)
        # overview: every sensor at once
        self.overview = QtWidgets.QTableWidget(0, 5)
        self.overview.setHorizontalHeaderLabels(["Sensor", "Verdict", "RMS (\u00b0)",
                                                 f"Mean \u00b1 SD\n{SCALE_TEXT}", "Why"])
        self.overview.horizontalHeaderItem(3).setToolTip(
            f"mean \u00b1 SD of the validation error ({ERROR_AXIS}) on a scale of \u2212{BAND_DEG:g} to "
            f"+{BAND_DEG:g}\u00b0; shaded: the paper's \u00b1{GREEN_RMS_DEG:g}\u00b0. {SIGN_CONVENTION}")
        font = self.overview.font()
        font.setPointSize(10)
        self.overview.setFont(font)
        self.overview.verticalHeader().setDefaultSectionSize(21)
        self.overview.verticalHeader().setMinimumSectionSize(21)
        self.overview.verticalHeader().setSectionResizeMode(QtWidgets.QHeaderView.ResizeToContents)
        self.overview.setEditTriggers(QtWidgets.QAbstractItemView.NoEditTriggers)
        self.overview.setSelectionBehavior(QtWidgets.QAbstractItemView.SelectRows)
        self.overview.setSelectionMode(QtWidgets.QAbstractItemView.SingleSelection)
        self.overview.verticalHeader().setVisible(False)
        self.overview.setWordWrap(True)                 # "Why" in full: wrapped, row heights follow
        self.overview.setTextElideMode(QtCore.Qt.ElideNone)
        self.overview.setItemDelegateForColumn(3, BandDelegate(self.overview))
        hh = self.overview.horizontalHeader()
        hh.setFont(font)
        hh.setSectionResizeMode(QtWidgets.QHeaderView.ResizeToContents)
        hh.setSectionResizeMode(0, QtWidgets.QHeaderView.Interactive)      # the names: see _fill_overview
        hh.setSectionResizeMode(3, QtWidgets.QHeaderView.Fixed)
        hh.setSectionResizeMode(4, QtWidgets.QHeaderView.Stretch)
        bold = QtGui.QFont(font)
        bold.setBold(True)
        self.overview.setColumnWidth(3, max(130, QtGui.QFontMetrics(bold).horizontalAdvance(SCALE_TEXT) + 28))
        self.overview.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarAlwaysOff)
        self.overview.cellDoubleClicked.connect(lambda row, _col: self.open_sensor_row(row))
        self.overview.currentCellChanged.connect(lambda row, *_: self._show_details(row))
        self.details = text_label("", "pageText")          # the selected sensor in full, whatever the width
        self.details.setTextInteractionFlags(QtCore.Qt.TextSelectableByMouse)
        self.overview_hint = text_label(f"Validation error of each sensor against the reference angles: RMS, and "
                                        f"mean \u00b1 SD on a scale of \u2212{BAND_DEG:g} to +{BAND_DEG:g}\u00b0 over "
                                        f"the paper's \u00b1{GREEN_RMS_DEG:g}\u00b0 (shaded). {SIGN_CONVENTION} "
                                        "Double-click a sensor to see its curve and errors.", "hint")
        overview_tab = QtWidgets.QWidget()
        ol = QtWidgets.QVBoxLayout(overview_tab)
        ol.setContentsMargins(4, 4, 4, 4)
        ol.addWidget(self.overview, 1)
        about = QtWidgets.QWidget()                         # the selected sensor and the key: bounded, scrolls
        al = QtWidgets.QVBoxLayout(about)
        al.setContentsMargins(0, 0, 0, 0)
        al.addWidget(self.details)
        al.addWidget(self.overview_hint)
        self.about_area = BoundedScrollArea(about)
        self.about_area.setSizePolicy(QtWidgets.QSizePolicy.Preferred, QtWidgets.QSizePolicy.Maximum)
        ol.addWidget(self.about_area)
        # one sensor: Figs. 7-9
        self.sensor = QtWidgets.QComboBox()
        self.sensor.setSizeAdjustPolicy(QtWidgets.QComboBox.AdjustToMinimumContentsLengthWithIcon)
        self.sensor.setMinimumContentsLength(22)
        self.sensor.currentIndexChanged.connect(lambda _i: self.show_sensor(self.sensor.currentData()))
        self.sensor_verdict = text_label("")
        self.flags = text_label("", "warn")
        self.plots = pg.GraphicsLayoutWidget()
        self.fit_plot = self.plots.addPlot(row=0, col=0, rowspan=2, title="Calibration curve")
        self.err_time = self.plots.addPlot(row=0, col=1, title=f"Error ({ERROR_AXIS}) vs time")
        self.err_raw = self.plots.addPlot(row=1, col=1, title=f"Error ({ERROR_AXIS}) vs raw")
        self.fit_legend = pg.LegendItem(labelTextSize="8pt", colCount=3)   # below the plot, not over the data
        self.plots.addItem(self.fit_legend, row=2, col=0, colspan=2)
        self.plots.ci.layout.setColumnStretchFactor(0, 3)
        self.plots.ci.layout.setColumnStretchFactor(1, 2)
        self.fit_plot.setLabel("bottom", "raw (counts)")
        self.fit_plot.setLabel("left", "angle (deg)")
        self.err_time.setLabel("bottom", "time (s)")
        self.err_time.setLabel("left", "error (deg)")
        self.err_raw.setLabel("bottom", "raw (counts)")
        self.err_raw.setLabel("left", "error (deg)")
        for p in (self.fit_plot, self.err_time, self.err_raw):
            p.showGrid(x=True, y=True, alpha=0.25)
            p.setMenuEnabled(False)
            p.vb.setMinimumHeight(PLOT_MIN_PX)
        self.plots_area = QtWidgets.QScrollArea()           # a low page scrolls the plots, never flattens them
        self.plots_area.setWidgetResizable(True)
        self.plots_area.setFrameShape(QtWidgets.QFrame.NoFrame)
        self.plots_area.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarAlwaysOff)
        self.plots_area.setWidget(self.plots)
        self.plots.viewport().installEventFilter(self)     # the wheel scrolls them; Ctrl+wheel zooms
        self._fit_plots_height()
        srow = QtWidgets.QHBoxLayout()
        srow.addWidget(QtWidgets.QLabel("Sensor"))
        srow.addWidget(self.sensor)
        srow.addWidget(self.sensor_verdict, 1)
        sensor_tab = QtWidgets.QWidget()
        sl = QtWidgets.QVBoxLayout(sensor_tab)
        sl.setContentsMargins(4, 2, 4, 0)
        sl.setSpacing(2)
        sl.addLayout(srow)
        sl.addWidget(self.flags)
        sl.addWidget(self.plots_area, 1)
        # tables, warnings
        self.tables = QtWidgets.QTabWidget()
        self.tables.setUsesScrollButtons(True)
        self.tables.installEventFilter(self)
        self.warnings = QtWidgets.QListWidget()
        self.warnings.setWordWrap(True)
        self.main_tabs = QtWidgets.QTabWidget()
        self.main_tabs.addTab(overview_tab, "Overview")
        self.main_tabs.addTab(sensor_tab, "Sensor fits and errors (Figs. 7-9)")
        self.main_tabs.addTab(self.tables, "Accuracy tables")
        self.main_tabs.addTab(self.warnings, "Warnings")
        # redo
        self.redo_text = text_label("", "pageText")
        self.redo_btn = QtWidgets.QPushButton("Redo the suggested recording")
        self.redo_choice = QtWidgets.QComboBox()
        self.redo_choice.setSizeAdjustPolicy(QtWidgets.QComboBox.AdjustToMinimumContentsLengthWithIcon)
        self.redo_choice.setMinimumContentsLength(18)
        self.redo_other_btn = QtWidgets.QPushButton("Redo")
        self.rerun_btn = QtWidgets.QPushButton("Run processing again")
        suggest = QtWidgets.QHBoxLayout()
        suggest.addWidget(self.redo_text, 1)
        suggest.addWidget(self.redo_btn)
        other = QtWidgets.QHBoxLayout()
        other.addWidget(QtWidgets.QLabel("Or redo another recording:"))
        other.addWidget(self.redo_choice)
        other.addWidget(self.redo_other_btn)
        other.addStretch(1)
        other.addWidget(self.rerun_btn)
        top = QtWidgets.QHBoxLayout()
        top.addWidget(self.verdict, 1)
        top.addWidget(self.lag)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addLayout(top)
        lay.addWidget(self.notes_area)
        lay.addWidget(self.main_tabs, 1)
        lay.addLayout(suggest)
        lay.addLayout(other)
        self.redo_btn.clicked.connect(self._redo_suggested)
        self.redo_other_btn.clicked.connect(self._redo_other)
        self.rerun_btn.clicked.connect(self._rerun)
        self._verdict = None
        self._redo_step = None

    # ------------------------------------------------------------ filling in
    def on_enter(self):
        c = self.controller
        r = c.processing.state.result
        self.redo_choice.clear()
        for st in c.takes.trials.values():
            self.redo_choice.addItem(st.step.title, st.step.name)
        if r is None:
            return
        self._verdict = c.processing.review_verdict()
        if self._verdict is None:                # the evidence still shows; say why the verdict does not
            set_state_label(self.verdict, f"No verdict: {c.processing.verdict_error()}", "bad")
        notes = [self._show_lag(r)]
        if self._verdict is not None:
            v = self._verdict
            set_state_label(self.verdict, f"{VERDICT_WORDS[v.colour]}: {v.headline or v.summary} "
                            f"({validated_short(v.validated_against)})", f"verdict_{v.colour}")
            self.verdict.setToolTip(v.validated_words)
            notes.insert(0, " ".join(v.notes) if v.headline else "")
        self.verdict_notes.setText("\n".join(n for n in notes if n))
        self.notes_area.setVisible(bool(self.verdict_notes.text()))
        self._bound_text_areas()
        self._fill_overview()
        self._fill_sensors(r)
        self._fill_tables(r)
        self._fill_warnings()
        self._show_redo()

    def verdict_text(self) -> str:
        """The verdict as shown: the coloured headline and its notes (tests)."""
        return " ".join(t for t in (self.verdict.text(), self.verdict_notes.text()) if t)

    def _bound_text_areas(self) -> None:
        """The verdict's notes up to NOTES_MAX_LINES lines, the overview's details and key up to 4 (the
        style sheet's font, known once polished)."""
        self.notes_area.max_px = NOTES_MAX_LINES * QtGui.QFontMetrics(self.verdict_notes.font()).lineSpacing() + 6
        self.about_area.max_px = 4 * QtGui.QFontMetrics(self.details.font()).lineSpacing() + 6
        self.notes_area.updateGeometry()
        self.about_area.updateGeometry()

    def _fit_plots_height(self) -> None:
        """The plots' widget at least as high as its grid needs (each data area PLOT_MIN_PX, the titles, axes
        and legend): the scroll area around it scrolls instead of squeezing the grid."""
        need = self.plots.ci.layout.effectiveSizeHint(QtCore.Qt.MinimumSize).height()
        self.plots.setMinimumHeight(int(np.ceil(need)) + 2 * self.plots.frameWidth() + 2)

    def _show_lag(self, r) -> str:
        """The lag beside the headline; returns what processing skipped, for the notes ('' if nothing)."""
        lag, skipped, offsets = r.lag_s, list(r.skipped), r.take_offsets_s
        if offsets:                       # marker files imported: every take has its own offset
            ms = [1000 * float(v) for v in offsets.values()]
            text = f"Glove-to-tracker offset per take (imported marker files): {min(ms):.0f} to {max(ms):.0f} ms"
        else:
            text = f"Glove-to-tracker lag: {1000 * lag:.0f} ms"
        self.lag.setText(text)
        return f"Skipped: {plain_words('; '.join(skipped))}" if skipped else ""

    def _fill_overview(self):
        v = self._verdict
        rows = v.sensors if v is not None else ()
        by = v.validated_against if v is not None else "reference"
        self.overview.horizontalHeaderItem(2).setText(f"RMS (\u00b0)\nvs {by}")
        self.overview.horizontalHeaderItem(3).setToolTip(
            f"mean \u00b1 SD of the validation error ({error_axis(by)}) on a scale of \u2212{BAND_DEG:g} to "
            f"+{BAND_DEG:g}\u00b0; shaded: the paper's \u00b1{GREEN_RMS_DEG:g}\u00b0. {sign_convention(by)}")
        self.overview_hint.setText(f"Validation error of each sensor against {validator_words(by)}: RMS, and mean "
                                   f"\u00b1 SD on a scale of \u2212{BAND_DEG:g} to +{BAND_DEG:g}\u00b0 over the "
                                   f"paper's \u00b1{GREEN_RMS_DEG:g}\u00b0 (shaded). Error = {error_axis(by)}: "
                                   "negative where the glove reads high. The reference's figures: the Accuracy "
                                   "tables. Double-click a sensor to see its curve and errors.")
        self.overview.setRowCount(len(rows))
        for i, s in enumerate(rows):
            colour = VERDICT_COLOURS[s.colour]
            lo, hi = s.calibrated_range
            why = "; ".join(s.reasons) or f"within the paper's \u00b1{GREEN_RMS_DEG:g}\u00b0"
            cells = [s.name, VERDICT_WORDS[s.colour], _num(s.rms_deg), "", why[:1].upper() + why[1:]]
            span = f"calibrated range {lo:.0f}\u2013{hi:.0f} counts" if np.isfinite(lo) else "not calibrated"
            for j, text in enumerate(cells):
                item = QtWidgets.QTableWidgetItem(text)
                item.setToolTip(f"{s.name} \u2192 {s.angle_name}; {span}" if j == 0 else text)
                if j == 1:
                    item.setBackground(colour)
                    item.setForeground(QtGui.QColor("white"))
                    f = item.font()
                    f.setBold(True)
                    item.setFont(f)
                    item.setTextAlignment(QtCore.Qt.AlignCenter)
                if j == 3:
                    item.setData(QtCore.Qt.UserRole, (s.mean_deg, s.sd_deg if s.n > 1 else None, s.colour))
                    item.setToolTip(f"{error_axis(by)}: {_error_words(s)} (shaded: \u00b1{GREEN_RMS_DEG:g}\u00b0)")
                self.overview.setItem(i, j, item)
        self._fill_left_out(len(rows))
        self.overview.resizeColumnToContents(0)         # the longest names wrap after two words: "Why" gets the room
        cap = QtGui.QFontMetrics(self.overview.font()).horizontalAdvance("Index\u2013middle spread") + 16
        self.overview.setColumnWidth(0, min(self.overview.columnWidth(0), cap))
        self.overview.resizeRowsToContents()
        if rows:
            first = next((i for i, s in enumerate(rows) if s.colour != "green"), 0)
            self.overview.setCurrentCell(first, 0)
            self._show_details(first)
        else:
            self.details.setText("")

    def _fill_left_out(self, first: int) -> None:
        """Rows for the sensors accepted as broken at the glove check (`verdict.left_out`): named, not judged."""
        left = self._verdict.left_out if self._verdict is not None else ()
        self.overview.setRowCount(first + len(left))
        for i, s in enumerate(left, start=first):
            text = s.text[:1].upper() + s.text[1:] + "; its angle is not measured"
            for j, cell in enumerate((s.name, "LEFT OUT", "\u2013", "", text)):
                item = QtWidgets.QTableWidgetItem(cell)
                item.setToolTip(f"{s.name} \u2192 {s.angle_name}; {s.text}" if j == 0 else cell)
                if j == 1:
                    item.setBackground(QtGui.QColor(120, 120, 120))
                    item.setForeground(QtGui.QColor("white"))
                    item.setTextAlignment(QtCore.Qt.AlignCenter)
                self.overview.setItem(i, j, item)

    def _show_details(self, row: int) -> None:
        """The selected sensor in full below the table: what it measures, verdict, error figures, why."""
        v = self._verdict
        if v is None or not 0 <= row < len(v.sensors):
            return
        s = v.sensors[row]
        why = "; ".join(s.reasons) or f"within the paper's \u00b1{GREEN_RMS_DEG:g}\u00b0"
        self.details.setText(f"<b>{s.name}</b> \u2192 {s.angle_name}: {VERDICT_WORDS[s.colour]}. Validation RMS "
                             f"{_num(s.rms_deg)}\u00b0 against the {method_name(s.validated_against)}, "
                             f"{_error_words(s)}. {why[:1].upper() + why[1:]}.")

    def overview_why(self) -> list:
        """[(Why text, cell rect, text rect needed)] of the overview (tests: the reasons are readable in full)."""
        out = []
        col = 4
        for i in range(self.overview.rowCount()):
            item = self.overview.item(i, col)
            rect = self.overview.visualItemRect(item)
            fm = QtGui.QFontMetrics(item.font() if item.font() is not None else self.overview.font())
            need = fm.boundingRect(QtCore.QRect(0, 0, max(rect.width() - 8, 1), 10000),
                                   int(QtCore.Qt.TextWordWrap), item.text())
            out.append((item.text(), rect, need))
        return out

    def overview_rows(self) -> list:
        """[(sensor name, verdict word, RMS text)] as shown (tests)."""
        return [tuple(self.overview.item(i, j).text() for j in (0, 1, 2)) for i in range(self.overview.rowCount())]

    def _fill_sensors(self, r):
        current = self.sensor.currentData()
        self.sensor.blockSignals(True)
        self.sensor.clear()
        names = {s.sensor: s for s in self._verdict.sensors} if self._verdict is not None else {}
        for code in r.sensor_plots:
            sv = names.get(code)
            pix = QtGui.QPixmap(12, 12)
            pix.fill(VERDICT_COLOURS[sv.colour] if sv is not None else QtGui.QColor("grey"))
            from handcal.calibration.vocabulary import sensor_name
            self.sensor.addItem(QtGui.QIcon(pix), sv.name if sv is not None else sensor_name(code), code)
        self.sensor.blockSignals(False)
        idx = self.sensor.findData(current)
        self.sensor.setCurrentIndex(max(0, idx))
        self.show_sensor(self.sensor.currentData())

    def open_sensor_row(self, row: int) -> None:
        """Overview row -> that sensor's curve and errors."""
        if self._verdict is None or not 0 <= row < len(self._verdict.sensors):
            return
        idx = self.sensor.findData(self._verdict.sensors[row].sensor)
        if idx >= 0:
            self.sensor.setCurrentIndex(idx)
        self.main_tabs.setCurrentIndex(1)

    def show_sensor(self, code):
        r = self.controller.processing.state.result
        for p in (self.fit_plot, self.err_time, self.err_raw):
            p.clear()
        self.flags.setText("")
        if r is None or not code:
            return
        d = r.sensor_plots.get(code)
        if d is None:
            return
        sv = None
        if self._verdict is not None:
            try:
                sv = self._verdict.sensor(code)
            except KeyError:
                sv = None
        from handcal.calibration.vocabulary import angle_name, sensor_name
        name = sv.name if sv is not None else sensor_name(code)
        target = sv.angle_name if sv is not None else angle_name(d.get("angle", ""))
        self.fit_plot.setTitle(f"Calibration curve of the {name.lower()}")
        self.fit_plot.setLabel("left", f"{target} (deg)")
        self.fit_legend.clear()
        if sv is not None:
            set_state_label(self.sensor_verdict,
                            f"{VERDICT_WORDS[sv.colour]}: RMS {_num(sv.rms_deg)}\u00b0 vs {sv.validated_against}, "
                            f"{_error_words(sv)}",
                            {"green": "ok", "amber": "warn", "red": "bad"}[sv.colour])
            self.sensor_verdict.setToolTip(SIGN_CONVENTION)
        flags = []
        if sv is not None and np.isfinite(sv.calibrated_range[0]):
            lo, hi = sv.calibrated_range
            band = pg.LinearRegionItem((lo, hi), movable=False, brush=pg.mkBrush(30, 90, 200, 28),
                                       pen=pg.mkPen((30, 90, 200, 90)))
            band.setZValue(-10)
            self.fit_plot.addItem(band)
            self.fit_legend.addItem(pg.PlotDataItem([], [], pen=pg.mkPen((30, 90, 200, 90), width=8)),
                                    f"calibrated range {lo:.0f}\u2013{hi:.0f}")
        vr, vref = _arr(d, "valid_raw"), _arr(d, "valid_ref")
        self._plot_fit(_arr(d, "calib_raw"), _arr(d, "calib_angle"), "calibration points", pen=None, symbol="o",
                       symbolSize=4, symbolPen=None, symbolBrush=pg.mkBrush(*_GREY, 120))
        inside = np.ones(vr.size, bool)
        if sv is not None and np.isfinite(sv.calibrated_range[0]):
            inside = (vr >= sv.calibrated_range[0]) & (vr <= sv.calibrated_range[1])
        self._plot_fit(vr[inside], vref[inside], "validation (reference)", pen=None, symbol="o", symbolSize=3,
                       symbolPen=None, symbolBrush=pg.mkBrush(*_BLACK, 150))
        if (~inside).any():
            self._plot_fit(vr[~inside], vref[~inside], "validation beyond the range", pen=None, symbol="o",
                           symbolSize=4, symbolPen=None, symbolBrush=pg.mkBrush(*_RED, 200))
        cr, ca = _arr(d, "curve_raw"), _arr(d, "curve_angle")
        order = np.argsort(cr)
        hook = sv is not None and not sv.monotonic
        self._plot_fit(cr[order], ca[order], "fitted curve" + (" (turns back)" if hook else ""),
                       pen=pg.mkPen(_RED if hook else _BLUE, width=3))
        if sv is not None:
            if sv.extrapolated:
                flags.append(f"Used beyond its calibrated range: {100 * sv.extrapolated_share:.0f}% of the "
                             f"validation readings, up to {counts_words(sv.extrapolated_by_counts)} past it (red "
                             "points). Bend that joint further in its calibration movement.")
            elif sv.extrapolated_by_counts > 0:
                flags.append(f"The validation went {counts_words(sv.extrapolated_by_counts)} past the calibrated "
                             f"range ({100 * sv.extrapolated_share:.0f}% of its readings): within tolerance.")
            if hook:
                flags.append(f"The fitted curve turns back by {sv.hook_deg:.1f}\u00b0 within the range used: "
                             "not monotonic (red curve).")
        self.flags.setText("\n".join(flags))
        self.flags.setVisible(bool(flags))
        t, e = _arr(d, "valid_time"), _arr(d, "valid_error")           # reference - glove
        b = _arr(d, "valid_best_error")                                 # best - glove (validated against best)
        if b.size:                     # both errors: the title is their legend (the x axis says time / raw)
            for p in (self.err_time, self.err_raw):
                p.setTitle(f"{ERROR_AXIS} grey, {error_axis('best')} blue", size="8pt")
        else:
            self.err_time.setTitle(f"Error ({ERROR_AXIS}) vs time")
            self.err_raw.setTitle(f"Error ({ERROR_AXIS}) vs raw")
        for p in (self.err_time, self.err_raw):
            for y in (-GREEN_RMS_DEG, GREEN_RMS_DEG):
                p.addLine(y=y, pen=pg.mkPen((200, 60, 60), width=1, style=QtCore.Qt.DashLine))
        if b.size:     # best - glove under, wider; reference - glove over it, thin and dashed: both seen
            self.err_time.plot(t, b, pen=pg.mkPen(_BLUE, width=2.5), connect="finite")
            self.err_raw.plot(vr, b, pen=None, symbol="o", symbolSize=5, symbolPen=None,
                              symbolBrush=pg.mkBrush(*_BLUE, 110))
            ref_t = self.err_time.plot(t, e, pen=pg.mkPen(_DARK_GREY, width=1, style=QtCore.Qt.DashLine),
                                       connect="finite")
            ref_r = self.err_raw.plot(vr, e, pen=None, symbol="o", symbolSize=2.5, symbolPen=None,
                                      symbolBrush=pg.mkBrush(*_DARK_GREY, 220))
            for item in (ref_t, ref_r):
                item.setZValue(1)
        else:
            self.err_time.plot(t, e, pen=pg.mkPen(_BLACK, width=1), connect="finite")
            self.err_raw.plot(vr, e, pen=None, symbol="o", symbolSize=3, symbolPen=None,
                              symbolBrush=pg.mkBrush(*_BLACK, 150))
        self._fit_plots_height()                  # the titles and the legend's rows change with the sensor

    def _plot_fit(self, x, y, name, **kw):
        item = self.fit_plot.plot(x, y, **kw)
        self.fit_legend.addItem(item, name)
        return item

    def _fill_tables(self, r):
        self.tables.clear()
        tables = page_tables(self.controller, r, self._verdict)
        self._tab_titles = fill_table_tabs(self.tables, tables, self.overview.font())   # compact, as the overview
        text = summary_view()                   # what the summary says besides the tables, wrapped
        text.setPlainText(summary_notes(r))
        self.tables.addTab(text, "Summary")
        self._tab_titles.append(("Summary", "Summary"))
        self._fit_tab_titles()

    def _fit_tab_titles(self):
        fit_tab_titles(self.tables, getattr(self, "_tab_titles", []))

    def eventFilter(self, obj, event):
        if event.type() == QtCore.QEvent.Type.Resize and obj is getattr(self, "tables", None):
            self._fit_tab_titles()          # its own width: a hidden tab's is not the page's
        if obj is self.plots.viewport() and event.type() == QtCore.QEvent.Type.Wheel:
            bar = self.plots_area.verticalScrollBar()
            if bar.isVisible() and not event.modifiers() & QtCore.Qt.ControlModifier:
                QtWidgets.QApplication.sendEvent(bar, event)     # scroll the plots, do not zoom one
                return True
        return super().eventFilter(obj, event)

    def table_titles(self) -> list:
        """[(tab title, caption)] of the accuracy tables (tests)."""
        out = []
        for i in range(self.tables.count()):
            w = self.tables.widget(i)
            cap = w.findChild(QtWidgets.QLabel)
            out.append((self.tables.tabText(i), cap.text() if cap is not None else ""))
        return out

    def _fill_warnings(self):
        self.warnings.clear()
        notices = self.controller.processing.run_warnings()
        for n in notices:
            item = QtWidgets.QListWidgetItem(("Warning: " if n.kind == "warning" else "Note: ") + plain_words(n.message))
            item.setToolTip(n.message)                  # the code names, as in the files and the log
            if n.kind == "warning":
                item.setForeground(QtGui.QColor(161, 92, 0))
            self.warnings.addItem(item)
        if not notices:
            self.warnings.addItem("Processing found nothing to warn about.")
        n_warn = sum(1 for n in notices if n.kind == "warning")
        self.main_tabs.setTabText(3, f"Warnings ({n_warn})" if n_warn else "Warnings")

    def _show_redo(self):
        v = self._verdict
        c = self.controller
        proposal = v.redo if v is not None else None
        step = None
        if proposal is not None:
            step = next((s.name for s in c.steps if s.kind == proposal.kind and not s.validation), None)
        self._redo_step = step
        if proposal is not None and step is not None:
            s = proposal.sensor
            who = next((x.name for x in v.sensors if x.sensor == s), s)
            self.redo_text.setText(f"Suggested: redo \u201c{c.takes.step(step).title}\u201d for the {who}.")
            self.redo_text.setToolTip(proposal.reason)
            self.redo_btn.setText(f"Redo: {c.takes.step(step).title}")
            self.redo_btn.setVisible(True)
            i = self.redo_choice.findData(step)
            if i >= 0:
                self.redo_choice.setCurrentIndex(i)
        else:
            self.redo_text.setText("No recording needs redoing." if v is not None and v.colour == "green" else "")
            self.redo_btn.setVisible(False)

    # ------------------------------------------------------------ actions
    def _redo_suggested(self):
        if self._redo_step:
            self.wizard().go_to_step(self._redo_step)

    def _redo_other(self):
        name = self.redo_choice.currentData()
        if name:
            self.wizard().go_to_step(name)

    def _rerun(self):
        self.controller.processing.state.stale = True
        self.wizard().go_to_processing()

    def isComplete(self) -> bool:
        return self.controller.processing.state.result is not None
