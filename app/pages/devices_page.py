"""Page 2: the glove and tracker sources, each with live status, measured rate and Reconnect.

Tracker "files": the lab records markers with its own software; no live tracker, each take's marker
file is chosen on its recording page. The label map of the lab's files (a preset of
handcal.devices.labels.PRESETS, or one edited in the mapping table after checking one of its files), their
units and a CSV's rate are chosen here.

Tracker "lsl": a marker stream of the lab tracker's Lab Streaming Layer bridge. The page lists the
streams it finds (searched in a worker: the search listens for a second), opens the one chosen (in a
worker), maps its labels through the same table as files mode and shows the clock offset and jitter."""
from __future__ import annotations

import math

from PySide6 import QtCore, QtWidgets

from handcal.app.background import Background
from handcal.app.label_map_dialog import LabelMapDialog, seen_text
from handcal.app.pages.base import BasePage
from handcal.app.style import set_state_label, text_label
from handcal.core.errors import InputError
from handcal.devices.live.lsl_clock import LslUnavailable

FILES_TEXT = "Marker files from the lab's tracker (no live view)."
FILES_HINT = ("Record each take in the lab's own tracker software at the same time as the glove, then choose "
              "its marker file (.c3d, Qualisys .tsv, .trc or plain .csv) on the recording page, after Stop.")
SUBTITLE = "Choose the glove and the motion tracker. Both must be running before you go on."
SUBTITLE_FILES = ("Choose the glove and the motion tracker. The glove must be running before you go on; "
                  "the markers come as files from the lab's tracker.")
NO_PRESET = "no label map (spec labels)"
EDITED = "__edited__"
MARKER_FILE_FILTER = "Marker files (*.c3d *.tsv *.trc *.csv);;All files (*)"
LSL_HINT = ("Start the tracker's LSL bridge (Qualisys, Vicon or OptiTrack LSL app) on the lab network, "
            "then pick its marker stream.")
LSL_NONE = ("No marker stream found. Is the lab's LSL bridge running on this network? (Without a tracker: "
            "python -m handcal.devices.live.lsl_fake_tracker.) Then press Refresh.")

_STATE_STYLE = {"running": "ok", "stopped": "warn", "disconnected": "bad", "error": "bad"}


