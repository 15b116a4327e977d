"""After Export: "Try it live" - the calibrated glove beside the mocap hand, with the per-joint difference.

The glove's calibrated angles (`handcal.app.services.try_live_compare.LiveCalibratedGlove`, apply's numbers) pose one hand,
the tracker's live marker angles (the session's `LiveAngleEstimator`) the other: 3-D hand models where
OpenGL works (`handcal.app.gl_view`), 2-D drawings otherwise (`handcal.app.hand_sketch`; always offscreen). Beside them,
glove minus mocap per joint, RMS over the newest 5 s, as bars. A tab lists each joint's absolute angles
in degrees now (glove and markers), for a check with a goniometer ("Hold" freezes the numbers). A button starts / stops the LSL stream of
the calibrated angles (`handcal.calibration.live.stream.BackgroundAngleStream`, what `handcal stream` publishes).
The session's geometry is built in a worker when the page is entered (1-2 s).
"""
from __future__ import annotations

import logging

import numpy as np
from PySide6 import QtCore, QtWidgets

from handcal.app.background import Background
from handcal.app.hand_sketch import DifferenceBars, HandSketch, finger_abad
from handcal.app.pages.base import BasePage
from handcal.app.try_live_session import DIFF_WINDOW_S
from handcal.app.style import set_state_label, text_label

log = logging.getLogger(__name__)

NETWORK_NOTE = ("Every computer on the lab's network can read the stream's name and description: they hold the "
                "subject's id unless you leave it out.")

SUBTITLE = ("The calibrated glove beside the markers, live. Ask the subject to open and close the hand and "
            "spread the fingers: the two hands should move alike, the differences stay small.")
NO_TRACKER = "No live markers (marker files from the lab's tracker): the glove alone."
DIFF_TITLE = "Glove \u2212 markers, RMS over {:g} s"
# the order of the difference rows: thumb, then finger by finger, then the spreads
ORDER = ("thumb_cmc_fe", "thumb_cmc_abad", "thumb_mcp_fe", "thumb_ip_fe") + tuple(
    f"{f}_{j}" for f in ("index", "middle", "ring", "little") for j in ("mcp_fe", "pip_fe", "dip_fe")) + (
    "index_middle_abad", "middle_ring_abad", "ring_little_abad")


def _deg(value: float) -> str:
    """'12.3' degrees, or a dash where the angle is not known."""
    return f"{value:.1f}" if np.isfinite(value) else "\u2013"


