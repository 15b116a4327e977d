"""`BasePage`: a QWizardPage holding the controller, with enter/leave hooks and a poll timer."""
from __future__ import annotations

from PySide6 import QtCore, QtWidgets


class BasePage(QtWidgets.QWizardPage):
    """Subclasses implement on_enter(), on_leave(), poll() (called ~`poll_hz` while shown)."""

    poll_hz = 0.0

    def __init__(self, controller, title: str, subtitle: str = "", parent=None):
        super().__init__(parent)
        self.controller = controller
        self.setTitle(title)
        if subtitle:
            self.setSubTitle(subtitle)
        self._timer = QtCore.QTimer(self)
        self._timer.timeout.connect(self._tick)
        self._complete = None

    # QWizard hooks -------------------------------------------------------
    def initializePage(self):
        self.on_enter()
        if self.poll_hz > 0:
            self._timer.start(int(round(1000.0 / self.poll_hz)))

    def cleanupPage(self):          # Back: keep everything that was entered or recorded
        self.leave()

    def leave(self):
        self._timer.stop()
        self.on_leave()

    def _tick(self):
        self.poll()
        self.refresh_complete()

    def refresh_complete(self):
        now = self.isComplete()
        if now != self._complete:
            self._complete = now
            self.completeChanged.emit()

    # for subclasses -------------------------------------------------------
    def on_enter(self):
        pass

    def on_leave(self):
        pass

    def poll(self):
        pass
