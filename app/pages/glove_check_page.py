"""Page 3: the glove check before the first take (`calibration.glove_check` through the controller).

Two instructions, one after the other: "make a fist, then open the hand wide" (every bend sensor must move)
and "spread the fingers apart and together" (the spread sensors: a fist alone hardly moves them). On the
simulator (or a replay) the subject does what is asked (`controller.glove_check_movement`). Per sensor a
bar over the glove's 0-4095 counts with the live minimum-maximum span and the current reading, in the
sensor's plain name; the glove's side against the subject's; dead, stuck, noisy or saturated sensors
named in plain words. Next only when the check passes. A sensor the lab knows is broken can be accepted
explicitly (the controller records it in session.json and the quality gate then leaves it out); a glove for
the other hand cannot be accepted.
"""
from __future__ import annotations

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

from app.drawings import paint_movement
from app.pages.base import BasePage
from app.style import FitScrollArea, PictureWidget, set_state_label, text_label
from calibration.glove_check import SPREAD_SENSORS
from devices.glove_5dt import COUNTS_MAX

PHASES = {"bend": ("flexion", "Make a fist, then open the hand wide with the fingers straight. Repeat it "
                              "slowly three times."),
          "spread": ("abad", "Spread the fingers and the thumb apart as far as comfortable, then bring them "
                             "together again. Repeat it slowly three times.")}
STATE_COLOURS = {"ok": QtGui.QColor(30, 150, 60), "waiting": QtGui.QColor(150, 150, 150),
                 "next": QtGui.QColor(185, 185, 185), "stuck": QtGui.QColor(205, 125, 0),
                 "dead": QtGui.QColor(190, 30, 40), "noisy": QtGui.QColor(190, 30, 40),
                 "saturated": QtGui.QColor(190, 30, 40), "accepted": QtGui.QColor(120, 120, 120)}
STATE_WORDS = {"ok": "moves", "waiting": "waiting", "next": "next step", "stuck": "hardly moves",
               "dead": "no response", "noisy": "noisy", "saturated": "at its limit", "accepted": "accepted as broken"}
HARD = ("dead", "noisy", "saturated")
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
        p.setPen(QtGui.QColor(90, 90, 90))
        for c in range(ncols):
            x0 = c * col_w + name_w
            bw = col_w - name_w - word_w - 10
            p.drawText(QtCore.QRectF(x0, 0, bw, 18), QtCore.Qt.AlignLeft | QtCore.Qt.AlignVCenter, "0")
            p.drawText(QtCore.QRectF(x0, 0, bw, 18), QtCore.Qt.AlignRight | QtCore.Qt.AlignVCenter,
                       f"{COUNTS_MAX} counts")
        for i, (name, lo, hi, cur, state) in enumerate(self.rows):
            c, r = divmod(i, half)
            x, y = c * col_w, 20 + r * self.ROW_PX
            h = self.ROW_PX - 6
            p.setPen(QtGui.QColor(30, 30, 30))
            p.drawText(QtCore.QRectF(x, y, name_w - 6, h), QtCore.Qt.AlignRight | QtCore.Qt.AlignVCenter,
                       fm.elidedText(name, QtCore.Qt.ElideRight, int(name_w - 6)))
            bx, bw = x + name_w, col_w - name_w - word_w - 10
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
            p.setPen(colour.darker(130) if state != "next" else QtGui.QColor(120, 120, 120))
            p.drawText(QtCore.QRectF(bx + bw + 6, y, word_w, h), QtCore.Qt.AlignLeft | QtCore.Qt.AlignVCenter,
                       STATE_WORDS.get(state, state))
        p.end()


