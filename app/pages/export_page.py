"""Export: calibration.json and report.html into the subject's session folder; open the folder or the report."""
from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from handcal.app.pages.base import BasePage
from handcal.app.style import set_state_label, text_label


class ExportPage(BasePage):
    def __init__(self, controller):
        super().__init__(controller, "Export", "Save the calibration of this glove donning.")
        self.where = text_label("")
        self.verdict = text_label("")
        self.save_btn = QtWidgets.QPushButton("Save calibration")
        self.save_btn.setObjectName("record")
        self.open_btn = QtWidgets.QPushButton("Open folder")
        self.report_btn = QtWidgets.QPushButton("Open report")
        self.report_btn.setToolTip("report.html in the web browser: devices, verdict per sensor, tables")
        self.result = text_label("")
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.save_btn)
        row.addWidget(self.open_btn)
        row.addWidget(self.report_btn)
        row.addStretch(1)
        lay = QtWidgets.QVBoxLayout(self)
        lay.addWidget(self.where)
        lay.addWidget(self.verdict)
        lay.addLayout(row)
        lay.addWidget(self.result)
        lay.addStretch(1)
        self.save_btn.clicked.connect(self.save)
        self.open_btn.clicked.connect(self.open_folder)
        self.report_btn.clicked.connect(self.open_report)
        self.setFinalPage(True)

    def on_enter(self):
        c = self.controller
        n_old = len([p for p in c.sessions.previous_calibrations() if p.parent != c.sessions.folder])
        self.where.setText(f"Folder: {c.sessions.folder}"
                           + (f"\n{n_old} earlier calibration(s) of {c.sessions.subject.id} stay in their own folders."
                              if n_old else ""))
        v = c.processing.review_verdict()        # None: the review page already said why
        if v is not None:
            word = {"green": "PASS", "amber": "CHECK", "red": "FAIL"}[v.colour]
            set_state_label(self.verdict, f"Verdict: {word}. {v.summary} The report lists every sensor.",
                            {"green": "ok", "amber": "warn", "red": "bad"}[v.colour])
        self.verdict.setVisible(v is not None)
        self._show()

    def _show(self):
        paths = self.controller.processing.state.exported
        self.open_btn.setEnabled(bool(paths))
        self.report_btn.setEnabled(self.controller.processing.report_path is not None)
        if paths:
            set_state_label(self.result, "Saved:\n" + "\n".join(str(p) for p in paths), "ok")
        self.refresh_complete()

    def save(self):
        try:
            self.controller.processing.export()
        except Exception as exc:
            set_state_label(self.result, f"Could not save: {exc}", "bad")
            return
        self._show()

    def open_folder(self):
        QtGui.QDesktopServices.openUrl(QtCore.QUrl.fromLocalFile(str(self.controller.sessions.folder)))

    def open_report(self):
        path = self.controller.processing.report_path
        if path is not None:
            QtGui.QDesktopServices.openUrl(QtCore.QUrl.fromLocalFile(str(path)))

    def isComplete(self) -> bool:
        return bool(self.controller.processing.state.exported)
