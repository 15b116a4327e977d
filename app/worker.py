"""Run the calibration pipeline off the GUI thread.

`ProcessWorker(fn)` is a QThread: `run()` calls `fn(progress, cancel)` with PLAIN callables (the
back-end never sees a Qt object); progress is forwarded to the GUI thread by a queued signal.
Signals: progressed(fraction, message), succeeded(result), failed(message), cancelled().
"""
from __future__ import annotations

import logging
import threading

from PySide6 import QtCore

from handcal.core.progress import Cancelled

log = logging.getLogger(__name__)


class ProcessWorker(QtCore.QThread):
    progressed = QtCore.Signal(float, str)
    succeeded = QtCore.Signal(object)
    failed = QtCore.Signal(str)
    cancelled = QtCore.Signal()

    def __init__(self, fn, parent=None):
        super().__init__(parent)
        self._fn = fn
        self._cancel = threading.Event()

    def cancel(self) -> None:
        """Ask the back-end to stop at its next check (it raises handcal.core.progress.Cancelled)."""
        self._cancel.set()

    def run(self) -> None:                 # worker thread: no widget is touched here
        def progress(fraction, message=""):
            self.progressed.emit(float(fraction), str(message))

        def cancel() -> bool:
            return self._cancel.is_set()

        try:
            result = self._fn(progress, cancel)
        except Exception as exc:
            if isinstance(exc, Cancelled) or self._cancel.is_set():
                self.cancelled.emit()
                return
            from handcal.core.errors import InputError
            if not isinstance(exc, InputError):
                log.exception("processing failed")
            self.failed.emit(f"{type(exc).__name__}: {exc}" if not isinstance(exc, InputError) else str(exc))
            return
        if self._cancel.is_set():
            self.cancelled.emit()
        else:
            self.succeeded.emit(result)
