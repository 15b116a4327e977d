"""Pages 5...: one recording (static pose or a predefined movement) with live plots and a quality gate.

Top: the picture, what to tell the subject, Record / Redo / Stop (Space records and stops), the countdown,
and after Stop the quality gate's words (they scroll if long); under it the take's progress bar across the
page (how much of the step's duration the take lasted), and under it a strip of the markers the take needs,
green while the tracker sees them, red while missing (`handcal.app.marker_strip`). Below, joint by joint, the angles from
the markers with the glove sensor that measures each joint, and each sensor's calibration curve forming
(`handcal.app.live_plots.page.JointPlots`); under them, what the live angles rest on (`controller.live.text()`).
A short sound marks the start and the end of a take (`handcal.app.sound`).

With marker files from the lab's tracker (controller.devices.files_mode) the glove take is recorded here and
the page then asks for that take's marker file: `handcal.app.pages.file_import_panel.FileImportPanel`, a box
across the page under the header, imports it before the quality gate.

The countdown, the elapsed time shown and the auto-stop run on the sources' clock (the controller's
`devices.source_time()`, their newest time stamps), so they show and cut the subject's own seconds whatever
the wall clock does; the wall clock stands in only while no source has sent a sample yet."""
from __future__ import annotations

import logging
import time

from PySide6 import QtCore, QtGui, QtWidgets

from handcal.app import sound
from handcal.app.drawings import paint_movement
from handcal.app.live_plots.page import JointPlots
from handcal.app.pages.base import BasePage
from handcal.app.pages.file_import_panel import FileImportPanel
from handcal.app.style import FitScrollArea, PictureWidget, set_state_label, text_label
from handcal.calibration.vocabulary import MOVEMENT_ANGLES
from handcal.core.trial_kinds import HELD_KINDS

log = logging.getLogger(__name__)
COUNTDOWN_S = 3.0
MARKER_STRIP_WINDOW_S = 0.25        # a marker counts as seen in the strip if in >= 80 % of this newest stretch
# the static pose exercises no joint: its page shows the open-and-close joints, which must stay still at zero
STATIC_COLUMNS = MOVEMENT_ANGLES["flexion"]


def plot_columns(kind: str) -> tuple:
    """The angle columns a recording page of this movement plots, joint by joint."""
    return MOVEMENT_ANGLES.get(kind) or STATIC_COLUMNS


class _ThinProgress(QtWidgets.QProgressBar):
    """The take's progress: a bar without text, HEIGHT_PX high, across the page."""

    HEIGHT_PX = 10

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setTextVisible(False)
        self.setFixedHeight(self.HEIGHT_PX)

    def minimumSizeHint(self):
        return QtCore.QSize(super().minimumSizeHint().width(), self.HEIGHT_PX)

    def sizeHint(self):
        return QtCore.QSize(super().sizeHint().width(), self.HEIGHT_PX)


def interrupted_text(mark: dict) -> str:
    """The note of a take cut short by quitting (session.json `trials[].interrupted`)."""
    got, want = mark.get("recorded_s"), mark.get("suggested_s")
    how = f" after {got:.1f} s of {want:g} s" if isinstance(got, (int, float)) and isinstance(want, (int, float)) else ""
    return f"This take was cut short{how}: handcal was quit during it. Its samples are kept."


