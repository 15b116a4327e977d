"""Pages 5...: one recording (static pose or a predefined movement) with live plots and a quality gate.

Top: the picture, what to tell the subject, Record / Redo / Stop (Space records and stops), the countdown,
and after Stop the quality gate's words (they scroll if long); under it the take's progress bar across the
page (how much of the step's duration the take lasted), and under it a strip of the markers the take needs,
green while the tracker sees them, red while missing (`handcal.app.marker_strip`). Below, joint by joint, the angles from
the markers with the glove sensor that measures each joint, and each sensor's calibration curve forming
(`handcal.app.live_plot.JointPlots`); under them, what the live angles rest on (`controller.live.text()`).
A short sound marks the start and the end of a take (`handcal.app.sound`).

With marker files from the lab's tracker (controller.devices.files_mode) the glove take is recorded here and
the page then asks for that take's marker file (a box across the page under the header: the file, the
seconds of it to use, Re-import or Fix labels, what the import found), which the controller imports before
the quality gate.

The countdown, the elapsed time shown and the auto-stop run on the sources' clock (the controller's
`source_time()`, their newest time stamps), so they show and cut the subject's own seconds whatever
the wall clock does; the wall clock stands in only while no source has sent a sample yet."""
from __future__ import annotations

import logging
import time

from PySide6 import QtCore, QtGui, QtWidgets

from handcal.app import sound
from handcal.app.drawings import paint_movement
from handcal.app.live_plot import JointPlots
from handcal.app.pages.base import BasePage
from handcal.app.style import FitScrollArea, PictureWidget, set_state_label, text_label
from handcal.calibration.vocabulary import MOVEMENT_ANGLES

log = logging.getLogger(__name__)
COUNTDOWN_S = 3.0
MARKER_STRIP_WINDOW_S = 0.25        # a marker counts as seen in the strip if in >= 80 % of this newest stretch
MARKER_FILE_FILTER = "Marker files (*.c3d *.tsv *.trc *.csv);;All files (*)"
FILES_NOTE = ("Start the lab's tracker together with Record: the file must cover this same take "
              "(processing finds each take's start offset, up to \u00b10.5 s). After Stop, choose it here.")
# the static pose exercises no joint: its page shows the open-and-close joints, which must stay still at zero
STATIC_COLUMNS = MOVEMENT_ANGLES["flexion"]


def plot_columns(kind: str) -> tuple:
    """The angle columns a recording page of this movement plots, joint by joint."""
    return MOVEMENT_ANGLES.get(kind) or STATIC_COLUMNS


LABELS_PROBLEM = "Labels problem:"
WINDOW_TIP = ("Only this part of the lab's file is the take, in seconds from the file's start (a static pose held "
              "inside a longer take, say). Empty: all of it.")


class _FitScroll(QtWidgets.QScrollArea):
    """A scroll area that asks for the height its (word-wrapped) content needs at its width, up to MAX_PX
    (more scrolls: the live plots below keep their room)."""

    MAX_PX = 170

    def sizeHint(self):
        hint = super().sizeHint()
        w = self.widget()
        lay = w.layout() if w is not None else None
        if lay is None:
            return hint
        width = max(self.viewport().width(), 200)
        h = lay.heightForWidth(width) if lay.hasHeightForWidth() else w.sizeHint().height()
        return QtCore.QSize(hint.width(), min(h + 6, self.MAX_PX))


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


