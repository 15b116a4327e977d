"""`FileImportPanel`: a recording page's box for the take's marker file when the markers come as files.

With marker files from the lab's tracker (`controller.devices.files_mode`) the glove take is recorded on the
page and the page then asks for that take's marker file: this box across the page under its header holds
the file (Choose marker file...), the seconds of it to use (start / end, empty: all of it), Re-import or
Fix labels (the label mapping table, `handcal.app.label_map_dialog`), and what the import found; its `note`
(start the lab's tracker together with Record) sits in the page's header before the take. The import is
`controller.markers.import_file`; the page is told (`imported()`) to show the quality gate after it.
"""
from __future__ import annotations

import re
from typing import Callable

from PySide6 import QtWidgets

from handcal.app.style import BoundedScrollArea, text_label

MARKER_FILE_FILTER = "Marker files (*.c3d *.tsv *.trc *.csv);;All files (*)"
FILES_NOTE = ("Start the lab's tracker together with Record: the file must cover this same take "
              "(processing finds each take's start offset, up to \u00b10.5 s). After Stop, choose it here.")
LABELS_PROBLEM = "Labels problem:"
WINDOW_TIP = ("Only this part of the lab's file is the take, in seconds from the file's start (a static pose held "
              "inside a longer take, say). Empty: all of it.")


def short_labels_problem(problem: str, path: str | None = None) -> str:
    """A labels problem's first finding without the file's name or the explanation in brackets, e.g.
    'CAP, MCP2, MCP3, MCP5 not in the file.' (the whole message is the tooltip)."""
    text = problem or ""
    if path and text.startswith(f"{path}: "):
        text = text[len(path) + 2:]
    first = re.sub(r"\s*\([^)]*\)", "", text.split(";", 1)[0]).strip()
    return re.sub(r"^marker labels? ", "", first) + "."


class FileImportPanel(QtWidgets.QGroupBox):
    """The marker file of one step's current take (files mode). `imported()`: called after each import."""

    def __init__(self, controller, step, imported: Callable[[], None], parent=None):
        super().__init__("Marker file of this take", parent)
        self.controller = controller
        self.step = step
        self._imported = imported
        self.setToolTip(FILES_NOTE)
        box_lay = QtWidgets.QVBoxLayout(self)
        box_lay.setContentsMargins(4, 4, 4, 4)
        files_content = QtWidgets.QWidget()
        fl = QtWidgets.QVBoxLayout(files_content)
        fl.setContentsMargins(4, 0, 4, 0)
        files_scroll = BoundedScrollArea(files_content, max_px=170)   # a small window scrolls the findings
        files_scroll.setMinimumHeight(40)
        box_lay.addWidget(files_scroll)
        self._files_scroll = files_scroll
        self.note = text_label(FILES_NOTE)            # the page's header shows it before Record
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
        self.note.setVisible(False)
        fl.addLayout(prow)
        fl.addWidget(self._window_row)
        fl.addWidget(self.marker_msg)
        fl.addWidget(self.labels_msg)
        fl.addWidget(self.marker_warn)
        fl.addWidget(self.marker_notes)
        fl.addStretch(1)
        self.setVisible(False)
        self.setSizePolicy(QtWidgets.QSizePolicy.Preferred, QtWidgets.QSizePolicy.Fixed)  # its hint

    # ------------------------------------------------------------ choosing and importing the file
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
        """Import `path` as the current take's markers (controller.markers), then have the page show the
        quality gate. Only the seconds in the window fields are kept, if given."""
        try:
            window = self.window_s()
        except ValueError as exc:
            self.marker_msg.setText(str(exc))
            self.marker_msg.setVisible(True)
            return
        self.controller.markers.import_file(self.step.name, path, window_s=window)
        self._imported()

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
                             c.required_markers(), accept_text="Use this map and import the file",
                             parent=self.parentWidget() or self)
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

    # ------------------------------------------------------------ showing the take's state
    def show_take(self, st) -> bool:
        """Show the box (files mode only) for the step's TrialState `st`; True if the take still waits for its
        marker file."""
        c = self.controller
        self.setVisible(c.devices.files_mode)
        if not c.devices.files_mode:
            self.note.setVisible(False)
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
        self.note.setVisible(t is None)               # before Record; afterwards the box's tooltip says it
        self._window_row.setVisible(t is not None)
        notes = "\n".join(f"- {n if len(n) <= 150 else n[:147] + '...'}" for n in st.marker_notes)
        self.marker_notes.setText(f"Checked at import:\n{notes}" if notes else "")
        self.marker_notes.setToolTip("\n".join(st.marker_notes))
        self._files_scroll.updateGeometry()
        self.marker_notes.setVisible(bool(notes))
        return c.takes.needs_marker_file(self.step.name)

    def update_buttons(self, st, busy: bool) -> None:
        """Choose and Re-import need the take's glove recording and no take or countdown running."""
        t = st.trial
        self.choose_btn.setEnabled(t is not None and t.glove is not None and not busy)
        self.reimport_btn.setEnabled(bool(st.marker_path) and t is not None and t.glove is not None and not busy)
