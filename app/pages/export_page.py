"""Export: calibration.json and report.html into the subject's session folder; open the folder."""
from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from app.pages.base import BasePage
from app.style import set_state_label, text_label


class ExportPage(BasePage):
    def __init__(self, controller):
        super().__init__(controller, "Export", "Save the calibration of this glove donning.")
        self.where = text_label("")
        self.save_btn = QtWidgets.QPushButton("Save calibration")
        self.save_btn.setObjectName("record")
        self.open_btn = QtWidgets.QPushButton("Open folder")
        self.result = text_label("")
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.save_btn)
        row.addWidget(self.open_btn)
        row.addStretch(1)
        lay = QtWidgets.QVBoxLayout(self)
        lay.addWidget(self.where)
        lay.addLayout(row)
        lay.addWidget(self.result)
        lay.addStretch(1)
        self.save_btn.clicked.connect(self.save)
        self.open_btn.clicked.connect(self.open_folder)
        self.setFinalPage(True)

    def on_enter(self):
        c = self.controller
        n_old = len([p for p in c.previous_calibrations() if p.parent != c.session_folder])
        self.where.setText(f"Folder: {c.session_folder}\n"
                           + (f"{n_old} earlier calibration(s) of {c.subject.id} stay in their own folders."
                              if n_old else ""))
        self._show()

    def _show(self):
        paths = self.controller.process.exported
        self.open_btn.setEnabled(bool(paths))
        if paths:
            set_state_label(self.result, "Saved:\n" + "\n".join(str(p) for p in paths), "ok")
        self.refresh_complete()

    def save(self):
        try:
            self.controller.export()
        except Exception as exc:
            set_state_label(self.result, f"Could not save: {exc}", "bad")
            return
        self._show()

    def open_folder(self):
        QtGui.QDesktopServices.openUrl(QtCore.QUrl.fromLocalFile(str(self.controller.session_folder)))

    def isComplete(self) -> bool:
        return bool(self.controller.process.exported)
