"""The re-donning dialog (Subject page, "Re-don without markers..."; `docs/redon.md`, `docs/wizard.md`).

For a subject with an earlier calibration, in four stages (said at the top, the current one in bold):
1. the glove check, the calibration path's own (`GloveCheckPanel` on `controller.glove_checks`, started anew: the
   glove was put on again), with the order it finds compared with the earlier calibration's glove.sensor_map
   (`handcal.app.services.redon.order_note`); a mismatch is corrected with "Use the order found";
2. the short glove-only takes one after the other, the subject's calibrated angles shown live, improving after each;
3. the verdict and the export (calibration.json and report.html in the new session folder of the subject, listed
   with its donnings);
4. Try it live: the new calibration's angles live (glove only: a re-donning has no markers), with "Re-zero on
   this pose".
Thin: `handcal.app.services.redon.RedonRun` does the work.
"""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from PySide6 import QtCore, QtWidgets

from handcal.app.pages.glove_check_panel import GloveCheckPanel
from handcal.app.style import FitScrollArea, set_state_label, text_label
from handcal.calibration.vocabulary import angle_name

log = logging.getLogger(__name__)

STAGES = ("Glove check", "Takes", "Verdict and export", "Try it live")


class RedonDialog(QtWidgets.QDialog):
    poll_ms = 100

    def __init__(self, controller, calibrations, parent=None):
        super().__init__(parent)
        self.setWindowTitle("Re-don without markers")
        self.controller = controller
        self.run = None
        self.recording = None
        self.earlier_map = {}
        self.stage_index = -1                           # -1: choosing the calibration; then STAGES' index
        self.pick = QtWidgets.QComboBox()
        for p in reversed(list(calibrations)):          # the newest first
            self.pick.addItem(f"{p.parent.name}  ({p})", str(p))
        self.pick.setSizeAdjustPolicy(QtWidgets.QComboBox.AdjustToMinimumContentsLengthWithIcon)
        self.pick.setMinimumContentsLength(24)
        self.begin_btn = QtWidgets.QPushButton("Begin")
        self.begin_btn.clicked.connect(self.begin)
        top = QtWidgets.QHBoxLayout()
        top.addWidget(QtWidgets.QLabel("Earlier calibration:"))
        top.addWidget(self.pick, 1)
        top.addWidget(self.begin_btn)
        self.stages = text_label("")
        self.stages.setTextFormat(QtCore.Qt.RichText)
        self.intro = text_label("Choose the calibration to re-don from and press Begin. The glove is put on; no "
                                "markers are needed. First the glove check (about 90 s: fists, spreads, then one "
                                "movement at a time, which confirms the glove's sensor order), then about a minute "
                                "of glove-only takes.")
        self.intro.setAlignment(QtCore.Qt.AlignLeft | QtCore.Qt.AlignTop)
        # stage 1: the glove check
        c = controller
        self.check = GloveCheckPanel(c.glove_checks, apply_order=c.glove_checks.apply_order,
                                     accept_broken=c.glove_checks.accept_broken,
                                     data_root=lambda: c.sessions.data_root, order_note=self._order_note,
                                     no_glove="No glove is running: close this, and choose one on the Devices page.",
                                     go_on="Press 'Go on to the takes'.")
        self.to_takes_btn = QtWidgets.QPushButton("Go on to the takes")
        self.to_takes_btn.setEnabled(False)
        self.to_takes_btn.clicked.connect(self.start_takes)
        check_page = QtWidgets.QWidget()
        cl = QtWidgets.QVBoxLayout(check_page)
        cl.setContentsMargins(0, 0, 0, 0)
        cl.addWidget(FitScrollArea(self.check), 1)
        crow = QtWidgets.QHBoxLayout()
        crow.addStretch(1)
        crow.addWidget(self.to_takes_btn)
        cl.addLayout(crow)
        # stages 2-4: the takes, the verdict, the calibrated glove live
        self.step_text = text_label("")
        self.record_btn = QtWidgets.QPushButton("Record")
        self.record_btn.setObjectName("record")
        self.record_btn.setEnabled(False)
        self.record_btn.clicked.connect(self.toggle)
        self.done_text = text_label("", "hint")
        self.stage = text_label("", "hint")
        self.table = QtWidgets.QTableWidget(0, 2)
        self.table.setHorizontalHeaderLabels(["Joint", "Glove (\u00b0)"])
        self.table.verticalHeader().setVisible(False)
        self.table.setEditTriggers(QtWidgets.QAbstractItemView.NoEditTriggers)
        self.table.horizontalHeader().setSectionResizeMode(0, QtWidgets.QHeaderView.Stretch)
        self.verdict = text_label("")
        self.finish_btn = QtWidgets.QPushButton("Verdict and export")
        self.finish_btn.setEnabled(False)
        self.finish_btn.setVisible(False)             # from the takes on
        self.finish_btn.clicked.connect(self.finish)
        self.rezero_btn = QtWidgets.QPushButton("Re-zero on this pose")
        self.rezero_btn.setToolTip("The subject holds the static pose: each sensor's offset is fitted so it reads as "
                                   "the calibration's static take (the glove crept; docs/redon.md)")
        self.rezero_btn.clicked.connect(self.rezero)
        self.rezero_btn.setVisible(False)
        takes_page = QtWidgets.QWidget()
        tl = QtWidgets.QVBoxLayout(takes_page)
        tl.setContentsMargins(0, 0, 0, 0)
        tl.addWidget(self.step_text)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.record_btn)
        row.addWidget(self.done_text, 1)
        tl.addLayout(row)
        tl.addWidget(self.stage)
        tl.addWidget(self.table, 1)
        self.stack = QtWidgets.QStackedWidget()
        for w in (self.intro, check_page, takes_page):
            self.stack.addWidget(w)
        self.message = text_label("")                 # what went wrong or what to know, at every stage
        self.message.setVisible(False)
        close = QtWidgets.QPushButton("Close")
        close.clicked.connect(self.accept)
        bottom = QtWidgets.QHBoxLayout()
        bottom.addWidget(self.finish_btn)
        bottom.addWidget(self.rezero_btn)
        bottom.addStretch(1)
        bottom.addWidget(close)
        lay = QtWidgets.QVBoxLayout(self)
        lay.addLayout(top)
        lay.addWidget(self.stages)
        lay.addWidget(self.stack, 1)
        lay.addWidget(self.verdict)
        lay.addWidget(self.message)
        lay.addLayout(bottom)
        self.timer = QtCore.QTimer(self)
        self.timer.timeout.connect(self.poll)
        self._show_stages()
        self.resize(1000, 700)

    # ------------------------------------------------------------ stages
    def _show_stages(self) -> None:
        parts = []
        for i, name in enumerate(STAGES):
            text = f"{i + 1}. {name}"
            parts.append(f"<b>\u25b6 {text}</b>" if i == self.stage_index else
                         (f"\u2713 {text}" if i < self.stage_index else text))
        self.stages.setText("&nbsp;&nbsp;&nbsp;".join(parts))

    def _set_stage(self, index: int) -> None:
        self.stage_index = index
        self._show_stages()
        self.stack.setCurrentIndex(0 if index < 0 else (1 if index == 0 else 2))

    def _say(self, text: str, state: str = "warn") -> None:
        set_state_label(self.message, text, state)
        self.message.setVisible(bool(text))

    def next_step(self):
        return next((s for s in self.run.steps if s.name not in self.run.recorded), None) if self.run else None

    def begin(self) -> None:
        """Stage 1: the glove check, started anew (the glove was put on again), against the earlier calibration."""
        from handcal.app.services.redon import calibration_sensor_map
        from handcal.core.errors import InputError
        c = self.controller
        try:
            self.earlier_map = calibration_sensor_map(Path(self.pick.currentData()))
            if c.devices.glove is None:
                c.devices.set_glove(c.default_glove)
        except InputError as exc:                # a damaged calibration, no glove: said, nothing else happens
            self._say(f"Cannot re-don: {exc}", "bad")
            return
        self._say("")
        self.pick.setEnabled(False)
        self.begin_btn.setEnabled(False)
        c.glove_checks.restart()
        self._set_stage(0)
        self.check.on_enter()
        self.timer.start(self.poll_ms)

    def _order_note(self, result):
        """The order found against the earlier calibration's (the panel shows it under the order found)."""
        from handcal.app.services.redon import order_note
        g = self.controller.devices.glove
        if g is None:
            return None
        return order_note(result, g.sensor_map, self.earlier_map, g.names)

    def start_takes(self) -> None:
        """Stage 2, once the glove check passed: the new session folder (with the check's record and the order in
        use) and the takes."""
        try:
            self.run = self.controller.start_redon(Path(self.pick.currentData()))
        except Exception as exc:                 # bad calibration, another glove: said, nothing else happens
            self._say(f"Cannot re-don: {exc}", "bad")
            return
        self._say("")
        self.to_takes_btn.setEnabled(False)
        self.table.setRowCount(len(self.run.live.columns))
        for r, col in enumerate(self.run.live.columns):
            self.table.setItem(r, 0, QtWidgets.QTableWidgetItem(angle_name(col)))
            self.table.setItem(r, 1, QtWidgets.QTableWidgetItem("\u2013"))
        self._set_stage(1)
        self.finish_btn.setVisible(True)
        self._show_step()

    def _show_step(self) -> None:
        step = self.next_step()
        done = [s.name for s in self.run.steps if s.name in self.run.recorded]
        self.done_text.setText("Recorded: " + (", ".join(done) if done else "nothing yet"))
        self.stage.setText(f"Angles from: {self.run.stage}.")
        if step is None:
            self.step_text.setText("Every take is recorded: press 'Verdict and export'.")
            self.record_btn.setEnabled(False)
            self.finish_btn.setEnabled(True)
            return
        i = [s.name for s in self.run.steps].index(step.name) + 1
        self.step_text.setText(f"Take {i} of {len(self.run.steps)}: {step.text} About {step.seconds:.0f} s.")
        self.record_btn.setEnabled(True)
        self.controller.devices.set_movement(step.kind)            # the simulator: the hand does it

    def toggle(self) -> None:
        try:
            if self.recording is None:
                step = self.next_step()
                self.run.start(step.name)
                self.recording = step.name
                self.record_btn.setText("Stop")
            else:
                self.run.stop()
                self.recording = None
                self.record_btn.setText("Record")
                self._show_step()
        except Exception as exc:                          # the take failed: said, the dialog goes on
            log.warning("re-donning take: %s", exc)
            self.recording = None
            self.record_btn.setText("Record")
            self._say(f"The take failed: {exc}", "bad")

    def finish(self) -> None:
        """Stages 3 and 4: the verdict, the export, then the new calibration live."""
        try:
            res = self.run.finish()
            cal, report = self.run.export(self.run.folder)
        except Exception as exc:
            self._say(f"No verdict: {exc}", "bad")
            return
        v = res.calibration["redon"]["verdict"]
        self.run.go_live()
        self.stage.setText(f"Angles from: {self.run.stage}.")
        set_state_label(self.verdict, v["text"][0].upper() + v["text"][1:] + f". Saved {cal} and its report "
                        "(listed with the subject's donnings).", "ok" if v["usable"] else "bad")
        self.finish_btn.setVisible(False)
        self.record_btn.setVisible(False)
        self.rezero_btn.setVisible(True)
        self.step_text.setText("Try it live: the angles below are the new calibration, as exported, on the glove "
                               "now. Ask the subject to move; 'Re-zero on this pose' if the glove crept.")
        self._set_stage(3)

    def rezero(self) -> None:
        try:
            text = self.run.live.rezero()
        except Exception as exc:                          # the live view never stops the dialog
            log.exception("re-donning: re-zero")
            text = f"Not re-zeroed: {exc}"
        self._say(text, "pageText")

    def poll(self) -> None:
        if self.stage_index == 0:
            self.check.poll()
            self.to_takes_btn.setEnabled(self.controller.glove_checks.passed())
            return
        if self.run is None:
            return
        try:
            self.run.live.poll()
        except Exception as exc:                          # the view never stops the dialog
            log.exception("re-donning live angles")
            self.stage.setText(f"Live angles stopped: {exc}")
            self.timer.stop()
            return
        _, deg = self.run.live.buffer.latest(1)
        if deg.shape[0]:
            for r, v in enumerate(deg[-1]):
                self.table.item(r, 1).setText(f"{v:.1f}" if np.isfinite(v) else "\u2013")

    def done(self, r) -> None:
        self.timer.stop()
        if self.run is not None and self.recording is not None:
            try:
                self.run.stop()
            except Exception:                             # closing never loses the journal (handcal.devices.live.recorder)
                log.exception("re-donning: stopping the take on close")
        super().done(r)