class _SourceBox(QtWidgets.QGroupBox):
    """Radio choices + replay folder + status line + Reconnect, for one source."""

    def __init__(self, title: str, choices, on_choose, on_reconnect, what: str = "", per_row: int = 4):
        super().__init__(title)
        self.what = what or title
        self.buttons = {}
        lay = QtWidgets.QVBoxLayout(self)
        row = QtWidgets.QGridLayout()
        for i, (key, label) in enumerate(choices):
            b = QtWidgets.QRadioButton(label)
            b.toggled.connect(lambda checked, k=key: checked and on_choose(k))
            self.buttons[key] = b
            row.addWidget(b, i // per_row, i % per_row)
        row.setColumnStretch(per_row, 1)
        lay.addLayout(row)
        self.folder = QtWidgets.QLineEdit()
        self.folder.setPlaceholderText("recorded session folder to replay")
        self.browse = QtWidgets.QPushButton("Choose folder...")
        frow = QtWidgets.QHBoxLayout()
        frow.addWidget(self.folder, 1)
        frow.addWidget(self.browse)
        lay.addLayout(frow)
        self.status = text_label("not started", "warn")
        self.rate = text_label("", wrap=False)
        self.reconnect = QtWidgets.QPushButton("Reconnect")
        self.reconnect.clicked.connect(on_reconnect)
        srow = QtWidgets.QHBoxLayout()
        srow.addWidget(self.status, 1)
        srow.addWidget(self.rate)
        srow.addWidget(self.reconnect)
        lay.addLayout(srow)
        self.message = text_label("", "fieldError")
        lay.addWidget(self.message)
        self.browse.clicked.connect(self._browse)
        self.on_choose = on_choose

    def _browse(self):
        folder = QtWidgets.QFileDialog.getExistingDirectory(self, "Recorded session folder")
        if folder:
            self.folder.setText(folder)
            self.buttons["replay"].setChecked(True)
            self.on_choose("replay")

    def show_files(self):
        set_state_label(self.status, FILES_TEXT, "ok")
        self.rate.setText("")

    def show_source(self, src):
        if src is None:
            set_state_label(self.status, "not started", "warn")
            self.rate.setText("")
            return
        kind = "SIMULATED - " if src.simulated else ""
        text = kind + src.status_text
        if src.state == "disconnected":          # said plainly first, the technical cause after it
            text = f"{self.what} disconnected - plug it back in. ({src.status_text})"
        elif src.state == "error":
            text = f"{self.what} failed - press Reconnect. ({src.status_text})"
        set_state_label(self.status, text, _STATE_STYLE.get(src.state, "warn"))
        rate = src.measured_rate_hz
        if src.state != "running":
            self.rate.setText("no data now")
            return
        self.rate.setText(f"{rate:5.1f} Hz measured (nominal {src.rate_hz:g})" if math.isfinite(rate)
                          else f"no samples yet (nominal {src.rate_hz:g} Hz)")


class _LslPanel(QtWidgets.QWidget):
    """Tracker 'lsl': the streams found (Refresh), Use this stream, Map labels, labels and clock lines."""

    COLUMNS = ("Stream", "Type", "Markers", "Rate", "Host")

    def __init__(self):
        super().__init__()
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        top = QtWidgets.QHBoxLayout()
        self.found = text_label(LSL_HINT)
        self.refresh_btn = QtWidgets.QPushButton("Refresh")
        top.addWidget(self.found, 1)
        top.addWidget(self.refresh_btn)
        lay.addLayout(top)
        self.table = QtWidgets.QTableWidget(0, len(self.COLUMNS))
        self.table.setHorizontalHeaderLabels(self.COLUMNS)
        self.table.verticalHeader().setVisible(False)
        self.table.setSelectionBehavior(QtWidgets.QAbstractItemView.SelectRows)
        self.table.setSelectionMode(QtWidgets.QAbstractItemView.SingleSelection)
        self.table.setEditTriggers(QtWidgets.QAbstractItemView.NoEditTriggers)
        hh = self.table.horizontalHeader()
        hh.setSectionResizeMode(0, QtWidgets.QHeaderView.Stretch)
        for k in range(1, len(self.COLUMNS)):
            hh.setSectionResizeMode(k, QtWidgets.QHeaderView.ResizeToContents)
        self.table.setMinimumHeight(84)
        self.table.setMaximumHeight(118)
        lay.addWidget(self.table)
        brow = QtWidgets.QHBoxLayout()
        self.use_btn = QtWidgets.QPushButton("Use this stream")
        self.map_btn = QtWidgets.QPushButton("Map labels...")
        self.labels = text_label("")
        brow.addWidget(self.use_btn)
        brow.addWidget(self.map_btn)
        brow.addWidget(self.labels, 1)
        lay.addLayout(brow)
        self.clock = text_label("")
        lay.addWidget(self.clock)
        self.notes = text_label("")              # how the stream is read (rate, units, default names...)
        lay.addWidget(self.notes)

    def show_streams(self, streams, current_uid=None) -> None:
        self.table.setRowCount(len(streams))
        for r, rec in enumerate(streams):
            rate = f"{rec.rate_hz:g} Hz" if rec.rate_hz > 0 else "irregular"
            cells = (rec.name, rec.type or "-", f"{len(rec.marker_labels)} ({rec.channel_count} ch)", rate,
                     rec.host or "?")
            for k, text in enumerate(cells):
                item = QtWidgets.QTableWidgetItem(text)
                item.setToolTip(f"{rec.label}\nsource_id: {rec.source_id or '(none)'}\n"
                                f"markers: {', '.join(rec.marker_labels[:30])}")
                self.table.setItem(r, k, item)
            if current_uid is not None and rec.uid == current_uid:
                self.table.selectRow(r)
        if streams and not self.table.selectedItems():
            self.table.selectRow(0)


def clock_text(info: dict | None) -> str:
    """'Clock: offset +0.02 ms (jitter 0.01 ms); time stamps jitter 0.3 ms; one clock with the glove'."""
    if not info:
        return ""

    def ms(x):
        return "measuring" if x is None else f"{x * 1e3:.2f} ms"
    off = info.get("clock_offset_s")
    if off is None:
        return "Clock: connecting to the stream, measuring its offset..."
    parts = [f"Clock offset {'-' if off is None else f'{off * 1e3:+.2f} ms'} (jitter {ms(info.get('clock_offset_jitter_s'))})",
             f"stamp jitter {ms(info.get('timestamp_jitter_s'))}"]
    d = info.get("lsl_minus_source_s") or 0.0
    parts.append("glove on the same clock" if d == 0.0 else f"glove clock {d * 1e3:+.3f} ms from LSL's")
    return " \u00b7 ".join(parts)


class DevicesPage(BasePage):
    poll_hz = 4.0
    lsl_find_timeout_s = None          # None: the controller's default (LSL_FIND_TIMEOUT_S)

    def __init__(self, controller):
        super().__init__(controller, "Devices",
                         SUBTITLE)
        c = controller
        glove_choices = [("simulated", "Simulated glove"), ("5dt", "5DT USB glove"), ("replay", "Replay a session")]
        self.glove_box = _SourceBox("Glove", glove_choices, self._choose_glove, lambda: self._reconnect("glove"),
                                    what="Glove")
        self.tracker_box = _SourceBox("Motion tracker", [("simulated", "Simulated tracker"),
                                                         ("replay", "Replay a session"),
                                                         ("files", "Files from the lab's tracker"),
                                                         ("lsl", "Lab Streaming Layer (live)")],
                                      self._choose_tracker, lambda: self._reconnect("tracker"), what="Tracker",
                                      per_row=2)
        from handcal.devices.labels import PRESETS
        # files mode: the label map, units and CSV rate of the lab's files
        self.files_panel = QtWidgets.QWidget()
        fl = QtWidgets.QVBoxLayout(self.files_panel)
        fl.setContentsMargins(0, 0, 0, 0)
        self.preset = QtWidgets.QComboBox()
        self.preset.addItem(NO_PRESET, None)
        for key in PRESETS:
            self.preset.addItem(f"label preset: {key}", key)
        self.preset.currentIndexChanged.connect(self._preset_changed)
        self.check_btn = QtWidgets.QPushButton("Check a lab file's labels...")
        self.check_btn.clicked.connect(self._browse_check_file)
        prow = QtWidgets.QHBoxLayout()
        prow.addWidget(QtWidgets.QLabel("Marker labels in the lab's files:"))
        prow.addWidget(self.preset, 1)
        fl.addLayout(prow)
        self.map_text = text_label("")
        mrow = QtWidgets.QHBoxLayout()
        mrow.addWidget(self.map_text, 1)
        mrow.addWidget(self.check_btn)
        fl.addLayout(mrow)
        self.files_support = text_label("")         # what the checked lab file's markers allow
        self.files_support.setVisible(False)
        fl.addWidget(self.files_support)
        self.units = QtWidgets.QComboBox()
        for u in ("mm", "cm", "m"):
            self.units.addItem(u, u)
        self.csv_rate = QtWidgets.QLineEdit()
        self.csv_rate.setPlaceholderText("from the file")
        self.csv_rate.setMaximumWidth(110)
        urow = QtWidgets.QHBoxLayout()
        urow.addWidget(QtWidgets.QLabel("Units if a file does not say:"))
        urow.addWidget(self.units)
        urow.addSpacing(12)
        urow.addWidget(QtWidgets.QLabel("CSV without times:"))
        urow.addWidget(self.csv_rate)
        urow.addWidget(QtWidgets.QLabel("Hz"))
        urow.addStretch(1)
        fl.addLayout(urow)
        self.units.currentIndexChanged.connect(self._reading_changed)
        self.csv_rate.editingFinished.connect(self._reading_changed)
        self.files_hint = text_label(FILES_HINT)
        self.files_hint.setVisible(False)
        fl.addWidget(self.files_hint)
        self.files_panel.setVisible(False)
        self.tracker_box.layout().insertWidget(1, self.files_panel)
        # lsl mode: the marker streams found on the network
        self.lsl = _LslPanel()
        self.lsl.setVisible(False)
        self.tracker_box.layout().insertWidget(2, self.lsl)
        self.lsl.refresh_btn.clicked.connect(self.refresh_streams)
        self.lsl.use_btn.clicked.connect(self.use_selected_stream)
        self.lsl.table.doubleClicked.connect(lambda _i: self.use_selected_stream())
        self.lsl.map_btn.clicked.connect(self.open_lsl_label_map)
        self.streams: list = []
        self._search: Background | None = None
        self._opening: Background | None = None
        self.label_dialog: LabelMapDialog | None = None
        found = c.devices.gloves_found
        self.found = text_label("Gloves found on USB: " + (", ".join(g.label for g in found) if found else
                                                            "none (the simulated glove is used)"))
        if not found:
            self.glove_box.buttons["5dt"].setEnabled(False)
        content = QtWidgets.QWidget()
        lay = QtWidgets.QVBoxLayout(content)
        lay.setContentsMargins(0, 0, 4, 0)
        lay.addWidget(self.found)
        lay.addWidget(self.glove_box)
        lay.addWidget(self.tracker_box)
        lay.addStretch(1)
        scroll = QtWidgets.QScrollArea()          # a small window scrolls instead of squashing the boxes
        scroll.setWidgetResizable(True)
        scroll.setFrameShape(QtWidgets.QFrame.NoFrame)
        scroll.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarAlwaysOff)
        scroll.setWidget(content)
        outer = QtWidgets.QVBoxLayout(self)
        outer.setContentsMargins(0, 0, 0, 0)
        outer.addWidget(scroll)

    def _choose(self, box, setter, key):
        box.message.setText("")
        try:
            if key == "replay":
                setter(key, replay_folder=box.folder.text().strip() or None)
            elif key == "files":
                preset = self.preset.currentData()
                setter(key, labels_preset=self.controller.devices.files_labels_preset if preset == EDITED else preset)
            elif key == "lsl":
                if self.controller.devices.tracker_choice != "lsl":
                    setter(key, lsl_source=None)      # no stream until one is chosen
                if not self.streams and self._search is None:
                    self.refresh_streams()
            else:
                setter(key)
        except (InputError, OSError, RuntimeError, ImportError) as exc:
            box.message.setText(str(exc))
        self.poll()
        self.refresh_complete()
        w = self.wizard()
        if w is not None and hasattr(w, "refresh_banner"):
            w.refresh_banner()

    def _reconnect(self, which):
        self.controller.devices.reconnect(which)
        self.poll()
        self.refresh_complete()

    def _choose_glove(self, key):
        self._choose(self.glove_box, self.controller.devices.set_glove, key)

    def _choose_tracker(self, key):
        self._choose(self.tracker_box, self.controller.devices.set_tracker, key)

    # ------------------------------------------------------------ files: labels, units, rate
    def _preset_changed(self, _index):
        if self.preset.currentData() == EDITED or not self.controller.devices.files_mode:
            return
        self.controller.devices.set_files_label_map(None)         # a preset replaces an edited map
        self._choose_tracker("files")

    def _reading_changed(self):
        text = self.csv_rate.text().strip()
        try:
            self.controller.devices.set_files_reading(self.units.currentData(), text or None)
            self.csv_rate.setProperty("invalid", False)
            self.tracker_box.message.setText("")
        except InputError as exc:
            self.csv_rate.setProperty("invalid", True)
            self.tracker_box.message.setText(str(exc))
        self.csv_rate.style().unpolish(self.csv_rate)
        self.csv_rate.style().polish(self.csv_rate)

    def _browse_check_file(self):
        path, _ = QtWidgets.QFileDialog.getOpenFileName(self, "A marker file of the lab's tracker", "",
                                                        MARKER_FILE_FILTER)
        if path:
            self.check_marker_file(path)

    def check_marker_file(self, path) -> LabelMapDialog | None:
        """Read a lab file's labels and open the mapping table on them (None, with the reason beside the
        choice, if the file cannot be read). Using the map makes it the session's files map, and the file the
        one the Markers page judges the markers by."""
        from handcal.app.label_map_dialog import open_file_label_map
        self.tracker_box.message.setText("")
        dlg, error = open_file_label_map(self.controller, path, self, self._files_map_chosen)
        if error:
            self.tracker_box.message.setText(error)
        self.label_dialog = dlg
        return dlg

    def _files_map_chosen(self, error):
        if error:
            self.tracker_box.message.setText(error)
        self.poll()

    def _show_files_map(self):
        c = self.controller
        i = self.preset.findData(EDITED)
        if c.devices.files_labels_map is not None and i < 0:
            self.preset.addItem("edited map (from the mapping table)", EDITED)
            i = self.preset.count() - 1
        elif c.devices.files_labels_map is None and i >= 0:
            self.preset.removeItem(i)
            i = -1
        want = i if c.devices.files_labels_map is not None else self.preset.findData(c.devices.files_labels_preset)
        if want >= 0 and want != self.preset.currentIndex():
            self.preset.blockSignals(True)
            self.preset.setCurrentIndex(want)
            self.preset.blockSignals(False)
        lmap = c.devices.files_label_map()
        items = [f"{k} \u2190 {v}" for k, v in lmap.items() if k != "dorsum"]
        if "dorsum" in lmap:
            items.append(f"dorsum \u2190 {', '.join(lmap['dorsum'])}")
        text = ("Label map: " + (", ".join(items[:6]) + (f", ... ({len(items)} entries)" if len(items) > 6 else "")
                                 if items else "none - the files must use handcal's labels (CAP, MCP2, ...)"))
        if self.map_text.text() != text:
            self.map_text.setText(text)
        support = c.marker_check.support()
        check = (f"Checked with {c.marker_check.checked_file}: {support.headline()}" if support is not None else "")
        if self.files_support.text() != check:
            set_state_label(self.files_support, check, {"full": "ok", "reduced": "warn"}.get(
                support.level if support is not None else "", "bad"))
        self.files_support.setVisible(bool(check))
        u = self.units.findData(c.devices.files_units)
        if u >= 0 and u != self.units.currentIndex():
            self.units.blockSignals(True)
            self.units.setCurrentIndex(u)
            self.units.blockSignals(False)

    # ------------------------------------------------------------ lsl: find, open, map
    def refresh_streams(self) -> None:
        """Search the network for marker streams (in a worker; the table fills when it ends)."""
        if self._search is not None:
            return
        c = self.controller
        timeout = self.lsl_find_timeout_s
        self._search = c.background.run(c.devices.find_lsl_streams, *(() if timeout is None else (timeout,)))
        self.lsl.refresh_btn.setEnabled(False)
        self.lsl.found.setText("Looking for marker streams on the network...")

    def _search_done(self) -> None:
        job, self._search = self._search, None
        self.lsl.refresh_btn.setEnabled(True)
        try:
            self.streams = list(job.result())
        except LslUnavailable as exc:                 # no pylsl / liblsl
            self.streams = []
            set_state_label(self.lsl.found, f"Cannot search for LSL streams: {exc}", "bad")
            return
        current = self.controller.devices.lsl_stream
        self.lsl.show_streams(self.streams, current.uid if current is not None else None)
        if self.streams:
            n = len(self.streams)
            set_state_label(self.lsl.found, f"{n} marker stream{'s' if n > 1 else ''} found: pick one, then "
                                            "Use this stream.", "pageText")
        else:
            set_state_label(self.lsl.found, LSL_NONE, "warn")

    def selected_stream(self):
        rows = self.lsl.table.selectionModel().selectedRows() if self.lsl.table.selectionModel() else []
        r = rows[0].row() if rows else -1
        return self.streams[r] if 0 <= r < len(self.streams) else None

    def select_stream(self, source_id: str) -> bool:
        """Select the listed stream with this source_id (tests, scripts); True if it is listed."""
        for r, rec in enumerate(self.streams):
            if rec.source_id == source_id:
                self.lsl.table.selectRow(r)
                return True
        return False

    def use_selected_stream(self) -> None:
        """Open the selected stream (in a worker) with the current label map; it becomes the tracker."""
        rec = self.selected_stream()
        if rec is None or self._opening is not None:
            return
        self._open(rec)

    def _open(self, rec) -> None:
        self.tracker_box.message.setText("")
        self._opening = self.controller.background.run(self.controller.devices.open_lsl_source, rec)
        self.lsl.use_btn.setEnabled(False)
        set_state_label(self.tracker_box.status, f"Opening LSL stream {rec.name!r}...", "warn")

    def _opening_done(self) -> None:
        job, self._opening = self._opening, None
        self.lsl.use_btn.setEnabled(True)
        try:
            src = job.result()
        except Exception as exc:                      # gone, ambiguous, no markers: one line beside it
            self.tracker_box.message.setText(str(exc))
            return
        if not self.controller.devices.take_lsl_source(src):  # the operator chose another tracker meanwhile
            return
        w = self.wizard()
        if w is not None and hasattr(w, "refresh_banner"):
            w.refresh_banner()

    @property
    def lsl_busy(self) -> bool:
        """A stream search or a stream opening is running."""
        return self._search is not None or self._opening is not None

    def open_lsl_label_map(self) -> LabelMapDialog | None:
        """The mapping table on the chosen stream's labels (seen: the newest 2 s); using the map reopens
        the stream with it."""
        c = self.controller
        labels = c.devices.lsl_labels()
        if not labels:
            self.tracker_box.message.setText("Choose a marker stream first (Use this stream).")
            return None
        seen = {lab: seen_text(f) for lab, f in c.devices.lsl_label_seen().items()}
        name = c.devices.lsl_stream.name if c.devices.lsl_stream is not None else "LSL stream"
        dlg = LabelMapDialog(c, labels, seen, c.devices.lsl_label_map() or None, f"LSL stream {name!r}",
                             c.required_markers(), accept_text="Use this map (reopens the stream)", parent=self)
        dlg.accepted.connect(lambda: self._lsl_map_chosen(dlg))
        self.label_dialog = dlg
        dlg.open()
        return dlg

    def _lsl_map_chosen(self, dlg):
        c = self.controller
        try:
            c.devices.set_lsl_label_map(dlg.result_map())
        except InputError as exc:
            self.tracker_box.message.setText(str(exc))
            return
        if c.devices.lsl_stream is not None:
            self._open(c.devices.lsl_stream)

    def _show_lsl(self):
        c = self.controller
        src = c.devices.tracker
        if src is None:
            self.lsl.labels.setText("")
            self.lsl.clock.setText("")
            self.lsl.notes.setText("")
            self.lsl.map_btn.setEnabled(bool(c.devices.lsl_labels()))
            return
        self.lsl.map_btn.setEnabled(True)
        need = c.required_markers()
        names = {n.upper() for n in src.names}
        missing = [lab for lab in need if lab.upper() not in names]
        renamed = sum(1 for n, s in zip(src.names, src.stream_labels) if n != s)
        text = (f"Labels: all {len(need)} of the marker set found" if not missing else
                f"Labels: not in the stream: {', '.join(missing[:8])}{', ...' if len(missing) > 8 else ''} - "
                "press Map labels if the stream names them otherwise")
        if renamed:
            text += f" ({renamed} renamed by the map)"
        support = c.marker_check.support()
        if missing and support is not None:          # what that means, before anything is recorded
            text += f".\n{support.headline()}"
        if self.lsl.labels.text() != text:
            set_state_label(self.lsl.labels, text, "ok" if not missing else "warn")
        clock = clock_text(c.devices.tracker_clock_info())
        if self.lsl.clock.text() != clock:
            self.lsl.clock.setText(clock)
        notes = "\n".join(n[0].upper() + n[1:] + "." for n in c.devices.lsl_notes())
        if self.lsl.notes.text() != notes:
            self.lsl.notes.setText(notes)

    # ------------------------------------------------------------ page
    def on_enter(self):
        c = self.controller
        for box, current, default, setter in ((self.glove_box, c.devices.glove_choice, c.default_glove,
                                               self._choose_glove),
                                              (self.tracker_box, c.devices.tracker_choice, c.default_tracker,
                                               self._choose_tracker)):
            key = current or default
            if not box.buttons[key].isChecked():
                box.buttons[key].setChecked(True)        # toggled -> chooses it
            elif current is None:
                setter(key)
        self.poll()

    def poll(self):
        c = self.controller
        if self._search is not None and self._search.done():
            self._search_done()
        if self._opening is not None and self._opening.done():
            self._opening_done()
        for box, choice in ((self.glove_box, c.devices.glove_choice), (self.tracker_box, c.devices.tracker_choice)):
            b = box.buttons.get(choice)
            if b is not None and not b.isChecked():      # replay drives both: show it on both
                for x in box.buttons.values():
                    x.blockSignals(True)
                b.setChecked(True)
                for x in box.buttons.values():
                    x.blockSignals(False)
        if c.devices.replay_folder is not None and c.devices.glove_choice == "replay":
            for box in (self.glove_box, self.tracker_box):
                if not box.folder.text():
                    box.folder.setText(str(c.devices.replay_folder))
        files, lsl = c.devices.files_mode, c.devices.lsl_mode
        self.files_panel.setVisible(files)
        self.files_hint.setVisible(files)
        if files:
            self._show_files_map()
        self.preset.setEnabled(files)
        self.lsl.setVisible(lsl)
        if lsl:
            self._show_lsl()
        sub = SUBTITLE_FILES if files else SUBTITLE
        if self.subTitle() != sub:
            self.setSubTitle(sub)
        live_folder = not (files or lsl)
        self.tracker_box.folder.setVisible(live_folder)
        self.tracker_box.browse.setVisible(live_folder)
        self.tracker_box.reconnect.setEnabled(not files)
        self.glove_box.show_source(self.controller.devices.glove)
        if files:
            self.tracker_box.show_files()
        elif lsl and c.devices.tracker is None:
            if self._opening is None:
                set_state_label(self.tracker_box.status, "No stream chosen yet.", "warn")
            self.tracker_box.rate.setText("")
        else:
            self.tracker_box.show_source(self.controller.devices.tracker)
            src = c.devices.tracker
            if lsl and src.state == "running" and self._opening is None:   # the clock has its own line
                set_state_label(self.tracker_box.status, f"LSL stream {src.stream.name!r} on "
                                                         f"{src.stream.host or '?'}: running", "ok")

    def isComplete(self) -> bool:
        c = self.controller
        sources = (c.devices.glove,) if c.devices.files_mode else (c.devices.glove, c.devices.tracker)
        return all(s is not None and s.state == "running" for s in sources)