def short_labels_problem(problem: str, path: str | None = None) -> str:
    """A labels problem's first finding without the file's name or the explanation in brackets, e.g.
    'CAP, MCP2, MCP3, MCP5 not in the file.' (the whole message is the tooltip)."""
    import re
    text = problem or ""
    if path and text.startswith(f"{path}: "):
        text = text[len(path) + 2:]
    first = re.sub(r"\s*\([^)]*\)", "", text.split(";", 1)[0]).strip()
    return re.sub(r"^marker labels? ", "", first) + "."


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
        self.files_box = QtWidgets.QGroupBox("Marker file of this take")
        self.files_box.setToolTip(FILES_NOTE)
        box_lay = QtWidgets.QVBoxLayout(self.files_box)
        box_lay.setContentsMargins(4, 4, 4, 4)
        files_content = QtWidgets.QWidget()
        fl = QtWidgets.QVBoxLayout(files_content)
        fl.setContentsMargins(4, 0, 4, 0)
        files_scroll = _FitScroll()                   # a small window scrolls the findings, never clips them
        files_scroll.setWidgetResizable(True)
        files_scroll.setFrameShape(QtWidgets.QFrame.NoFrame)
        files_scroll.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarAlwaysOff)
        files_scroll.setWidget(files_content)
        files_scroll.setMinimumHeight(40)
        box_lay.addWidget(files_scroll)
        self._files_scroll = files_scroll
        self.files_note = text_label(FILES_NOTE)
        self.marker_path = QtWidgets.QLineEdit()
        self.marker_path.setReadOnly(True)
        self.marker_path.setPlaceholderText("no marker file yet")
        self.choose_btn = QtWidgets.QPushButton("Choose marker file...")
        self.choose_btn.clicked.connect(self._browse_marker_file)
        prow = QtWidgets.QHBoxLayout()
        prow.addWidget(self.choose_btn)
        prow.addWidget(self.marker_path, 1)
        # a take whose labels do not map: a labels problem with its fix here, never "redo the movement"
        self.labels_msg = text_label("", "bad")
        self.labels_msg.setVisible(False)
        self.fix_labels_btn = QtWidgets.QPushButton("Fix labels...")
        self.fix_labels_btn.setStyleSheet("font-weight: bold; color: #b00020;")
        self.fix_labels_btn.setToolTip("Open the label mapping table on this file; using the map imports it again")
        self.fix_labels_btn.setVisible(False)
        self.fix_labels_btn.clicked.connect(self.fix_label_map)
        # a static pose cut from a longer take: only [start, end] s of the lab's file (empty: all of it)
        self.window_start = QtWidgets.QLineEdit()
        self.window_end = QtWidgets.QLineEdit()
        for edit, hint in ((self.window_start, "start"), (self.window_end, "end")):
            edit.setPlaceholderText(hint)
            edit.setFixedWidth(62)
            edit.setToolTip(WINDOW_TIP)
            edit.editingFinished.connect(self._window_edited)
        self.reimport_btn = QtWidgets.QPushButton("Re-import")
        self.reimport_btn.setToolTip("Import the chosen file again (another part of it, or after changing the map)")
        self.reimport_btn.clicked.connect(self.reimport_marker_file)
        self._window_row = QtWidgets.QWidget()        # the seconds to use and Re-import: once there is a take
        wrow = QtWidgets.QHBoxLayout(self._window_row)
        wrow.setContentsMargins(0, 0, 0, 0)
        seconds = QtWidgets.QLabel("Only s")
        seconds.setToolTip(WINDOW_TIP)
        wrow.addWidget(seconds)
        wrow.addWidget(self.window_start)
        wrow.addWidget(QtWidgets.QLabel("\u2013"))
        wrow.addWidget(self.window_end)
        wrow.addStretch(1)
        wrow.addWidget(self.reimport_btn)
        wrow.addWidget(self.fix_labels_btn)
        self.marker_msg = text_label("", "fieldError")
        self.marker_msg.setVisible(False)
        self.marker_warn = text_label("", "warn")
        self.marker_warn.setVisible(False)
        self.label_dialog = None
        self.marker_notes = text_label("", "warn")
        self.marker_notes.setVisible(False)
        self.files_note.setVisible(False)
        fl.addLayout(prow)
        fl.addWidget(self._window_row)
        fl.addWidget(self.marker_msg)
        fl.addWidget(self.labels_msg)
        fl.addWidget(self.marker_warn)
        fl.addWidget(self.marker_notes)
        fl.addStretch(1)
        self.files_box.setVisible(False)
        self.files_box.setSizePolicy(QtWidgets.QSizePolicy.Preferred, QtWidgets.QSizePolicy.Fixed)  # its hint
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
        col_b.setContentsMargins(0, 0, 4, 0)
        col_b.addLayout(alert)
        col_b.addWidget(self.files_note)              # files mode, before Record: start the lab's tracker too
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
                    set_state_label(self.quality, "Recording: the subject moves now.", "pageText")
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

    # ------------------------------------------------------------ marker file (files mode)
    def _browse_marker_file(self):
        path, _ = QtWidgets.QFileDialog.getOpenFileName(self, f"Marker file of the {self.step.title} take",
                                                        "", MARKER_FILE_FILTER)
        if path:
            self.choose_marker_file(path)

    def window_s(self):
        """The part of the lab's file to import, (start, end) s, from the two fields (end None: to the end of
        the file); None = all of it.
        ValueError (said beside the fields) for text that is not a number."""
        a, b = self.window_start.text().strip(), self.window_end.text().strip()
        if not a and not b:
            return None
        try:
            start = float(a) if a else 0.0
            end = float(b) if b else None
        except ValueError:
            raise ValueError(f"Only seconds {a or '0'} to {b or 'end'}: not a number (expected seconds, "
                             "e.g. 2.5 to 7.5)") from None
        return start, end

    def _window_edited(self):
        try:
            self.window_s()
            self.marker_msg.setVisible(bool(self.controller.takes.trials[self.step.name].marker_error))
        except ValueError as exc:
            self.marker_msg.setText(str(exc))
            self.marker_msg.setVisible(True)

    def choose_marker_file(self, path) -> None:
        """Import `path` as the current take's markers (controller), then show the quality gate. Only the
        seconds in the window fields are kept, if given."""
        try:
            window = self.window_s()
        except ValueError as exc:
            self.marker_msg.setText(str(exc))
            self.marker_msg.setVisible(True)
            return
        self.controller.markers.import_file(self.step.name, path, window_s=window)
        self._show_state()

    def reimport_marker_file(self) -> None:
        """The last chosen file again (another window, or after a new label map)."""
        path = self.controller.takes.trials[self.step.name].marker_path
        if path:
            self.choose_marker_file(path)

    def fix_label_map(self):
        """Open the mapping table on the chosen file's labels; using the map imports the file again."""
        from handcal.app.label_map_dialog import LabelMapDialog, seen_text
        c = self.controller
        st = c.takes.trials[self.step.name]
        if not st.marker_path:
            return None
        try:
            window = self.window_s()
            survey = c.devices.survey_marker_file(st.marker_path, window_s=window)
        except (ValueError, OSError) as exc:
            self.marker_msg.setText(str(exc))
            self.marker_msg.setVisible(True)
            return None
        seen = {s.label: seen_text(s.seen_fraction, s.n_gaps, s.longest_gap_s) for s in survey.labels}
        where = f"{survey.path.name} ({survey.format}, {survey.n_frames} frames at {survey.rate_hz:g} Hz)"
        dlg = LabelMapDialog(c, [s.label for s in survey.labels], seen, c.devices.files_label_map() or None, where,
                             c.required_markers(), accept_text="Use this map and import the file", parent=self)
        dlg.accepted.connect(lambda: self._label_map_chosen(dlg))
        self.label_dialog = dlg
        dlg.open()
        return dlg

    def _label_map_chosen(self, dlg):
        from handcal.core.errors import InputError
        try:
            self.controller.devices.set_files_label_map(dlg.result_map())
        except InputError as exc:
            self.marker_msg.setText(str(exc))
            self.marker_msg.setVisible(True)
            return
        self.reimport_marker_file()

    def _show_files(self, st) -> bool:
        """Show the marker-file box (files mode); True if the take still waits for its marker file."""
        c = self.controller
        self.files_box.setVisible(c.devices.files_mode)
        if not c.devices.files_mode:
            self.files_note.setVisible(False)
            return False
        t = st.trial
        path = str(t.extra.get("markers_imported_from", t.markers)) if t is not None and t.markers else ""
        path = path or (st.marker_path or "" if t is not None and t.markers is None else "")
        if path != self.marker_path.text():
            self.marker_path.setText(path)
            self.marker_path.setToolTip(path)
            self.marker_path.setCursorPosition(len(path))      # the file name end is the telling part
        for label, text in ((self.marker_msg, st.marker_error), (self.marker_warn, st.marker_warning)):
            label.setText(text or "")
            label.setVisible(bool(text))
        problem = st.labels_problem
        self.labels_msg.setText(f"{LABELS_PROBLEM} {short_labels_problem(problem, st.marker_path)}" if problem else "")
        self.labels_msg.setToolTip(problem or "")
        self.labels_msg.setVisible(bool(problem))
        self.fix_labels_btn.setVisible(bool(problem) and st.labels_fixable)   # in the re-import button's place
        self.reimport_btn.setVisible(not problem)
        self.files_note.setVisible(t is None)          # before Record; afterwards the box's tooltip says it
        self._window_row.setVisible(t is not None)
        notes = "\n".join(f"- {n if len(n) <= 150 else n[:147] + '...'}" for n in st.marker_notes)
        self.marker_notes.setText(f"Checked at import:\n{notes}" if notes else "")
        self.marker_notes.setToolTip("\n".join(st.marker_notes))
        self._files_scroll.updateGeometry()
        self.marker_notes.setVisible(bool(notes))
        return c.takes.needs_marker_file(self.step.name)

    def _show_progress(self):
        """The bar shows how much of its suggested duration the current take lasted (a take stopped after
        1 s of 15 does not read 100 %)."""
        self.progress.setValue(int(round(1000 * self.controller.takes.take_fraction(self.step.name))))

    def _show_state(self):
        st = self.controller.takes.trials[self.step.name]
        self._shown = self._shown_key()
        self._update_buttons()
        waiting = self._show_files(st)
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
        st = c.takes.trials[self.step.name]
        t = st.trial
        self.choose_btn.setEnabled(t is not None and t.glove is not None and not busy)
        self.reimport_btn.setEnabled(bool(st.marker_path) and t is not None and t.glove is not None and not busy)
        self.refresh_complete()

    def isComplete(self) -> bool:
        c = self.controller
        st = c.takes.trials[self.step.name]
        if self.step.optional and st.trial is None:          # a held pose: the wizard goes on without it
            return not c.takes.recording and self._countdown_end is None
        return (st.trial is not None and st.accepted and not c.takes.needs_marker_file(self.step.name)
                and not c.takes.recording and self._countdown_end is None)