class GloveCheckPage(BasePage):
    poll_hz = 10.0

    def __init__(self, controller):
        super().__init__(controller, "Glove check",
                         "Before the first recording: does every sensor of the glove respond, and is it the "
                         "glove for the subject's hand?")
        self.phase = "bend"
        self.picture = PictureWidget(paint_movement, min_size=(150, 110), kind="flexion")
        self.picture.setMaximumWidth(200)
        self.step_labels = {k: text_label("") for k in PHASES}
        self.side = text_label("", "pageText")
        self.restart_btn = QtWidgets.QPushButton("Start the check again")
        self.restart_btn.setToolTip("After re-seating the glove or a sensor")
        self.restart_btn.clicked.connect(self.restart)
        steps = QtWidgets.QVBoxLayout()
        for k in PHASES:
            steps.addWidget(self.step_labels[k])
        steps.addWidget(self.side)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.restart_btn)
        row.addStretch(1)
        steps.addLayout(row)
        steps.addStretch(1)
        top = QtWidgets.QHBoxLayout()
        top.addWidget(self.picture)
        top.addLayout(steps, 1)
        self.bars = SensorBars()
        self.status = text_label("Waiting for the glove's data.", "warn")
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
        body = QtWidgets.QWidget()
        lay = QtWidgets.QVBoxLayout(body)
        lay.setContentsMargins(0, 0, 4, 0)
        lay.addLayout(top)
        lay.addWidget(self.status)                # what is wrong or awaited, above the bars it is about
        lay.addWidget(self.accept_box)
        lay.addWidget(self.bars)
        lay.addStretch(1)
        scroll = FitScrollArea(body)              # a low window scrolls, never squeezes the bars
        outer = QtWidgets.QVBoxLayout(self)
        outer.setContentsMargins(0, 0, 0, 0)
        outer.addWidget(scroll)
        self._accept_items = {}

    # ------------------------------------------------------------ lifecycle
    def on_enter(self):
        c = self.controller
        if not c.glove_check_passed():
            self._set_phase(self._phase_of(c.glove_check_report) if c.glove_check_report is not None else "bend")
        self.poll()

    def restart(self):
        self.controller.restart_glove_check()
        self._set_phase("bend")
        self.poll()

    def _set_phase(self, phase: str) -> None:
        self.phase = phase
        self.controller.glove_check_movement(phase)
        self.picture.set_args(kind=PHASES[phase][0])

    def _phase_of(self, report) -> str:
        """'spread' once every bend sensor has a verdict (moved, accepted, or found dead, noisy, saturated)."""
        acc = self.controller.glove_accepted_broken
        bend = [s for s in report.sensors if s.sensor not in SPREAD_SENSORS]
        done = bend and all(s.ok or s.sensor in acc or s.state in HARD for s in bend)
        return "spread" if done else "bend"

    # ------------------------------------------------------------ updates
    def poll(self):
        c = self.controller
        report = c.poll_glove_check()
        if report is None:
            set_state_label(self.status, "No glove: go back to Devices and choose one.", "bad")
            self.refresh_complete()
            return
        passed = c.glove_check_passed()
        if self.phase == "bend" and not passed and self._phase_of(report) == "spread":
            self._set_phase("spread")
        self._show_steps(passed)
        self._show_side(report)
        acc = c.glove_accepted_broken
        latest = c.glove_latest_counts()
        self.bars.set_rows((s.name, s.minimum, s.maximum, latest.get(s.sensor), shown_state(s, self.phase, acc, report))
                           for s in report.sensors)
        self._show_status(report, passed)
        self._show_accept(report)
        self.refresh_complete()

    def _show_steps(self, passed: bool):
        for i, (k, (_, text)) in enumerate(PHASES.items(), start=1):
            done = passed or (k == "bend" and self.phase == "spread")
            current = k == self.phase and not passed
            mark = "\u2713 " if done else ("\u25b6 " if current else "")
            html = f"{mark}{i}. {text}"
            self.step_labels[k].setText(f"<b>{html}</b>" if current else html)
            self.step_labels[k].setObjectName("ok" if done else "pageText")
            self.step_labels[k].style().polish(self.step_labels[k])

    def _show_side(self, report):
        c = self.controller
        check = c.glove_check()
        subject = check.subject_side if check is not None else None
        glove = check.glove_side if check is not None else None
        if report.side_ok is False:
            set_state_label(self.side, report.messages[0], "bad")
        elif report.side_ok:
            set_state_label(self.side, f"\u2713 The glove is for the {glove} hand, as the subject's.", "ok")
        else:
            set_state_label(self.side, "The glove does not say which hand it is for: check that it is a "
                                       f"{subject or 'matching'}-hand glove.", "warn")

    def _show_status(self, report, passed: bool):
        acc = self.controller.glove_accepted_broken
        problems = [s for s in report.problems() if shown_state(s, self.phase, acc, report) == s.state]
        lines = [s.message for s in problems]
        if passed:
            extra = f" ({len(acc)} accepted as broken)" if acc else ""
            set_state_label(self.status, f"Glove check passed: every sensor responds{extra}. Press Next.", "ok")
            return
        if report.side_ok is False:
            set_state_label(self.status, "\n".join([report.messages[0]] + lines), "bad")
            return
        if self.phase == "spread":
            waiting = [s.name for s in report.sensors if shown_state(s, self.phase, acc, report) in ("waiting", "next")]
            ask = "Spread the fingers apart and together"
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

    def _show_accept(self, report):
        acc = self.controller.glove_accepted_broken
        offer = [s for s in report.problems() if shown_state(s, self.phase, {}, report) == s.state]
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
        self.controller.accept_broken_sensor(sensor, accept)
        self.poll()

    def isComplete(self) -> bool:
        return self.controller.glove_check_passed()