class TryLivePage(BasePage):
    poll_hz = 15.0

    def __init__(self, controller):
        super().__init__(controller, "Try it live", SUBTITLE)
        side = "right"
        self.status = text_label("")
        self.glove_sketch = HandSketch("Glove (calibrated)", side)
        self.mocap_sketch = HandSketch("Markers", side)
        drawing = QtWidgets.QWidget()
        dl = QtWidgets.QHBoxLayout(drawing)
        dl.setContentsMargins(0, 0, 0, 0)
        dl.addWidget(self.glove_sketch)
        dl.addWidget(self.mocap_sketch)
        self.tabs = QtWidgets.QTabWidget()
        self._gl_tab = None
        self.hands3d = None
        from handcal.app.gl_view import gl_available
        if gl_available():
            self._gl_tab = QtWidgets.QWidget()
            QtWidgets.QHBoxLayout(self._gl_tab).setContentsMargins(0, 0, 0, 0)
            self.tabs.addTab(self._gl_tab, "3-D hands")
            self.tabs.currentChanged.connect(self._tab_changed)
        self.tabs.addTab(drawing, "Drawing")
        # each joint's calibrated angle in degrees, absolute: for a goniometer check (Hold freezes them)
        deg = QtWidgets.QWidget()
        degl = QtWidgets.QVBoxLayout(deg)
        degl.setContentsMargins(2, 2, 2, 2)
        self.hold = QtWidgets.QCheckBox("Hold the numbers")
        self.hold.setToolTip("Freeze the table to read it beside a goniometer; untick to follow the glove again")
        degl.addWidget(self.hold)
        self.degrees = QtWidgets.QTableWidget(0, 3)
        self.degrees.setHorizontalHeaderLabels(["Joint", "Glove (\u00b0)", "Markers (\u00b0)"])
        self.degrees.verticalHeader().setVisible(False)
        self.degrees.verticalHeader().setDefaultSectionSize(20)
        self.degrees.setEditTriggers(QtWidgets.QAbstractItemView.NoEditTriggers)
        self.degrees.setSelectionMode(QtWidgets.QAbstractItemView.NoSelection)
        hh = self.degrees.horizontalHeader()
        hh.setSectionResizeMode(0, QtWidgets.QHeaderView.Stretch)
        for k in (1, 2):
            hh.setSectionResizeMode(k, QtWidgets.QHeaderView.ResizeToContents)
        degl.addWidget(self.degrees, 1)
        self.tabs.addTab(deg, "Angles in degrees")
        self.diff_title = text_label(DIFF_TITLE.format(DIFF_WINDOW_S))
        self.bars = DifferenceBars()
        self.bars.setStyleSheet("font-size: 10pt;")
        self.bars.set_values({}, ())
        self.diff_note = text_label("")
        # the LSL stream of the calibrated angles
        box = QtWidgets.QGroupBox("Stream the calibrated angles (Lab Streaming Layer)")
        bl = QtWidgets.QVBoxLayout(box)
        srow = QtWidgets.QHBoxLayout()
        self.stream_name = QtWidgets.QLineEdit()
        self.stream_name.setPlaceholderText("handcal <subject>")
        self.stream_name.setMaximumWidth(260)
        self.stream_btn = QtWidgets.QPushButton("Start stream")
        self.stream_btn.setObjectName("record")
        self.stream_btn.clicked.connect(self.toggle_stream)
        self.stream_status = text_label("Not streaming.")
        self.stream_anonymous = QtWidgets.QCheckBox("Leave the subject's id out")
        self.stream_anonymous.setToolTip("The stream's name, source id and description then carry no subject id "
                                         "and no file path.")
        self.stream_anonymous.toggled.connect(self._anonymous_toggled)
        self.stream_network = text_label(NETWORK_NOTE)
        srow.addWidget(QtWidgets.QLabel("Name:"))
        srow.addWidget(self.stream_name, 1)
        srow.addWidget(self.stream_anonymous)
        srow.addWidget(self.stream_btn)
        srow.addStretch(1)
        bl.addLayout(srow)
        bl.addWidget(self.stream_network)
        bl.addWidget(self.stream_status)
        right = QtWidgets.QVBoxLayout()
        right.setContentsMargins(0, 0, 0, 0)
        right.addWidget(self.diff_title)
        right.addWidget(self.bars)
        right.addStretch(1)
        right_w = QtWidgets.QWidget()
        right_w.setLayout(right)
        right_w.setFixedWidth(280)
        left = QtWidgets.QVBoxLayout()            # the bars' summary under the hands: the bars fill the column
        left.setContentsMargins(0, 0, 0, 0)       # at 1024 x 700
        left.addWidget(self.tabs, 1)
        left.addWidget(self.diff_note)
        body = QtWidgets.QHBoxLayout()
        body.addLayout(left, 1)
        body.addWidget(right_w)
        # re-zero on a static pose (the glove crept, or was put on again): offsets only; beside the status line,
        # which then says what it did (no room to spare below at 1024 x 700)
        zrow = QtWidgets.QHBoxLayout()
        self.rezero_btn = QtWidgets.QPushButton("Re-zero on this pose")
        self.rezero_btn.setToolTip("Ask the subject to hold the static pose (hand flat, as in the calibration's "
                                   "static take) still, then click: each sensor's offset is fitted again, its "
                                   "curve kept")
        self.rezero_btn.clicked.connect(self.rezero)
        self.rezero_status = self.status
        zrow.addWidget(self.status, 1)
        zrow.addWidget(self.rezero_btn, 0, QtCore.Qt.AlignTop)
        lay = QtWidgets.QVBoxLayout(self)
        lay.addLayout(zrow)
        lay.addLayout(body, 1)
        lay.addWidget(box)
        self._preparing: Background | None = None
        self.live = None
        self.view = None

    # ------------------------------------------------------------ lifecycle
    def on_enter(self):
        c = self.controller
        side = c.sessions.subject.side if c.sessions.subject is not None else "right"
        for sk in (self.glove_sketch, self.mocap_sketch):
            sk.side = side
        if not self.stream_name.text() and c.sessions.subject is not None:
            self.stream_name.setText(f"handcal {c.sessions.subject.id}")
        c.devices.set_movement("flexion")                   # the simulator: open and close the hand
        self.live = None
        set_state_label(self.status, "Preparing: the session's hand geometry and the calibration...", "warn")
        self._preparing = c.background.run(c.outputs.prepare_try_live)
        self._tab_changed(self.tabs.currentIndex())       # the 3-D tab comes first where OpenGL works
        self._show_stream()

    def on_leave(self):
        self.controller.outputs.stop_try_live()
        self.live = None

    def _started(self) -> None:
        job, self._preparing = self._preparing, None
        c = self.controller
        try:
            self.live = c.outputs.start_try_live(job.result())
        except Exception as exc:                     # no calibration, a glove that does not match it
            log.warning("try it live: %s", exc)
            set_state_label(self.status, f"Cannot try the calibration live: {exc}", "bad")
            return
        path = self.live.parts.path
        what = "glove and markers" if self.live.tracker is not None else "glove only"
        set_state_label(self.status, f"{path.name} of session {path.parent.name}, on the running {what}.", "ok")
        self.status.setToolTip(str(path))
        if self.live.tracker is None:
            self.mocap_sketch.set_angles({}, NO_TRACKER)
        else:                                        # the rows to come: the bars get their room now
            cols = set(self.live.columns) & set(self.live.estimator.columns)
            self.bars.set_values({}, [c for c in ORDER if c in cols] + sorted(cols - set(ORDER)))

    def rezero(self) -> None:
        if self.live is None:
            set_state_label(self.rezero_status, "Nothing to re-zero: Try it live is not running.", "warn")
            return
        try:
            text = self.controller.outputs.rezero_try_live()
        except Exception as exc:                     # the wizard goes on; the operator reads why
            log.warning("re-zero: %s", exc)
            set_state_label(self.rezero_status, f"Not re-zeroed: {exc}", "bad")
            return
        set_state_label(self.rezero_status, text[0].upper() + text[1:] + ".", "ok" if text.startswith("re-zeroed") else "warn")

    def _tab_changed(self, index):
        if self.tabs.widget(index) is self._gl_tab and self.hands3d is None:
            from handcal.app.gl_view import HandView3D
            self.hands3d = (HandView3D(self.controller), HandView3D(self.controller))
            for view, title in zip(self.hands3d, (self.glove_sketch.title, self.mocap_sketch.title)):
                box = QtWidgets.QWidget()
                bl = QtWidgets.QVBoxLayout(box)
                bl.setContentsMargins(0, 0, 0, 0)
                label = QtWidgets.QLabel(f"<b>{title}</b>")
                bl.addWidget(label)
                bl.addWidget(view, 1)
                self._gl_tab.layout().addWidget(box)

    # ------------------------------------------------------------ polling
    def poll(self):
        if self._preparing is not None and self._preparing.done():
            self._started()
        if self.live is not None:
            try:
                self.view = view = self.live.poll()
            except Exception as exc:                  # the view must never stop the wizard
                log.exception("try it live")
                set_state_label(self.status, f"Live view stopped: {exc}", "bad")
                self.live = None
                return
            self.glove_sketch.set_angles(view.glove)
            if not self.hold.isChecked():
                self.show_degrees(view)
            if self.live.tracker is not None:
                self.mocap_sketch.set_angles(view.mocap)
                order = [c for c in ORDER if c in view.rms] + [c for c in view.rms if c not in ORDER]
                self.bars.set_values(view.rms, order)
                vals = np.array([v for v in view.rms.values() if np.isfinite(v)])
                self.diff_note.setText(f"Glove \u2212 markers: median {np.median(vals):.1f}\u00b0, "
                                       f"largest {vals.max():.1f}\u00b0" if vals.size else
                                       "Waiting for glove and markers...")
                self.diff_note.setToolTip(f"The RMS differences over the joints, the newest {DIFF_WINDOW_S:g} s: "
                                          f"{view.n_glove} glove samples, {view.n_mocap} marker frames")
            if self.hands3d is not None and self.tabs.currentWidget() is self._gl_tab:
                for hv, values in zip(self.hands3d, (view.glove, view.mocap)):
                    if values:                    # ab-ad from the spreads on both hands, as in the drawing
                        values = {**values, **{f"{f}_mcp_abad": a for f, a in finger_abad(values).items()}}
                        cols = tuple(values)
                        hv.refresh(cols, [values[k] for k in cols])
        self._show_stream()

    def show_degrees(self, view) -> None:
        """The table of each joint's absolute angles now: the calibrated glove's and the markers'."""
        from handcal.calibration.vocabulary import angle_name, angle_short
        rows = view.degrees(ORDER)
        table = self.degrees
        if table.rowCount() != len(rows):
            table.setRowCount(len(rows))
            for r, (col, *_) in enumerate(rows):
                for k in range(3):
                    item = QtWidgets.QTableWidgetItem("")
                    if k:
                        item.setTextAlignment(QtCore.Qt.AlignRight | QtCore.Qt.AlignVCenter)
                    table.setItem(r, k, item)
                table.item(r, 0).setToolTip(angle_name(col))
        for r, (col, glove, mocap, _rms) in enumerate(rows):
            texts = (angle_short(col), _deg(glove), _deg(mocap) if self.live.tracker is not None else "no markers")
            for k, text in enumerate(texts):
                item = table.item(r, k)
                if item.text() != text:
                    item.setText(text)

    # ------------------------------------------------------------ LSL stream
    def _anonymous_toggled(self, anonymous: bool) -> None:
        c = self.controller
        if c.sessions.subject is None:
            return
        named, plain = f"handcal {c.sessions.subject.id}", "handcal"
        text = self.stream_name.text().strip()
        if anonymous and text == named:
            self.stream_name.setText(plain)
        elif not anonymous and text == plain:
            self.stream_name.setText(named)

    def toggle_stream(self):
        c = self.controller
        if c.outputs.angle_stream is not None:
            c.outputs.stop_angle_stream()
        else:
            try:
                name = c.outputs.start_angle_stream(self.stream_name.text().strip() or None,
                                            anonymous=self.stream_anonymous.isChecked())
                self.stream_name.setText(name)
            except Exception as exc:                  # a bad name, no liblsl, a glove that does not match
                set_state_label(self.stream_status, f"Cannot start the stream: {exc}", "bad")
                return
        self._show_stream()

    def _show_stream(self):
        s = self.controller.outputs.angle_stream
        self.stream_btn.setText("Stop stream" if s is not None else "Start stream")
        self.stream_name.setEnabled(s is None)
        self.stream_anonymous.setEnabled(s is None)
        if s is None:
            self.stream_network.setText(NETWORK_NOTE)
        elif s.anonymous:
            self.stream_network.setText("Every computer on the lab's network can read this stream's name and "
                                        "description; the subject's id is left out of them.")
        else:
            self.stream_network.setText("Every computer on the lab's network can read this stream's name and "
                                        "description, which hold the subject's id.")
        self.stream_btn.setEnabled(s is not None or self.controller.processing.calibration_path is not None)
        if s is None:
            if not self.stream_status.text().startswith("Cannot"):
                set_state_label(self.stream_status, "Not streaming.", "pageText")
            return
        if s.error is not None:
            set_state_label(self.stream_status, f"Stream {s.name!r} stopped: {s.error}", "bad")
            return
        set_state_label(self.stream_status,
                        f"Streaming {s.name!r} (JointAngles, {len(s.columns)} channels in degrees): "
                        f"{s.stats.published} samples sent.", "ok")
