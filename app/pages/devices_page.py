"""Page 2: the glove and tracker sources, each with live status, measured rate and Reconnect."""
from __future__ import annotations

import math

from PySide6 import QtWidgets

from app.pages.base import BasePage
from app.style import set_state_label, text_label
from devices.errors import InputError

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

    def show_source(self, src, nominal_hz: float | None = None):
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
                         "Choose the glove and the motion tracker. Both must be running before you go on.")
        c = controller
        glove_choices = [("simulated", "Simulated glove"), ("5dt", "5DT USB glove"), ("replay", "Replay a session")]
        self.glove_box = _SourceBox("Glove", glove_choices, self._choose_glove, lambda: self._reconnect("glove"),
                                    what="Glove")
        self.tracker_box = _SourceBox("Motion tracker", [("simulated", "Simulated tracker"),
                                                         ("replay", "Replay a session")],
                                      self._choose_tracker, lambda: self._reconnect("tracker"), what="Tracker")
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
            setter(key, replay_folder=box.folder.text().strip() or None) if key == "replay" else setter(key)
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
        self.glove_box.show_source(self.controller.glove)
        self.tracker_box.show_source(self.controller.tracker)

    def isComplete(self) -> bool:
        c = self.controller
        return all(s is not None and s.state == "running" for s in (c.glove, c.tracker))
