"""Page 1: the subject: id, side, hand length and palm width (with pictures of how to measure), the operator's
name and notes on the session (session.json `operator`, `notes`; shown in the report), and, for a subject
whose last session was interrupted, the choice to continue it (the default) or to start a new one."""
from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from handcal.app.drawings import paint_measure_length, paint_measure_width
from handcal.app.pages.base import BasePage
from handcal.app.style import FitScrollArea, PictureWidget, text_label
from handcal.core.errors import InputError
from handcal.core.records import check_subject_id

_FIELDS = ("id", "side", "hand_length_mm", "palm_width_mm")
HELD_WHY = ("Recommended when the subject will wear the glove again: the two poses let a later donning be "
            "calibrated from about a minute of glove-only takes, without markers (Re-don without markers...).")


def session_when(folder_name: str) -> str:
    """A session folder's name (YYYYmmdd-HHMMSS[-n]) as a date and time, e.g. '2 Jan 2024, 03:04'."""
    from datetime import datetime
    try:
        t = datetime.strptime(folder_name[:15], "%Y%m%d-%H%M%S")
    except ValueError:
        return folder_name
    return f"{t.day} {t:%b %Y}, {t:%H:%M}"


class SubjectPage(BasePage):
    def __init__(self, controller):
        super().__init__(controller, "Subject",
                         "Who is calibrating today? An existing subject's details load when you pick the id.")
        grid = QtWidgets.QGridLayout()
        grid.setColumnStretch(2, 1)
        self.id_edit = QtWidgets.QComboBox()
        self.id_edit.setEditable(True)
        self.id_edit.setInsertPolicy(QtWidgets.QComboBox.NoInsert)
        self.id_edit.lineEdit().setPlaceholderText("e.g. S01")
        self.id_edit.setMinimumWidth(220)
        self.right = QtWidgets.QRadioButton("Right hand")
        self.left = QtWidgets.QRadioButton("Left hand")
        self.right.setChecked(True)
        side_box = QtWidgets.QHBoxLayout()
        side_box.addWidget(self.right)
        side_box.addWidget(self.left)
        side_box.addStretch(1)
        self.length_edit = QtWidgets.QLineEdit()
        self.length_edit.setPlaceholderText("mm, e.g. 190")
        self.width_edit = QtWidgets.QLineEdit()
        self.width_edit.setPlaceholderText("mm, e.g. 85")
        self.operator_edit = QtWidgets.QLineEdit()
        self.operator_edit.setPlaceholderText("your name (optional)")
        self.notes_edit = QtWidgets.QPlainTextEdit()
        self.notes_edit.setPlaceholderText("notes on this session, e.g. room temperature, glove size, anything "
                                           "unusual (optional; saved with the session and in the report)")
        self.notes_edit.setTabChangesFocus(True)
        self.notes_edit.setFixedHeight(2 * self.notes_edit.fontMetrics().lineSpacing() + 22)
        self.errors = {f: text_label("", "fieldError") for f in _FIELDS}
        rows = [("Subject id", self.id_edit, "id"), ("Hand", side_box, "side"),
                ("Hand length (mm)", self.length_edit, "hand_length_mm"),
                ("Palm width (mm)", self.width_edit, "palm_width_mm")]
        for r, (label, widget, key) in enumerate(rows):
            grid.addWidget(QtWidgets.QLabel(label), r, 0)
            if isinstance(widget, QtWidgets.QLayout):
                grid.addLayout(widget, r, 1)
            else:
                grid.addWidget(widget, r, 1)
            grid.addWidget(self.errors[key], r, 2)
        grid.addWidget(QtWidgets.QLabel("Operator"), len(rows), 0)
        grid.addWidget(self.operator_edit, len(rows), 1)
        grid.addWidget(QtWidgets.QLabel("Notes"), len(rows) + 1, 0)
        grid.addWidget(self.notes_edit, len(rows) + 1, 1, 1, 2)
        self.folder_label = text_label("")
        self.folder_btn = QtWidgets.QPushButton("Change data folder...")
        self.folder_btn.clicked.connect(self._choose_folder)
        folder_row = QtWidgets.QHBoxLayout()
        folder_row.addWidget(self.folder_label, 1)
        folder_row.addWidget(self.folder_btn)
        self.info = text_label("")
        # start-up recovery of recordings a crash left unfinished: said here, no dialog
        self.recovered = text_label("", "warn")
        self.recovered.setVisible(False)
        # an interrupted session of the subject: continued by default (Next), or a new one started
        self.resume = QtWidgets.QRadioButton("Continue the interrupted session")
        self.start_new = QtWidgets.QRadioButton("Start a new session (the interrupted one stays on disk)")
        self._resume_group = QtWidgets.QButtonGroup(self)
        for b in (self.resume, self.start_new):
            self._resume_group.addButton(b)
            b.setVisible(False)
        self.resume.setChecked(True)
        self.resume_detail = text_label("", "hint")       # what it holds, by the steps' names
        self.resume_detail.setContentsMargins(22, 0, 0, 0)
        self.resume_detail.setVisible(False)
        self._resume_folder = None
        # the protocol's two held poses: the operator's choice (docs/redon.md); preset by `--held-poses`, and on for
        # a subject who already has a calibration (one who comes back is the one a lab re-dons)
        self.held_box = QtWidgets.QCheckBox("Also record two held poses: a tight fist and a bottle grasp (10 s)")
        self.held_box.setToolTip("Re-donning without markers (Re-don without markers..., handcal redon) anchors the "
                                 "glove's gains on these two poses; without them a later re-donning cannot say its "
                                 "angles are usable. Both steps stay optional.")
        self.held_box.setChecked(controller.held_poses_preset)
        self.held_box.toggled.connect(self._held_toggled)
        self.held_hint = text_label(HELD_WHY, "hint")     # why, and why the box is ticked (wraps)
        self.held_hint.setContentsMargins(22, 0, 0, 0)
        self._held_for = (self.held_box.isChecked(), "")   # the default the box was last set to (on, why)
        # a subject with an earlier calibration can be re-donned without markers (docs/redon.md)
        self.redon_btn = QtWidgets.QPushButton("Re-don without markers...")
        self.redon_btn.setToolTip("The glove was put on again: make the subject's earlier calibration valid for this "
                                  "donning from about a minute of glove-only takes, with a verdict")
        self.redon_btn.clicked.connect(self.open_redon)
        self.redon_btn.setVisible(False)
        pics = QtWidgets.QGridLayout()                # pictures in one row, captions under them: equally high
        self.pictures = []
        for i, (fn, caption) in enumerate(((paint_measure_length, "Hand length: from the wrist crease (palm side) "
                                                                  "to the tip of the middle finger."),
                                           (paint_measure_width, "Palm width: across the palm at the knuckles, "
                                                                 "fingers together."))):
            pic = PictureWidget(fn, min_size=(200, 150))
            pics.addWidget(pic, 0, i)
            pics.addWidget(text_label(caption), 1, i, QtCore.Qt.AlignTop)
            pics.setColumnStretch(i, 1)
            self.pictures.append(pic)
        pics.setRowStretch(0, 1)
        body = QtWidgets.QWidget()
        lay = QtWidgets.QVBoxLayout(body)
        lay.setContentsMargins(0, 0, 4, 0)
        lay.addWidget(self.recovered)
        lay.addLayout(folder_row)
        lay.addLayout(grid)
        lay.addWidget(self.info)
        lay.addWidget(self.held_box)
        lay.addWidget(self.held_hint)
        lay.addWidget(self.resume)
        lay.addWidget(self.resume_detail)
        lay.addWidget(self.start_new)
        lay.addWidget(self.redon_btn, 0, QtCore.Qt.AlignLeft)
        lay.addLayout(pics, 1)
        outer = QtWidgets.QVBoxLayout(self)       # a low window scrolls (a subject to continue and re-don: 700 px)
        outer.setContentsMargins(0, 0, 0, 0)
        outer.addWidget(FitScrollArea(body))
        self.id_edit.currentTextChanged.connect(self._id_changed)
        self.right.toggled.connect(self._side_changed)

    def recovery_text(self) -> str:
        """The notice of recordings recovered at start-up ('' if none)."""
        lines = []
        for r in self.controller.sessions.recoveries:
            where = f"{r.subject_id}, session {r.session.name}"
            if r.error:
                lines.append(f"Unfinished recording(s) of {where} could not be recovered: {r.error}")
                continue
            takes = ", ".join(f"{n} ({sec:.1f} s)" if sec is not None else n for n, sec in zip(r.trials, r.seconds))
            lines.append(f"Recovered after an interrupted run: {where}: {takes}. Saved in that session; "
                         f"pick {r.subject_id} to continue it.")
        return "\n".join(lines)

    def _choose_folder(self):
        folder = QtWidgets.QFileDialog.getExistingDirectory(self, "Data folder for subjects and sessions",
                                                            str(self.controller.sessions.data_root))
        if folder:
            self.set_data_folder(folder)

    def set_data_folder(self, folder) -> None:
        """Switch the data folder (the button's dialog calls this) and refresh the subject list."""
        try:
            self.controller.sessions.set_data_root(folder)
        except RuntimeError as exc:
            self.info.setText(f"The data folder cannot change now: {exc}")
            return
        self.on_enter()

    def on_enter(self):
        self.folder_label.setText(f"Data folder: {self.controller.sessions.data_root}")
        self.folder_btn.setEnabled(self.controller.sessions.folder is None)
        text = self.recovery_text()
        self.recovered.setText(text)
        self.recovered.setVisible(bool(text))
        current = self.id_edit.currentText()
        self.id_edit.blockSignals(True)
        self.id_edit.clear()
        self.id_edit.addItems(self.controller.sessions.known_subjects())
        self.id_edit.setEditText(current)
        self.id_edit.blockSignals(False)

    def _side_changed(self):
        side = "right" if self.right.isChecked() else "left"
        for pic in self.pictures:
            pic.set_args(side=side)

    def _show_resume(self, subject_id: str | None):
        c = self.controller
        folder = c.sessions.resumable_session(subject_id) if subject_id else None
        if folder is not None and c.sessions.folder is not None and folder == c.sessions.folder:
            folder = None                          # already the current session
        self._resume_folder = folder
        self._resume_visible(folder is not None)
        if folder is None:
            return
        try:
            titles = c.takes.session_take_titles(folder)
        except InputError as exc:                  # unreadable session.json: say it, do not offer to continue
            self._resume_visible(False)
            self._resume_folder = None
            self.info.setText(self.info.text() + f" The last session cannot be continued: {exc}")
            return
        self.resume.setText(f"Continue the interrupted session of {session_when(folder.name)} (Next)")
        self.resume.setToolTip(str(folder))
        n = len(titles)
        self.resume_detail.setText(f"{n} recording{'s' if n != 1 else ''} kept: {', '.join(titles)}. "
                                   "Next goes on with it: the recorded steps are ticked, record the rest.")
        self.resume.setChecked(True)               # offered by default: Next continues it
        chosen = c.session_held_poses(folder)      # readable: its take titles were read above
        if chosen is not None:
            self._preset_held(subject_id, False, chosen)

    def _resume_visible(self, show: bool) -> None:
        for b in (self.resume, self.resume_detail, self.start_new):
            b.setVisible(show)
        if not show:
            self.resume.setChecked(True)

    def _id_changed(self, text: str):
        self._set_error("id", "")
        text = text.strip()
        self._show_resume(None)
        self.redon_btn.setVisible(False)
        try:
            check_subject_id(text)
            subject = self.controller.sessions.load_subject(text)
        except InputError as exc:
            self.info.setText("" if not text else str(exc))
            return
        if subject is None:
            self.info.setText("New subject." if text else "")
            self._preset_held(text, False)
            return
        self.right.setChecked(subject.side == "right")
        self.left.setChecked(subject.side == "left")
        self.length_edit.setText(f"{subject.hand_length_mm:g}")
        self.width_edit.setText(f"{subject.palm_width_mm:g}")
        n, unfinished = self.controller.sessions.subject_history(subject.id)
        extra = f" {n} earlier calibration(s) are kept." if n else ""
        if unfinished:
            extra += f" {unfinished} unfinished recording(s) can be recovered."
        donnings = self.controller.sessions.donnings(subject.id)
        if donnings:                               # the subject's history: every donning with a calibration
            extra += " Donnings: " + "; ".join(f"{session_when(p.parent.name)} ({what})" for p, what in donnings) + "."
        self.info.setText(f"Existing subject: details loaded.{extra}")
        self._preset_held(subject.id, n > 0)
        self._show_resume(subject.id)
        self.redon_btn.setVisible(n > 0)

    # ------------------------------------------------------------ the held poses (the protocol's steps follow the box)
    def _preset_held(self, subject_id: str, calibrated: bool, session_choice: bool | None = None) -> None:
        """The box's default for this subject: the session's own choice when it is continued, else on with
        `--held-poses` or for a subject with a calibration, else off. Set only when that default changes (a
        tick the operator made stays while the id is typed)."""
        c = self.controller
        if session_choice is not None:
            on, why = session_choice, "as in the interrupted session"
        elif c.held_poses_preset:
            on, why = True, "handcal was started with --held-poses"
        elif calibrated:
            on, why = True, f"{subject_id} already has a calibration, so is likely to wear the glove again"
        else:
            on, why = False, ""
        if (on, why) == self._held_for:
            return
        self._held_for = (on, why)
        self.held_box.blockSignals(True)
        self.held_box.setChecked(on)
        self.held_box.blockSignals(False)
        self.held_hint.setText(HELD_WHY + (f" Ticked: {why}." if on and why else ""))
        if self.controller.sessions.folder is None:     # else at Next (an open session is another subject's, maybe)
            self._store_held_poses()

    def _held_toggled(self, on: bool) -> None:
        """The operator's tick: the protocol's steps follow at once (the side panel lists them)."""
        self.held_hint.setText(HELD_WHY)
        self._store_held_poses()

    def _store_held_poses(self) -> bool:
        """The box's choice into the protocol (the controller rebuilds its steps); said beside the box if refused."""
        try:
            self.controller.set_held_poses(self.held_box.isChecked())
        except InputError as exc:
            self.held_box.blockSignals(True)
            self.held_box.setChecked(self.controller.held_poses)
            self.held_box.blockSignals(False)
            why = str(exc).split(": ", 1)[-1]
            self.held_hint.setText(HELD_WHY + " " + why[:1].upper() + why[1:] + ".")
            return False
        w = self.wizard()
        if w is not None and hasattr(w, "refresh_steps"):
            w.refresh_steps()
        return True

    def open_redon(self) -> None:
        """The re-donning dialog for the subject entered (its details stored first, as Next would)."""
        from handcal.app.pages.redon_dialog import RedonDialog
        if not self._store_subject():
            return
        self.redon = RedonDialog(self.controller, self.controller.sessions.previous_calibrations(), self)
        self.redon.open()

    def _set_error(self, key: str, message: str):
        self.errors[key].setText(message)
        widget = {"id": self.id_edit, "hand_length_mm": self.length_edit, "palm_width_mm": self.width_edit}.get(key)
        if widget is not None:
            widget.setProperty("invalid", bool(message))
            widget.style().unpolish(widget)
            widget.style().polish(widget)

    def _number(self, key: str, edit: QtWidgets.QLineEdit):
        text = edit.text().strip().replace(",", ".")
        try:
            return float(text)
        except ValueError:
            self._set_error(key, "Enter a number of millimetres." if text else "Required.")
            return None

    def validatePage(self) -> bool:
        if not self._store_subject():
            return False
        resuming = not self.resume.isHidden() and self.resume.isChecked() and self._resume_folder is not None
        if not resuming and not self._store_held_poses():
            return False
        return self._after_subject()

    def _store_subject(self) -> bool:
        """Check the fields and store the subject (and the operator's notes); errors beside the fields."""
        for key in _FIELDS:
            self._set_error(key, "")
        sid = self.id_edit.currentText().strip()
        ok = True
        try:
            check_subject_id(sid)
        except InputError:
            self._set_error("id", "Required: letters, digits, _ - . (no spaces)." if sid else "Required.")
            ok = False
        length = self._number("hand_length_mm", self.length_edit)
        width = self._number("palm_width_mm", self.width_edit)
        ok = ok and length is not None and width is not None
        if not ok:
            return False
        try:       # the valid ranges are decided in one place (handcal.core.input_ranges), said by the records
            self.controller.set_subject(sid, "right" if self.right.isChecked() else "left", length, width)
        except InputError as exc:
            msg = str(exc)
            key = next((k for k in _FIELDS if f"subject.{k}" in msg), "id")
            self._set_error(key, msg.split(": ", 1)[-1])
            return False
        self.controller.set_operator(self.operator_edit.text(), self.notes_edit.toPlainText())
        return True

    def _after_subject(self) -> bool:
        """Continue the interrupted session when that is chosen."""
        sid = self.id_edit.currentText().strip()
        if not self.resume.isHidden() and self.resume.isChecked() and self._resume_folder is not None:
            try:
                found = self.controller.resume_session(self._resume_folder, held_poses=self.held_box.isChecked())
            except InputError as exc:
                self.info.setText(f"Cannot continue that session: {exc}")
                return False
            self.info.setText(f"Continuing the session of {session_when(self._resume_folder.name)}: "
                              f"{len(found)} recording(s) kept.")
            c = self.controller                       # the session's own operator and notes where none typed
            if not self.operator_edit.text().strip() and c.sessions.operator:
                self.operator_edit.setText(c.sessions.operator)
            if not self.notes_edit.toPlainText().strip() and c.sessions.notes:
                self.notes_edit.setPlainText(c.sessions.notes)
            self.held_box.blockSignals(True)
            self.held_box.setChecked(c.held_poses)       # a session with a held pose recorded keeps them
            self.held_box.blockSignals(False)
            self._show_resume(sid)
            w = self.wizard()
            if w is not None and hasattr(w, "refresh_steps"):
                w.refresh_steps()
        return True

    def errors_text(self) -> dict:
        return {k: v.text() for k, v in self.errors.items() if v.text()}