class TrialPage(BasePage):
    poll_hz = 30.0

    def __init__(self, controller, step, index: int, total: int):
        super().__init__(controller, f"Recording {index} of {total}: {step.title}", "")
        self.step = step
        self.picture = PictureWidget(paint_movement, min_size=(120, 100), kind=step.kind)
        self.picture.setMaximumSize(160, 140)
        self.instructions = text_label(step.instructions)
        self.record_btn = QtWidgets.QPushButton("Record")
        self.record_btn.setObjectName("record")
        self.record_btn.setToolTip("Space")
        self.stop_btn = QtWidgets.QPushButton("Stop")
        self.stop_btn.setToolTip("Space")
        self.redo_btn = QtWidgets.QPushButton("Redo")
        self.redo_btn.setToolTip("Space")
        self.space_hint = text_label("Space: record / stop", "hint", wrap=False)
        self.countdown = text_label("", "countdown", wrap=False)
        self.countdown.ensurePolished()
        self.countdown.setMinimumWidth(self.countdown.fontMetrics().horizontalAdvance("REC 00.0 / 00 s") + 8)
        self.progress = _ThinProgress()
        self.progress.setRange(0, 1000)
        # which markers the tracker sees now (live trackers; files mode has none): green seen, red missing
        from handcal.app.marker_strip import MarkerStrip
        self.marker_strip = MarkerStrip()
        self.marker_strip.setVisible(False)
        self.quality = text_label("Press Record when the subject is ready.")
        self.keep = QtWidgets.QCheckBox("Keep this recording anyway")
        self.keep.setVisible(False)
        self.gate_hint = text_label("", "warn")
        self.gate_hint.setVisible(False)
        # a device that went away (unplugged glove) or a replay that cannot follow this page, plainly
        self.device_alert = text_label("", "bad")
        self.device_alert.setVisible(False)
        self.reconnect_btn = QtWidgets.QPushButton("Reconnect")
        self.reconnect_btn.setVisible(False)
        self.reconnect_btn.clicked.connect(self._reconnect)
        # files mode: the lab tracker's marker file of this take, chosen after Stop
        self.files_box = FileImportPanel(controller, step, imported=self._show_state)
        # header: picture | what to do, buttons, countdown | the take's result (scrolls if long)
        btns = QtWidgets.QHBoxLayout()
        for b in (self.record_btn, self.redo_btn, self.stop_btn):
            btns.addWidget(b)
        btns.addWidget(self.space_hint)
        btns.addStretch(1)
        col_a = QtWidgets.QVBoxLayout()
        col_a.setContentsMargins(0, 0, 0, 0)
        col_a.addWidget(self.instructions)
        col_a.addLayout(btns)
        col_a.addWidget(self.countdown)
        col_a.addStretch(1)
        alert = QtWidgets.QHBoxLayout()
        alert.addWidget(self.device_alert, 1)
        alert.addWidget(self.reconnect_btn)
        result = QtWidgets.QWidget()
        col_b = QtWidgets.QVBoxLayout(result)
        col_b.setContentsMargins(10, 0, 4, 0)        # off what to do: the two read as two texts, not one
        col_b.addLayout(alert)
        col_b.addWidget(self.files_box.note)          # files mode, before Record: start the lab's tracker too
        col_b.addWidget(self.quality)
        col_b.addWidget(self.keep)
        col_b.addWidget(self.gate_hint)
        col_b.addStretch(1)
        self.result_area = FitScrollArea(result)      # a long result scrolls, never squeezed
        header = QtWidgets.QHBoxLayout()
        header.addWidget(self.picture)
        header.addLayout(col_a, 5)
        header.addWidget(self.result_area, 4)
        header_w = QtWidgets.QWidget()
        header_w.setLayout(header)
        header.setContentsMargins(0, 0, 0, 0)
        header_w.setMaximumHeight(200)
        self.plots = None                     # made when the page is first shown (fast start-up)
        self.tabs = QtWidgets.QTabWidget()
        self.tabs.setTabBarAutoHide(True)         # one tab (no OpenGL): no tab bar taking height
        self._plot_tab = QtWidgets.QWidget()
        tab_lay = QtWidgets.QVBoxLayout(self._plot_tab)
        tab_lay.setContentsMargins(2, 2, 2, 2)
        self.angles_note = text_label("", "hint")
        self._note_fit = None
        tab_lay.addWidget(self.angles_note)
        self.tabs.addTab(self._plot_tab, "Live signals")
        self._gl_tab = None
        from handcal.app.gl_view import gl_available
        if gl_available():
            self._gl_tab = QtWidgets.QWidget()
            QtWidgets.QVBoxLayout(self._gl_tab)
            self.tabs.addTab(self._gl_tab, "3-D hand")
            self.tabs.currentChanged.connect(self._tab_changed)
        self.hand3d = None
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(header_w)
        lay.addWidget(self.files_box)             # files mode: the whole width under the header
        lay.addWidget(self.progress)              # the take's progress, the whole width under the header
        lay.addWidget(self.marker_strip)          # the markers seen / missing now, under it
        lay.addWidget(self.tabs, 1)
        self.record_btn.clicked.connect(self.record)
        self.stop_btn.clicked.connect(self.stop)
        self.redo_btn.clicked.connect(self.record)
        self.keep.toggled.connect(self._keep_toggled)
        # Space records and stops while this page is the current one (enabled in on_enter)
        self.space = QtGui.QShortcut(QtGui.QKeySequence(QtCore.Qt.Key_Space), self)
        self.space.setContext(QtCore.Qt.WindowShortcut)
        self.space.setEnabled(False)
        self.space.activated.connect(self.toggle_recording)
        self._countdown_end = None            # (source-clock start of the countdown | None, wall start)
        self._finishing = False
        self._take_since = None               # the current take's start, sources' clock (scatter from there)
        self._shown = None
        self._estimator = None
        self._sources = None
        self._update_buttons()

    # ------------------------------------------------------------ lifecycle
    def on_enter(self):
        c = self.controller
        c.devices.set_movement(self.step.kind)
        self.space.setEnabled(True)
        self._attach()
        self._show_state()
        self._show_devices()

    def _reconnect(self):
        self.controller.devices.reconnect("both")
        self._show_devices()

    def device_text(self) -> str:
        """What is wrong with the live sources right now, plainly ('' if nothing)."""
        c = self.controller
        lines = c.devices.source_problems()
        if lines and c.takes.recording:
            lines.append("The recording goes on; the samples so far are kept.")
        if c.devices.source_message:
            lines.append(c.devices.source_message)
        return "\n".join(lines)

    def _show_devices(self):
        text = self.device_text()
        if text != self.device_alert.text():
            self.device_alert.setText(text)
        self.device_alert.setVisible(bool(text))
        self.reconnect_btn.setVisible(bool(self.controller.devices.source_problems()))

    def _attach(self):
        c = self.controller
        try:
            self._estimator = c.live.estimator() if not c.devices.files_mode else None
        except Exception as exc:                  # live angles are a view; recording works without them
            log.warning("no live angles: %s", exc)
            self._estimator = None
        if self.plots is None:
            self.plots = JointPlots(plot_columns(self.step.kind))
            self._plot_tab.layout().insertWidget(0, self.plots, 1)
        self.plots.attach(c.devices.glove, c.devices.tracker, self._estimator)
        if c.takes.recording:                   # re-attached during a take (the first take makes the session): its
            self.plots.clear_scatter(since=self._take_since)           # scatter still starts with the take
        self._sources = (c.devices.glove, c.devices.tracker, self._estimator)
        self._show_angles_note()

    def _show_angles_note(self):
        c = self.controller
        if c.devices.files_mode:
            text = "No marker angles live: the markers come from the lab's file after the take."
        elif self._estimator is None:
            text = "Marker angles: not available."
        else:
            text = "Live angles: " + c.live.text()
        if text != self.angles_note.text():
            self.angles_note.setText(text)
        w = self.angles_note.width()
        if w > 200 and (text, w) != self._note_fit:
            # as tall as its wrapped lines: beside plots that stretch, the tab's layout squeezes it otherwise
            self._note_fit = (text, w)
            need = self.angles_note.fontMetrics().boundingRect(QtCore.QRect(0, 0, w - 4, 10000),
                                                               int(QtCore.Qt.TextWordWrap), text).height()
            self.angles_note.setMinimumHeight(need + 2)


    def on_leave(self):
        self.space.setEnabled(False)
        if self._countdown_end is not None:
            self._countdown_end = None
        if self.controller.takes.recording:
            self._finish()
        if self.hand3d is not None:
            self.hand3d.pause()

    def _tab_changed(self, index):
        if self.tabs.widget(index) is self._gl_tab and self.hand3d is None:
            from handcal.app.gl_view import HandView3D
            self.hand3d = HandView3D(self.controller)
            self._gl_tab.layout().addWidget(self.hand3d)

    # ------------------------------------------------------------ recording
    def toggle_recording(self):
        """Space: Record (or Redo) when idle, Stop during the countdown or the take."""
        if self.controller.takes.recording or self._countdown_end is not None:
            self.stop()
        elif any(not b.isHidden() and b.isEnabled() for b in (self.record_btn, self.redo_btn)):
            self.record()

    def record(self):
        if self.controller.takes.recording or self._countdown_end is not None:
            return
        self.keep.setVisible(False)
        self.keep.setChecked(False)
        self.gate_hint.setVisible(False)
        self.progress.setValue(0)
        self._countdown_end = (self.controller.devices.source_time(), time.monotonic())
        set_state_label(self.quality, "Get ready...", "pageText")
        self._update_buttons()

    def stop(self):
        if self._countdown_end is not None:
            self._countdown_end = None
            self.countdown.setText("")
            set_state_label(self.quality, "Cancelled before recording.", "warn")
            self._show_progress()
        elif self.controller.takes.recording:
            self._finish()
        self._update_buttons()

    def _finish(self, duration_s=None):
        if self._finishing:                   # a poll while "Saving..." is painted: stopped once only
            return
        self._finishing = True
        self.countdown.setText("Saving...")
        try:
            QtWidgets.QApplication.processEvents(QtCore.QEventLoop.ExcludeUserInputEvents)
            self.controller.stop_recording(duration_s)
        except Exception as exc:
            log.exception("stopping the recording")
            set_state_label(self.quality, f"Recording failed: {exc}", "bad")
        finally:
            self._finishing = False
        sound.play("stop")
        self.countdown.setText("")
        self._show_state()

    def _shown_key(self):
        st = self.controller.takes.trials[self.step.name]
        return (st.trial, st.marker_error, st.accepted, st.labels_problem, st.marker_notes)

    def _show_marker_strip(self) -> None:
        c = self.controller
        live = not c.devices.files_mode and c.devices.tracker is not None
        if live:
            self.marker_strip.set_seen(c.markers_seen(MARKER_STRIP_WINDOW_S))
        if self.marker_strip.isHidden() == live:
            self.marker_strip.setVisible(live)

    def poll(self):
        c = self.controller
        self._show_devices()
        self._show_marker_strip()
        if c.devices.files_mode and not c.takes.recording and self._shown_key() != self._shown:
            self._show_state()                    # a marker file imported through the controller
        estimator = c.live.estimator() if not c.devices.files_mode and c.sessions.subject is not None else None
        if self.plots is None or (c.devices.glove, c.devices.tracker, estimator) != self._sources:
            self._attach()
        if self.plots is not None:
            self.plots.poll()
        if c.takes.recording:
            c.live.tick()
        self._show_angles_note()
        latest = self.plots.latest_angles() if self.plots is not None else None
        if self.hand3d is not None and self.tabs.currentWidget() is self._gl_tab and latest is not None:
            self.hand3d.refresh(*latest)
        if self._countdown_end is not None:
            left, t_start = self._countdown_left()
            if left > 0:
                self.countdown.setText(f"{int(left) + 1}")
            else:
                self._countdown_end = None
                try:
                    c.start_recording(self.step.name, t_start)
                    still = self.step.kind in ("static",) + HELD_KINDS      # held still: "moves" misread there
                    set_state_label(self.quality, "Recording: the subject "
                                    f"{'holds still' if still else 'moves'} now.", "pageText")
                    sound.play("start")
                    self._take_since = t_start            # the take's start on the sources' clock (or None)
                    if self.plots is not None:
                        self.plots.clear_scatter(since=t_start)   # the curves of this take, forming
                except Exception as exc:
                    log.exception("starting the recording")
                    set_state_label(self.quality, f"Could not start recording: {exc}", "bad")
                self._update_buttons()
        elif c.takes.recording:
            el = c.takes.recording_elapsed_s()
            self.countdown.setText(f"REC {el:.1f} / {self.step.duration_s:g} s")
            self.progress.setValue(int(1000 * min(1.0, el / self.step.duration_s)))
            if el >= self.step.duration_s:
                self._finish(self.step.duration_s)
                self._update_buttons()

    def _countdown_left(self):
        """(subject seconds left of the countdown, the take's start on the source clock or None)."""
        t0, wall0 = self._countdown_end
        now = self.controller.devices.source_time()
        if t0 is not None and now is not None:
            return COUNTDOWN_S - (now - t0), t0 + COUNTDOWN_S
        return COUNTDOWN_S - (time.monotonic() - wall0) * self.controller.devices.speed, None

    def _show_progress(self):
        """The bar shows how much of its suggested duration the current take lasted (a take stopped after
        1 s of 15 does not read 100 %)."""
        self.progress.setValue(int(round(1000 * self.controller.takes.take_fraction(self.step.name))))

    def _show_state(self):
        st = self.controller.takes.trials[self.step.name]
        self._shown = self._shown_key()
        self._update_buttons()
        waiting = self.files_box.show_take(st)
        self._show_progress()
        if st.trial is None:
            self.keep.setVisible(False)
            self.gate_hint.setVisible(False)
            return
        failed = False
        if waiting and st.labels_problem and st.labels_fixable:
            set_state_label(self.quality, "Glove take saved. Press \"Fix labels...\" below: no need to redo "
                                          "the movement.", "warn")
        elif waiting and st.labels_problem:           # no label left to map: a map cannot help
            set_state_label(self.quality, "Glove take saved. This marker file lacks markers the take needs and "
                                          "has no other labels to take them from. Choose this take's file with "
                                          "those markers (Choose marker file...), or Redo the take.", "bad")
        elif waiting:
            set_state_label(self.quality, "Glove take saved. Now choose this take's marker file below.", "warn")
        elif st.error:
            set_state_label(self.quality, f"Could not check this recording: {st.error}. Redo it.", "bad")
            failed = True
        elif st.report is None and not st.problems:
            set_state_label(self.quality, "Recorded.", "ok")
        elif st.report is not None and st.report.ok and not st.problems and st.report.live:
            notes = [m for m in st.report.messages if not m.endswith(": good.") and m not in st.report.live]
            live = [m[len("Live view: "):] if m.startswith("Live view: ") else m for m in st.report.live]
            set_state_label(self.quality, "Recording saved and usable" + (f" ({' '.join(notes)})" if notes else "")
                            + ", but the live angles were not right:\n" + "\n".join(f"- {m}" for m in live), "warn")
        elif st.report is not None and st.report.ok and not st.problems:
            notes = [m for m in st.report.messages if not m.endswith(": good.")]
            set_state_label(self.quality, "Recording looks good." + (f" {' '.join(notes)}" if notes else ""), "ok")
        else:
            report = list(st.report.messages) if st.report is not None else []
            redo = [m[len("Redo: "):] if m.startswith("Redo: ") else m for m in report if m.startswith("Redo")]
            fails = [p if p.endswith(".") else p + "." for p in st.problems] + (
                redo or ([] if st.problems else report))
            why = "\n".join(f"- {m[:1].upper()}{m[1:]}" for m in fails) or "- the quality check failed"
            set_state_label(self.quality, f"Please redo this recording:\n{why}", "bad")
            failed = True
        cut = st.trial.extra.get("interrupted")
        if isinstance(cut, dict):                     # quit during the take: said above the gate's words
            self.quality.setText(interrupted_text(cut) + "\n" + self.quality.text())
        self.keep.setVisible(failed)
        self.keep.blockSignals(True)
        self.keep.setChecked(failed and st.accepted)
        self.keep.blockSignals(False)
        self._show_gate_hint()
        self.refresh_complete()

    def _show_gate_hint(self):
        st = self.controller.takes.trials[self.step.name]
        show = not self.keep.isHidden() and not st.accepted
        self.gate_hint.setText("Press Redo, or tick \"Keep this recording anyway\", to go on." if show else "")
        self.gate_hint.setVisible(show)

    def _keep_toggled(self, checked):
        st = self.controller.takes.trials[self.step.name]
        if checked:
            self.controller.takes.accept_anyway(self.step.name)
        elif st.error or (st.report is not None and not st.report.ok):
            st.accepted = False
        self._show_gate_hint()
        self.refresh_complete()

    def _update_buttons(self):
        c = self.controller
        busy = c.takes.recording or self._countdown_end is not None
        recorded = c.takes.recorded(self.step.name)
        self.record_btn.setVisible(not recorded)
        self.redo_btn.setVisible(recorded)
        self.record_btn.setEnabled(not busy)
        self.redo_btn.setEnabled(not busy)
        self.stop_btn.setEnabled(busy)
        self.files_box.update_buttons(c.takes.trials[self.step.name], busy)
        self.refresh_complete()

    def isComplete(self) -> bool:
        c = self.controller
        st = c.takes.trials[self.step.name]
        if self.step.optional and st.trial is None:          # a held pose: the wizard goes on without it
            return not c.takes.recording and self._countdown_end is None
        return (st.trial is not None and st.accepted and not c.takes.needs_marker_file(self.step.name)
                and not c.takes.recording and self._countdown_end is None)
