"""The re-donning dialog (Subject page, "Re-don without markers..."; `docs/redon.md`, `docs/wizard.md`).

For a subject with an earlier calibration: pick it, record the short glove-only takes one after the other
(the subject's calibrated angles shown live, improving after each take), then the verdict, the export into a new
session folder of the subject (listed with its donnings), and the calibrated glove live (Try it live, glove only:
a re-donning has no markers). Thin: `handcal.app.services.redon.RedonRun` does the work.
"""
from __future__ import annotations

import logging

import numpy as np
from PySide6 import QtCore, QtWidgets

from handcal.app.style import set_state_label, text_label
from handcal.calibration.vocabulary import angle_name

log = logging.getLogger(__name__)


class RedonDialog(QtWidgets.QDialog):
    poll_ms = 100

    def __init__(self, controller, calibrations, parent=None):
        super().__init__(parent)
        self.setWindowTitle("Re-don without markers")
        self.controller = controller
        self.run = None
        self.recording = None
        self.pick = QtWidgets.QComboBox()
        for p in reversed(list(calibrations)):          # the newest first
            self.pick.addItem(f"{p.parent.name}  ({p})", str(p))
        self.begin_btn = QtWidgets.QPushButton("Begin")
        self.begin_btn.clicked.connect(self.begin)
        top = QtWidgets.QHBoxLayout()
        top.addWidget(QtWidgets.QLabel("Earlier calibration:"))
        top.addWidget(self.pick, 1)
        top.addWidget(self.begin_btn)
        self.step_text = text_label("Choose the calibration to re-don from and press Begin. The glove is put on; "
                                    "no markers are needed.")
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
        self.finish_btn.clicked.connect(self.finish)
        close = QtWidgets.QPushButton("Close")
        close.clicked.connect(self.accept)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.record_btn)
        row.addWidget(self.done_text, 1)
        bottom = QtWidgets.QHBoxLayout()
        bottom.addWidget(self.finish_btn)
        bottom.addStretch(1)
        bottom.addWidget(close)
        lay = QtWidgets.QVBoxLayout(self)
        lay.addLayout(top)
        lay.addWidget(self.step_text)
        lay.addLayout(row)
        lay.addWidget(self.stage)
        lay.addWidget(self.table, 1)
        lay.addWidget(self.verdict)
        lay.addLayout(bottom)
        self.timer = QtCore.QTimer(self)
        self.timer.timeout.connect(self.poll)
        self.resize(760, 620)

    # ------------------------------------------------------------ steps
    def next_step(self):
        return next((s for s in self.run.steps if s.name not in self.run.recorded), None) if self.run else None

    def begin(self) -> None:
        from pathlib import Path
        try:
            self.run = self.controller.start_redon(Path(self.pick.currentData()))
        except Exception as exc:                 # bad calibration, another glove: said, nothing else happens
            set_state_label(self.verdict, f"Cannot re-don: {exc}", "bad")
            return
        self.pick.setEnabled(False)
        self.begin_btn.setEnabled(False)
        self.table.setRowCount(len(self.run.live.columns))
        for r, c in enumerate(self.run.live.columns):
            self.table.setItem(r, 0, QtWidgets.QTableWidgetItem(angle_name(c)))
            self.table.setItem(r, 1, QtWidgets.QTableWidgetItem("\u2013"))
        self.timer.start(self.poll_ms)
        self._show_step()
        if not self.controller.glove_checks.passed():     # the check lives on its own page (not repeated here)
            set_state_label(self.verdict, "The glove check has not passed for this glove: its sensors' order is not "
                            "confirmed (Glove check page). The takes can be recorded; check the glove when in doubt.",
                            "warn")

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
            set_state_label(self.verdict, f"The take failed: {exc}", "bad")

    def finish(self) -> None:
        try:
            res = self.run.finish()
            cal, report = self.run.export(self.run.folder)
        except Exception as exc:
            set_state_label(self.verdict, f"No verdict: {exc}", "bad")
            return
        v = res.calibration["redon"]["verdict"]
        self._live_final(res.calibration)
        set_state_label(self.verdict, v["text"][0].upper() + v["text"][1:] + f". Saved {cal} and its report; the "
                        "angles above are the new calibration live (Try it live, glove only).",
                        "ok" if v["usable"] else "bad")
        self.finish_btn.setEnabled(False)

    def _live_final(self, calibration) -> None:
        from handcal.calibration.live.stream import BlockCalibrator
        live = self.run.live
        live.calibrator = BlockCalibrator(calibration, live.calibrator.sensors, live.calibrator.source)
        self.run.stage = "the re-donned calibration as exported"
        self.stage.setText(f"Angles from: {self.run.stage}.")

    def poll(self) -> None:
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
