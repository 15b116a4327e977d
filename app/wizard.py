"""`CalibrationWizard`: the QWizard with one page per step and a side panel (steps, simulator banner)."""
from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from app.pages.devices_page import DevicesPage
from app.pages.export_page import ExportPage
from app.pages.markers_page import MarkersPage
from app.pages.processing_page import ProcessingPage
from app.pages.review_page import ReviewPage
from app.pages.subject import SubjectPage
from app.pages.trial_page import TrialPage
from app.pages.try_live_page import TryLivePage
from app.style import text_label


class CalibrationWizard(QtWidgets.QWizard):
    def __init__(self, controller, parent=None):
        super().__init__(parent)
        self.controller = controller
        self.setWindowTitle("handcal: glove calibration")
        self.setWizardStyle(QtWidgets.QWizard.ClassicStyle)
        self.setOption(QtWidgets.QWizard.NoBackButtonOnStartPage, True)
        self.setOption(QtWidgets.QWizard.NoCancelButtonOnLastPage, True)
        self.setButtonText(QtWidgets.QWizard.CancelButton, "Quit")
        self.resize(1280, 800)
        self.subject_page = SubjectPage(controller)
        self.devices_page = DevicesPage(controller)
        self.markers_page = MarkersPage(controller)
        n = len(controller.steps)
        self.trial_pages = {s.name: TrialPage(controller, s, i + 1, n) for i, s in enumerate(controller.steps)}
        self.processing_page = ProcessingPage(controller)
        self.review_page = ReviewPage(controller)
        self.export_page = ExportPage(controller)
        self.try_live_page = TryLivePage(controller)
        self.page_ids = {}
        for key, page in ([("subject", self.subject_page), ("devices", self.devices_page),
                           ("markers", self.markers_page)] + list(self.trial_pages.items())
                          + [("processing", self.processing_page), ("review", self.review_page),
                             ("export", self.export_page), ("try_live", self.try_live_page)]):
            self.page_ids[key] = self.addPage(page)
        self._side()
        self._previous = None
        self.currentIdChanged.connect(self._page_changed)
        self._banner_timer = QtCore.QTimer(self)
        self._banner_timer.timeout.connect(self.refresh_banner)
        self._banner_timer.start(1000)
        self.refresh_banner()

    # side panel ----------------------------------------------------------
    def _side(self):
        w = QtWidgets.QWidget()
        w.setFixedWidth(260)
        lay = QtWidgets.QVBoxLayout(w)
        self.banner = text_label("SIMULATED DEVICES\nno real glove or tracker", "banner")
        self.banner.setAlignment(QtCore.Qt.AlignCenter)
        lay.addWidget(self.banner)
        self.steps = text_label("", "stepList")
        self.steps.setTextFormat(QtCore.Qt.RichText)
        lay.addWidget(self.steps)
        lay.addStretch(1)
        self._side_widget = w
        self.setSideWidget(w)

    def refresh_banner(self):
        c = self.controller
        glove_sim = c.glove.simulated if c.glove is not None else c.default_glove == "simulated"
        files = getattr(c, "files_mode", False)       # markers from the lab's tracker: never simulated
        tracker_sim = (not files and (c.tracker.simulated if c.tracker is not None
                                      else c.default_tracker == "simulated"))
        sim = glove_sim or tracker_sim
        detail = ("no real glove or tracker" if glove_sim and tracker_sim else
                  "simulated tracker, real glove" if tracker_sim else
                  "simulated glove, marker files" if files else
                  "simulated glove, real tracker")
        text = f"SIMULATED DEVICES\n{detail}"
        if self.banner.text() != text:
            self.banner.setText(text)
        self.banner.setVisible(bool(sim))
        title = "handcal: glove calibration"
        self.setWindowTitle(title + ("  [SIMULATED DEVICES]" if sim else ""))

    def _step_list(self, current_key):
        c = self.controller
        groups = [("subject", "Subject"), ("devices", "Devices"), ("markers", "Markers")]
        groups += [(s.name, s.short or s.title) for s in c.steps]
        groups += [("processing", "Processing"), ("review", "Review"), ("export", "Export"),
                   ("try_live", "Try it live")]
        lines = []
        for key, title in groups:
            done = key in c.trials and c.recorded(key)
            mark = "&#10003; " if done else "&nbsp;&nbsp;&nbsp;"
            text = f"{mark}{title}"
            lines.append(f"<b>&#9654; {title}</b>" if key == current_key else text)
        self.steps.setText("<br>".join(lines))

    def refresh_steps(self):
        """Redraw the step list (ticks for recorded steps) for the current page."""
        key = next((k for k, v in self.page_ids.items() if v == self.currentId()), None)
        self._step_list(key)

    def _page_changed(self, page_id):
        prev = self.page(self._previous) if self._previous is not None else None
        if prev is not None and self._previous != page_id and hasattr(prev, "leave"):
            prev.leave()
        self._previous = page_id
        key = next((k for k, v in self.page_ids.items() if v == page_id), None)
        self._step_list(key)
        self.refresh_banner()

    # navigation ----------------------------------------------------------
    def go_to(self, key: str) -> None:
        """Jump back to an earlier page (its data is kept); Next walks forward again."""
        target = self.page_ids[key]
        visited = self.visitedIds()
        if target not in visited:
            return
        while self.currentId() != target and self.currentId() in visited:
            before = self.currentId()
            self.back()
            if self.currentId() == before:
                break

    def go_to_step(self, name: str) -> None:
        self.go_to(name)

    def go_to_processing(self) -> None:
        self.go_to("processing")
        self.processing_page.start()

    def done(self, result):
        self.controller.shutdown()
        super().done(result)
