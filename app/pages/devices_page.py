"""Page 2: the glove and tracker sources, each with live status, measured rate and Reconnect.

Tracker "files": the lab records markers with its own software; no live tracker, each take's marker
file is chosen on its recording page (optionally with a label preset of devices.labels.PRESETS)."""
from __future__ import annotations

import math

from PySide6 import QtWidgets

from app.pages.base import BasePage
from app.style import set_state_label, text_label
from devices.errors import InputError

FILES_TEXT = "Marker files from the lab's tracker (no live view)."
FILES_HINT = ("Record each take in the lab's own tracker software at the same time as the glove, then choose "
              "its marker file (.c3d, Qualisys .tsv or .trc) on the recording page, after Stop.")
SUBTITLE = "Choose the glove and the motion tracker. Both must be running before you go on."
SUBTITLE_FILES = ("Choose the glove and the motion tracker. The glove must be running before you go on; "
                  "the markers come as files from the lab's tracker.")
NO_PRESET = "no label map (spec labels)"

_STATE_STYLE = {"running": "ok", "stopped": "warn", "disconnected": "bad", "error": "bad"}


class _SourceBox(QtWidgets.QGroupBox):
    """Radio choices + replay folder + status line + Reconnect, for one source."""

    def __init__(self, title: str, choices, on_choose, on_reconnect, what: str = ""):
        super().__init__(title)
        self.what = what or title
        self.buttons = {}
        lay = QtWidgets.QVBoxLayout(self)
        row = QtWidgets.QHBoxLayout()
        for key, label in choices:
            b = QtWidgets.QRadioButton(label)
            b.toggled.connect(lambda checked, k=key: checked and on_choose(k))
            self.buttons[key] = b
            row.addWidget(b)
        row.addStretch(1)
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


class DevicesPage(BasePage):
    poll_hz = 4.0

    def __init__(self, controller):
        super().__init__(controller, "Devices",
                         SUBTITLE)
        c = controller
        glove_choices = [("simulated", "Simulated glove"), ("5dt", "5DT USB glove"), ("replay", "Replay a session")]
        self.glove_box = _SourceBox("Glove", glove_choices, self._choose_glove, lambda: self._reconnect("glove"),
                                    what="Glove")
        self.tracker_box = _SourceBox("Motion tracker", [("simulated", "Simulated tracker"),
                                                         ("replay", "Replay a session"),
                                                         ("files", "Files from the lab's tracker")],
                                      self._choose_tracker, lambda: self._reconnect("tracker"), what="Tracker")
        from devices.labels import PRESETS
        self.preset = QtWidgets.QComboBox()
        self.preset.addItem(NO_PRESET, None)
        for key in PRESETS:
            self.preset.addItem(f"label preset: {key}", key)
        self.preset.currentIndexChanged.connect(self._preset_changed)
        prow = QtWidgets.QHBoxLayout()
        prow.addWidget(QtWidgets.QLabel("Marker labels in the lab's files:"))
        prow.addWidget(self.preset, 1)
        self.tracker_box.layout().insertLayout(1, prow)
        self.files_hint = text_label(FILES_HINT)
        self.files_hint.setVisible(False)
        self.tracker_box.layout().insertWidget(2, self.files_hint)
        found = c.gloves_found
        self.found = text_label("Gloves found on USB: " + (", ".join(g.label for g in found) if found else
                                                            "none (the simulated glove is used)"))
        if not found:
            self.glove_box.buttons["5dt"].setEnabled(False)
        lay = QtWidgets.QVBoxLayout(self)
        lay.addWidget(self.found)
        lay.addWidget(self.glove_box)
        lay.addWidget(self.tracker_box)
        lay.addStretch(1)

    def _choose(self, box, setter, key):
        box.message.setText("")
        try:
            if key == "replay":
                setter(key, replay_folder=box.folder.text().strip() or None)
            elif key == "files":
                setter(key, labels_preset=self.preset.currentData())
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
        self.controller.reconnect(which)
        self.poll()
        self.refresh_complete()

    def _choose_glove(self, key):
        self._choose(self.glove_box, self.controller.set_glove, key)

    def _choose_tracker(self, key):
        self._choose(self.tracker_box, self.controller.set_tracker, key)

    def _preset_changed(self, _index):
        if self.controller.files_mode:
            self._choose_tracker("files")

    def on_enter(self):
        c = self.controller
        for box, current, default, setter in ((self.glove_box, c.glove_choice, c.default_glove, self._choose_glove),
                                              (self.tracker_box, c.tracker_choice, c.default_tracker,
                                               self._choose_tracker)):
            key = current or default
            if not box.buttons[key].isChecked():
                box.buttons[key].setChecked(True)        # toggled -> chooses it
            elif current is None:
                setter(key)
        self.poll()

    def poll(self):
        c = self.controller
        for box, choice in ((self.glove_box, c.glove_choice), (self.tracker_box, c.tracker_choice)):
            b = box.buttons.get(choice)
            if b is not None and not b.isChecked():      # replay drives both: show it on both
                for x in box.buttons.values():
                    x.blockSignals(True)
                b.setChecked(True)
                for x in box.buttons.values():
                    x.blockSignals(False)
        if c.replay_folder is not None and c.glove_choice == "replay":
            for box in (self.glove_box, self.tracker_box):
                if not box.folder.text():
                    box.folder.setText(str(c.replay_folder))
        files = c.files_mode
        i = self.preset.findData(c.files_labels_preset)
        if files and i >= 0 and i != self.preset.currentIndex():
            self.preset.blockSignals(True)
            self.preset.setCurrentIndex(i)
            self.preset.blockSignals(False)
        self.preset.setEnabled(files)
        self.files_hint.setVisible(files)
        sub = SUBTITLE_FILES if files else SUBTITLE
        if self.subTitle() != sub:
            self.setSubTitle(sub)
        self.tracker_box.folder.setEnabled(not files)
        self.tracker_box.browse.setEnabled(not files)
        self.tracker_box.reconnect.setEnabled(not files)
        self.glove_box.show_source(self.controller.glove)
        if files:
            self.tracker_box.show_files()
        else:
            self.tracker_box.show_source(self.controller.tracker)

    def isComplete(self) -> bool:
        c = self.controller
        sources = (c.glove,) if c.files_mode else (c.glove, c.tracker)
        return all(s is not None and s.state == "running" for s in sources)
