"""The glove check's widget (`GloveCheckPanel`), shared by the Glove check page and the re-donning dialog.

Three steps, each moving on once the repetitions asked for were seen: "make a fist, then open the hand
wide" three times (every bend sensor must move), "spread the fingers apart and together" three times (the
spread sensors), then one movement at a time, twice each (which value answers to which movement: the
glove's sensor order). On the simulator (or a replay) the subject does what is asked. Per sensor a bar over
the glove's 0-4095 counts with the live minimum-maximum span, its numbers and the current reading, in the
sensor's plain name; the glove's side against the subject's; dead, stuck, noisy or saturated sensors named
in plain words; a value that answers to another sensor's movement named, with "Use the order found". A
sensor the lab knows is broken can be accepted explicitly; a glove for the other hand cannot be accepted. A
5DT glove's raw USB reports can be written to a file ("Write the raw reports to a file...").

The panel shows a `handcal.app.services.glove_check.GloveCheckState`; what a decision changes beyond it (the
calibration session's session.json, the re-donning's comparison with the earlier calibration) is its owner's:
`apply_order()`, `accept_broken(sensor, accept)`, and `order_note(result)` (more lines under "The glove's
sensor order", with their state) are given by the page or the dialog.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

from handcal.app.drawings import paint_movement
from handcal.app.style import PictureWidget, set_state_label, text_label
from handcal.calibration.checks.glove_check import ANSWER_MIN_COUNTS, REPS_RANGE, REPS_SINGLE, SPREAD_SENSORS
from handcal.calibration.vocabulary import sensor_name
from handcal.devices.glove_5dt import COUNTS_MAX

PHASES = {"bend": ("flexion", "Make a fist, then open the hand wide with the fingers straight. Repeat it "
                              "slowly three times."),
          "spread": ("abad", "Spread the fingers and the thumb apart as far as comfortable, then bring them "
                             "together again. Repeat it slowly three times."),
          "order": ("mcp_fe", "One movement at a time, each twice, as asked below: which sensor answers to "
                              "which movement.")}
PROMPT_PICTURE = {"near": "mcp_fe", "far": "pip_dip_fe", "spread": "abad", "thumb": "thumb_mcp_ip_fe"}
STATE_COLOURS = {"ok": QtGui.QColor(30, 150, 60), "waiting": QtGui.QColor(150, 150, 150),
                 "next": QtGui.QColor(185, 185, 185), "stuck": QtGui.QColor(205, 125, 0),
                 "dead": QtGui.QColor(190, 30, 40), "noisy": QtGui.QColor(190, 30, 40),
                 "saturated": QtGui.QColor(190, 30, 40), "accepted": QtGui.QColor(120, 120, 120)}
STATE_WORDS = {"ok": "moves", "waiting": "waiting", "next": "next step", "stuck": "hardly moves",
               "dead": "no response", "noisy": "noisy", "saturated": "at its limit", "accepted": "accepted as broken"}
HARD = ("dead", "noisy", "saturated")
FINDINGS_SHOWN = 4              # more values in another order than this: counted, the first few named
WAITING_NAMED = 4               # more sensors awaited than this: counted, not named (the bars say which)


def shown_state(sensor_check, phase: str, accepted, report=None) -> str:
    """What the bar says for a sensor in this phase. A sensor of the group the current instruction moves
    (the bend sensors for the fist, the spread sensors for spreading) is said to hardly move or not to
    respond only once half of its group moved (before that the subject may just not have done it yet);
    during the fist a spread sensor is 'next' (spreading moves it)."""
    s = sensor_check
    if s.sensor in accepted:
        return "accepted"
    spread = s.sensor in SPREAD_SENSORS
    if s.state in ("waiting", "stuck", "dead"):
        if phase == "bend" and spread:
            return "next"
        if report is not None and s.state != "waiting":
            group = [x for x in report.sensors if (x.sensor in SPREAD_SENSORS) == spread]
            if sum(x.ok for x in group) < 0.5 * len(group):
                return "waiting"
    return s.state


class SensorBars(QtWidgets.QWidget):
    """All sensors in two columns: name, a bar over 0-4095 counts with the live min-max span (state colour)
    and the current reading (black tick), and the state in words."""

    ROW_PX = 22
    TWO_COLUMNS_PX = 1400                   # narrower: one column (long bars; the 14 rows fit 700 px)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.rows = []                      # (name, minimum, maximum, current, state)
        self.setSizePolicy(QtWidgets.QSizePolicy.Expanding, QtWidgets.QSizePolicy.Preferred)

    def _columns(self, width=None) -> int:
        return 2 if (self.width() if width is None else width) >= self.TWO_COLUMNS_PX else 1

    def hasHeightForWidth(self):
        return True

    def heightForWidth(self, width):
        n = max(len(self.rows), 14)
        return 22 + self.ROW_PX * int(np.ceil(n / self._columns(width)))

    def sizeHint(self):
        return QtCore.QSize(700, self.heightForWidth(700))

    def minimumSizeHint(self):
        return QtCore.QSize(360, self.heightForWidth(360))

    def set_rows(self, rows) -> None:
        n = len(self.rows)
        self.rows = list(rows)
        if len(self.rows) != n:
            self.updateGeometry()
        self.update()

    def paintEvent(self, event):
        p = QtGui.QPainter(self)
        p.fillRect(self.rect(), QtGui.QColor("white"))
        font = p.font()
        font.setPointSize(9)
        p.setFont(font)
        fm = QtGui.QFontMetrics(font)
        ncols = self._columns()
        half = int(np.ceil(len(self.rows) / ncols)) if self.rows else 1
        col_w = self.width() / float(ncols)
        name_w = min(max((fm.horizontalAdvance(r[0]) for r in self.rows), default=80) + 8, col_w * 0.42)
        word_w = fm.horizontalAdvance("accepted as broken") + 8
        num_w = fm.horizontalAdvance("0000-0000") + 10
        p.setPen(QtGui.QColor(90, 90, 90))
        for c in range(ncols):
            x0 = c * col_w + name_w
            bw = col_w - name_w - word_w - num_w - 10
            p.drawText(QtCore.QRectF(x0, 0, bw, 18), QtCore.Qt.AlignLeft | QtCore.Qt.AlignVCenter, "0")
            p.drawText(QtCore.QRectF(x0, 0, bw, 18), QtCore.Qt.AlignRight | QtCore.Qt.AlignVCenter,
                       f"{COUNTS_MAX} counts")
            p.drawText(QtCore.QRectF(x0 + bw + 4, 0, num_w, 18), QtCore.Qt.AlignLeft | QtCore.Qt.AlignVCenter,
                       "min-max")
        for i, (name, lo, hi, cur, state) in enumerate(self.rows):
            c, r = divmod(i, half)
            x, y = c * col_w, 20 + r * self.ROW_PX
            h = self.ROW_PX - 6
            p.setPen(QtGui.QColor(30, 30, 30))
            p.drawText(QtCore.QRectF(x, y, name_w - 6, h), QtCore.Qt.AlignRight | QtCore.Qt.AlignVCenter,
                       fm.elidedText(name, QtCore.Qt.ElideRight, int(name_w - 6)))
            bx, bw = x + name_w, col_w - name_w - word_w - num_w - 10
            p.setPen(QtGui.QColor(200, 200, 200))
            p.setBrush(QtGui.QColor(245, 245, 245))
            p.drawRect(QtCore.QRectF(bx, y, bw, h))
            colour = STATE_COLOURS.get(state, STATE_COLOURS["waiting"])
            if np.isfinite(lo) and np.isfinite(hi):
                x_lo, x_hi = (bx + bw * np.clip(v / COUNTS_MAX, 0, 1) for v in (lo, hi))
                p.setPen(QtCore.Qt.NoPen)
                p.setBrush(colour)
                p.drawRect(QtCore.QRectF(x_lo, y + 2, max(x_hi - x_lo, 2.0), h - 4))
            if cur is not None and np.isfinite(cur):
                xc = bx + bw * float(np.clip(cur / COUNTS_MAX, 0, 1))
                p.setPen(QtGui.QPen(QtGui.QColor(0, 0, 0), 2))
                p.drawLine(QtCore.QPointF(xc, y - 1), QtCore.QPointF(xc, y + h + 1))
            p.setPen(QtGui.QColor(60, 60, 60))
            nums = f"{lo:.0f}-{hi:.0f}" if np.isfinite(lo) and np.isfinite(hi) else "-"
            p.drawText(QtCore.QRectF(bx + bw + 4, y, num_w, h), QtCore.Qt.AlignLeft | QtCore.Qt.AlignVCenter, nums)
            p.setPen(colour.darker(130) if state != "next" else QtGui.QColor(120, 120, 120))
            p.drawText(QtCore.QRectF(bx + bw + num_w + 6, y, word_w, h),
                       QtCore.Qt.AlignLeft | QtCore.Qt.AlignVCenter, STATE_WORDS.get(state, state))
        p.end()


class GloveCheckPanel(QtWidgets.QWidget):
    """The glove check of `state` (a GloveCheckState): the steps, the side, the bars, the order found, the
    sensors to accept as broken, the raw reports. apply_order(): take the order found (after it the panel
    redraws); accept_broken(sensor, accept); data_root(): where the raw-report file is offered; order_note(result)
    -> (lines, state) or None: said under the order found; no_glove: what to say without a glove; go_on: what to
    press once it passed; changed(): after every redraw (the page's Next)."""

    def __init__(self, state, apply_order: Callable, accept_broken: Callable, data_root: Callable = Path.home,
                 order_note: Callable | None = None, no_glove: str = "No glove: go back to Devices and choose one.",
                 changed: Callable = lambda: None, go_on: str = "Press Next.", parent=None):
        super().__init__(parent)
        self.state = state
        self._apply_order = apply_order
        self._accept_broken = accept_broken
        self._data_root = data_root
        self.order_note = order_note
        self._no_glove = no_glove
        self._changed = changed
        self._go_on = go_on
        self.phase = "bend"
        self.picture = PictureWidget(paint_movement, min_size=(150, 110), kind="flexion")
        self.picture.setMaximumWidth(200)
        self.step_labels = {k: text_label("") for k in PHASES}
        self.prompt = text_label("", "pageText")           # the single movement asked for now
        self.side = text_label("", "pageText")
        self.restart_btn = QtWidgets.QPushButton("Start the check again")
        self.restart_btn.setToolTip("After re-seating the glove or a sensor")
        self.restart_btn.clicked.connect(self.restart)
        self.again_btn = QtWidgets.QPushButton("Ask this movement again")
        self.again_btn.setToolTip("The subject made another movement: forget it and ask again")
        self.again_btn.clicked.connect(self.ask_again)
        self.raw_btn = QtWidgets.QPushButton("Write the raw reports to a file...")
        self.raw_btn.setToolTip("A 5DT glove over USB: every raw 64-byte report, in hex with its time, to show "
                                "what this glove sends")
        self.raw_btn.clicked.connect(self._raw_clicked)
        self.raw_label = text_label("", "hint")
        steps = QtWidgets.QVBoxLayout()
        for k in PHASES:
            steps.addWidget(self.step_labels[k])
        steps.addWidget(self.prompt)
        steps.addWidget(self.side)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.restart_btn)
        row.addWidget(self.again_btn)
        row.addStretch(1)
        steps.addLayout(row)
        raw_row = QtWidgets.QHBoxLayout()             # its own row: the page fits 1024 px wide
        raw_row.addWidget(self.raw_btn)
        raw_row.addStretch(1)
        steps.addLayout(raw_row)
        steps.addWidget(self.raw_label)
        steps.addStretch(1)
        top = QtWidgets.QHBoxLayout()
        top.addWidget(self.picture)
        top.addLayout(steps, 1)
        self.bars = SensorBars()
        self.status = text_label("Waiting for the glove's data.", "warn")
        self.order_box = QtWidgets.QGroupBox("The glove's sensor order")
        ol = QtWidgets.QVBoxLayout(self.order_box)
        self.order_text = text_label("", "pageText")
        ol.addWidget(self.order_text)
        orow = QtWidgets.QHBoxLayout()
        self.use_order_btn = QtWidgets.QPushButton("Use the order found")
        self.use_order_btn.setToolTip("The glove's values are put in this order from now on, in every recording, "
                                      "and session.json and the calibration keep it")
        self.use_order_btn.clicked.connect(self.use_order)
        self.redo_combo = QtWidgets.QComboBox()
        self.redo_combo.setSizeAdjustPolicy(QtWidgets.QComboBox.AdjustToMinimumContentsLengthWithIcon)
        self.redo_combo.setMinimumContentsLength(14)
        self.redo_btn = QtWidgets.QPushButton("Ask it again")
        self.redo_btn.clicked.connect(lambda: self.redo_movement(self.redo_combo.currentData()))
        orow.addWidget(self.use_order_btn)
        orow.addWidget(QtWidgets.QLabel("Repeat one movement:"))
        orow.addWidget(self.redo_combo, 1)
        orow.addWidget(self.redo_btn)
        ol.addLayout(orow)
        self.order_box.setVisible(False)
        self.accept_box = QtWidgets.QGroupBox("A sensor the lab knows is broken")
        al = QtWidgets.QVBoxLayout(self.accept_box)
        al.addWidget(text_label("Tick it to go on without it: it is then left out of the checks, and the "
                                "session records that you accepted it. Its angle will not be calibrated well.",
                                "hint"))
        self.accept_list = QtWidgets.QListWidget()
        self.accept_list.setMaximumHeight(90)
        self.accept_list.itemChanged.connect(self._accept_changed)
        al.addWidget(self.accept_list)
        self.accept_box.setVisible(False)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 4, 0)
        lay.addLayout(top)
        lay.addWidget(self.status)                # what is wrong or awaited, above the bars it is about
        lay.addWidget(self.order_box)
        lay.addWidget(self.accept_box)
        lay.addWidget(self.bars)
        lay.addStretch(1)
        self._accept_items = {}
        self._redo_keys = ()

    # ------------------------------------------------------------ lifecycle
    def on_enter(self):
        st = self.state
        if st.check() is not None and not st.passed():
            st.ask_movement(st.phase)             # back on this page: the movement asked for again
        self.poll()

    def restart(self):
        self.state.restart()
        self.poll()

    def ask_again(self):
        pr = self.state.order_progress()
        if pr is not None:
            self.redo_movement(pr.prompt.sensor)

    def redo_movement(self, sensor) -> None:
        if sensor:
            self.state.redo_movement(sensor)
            self.poll()

    def use_order(self) -> None:
        """Take the order the check found (the button calls this)."""
        self._apply_order()
        self.poll()

    def start_raw_log(self, path) -> None:
        self.state.start_raw_log(path)
        self._show_raw()

    def stop_raw_log(self) -> int:
        n = self.state.stop_raw_log()
        self._show_raw(n)
        return n

    def _raw_clicked(self):
        if self.state.raw_log_path is not None:
            self.stop_raw_log()
            return
        default = str(Path(self._data_root()) / "glove_raw_reports.txt")
        path, _ = QtWidgets.QFileDialog.getSaveFileName(self, "Write the glove's raw reports to", default,
                                                        "Text (*.txt)")
        if path:
            self.start_raw_log(path)

    def _show_raw(self, n_written=None):
        can = self.state.can_write_raw
        self.raw_btn.setEnabled(bool(can))
        self.raw_btn.setToolTip("" if can else "Only a 5DT glove over USB has raw reports to write")
        path = self.state.raw_log_path
        self.raw_btn.setText("Stop writing the raw reports" if path else "Write the raw reports to a file...")
        if path:
            self.raw_label.setText(f"Writing every raw report to {path}")
        elif n_written is not None:
            self.raw_label.setText(f"{n_written} raw reports written.")
        self.raw_label.setVisible(bool(self.raw_label.text()))

    # ------------------------------------------------------------ updates
    def poll(self):
        report = self.state.poll()
        if report is None:
            set_state_label(self.status, self._no_glove, "bad")
            self._changed()
            return
        passed = self.state.passed()
        self.phase = self.state.phase
        progress = self.state.order_progress()
        self._show_picture(progress)
        self._show_steps(passed, progress)
        self._show_side(report)
        acc = self.state.accepted_broken
        latest = self.state.latest_counts()
        self.bars.set_rows((s.name, s.minimum, s.maximum, latest.get(s.sensor), shown_state(s, self.phase, acc, report))
                           for s in report.sensors)
        self._show_status(report, passed)
        self.status.setVisible(bool(self.status.text().strip()))
        self._show_order(self.state.order_result())
        self._show_accept(report)
        self._show_raw()
        self.again_btn.setVisible(progress is not None)
        self._changed()

    def _show_picture(self, progress):
        if progress is not None:
            s = progress.prompt.sensor
            key = "thumb" if s.startswith("thumb") else ("spread" if s in SPREAD_SENSORS else s.split("_")[1])
            kind = PROMPT_PICTURE[key]
        else:
            kind = PHASES.get(self.phase, PHASES["bend"])[0] if self.phase != "done" else "flexion"
        self.picture.set_args(kind=kind)

    def _show_steps(self, passed: bool, progress):
        order = list(PHASES)
        at = order.index(self.phase) if self.phase in order else len(order)
        for i, (k, (_, text)) in enumerate(PHASES.items(), start=1):
            done = passed or i - 1 < at
            current = k == self.phase and not passed
            mark = "\u2713 " if done else ("\u25b6 " if current else "")
            html = f"{mark}{i}. {text}"
            if current and k in ("bend", "spread"):
                html += f" (seen {min(self.state.reps, REPS_RANGE)} of {REPS_RANGE})"
            self.step_labels[k].setText(f"<b>{html}</b>" if current else html)
            self.step_labels[k].setObjectName("ok" if done else "pageText")
            self.step_labels[k].style().polish(self.step_labels[k])
        if progress is not None:
            p = progress
            seen = f"seen {min(p.reps, REPS_SINGLE)} of {REPS_SINGLE}"
            answers = (f" Answering most: {sensor_name(p.answering)} ({p.span:.0f} counts)."
                       if p.answering is not None and p.span >= ANSWER_MIN_COUNTS else "")
            self.prompt.setText(f"<b>Movement {p.index + 1} of {p.n_prompts}:</b> {p.prompt.instruction} "
                                f"Twice, slowly ({seen}).{answers}")
        self.prompt.setVisible(progress is not None)

    def _show_side(self, report):
        check = self.state.check()
        subject = check.subject_side if check is not None else None
        glove = check.glove_side if check is not None else None
        if report.side_ok is False:
            set_state_label(self.side, report.messages[0], "bad")
        elif report.side_ok:
            set_state_label(self.side, f"\u2713 The glove is for the {glove} hand, as the subject's.", "ok")
        else:
            set_state_label(self.side, "The glove does not say which hand it is for: check that it is a "
                                       f"{subject or 'matching'}-hand glove.", "warn")

    def _order_pending(self) -> bool:
        """A sensor order other than the driver's was found and not yet used: the sensors' names are then
        not yet theirs, so 'hardly moves' waits for the order (a dead, noisy or saturated one is said)."""
        r = self.state.order_result()
        return bool(r is not None and r.sensor_map)

    def _show_status(self, report, passed: bool):
        acc = self.state.accepted_broken
        pending = self._order_pending()
        problems = [s for s in report.problems() if shown_state(s, self.phase, acc, report) == s.state
                    and not (pending and s.state == "stuck")]
        lines = [s.message for s in problems]
        if pending:
            lines.insert(0, "The glove's values come in another order than its driver's (below): use the order "
                            "found, then every sensor is judged under its real name.")
        if passed:
            extra = f" ({len(acc)} accepted as broken)" if acc else ""
            fixed = " in the corrected order" if self.state.order_corrected else ""
            set_state_label(self.status, f"Glove check passed: every sensor responds{extra} and answers to its own "
                                         f"joint{fixed}. {self._go_on}", "ok")
            return
        if report.side_ok is False:
            set_state_label(self.status, "\n".join([report.messages[0]] + lines), "bad")
            return
        if self.phase in ("spread", "order", "done"):
            waiting = [s.name for s in report.sensors if shown_state(s, self.phase, acc, report) in ("waiting", "next")]
            ask = ("Spread the fingers apart and together" if self.phase == "spread" else
                   "Make each movement fully")
        else:
            waiting = [s.name for s in report.sensors if shown_state(s, self.phase, acc, report) == "waiting"]
            ask = "Make a fist and open the hand"
        if waiting:
            which = (", ".join(waiting) if len(waiting) <= WAITING_NAMED else
                     f"{len(waiting)} of the {len(report.sensors)} sensors (grey bars)")
            lines.append(f"{ask}; still waiting for {which}.")
        if not report.n_samples:
            lines = ["Waiting for the glove's data."]
        hard = any(s.state in HARD for s in problems)
        set_state_label(self.status, "\n".join(lines), "bad" if hard else "warn")

    def _show_order(self, result):
        corrected = self.state.order_corrected
        if result is None:
            self.order_box.setVisible(False)
            return
        lines, state = [], "warn"
        if result.findings:
            found = list(result.findings)
            if len(found) > FINDINGS_SHOWN:
                n_other = len(result.sensor_map) or len(found)
                lines.append(f"{n_other} of the {len(result.answers)} values answer to another sensor's movement "
                             "(the whole order is kept in session.json), e.g.:")
                found = found[:FINDINGS_SHOWN - 1]
            lines += found
            if result.sensor_map:
                lines.append("Press 'Use the order found' to read every value as the sensor it comes from (the "
                             "recordings, session.json and the calibration then keep that order), or repeat a "
                             "movement the subject did not make as asked.")
                state = "bad"
            elif result.complete:
                lines.append("Repeat the movement named, or accept its sensor as broken.")
        elif result.confirmed:
            lines.append("\u2713 Every value answers to its own sensor's movement"
                         + (f" in the corrected order ({len(corrected)} values reordered)." if corrected else "."))
            state = "ok"
        else:
            done = sum(v is not None for v in result.answers.values())
            lines.append(f"So far every value answers to its own movement ({done} of {len(result.answers)} made).")
            state = "pageText"
        note = self.order_note(result) if self.order_note is not None else None
        if note is not None:                      # the owner's lines, e.g. the earlier calibration's order
            more, more_state = note
            lines += list(more)
            rank = ("ok", "pageText", "warn", "bad")
            state = max((state, more_state), key=lambda s: rank.index(s) if s in rank else 1)
        set_state_label(self.order_text, "\n".join(lines), state)
        self.use_order_btn.setVisible(bool(result.sensor_map))
        keys = tuple(result.answers)
        if keys != self._redo_keys:
            from handcal.calibration.checks.glove_check import ORDER_PROMPTS
            words = {p.sensor: p.movement for p in ORDER_PROMPTS}
            self.redo_combo.clear()
            for k in keys:
                self.redo_combo.addItem(words.get(k, k), k)
            self._redo_keys = keys
        self.order_box.setVisible(self.phase in ("order", "done"))

    def _show_accept(self, report):
        acc = self.state.accepted_broken
        pending = self._order_pending()
        offer = [s for s in report.problems() if shown_state(s, self.phase, {}, report) == s.state
                 and not (pending and s.state == "stuck")]
        offer += [s for s in report.sensors if s.sensor in acc and s not in offer]
        keys = [s.sensor for s in offer]
        if keys != list(self._accept_items):
            self.accept_list.blockSignals(True)
            self.accept_list.clear()
            self._accept_items = {}
            for s in offer:
                item = QtWidgets.QListWidgetItem(f"{s.name}: {STATE_WORDS.get(s.state, s.state)}")
                item.setData(QtCore.Qt.UserRole, s.sensor)
                item.setFlags(item.flags() | QtCore.Qt.ItemIsUserCheckable)
                item.setCheckState(QtCore.Qt.Checked if s.sensor in acc else QtCore.Qt.Unchecked)
                self.accept_list.addItem(item)
                self._accept_items[s.sensor] = item
            self.accept_list.blockSignals(False)
        self.accept_box.setVisible(bool(offer) and report.side_ok is not False)

    def _accept_changed(self, item):
        sensor = item.data(QtCore.Qt.UserRole)
        self.accept_sensor(sensor, item.checkState() == QtCore.Qt.Checked)

    def accept_sensor(self, sensor: str, accept: bool = True) -> None:
        """Accept (or not) a sensor with a finding as broken (the list's tick calls this)."""
        self._accept_broken(sensor, accept)
        self.poll()

    def passed(self) -> bool:
        return self.state.passed()
