"""`CalibrationWizard`: the QWizard with one page per step and a side panel (steps, simulator banner).

The step list ticks the steps that are done; a done step is a link that goes back to it (or forward again
over done steps, up to the last recording). Leaving a page during a take (Back, a step link) asks first. Quitting (Quit, Esc, closing the window) asks first once a take
is recorded, and says that nothing is lost either way (every take is on disk as it is recorded).
Every page is usable at 1024 x 700 (tests/test_app_ui.py checks that no widget is clipped)."""
from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from handcal.app.pages.devices_page import DevicesPage
from handcal.app.pages.export_page import ExportPage
from handcal.app.pages.glove_check_page import GloveCheckPage
from handcal.app.pages.markers_page import MarkersPage
from handcal.app.pages.processing_page import ProcessingPage
from handcal.app.pages.review_page import ReviewPage
from handcal.app.pages.subject import SubjectPage
from handcal.app.pages.trial_page import TrialPage
from handcal.app.pages.try_live_page import TryLivePage
from handcal.app.style import text_label

SIDE_PX = 200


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
        self.glove_check_page = GloveCheckPage(controller)
        self.markers_page = MarkersPage(controller)
        self.processing_page = ProcessingPage(controller)
        self.review_page = ReviewPage(controller)
        self.export_page = ExportPage(controller)
        self.try_live_page = TryLivePage(controller)
        # every page the protocol can have, in order, with an id 10 apart: a step left out of the protocol now
        # (the held poses, a choice on the Subject page) has no page until it is chosen (`sync_steps`)
        keys = (["subject", "devices", "glove_check", "markers"] + [s.name for s in controller.all_steps]
                + ["processing", "review", "export", "try_live"])
        self._slot = {k: 10 * i for i, k in enumerate(keys)}
        fixed = {"subject": self.subject_page, "devices": self.devices_page, "glove_check": self.glove_check_page,
                 "markers": self.markers_page, "processing": self.processing_page, "review": self.review_page,
                 "export": self.export_page, "try_live": self.try_live_page}
        self.page_ids = {}
        self.trial_pages = {}
        for key, page in fixed.items():
            self.setPage(self._slot[key], page)
            self.page_ids[key] = self._slot[key]
        self._numbered = None
        self.sync_steps()
        self._side()
        self._previous = None
        self.currentIdChanged.connect(self._page_changed)
        self._banner_timer = QtCore.QTimer(self)
        self._banner_timer.timeout.connect(self.refresh_banner)
        self._banner_timer.timeout.connect(self.refresh_steps)
        self._banner_timer.start(1000)
        self.refresh_banner()
        self.quit_box = None                  # the open "Quit?" question (tests answer it)
        self.back_box = None                  # the open "Stop the recording and go back?" question
        back = self.button(QtWidgets.QWizard.BackButton)
        back.clicked.disconnect()             # Back asks first during a take (`back_clicked`)
        back.clicked.connect(self.back_clicked)

    # side panel ----------------------------------------------------------
    def _side(self):
        w = QtWidgets.QWidget()
        w.setFixedWidth(SIDE_PX)
        lay = QtWidgets.QVBoxLayout(w)
        self.banner = text_label("SIMULATED DEVICES\nno real glove or tracker", "banner")
        self.banner.setAlignment(QtCore.Qt.AlignCenter)
        lay.addWidget(self.banner)
        self.steps = text_label("", "stepList")
        self.steps.setTextFormat(QtCore.Qt.RichText)
        self.steps.setTextInteractionFlags(QtCore.Qt.LinksAccessibleByMouse | QtCore.Qt.TextSelectableByMouse)
        self.steps.linkActivated.connect(self.go_to_done_step)
        lay.addWidget(self.steps)
        lay.addStretch(1)
        self._side_widget = w
        self.setSideWidget(w)

    def refresh_banner(self):
        c = self.controller
        glove_sim = c.devices.glove.simulated if c.devices.glove is not None else c.default_glove == "simulated"
        files = c.devices.files_mode      # markers from the lab's tracker: never simulated
        tracker_sim = (not files and (c.devices.tracker.simulated if c.devices.tracker is not None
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

    def sync_steps(self) -> None:
        """The trial pages follow the controller's steps (the held poses chosen or not, `set_held_poses`): a page
        is made for a step chosen, removed for one left out; 'Recording i of n' counts the steps chosen."""
        c = self.controller
        steps = tuple(c.steps)
        if steps == self._numbered:
            return
        self._numbered = steps
        names = {s.name for s in steps}
        for name in [n for n in self.trial_pages if n not in names]:
            page = self.trial_pages.pop(name)
            self.removePage(self.page_ids.pop(name))
            page.deleteLater()
        for i, s in enumerate(steps):
            if s.name not in self.trial_pages:
                self.trial_pages[s.name] = TrialPage(c, s, i + 1, len(steps))
                self.setPage(self._slot[s.name], self.trial_pages[s.name])
            self.trial_pages[s.name].setTitle(f"Recording {i + 1} of {len(steps)}: {s.title}")
        ids = {**self.page_ids, **{n: self._slot[n] for n in self.trial_pages}}
        self.page_ids = dict(sorted(ids.items(), key=lambda kv: kv[1]))
        self.trial_pages = {s.name: self.trial_pages[s.name] for s in steps}

    def step_titles(self) -> list:
        c = self.controller
        groups = [("subject", "Subject"), ("devices", "Devices"), ("glove_check", "Glove check"),
                  ("markers", "Markers")]
        groups += [(s.name, s.short or s.title) for s in c.steps]
        groups += [("processing", "Processing"), ("review", "Review"), ("export", "Export"),
                   ("try_live", "Try it live")]
        return groups

    def step_done(self, key: str) -> bool:
        """A step is done when its page's work is (a take recorded and passed or kept, the glove check
        passed, ...); the marker check counts once its page was left forward."""
        c = self.controller
        if key in c.takes.trials:
            st = c.takes.trials[key]
            return st.trial is not None and st.accepted and not c.takes.needs_marker_file(key)
        if key == "subject":
            return c.sessions.subject is not None
        if key == "markers":
            ids = self.visitedIds()
            return self.page_ids["markers"] in ids and ids[-1] != self.page_ids["markers"]
        if key == "export":
            return bool(c.processing.state.exported)
        if key == "review":
            return c.processing.state.result is not None and not c.processing.state.stale
        if key == "try_live":                 # optional, nothing to finish there: never ticked
            return False
        page = self.page(self.page_ids[key])
        return page is not None and page.isComplete()

    def step_mark(self, key: str) -> str:
        """'done' (ticked), 'recorded' (a take that did not pass the quality gate and was not kept: '!')
        or '' (to do)."""
        c = self.controller
        if self.step_done(key):
            return "done"
        if key in c.takes.trials and c.takes.recorded(key):
            return "recorded"
        return ""

    def can_go_to(self, key: str) -> bool:
        """The step list's links: back to any page visited before this one, or forward over done steps
        (not beyond the last recording: processing starts by itself when it is entered)."""
        target, current = self.page_ids.get(key), self.currentId()
        order = list(self.page_ids.values())
        if target is None or current not in order or target == current:
            return False
        i, j = order.index(current), order.index(target)
        if j < i:
            return target in self.visitedIds()
        keys = list(self.page_ids)
        last_trial = max(order.index(self.page_ids[n]) for n in self.trial_pages)
        return j <= last_trial and all(self.step_done(keys[k]) for k in range(i, j))

    def _step_list(self, current_key):
        lines = []
        marks = {"done": "<span style='color:#1e7a3c'>&#10003;</span>",
                 "recorded": "<span style='color:#a15c00'><b>!</b></span>", "": "&nbsp;&nbsp;"}
        for key, title in self.step_titles():
            if key == current_key:
                lines.append(f"<b>&#9654; {title}</b>")
                continue
            text = (f"<a href='{key}' style='color:#1d4f91; text-decoration:none'>{title}</a>"
                    if self.can_go_to(key) else title)
            lines.append(f"{marks[self.step_mark(key)]} {text}")
        html = "<br>".join(lines)
        if html != self.steps.text():
            self.steps.setText(html)

    def refresh_steps(self):
        """Redraw the step list (ticks for recorded steps) for the current page."""
        self.sync_steps()
        key = next((k for k, v in self.page_ids.items() if v == self.currentId()), None)
        self._step_list(key)

    def go_to_done_step(self, key: str) -> None:
        """The step list's link: back to a visited step, or forward over done steps."""
        if not self.can_go_to(key):
            return
        target = self.page_ids[key]
        order = list(self.page_ids.values())
        if order.index(target) < order.index(self.currentId()):
            self.go_to(key)
            return
        while self.currentId() != target:
            before = self.currentId()
            if not self.currentPage().isComplete():
                break
            self.next()
            if self.currentId() == before:
                break

    def _page_changed(self, page_id):
        prev = self.page(self._previous) if self._previous is not None else None
        if prev is not None and self._previous != page_id and hasattr(prev, "leave"):
            prev.leave()
        self._previous = page_id
        key = next((k for k, v in self.page_ids.items() if v == page_id), None)
        self._step_list(key)
        self.refresh_banner()

    # navigation ----------------------------------------------------------
    def back_clicked(self) -> None:
        """The Back button: back one page, after asking when a take is being recorded."""
        if self.confirm_leave_take():
            self.back()

    def confirm_leave_take(self) -> bool:
        """True to leave the page. During a take asks first (Stop and go back / Keep recording, Keep recording
        the default): leaving stops the recording, and the samples so far become this step's take."""
        if not self.controller.takes.recording:
            return True
        return self._ask("back_box", "Stop the recording?", "Stop the recording and go back?",
                         "Going back stops the take now. The samples recorded so far are saved as this "
                         "step's take, and the quality check judges them; Redo records it again.",
                         "Stop and go back", "Keep recording")

    def _ask(self, attr: str, title: str, text: str, info: str, go_label: str, stay_label: str) -> bool:
        """A question box (the safe answer the default and Esc), kept as self.<attr> while it is open (tests
        answer it); True when the operator chose `go_label`."""
        box = QtWidgets.QMessageBox(self)
        box.setIcon(QtWidgets.QMessageBox.Question)
        box.setWindowTitle(title)
        box.setText(text)
        box.setInformativeText(info)
        box.setStyleSheet("QLabel#qt_msgbox_label, QLabel#qt_msgbox_informativelabel { min-width: 380px; }")
        go = box.addButton(go_label, QtWidgets.QMessageBox.DestructiveRole)
        stay = box.addButton(stay_label, QtWidgets.QMessageBox.RejectRole)
        box.setDefaultButton(stay)
        box.setEscapeButton(stay)
        setattr(self, attr, box)
        try:
            box.exec()
        finally:
            setattr(self, attr, None)
        return box.clickedButton() is go

    def go_to(self, key: str) -> None:
        """Jump back to an earlier page (its data is kept); Next walks forward again. During a take it asks
        first (`confirm_leave_take`)."""
        target = self.page_ids[key]
        visited = self.visitedIds()
        if target not in visited or not self.confirm_leave_take():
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

    # quitting ----------------------------------------------------------
    def reject(self):
        """Quit, Esc and closing the window come here: ask first once something is recorded."""
        if self.confirm_quit():
            super().reject()

    def confirm_quit(self) -> bool:
        """True to quit. Asks (Quit / Keep working, Keep working the default) when a take is recorded or
        recording, saying that nothing is lost."""
        warning = self.controller.quit_warning()
        if warning is None:
            return True
        return self._ask("quit_box", "Quit handcal?",
                         "Stop the recording and quit?" if self.controller.takes.recording else "Quit the calibration?",
                         warning, "Quit", "Keep working")

    def done(self, result):
        self.processing_page.stop_worker()
        self.controller.shutdown()
        super().done(result)
