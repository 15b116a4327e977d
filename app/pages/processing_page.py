"""Processing: the pipeline in a worker thread, with a progress bar and Cancel; when done, the result's tables
(as the Review page's accuracy tables, fitted to the page's width: `handcal.app.fit_table`) and the summary text
besides them."""
from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from handcal.app.fit_table import fill_table_tabs, fit_tab_titles, page_tables, summary_notes, summary_view
from handcal.app.pages.base import BasePage
from handcal.app.style import set_state_label, text_label
from handcal.app.worker import ProcessWorker


class ProcessingPage(BasePage):
    def __init__(self, controller):
        super().__init__(controller, "Processing",
                         "Centres of rotation, personalised hand model, joint angles, glove calibration and "
                         "validation. The subject may rest; this takes a little while.")
        self.bar = QtWidgets.QProgressBar()
        self.bar.setRange(0, 1000)
        self.message = text_label("")
        self.cancel_btn = QtWidgets.QPushButton("Cancel")
        self.rerun_btn = QtWidgets.QPushButton("Run again")
        self.redo_btn = QtWidgets.QPushButton("Redo this recording")   # when an error names a trial's file
        self.redo_btn.setVisible(False)
        self.redo_btn.clicked.connect(self._redo)
        self._redo_step = None
        self.tables = QtWidgets.QTabWidget()        # the result's tables, then the summary text
        self._tab_titles = [("Summary", "Summary")]
        self.tables.installEventFilter(self)
        self.summary = summary_view()               # what the summary says besides the tables, wrapped
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.bar, 1)
        row.addWidget(self.cancel_btn)
        row.addWidget(self.rerun_btn)
        row.addWidget(self.redo_btn)
        lay = QtWidgets.QVBoxLayout(self)
        lay.addLayout(row)
        lay.addWidget(self.message)
        self.tables.addTab(self.summary, "Summary")
        lay.addWidget(self.tables, 1)
        self.cancel_btn.clicked.connect(self.cancel)
        self.rerun_btn.clicked.connect(self.start)
        self.worker: ProcessWorker | None = None
        self._update()

    @property
    def running(self) -> bool:
        return self.worker is not None and self.worker.isRunning()

    def on_enter(self):
        if self.controller.processing.state.stale and not self.running:
            self.start()
        elif self.controller.processing.state.result is not None:
            self._show_result(self.controller.processing.state.result)

    def start(self):
        if self.running:
            return
        self.summary.clear()
        self._clear_tables()
        self.bar.setValue(0)
        self._set_redo(None)
        set_state_label(self.message, "Starting...", "pageText")
        c = self.controller
        self.worker = ProcessWorker(lambda progress, cancel: c.processing.run(progress, cancel), self)
        self.worker.progressed.connect(self._progress)
        self.worker.succeeded.connect(self._done)
        self.worker.failed.connect(self._failed)
        self.worker.cancelled.connect(self._cancelled)
        self.worker.finished.connect(self._update)
        self.worker.start()
        self._update()

    def cancel(self):
        if self.running:
            self.worker.cancel()
            set_state_label(self.message, "Cancelling...", "warn")

    def _progress(self, fraction, message):
        self.bar.setValue(int(1000 * max(0.0, min(1.0, fraction))))
        if message:
            self.message.setText(message)

    def _done(self, result):
        self.bar.setValue(1000)
        self._show_result(result)

    def _show_result(self, result):
        skipped = list(result.skipped)
        text = "Done." + (f" Skipped: {'; '.join(skipped)}" if skipped else "")
        set_state_label(self.message, text, "warn" if skipped else "ok")
        self.summary.setPlainText(summary_notes(result))
        self._fill_tables(result)

    def _fill_tables(self, result):
        """The tables of `result` as tabs before the summary text's (the verdict's captions and plain names; the
        result's own tables where the verdict cannot be made: the Review page says why)."""
        self._clear_tables()
        verdict = self.controller.processing.review_verdict()     # None: the Review page says why
        self.tables.removeTab(0)
        self._tab_titles = fill_table_tabs(self.tables, page_tables(self.controller, result, verdict), self.font())
        self.tables.addTab(self.summary, "Summary")
        self._tab_titles.append(("Summary", "Summary"))
        self.tables.setCurrentIndex(0)
        fit_tab_titles(self.tables, self._tab_titles)

    def eventFilter(self, obj, event):
        if obj is self.tables and event.type() == QtCore.QEvent.Type.Resize:
            fit_tab_titles(self.tables, self._tab_titles)     # its own width
        return super().eventFilter(obj, event)

    def _clear_tables(self):
        """Only the summary's tab left (emptied by the caller)."""
        while self.tables.count():
            w = self.tables.widget(0)
            self.tables.removeTab(0)
            if w is not self.summary:
                w.deleteLater()
        self.tables.addTab(self.summary, "Summary")
        self._tab_titles = [("Summary", "Summary")]

    def _set_redo(self, step_name):
        self._redo_step = step_name
        self.redo_btn.setVisible(step_name is not None)
        if step_name is not None:
            self.redo_btn.setText(f"Redo: {self.controller.takes.step(step_name).title.lower()}")

    def _redo(self):
        w = self.wizard()
        if self._redo_step is not None and w is not None:
            w.go_to_step(self._redo_step)

    def _failed(self, message):
        message = " ".join(str(message).split())           # one line, whatever the back-end said
        step = self.controller.takes.failed_trial(message)
        self._set_redo(step)
        advice = "Redo that recording, or run again." if step else "Go back to fix it, or run again."
        set_state_label(self.message, f"Processing failed: {message}. {advice}", "bad")

    def _cancelled(self):
        set_state_label(self.message, "Cancelled. Press Run again to start over.", "warn")

    def _update(self):
        self.cancel_btn.setEnabled(self.running)
        self.rerun_btn.setEnabled(not self.running)
        self.refresh_complete()

    def on_leave(self):
        self.stop_worker(10000)

    def stop_worker(self, timeout_ms: int = 60_000) -> bool:
        """Cancel a processing that runs and wait for its thread to end (leaving the page; the wizard
        closes: a QThread must not be destroyed while it runs); True if none runs any more."""
        if self.running:
            self.worker.cancel()
            self.worker.wait(timeout_ms)
        return not self.running

    def isComplete(self) -> bool:
        p = self.controller.processing.state
        return not self.running and p.result is not None and not p.stale
