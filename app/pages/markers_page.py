"""Page 3: marker placement: the hand picture with the chosen set beside what the tracker sees.

With marker files from the lab's tracker (no live tracker) it shows the picture only and says so.
Before the first take, this page says what the markers allow for the chosen method (the tracker's labels,
or in files mode a lab file checked here or on the Devices page): every angle, a reduced calibration the
operator must agree to (a tick), or no angle at all (Next stays off, and the line says what is missing)."""
from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from handcal.app.drawings import MISSING, NEUTRAL, SEEN, marker_label_layout, paint_hand
from handcal.app.pages.base import BasePage
from handcal.app.style import PictureWidget, set_state_label, text_label


def project_2d(points: np.ndarray, labels, side: str = "right") -> np.ndarray:
    """(n, 3) lab mm -> (n, 2): a dorsal view, fingers up, from the dorsum markers (PCA fallback).

    A right hand shows its thumb on the left, a left hand on the right (seen from the back)."""
    if side == "left":                       # mirror into a right hand, draw, mirror the drawing back
        mirrored = np.asarray(points, float).copy()
        mirrored[:, 0] *= -1.0
        xy = project_2d(mirrored, labels, "right")
        xy[:, 0] *= -1.0
        return xy
    up = [lab.upper() for lab in labels]
    finite = np.isfinite(points).all(axis=1)

    def get(lab):
        return points[up.index(lab)] if lab in up and finite[up.index(lab)] else None
    cap, m2, m3, m5 = get("CAP"), get("MCP2"), get("MCP3"), get("MCP5")
    if cap is not None and m2 is not None and m5 is not None:
        x = (m3 if m3 is not None else 0.5 * (m2 + m5)) - cap
        n = np.cross(m5 - cap, m2 - cap)                       # dorsal for a right hand
        x, n = x / np.linalg.norm(x), n / np.linalg.norm(n)
        y = np.cross(n, x)
        rel = points - cap
        return np.stack([-(rel @ y), rel @ x], axis=1)        # radial to the left (right-hand dorsal view)
    pts = points[finite]
    if pts.shape[0] < 3:
        return points[:, :2] - np.nanmean(points[:, :2], axis=0)
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
    rel = points - c
    return np.stack([rel @ vt[1], rel @ vt[0]], axis=1)


def _overlap(a, b) -> float:
    i = a.intersected(b)
    return i.width() * i.height() if a.intersects(b) else 0.0


SUBTITLE = "Place the markers as in the picture. Next unlocks when the tracker sees every one."
SUBTITLE_FILES = "Place the markers as in the picture (the lab's tracker checks them, not this page)."
FILES_NOTE = ("Markers come as files from the lab's own tracker software, so this page cannot check them "
              "live. Place the markers as in the picture and check in the lab's software that it sees "
              "every one, then press Next.")


class MarkersPage(BasePage):
    poll_hz = 10.0

    def __init__(self, controller):
        super().__init__(controller, "Markers", SUBTITLE)
        self.full = QtWidgets.QRadioButton("Full set (reference method, 21 markers)")
        self.reduced = QtWidgets.QRadioButton("Reduced set (inverse kinematics, 12 markers)")
        self.full.setChecked(True)
        self.full.toggled.connect(self._set_changed)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.full)
        row.addWidget(self.reduced)
        row.addStretch(1)
        self.picture = PictureWidget(paint_hand, min_size=(260, 220), marker_colors={})
        self.view = pg.PlotWidget(title="What the tracker sees (dorsal view)")
        self.view.setAspectLocked(True)
        self.view.hideAxis("left")
        self.view.hideAxis("bottom")
        self.view.setMenuEnabled(False)
        self.view.setMouseEnabled(False, False)
        self.scatter = pg.ScatterPlotItem(size=14, pen=pg.mkPen("w", width=1.5))
        self.view.addItem(self.scatter)
        self.texts: dict[str, pg.TextItem] = {}
        self.status = text_label("waiting for the tracker", "warn")
        # what the markers allow for the method, before anything is recorded
        self.support = text_label("", "warn")
        self.support_detail = text_label("", "hint")
        self.support_detail.setVisible(False)
        self.agree = QtWidgets.QCheckBox("Go on with this reduced calibration")
        self.agree.setVisible(False)
        self.agree.toggled.connect(self._agree_toggled)
        self.check_btn = QtWidgets.QPushButton("Check a lab file's labels...")
        self.check_btn.setToolTip("A short export from the lab's tracker with the markers on: its labels say "
                                  "what can be computed, before the first take")
        self.check_btn.clicked.connect(self._browse_check_file)
        self.check_btn.setVisible(False)
        self.label_dialog = None
        self.files_note = text_label(FILES_NOTE, "warn")
        self.files_note.setVisible(False)
        pics = QtWidgets.QHBoxLayout()
        pics.addWidget(self.picture, 1)
        pics.addWidget(self.view, 1)
        lay = QtWidgets.QVBoxLayout(self)
        lay.addLayout(row)
        lay.addLayout(pics, 1)
        lay.addWidget(self.files_note)
        lay.addWidget(self.status)
        srow = QtWidgets.QHBoxLayout()
        srow.addWidget(self.support, 1)
        srow.addWidget(self.check_btn)
        lay.addLayout(srow)
        lay.addWidget(self.support_detail)
        lay.addWidget(self.agree)

    def _set_changed(self):
        self.controller.marker_set = "reference" if self.full.isChecked() else "ik"
        self.poll()
        self.refresh_complete()

    def _agree_toggled(self, checked):
        self.controller.accept_reduced_markers(checked)
        self.refresh_complete()

    def _browse_check_file(self):
        from handcal.app.pages.file_import_panel import MARKER_FILE_FILTER
        path, _ = QtWidgets.QFileDialog.getOpenFileName(self, "A marker file of the lab's tracker", "",
                                                        MARKER_FILE_FILTER)
        if path:
            self.check_marker_file(path)

    def check_marker_file(self, path):
        """Files mode: the mapping table on a lab file's labels; using it judges the markers by that file."""
        from handcal.app.label_map_dialog import open_file_label_map
        dlg, error = open_file_label_map(self.controller, path, self, lambda err: self._file_checked(err))
        if error:
            set_state_label(self.support, error, "bad")
        self.label_dialog = dlg
        return dlg

    def _file_checked(self, error):
        if error:
            set_state_label(self.support, error, "bad")
        self.poll()
        self.refresh_complete()

    def show_support(self) -> None:
        """What the markers allow for the chosen method (MarkerSupport), the consent tick for a reduced
        calibration; in files mode the button that checks a lab file."""
        c = self.controller
        s = c.marker_check.support()
        files = c.devices.files_mode
        self.check_btn.setVisible(files)
        if s is None:
            text = ("Check a lab file's labels first (a short export from the lab's tracker with the markers on): "
                    "they say what can be computed, before anything is recorded." if files else "")
            state, detail, reduced = "warn", "", False
        else:
            where = f"{c.marker_check.checked_file}: " if files and c.marker_check.checked_file else ""
            text = where + s.headline()
            state = {"full": "ok", "reduced": "warn"}.get(s.level, "bad")
            reduced = s.level == "reduced"
            detail = "; ".join(s.digit_lines()) + "." if reduced else ""
            if s.level == "none":
                text += (" Map the labels (Devices page), or place the missing markers." if not files else
                         " Map its labels, or check a file that has those markers.")
        if self.support.text() != text:
            set_state_label(self.support, text, state)
        self.support.setVisible(bool(text))
        if self.support_detail.text() != detail:
            self.support_detail.setText(detail)
        self.support_detail.setVisible(bool(detail))
        self.agree.setVisible(reduced)
        if reduced:
            self.agree.setText(f"Go on with this reduced calibration ({len(s.computable)} of "
                               f"{len(s.computable) + len(s.lost)} angles; the others stay empty)")
        want = reduced and c.marker_check.reduced_accepted
        if self.agree.isChecked() != want:
            self.agree.blockSignals(True)
            self.agree.setChecked(want)
            self.agree.blockSignals(False)

    def on_enter(self):
        self.full.setChecked(self.controller.marker_set == "reference")
        self.reduced.setChecked(self.controller.marker_set != "reference")
        self.controller.devices.set_movement("static")
        side = self.controller.sessions.subject.side if self.controller.sessions.subject else "right"
        self.picture.set_args(side=side)
        self.poll()

    def poll(self):
        c = self.controller
        self.show_support()
        files = c.devices.files_mode
        self.files_note.setVisible(files)
        self.view.setVisible(not files)
        sub = SUBTITLE_FILES if files else SUBTITLE
        if self.subTitle() != sub:
            self.setSubTitle(sub)
        if files:
            self.picture.set_args(marker_colors={lab: NEUTRAL for lab in c.required_markers()})
            set_state_label(self.status, f"{len(c.expected_markers())} markers to place (no live check).", "ok")
            return
        seen = c.markers_seen()
        self.picture.set_args(marker_colors={lab: (SEEN if ok else MISSING) for lab, ok in seen.items()})
        missing = [lab for lab, ok in seen.items() if not ok]
        if c.devices.tracker is None:
            set_state_label(self.status, "No tracker: go back and choose one.", "bad")
        elif missing:
            set_state_label(self.status, f"Not seen ({len(missing)}): {', '.join(missing)}", "bad")
        else:
            set_state_label(self.status, f"All {len(seen)} markers seen.", "ok")
        if c.devices.tracker is None:
            return
        _, pts = c.devices.tracker.buffer.latest(1)
        if pts.shape[0] == 0:
            return
        labels = c.devices.tracker.names
        xy = project_2d(pts[0], labels, c.sessions.subject.side if c.sessions.subject else "right")
        need = set(c.required_markers())
        ok = np.isfinite(xy).all(axis=1)
        spots = [{"pos": xy[i], "brush": pg.mkBrush(SEEN if labels[i] in need else NEUTRAL)}
                 for i in range(len(labels)) if ok[i]]
        self.scatter.setData(spots)
        if ok.any():
            lo, hi = np.nanmin(xy[ok], axis=0), np.nanmax(xy[ok], axis=0)
            pad = 0.12 * max(float((hi - lo).max()), 50.0)
            self.view.setRange(xRange=(lo[0] - pad, hi[0] + 2 * pad), yRange=(lo[1] - pad, hi[1] + pad), padding=0)
        for i, lab in enumerate(labels):
            item = self.texts.get(lab)
            if item is None:
                item = pg.TextItem(lab, color=(40, 40, 40), anchor=(-0.15, 0.5))
                self.view.addItem(item)
                self.texts[lab] = item
            item.setVisible(bool(ok[i]))
            if ok[i]:
                item.setPos(float(xy[i, 0]), float(xy[i, 1]))
        self._spread_view_labels(labels, xy, ok)

    # the label beside each dot, on whichever side is free (anchor: (x, y) of the text box at the dot)
    _ANCHORS = ((-0.3, 0.5), (1.3, 0.5), (0.5, 1.15), (0.5, -0.15), (-0.2, 1.1), (-0.2, -0.1), (1.2, 1.1),
                (1.2, -0.1), (-0.3, 1.7), (-0.3, -0.7), (1.3, 1.7), (1.3, -0.7), (0.5, 2.2), (0.5, -1.2))

    def _spread_view_labels(self, labels, xy, ok):
        """Each tracker label on the first side of its dot where it overlaps no other label and no dot
        (in pixels: the view's scale changes with the window)."""
        vb = self.view.getViewBox()
        dot = 9.0                                              # half the scatter's symbol, px, and a margin
        px = {lab: vb.mapViewToScene(QtCore.QPointF(float(xy[i, 0]), float(xy[i, 1])))
              for i, lab in enumerate(labels) if ok[i]}
        dots = [QtCore.QRectF(p.x() - dot, p.y() - dot, 2 * dot, 2 * dot) for p in px.values()]
        placed = []
        for lab, p in px.items():
            item = self.texts[lab]
            br = item.textItem.boundingRect()
            w, h = br.width(), br.height()
            best, best_cost = None, None
            for ax, ay in self._ANCHORS:
                box = QtCore.QRectF(p.x() - ax * w, p.y() - ay * h, w, h).adjusted(3, 3, -3, -3)
                cost = sum(_overlap(box, o) for o in placed) + sum(_overlap(box, d) for d in dots)
                if best_cost is None or cost < best_cost:
                    best, best_cost = (ax, ay, box), cost
                if cost == 0:
                    break
            item.setAnchor(best[:2])
            placed.append(best[2])

    def view_label_rects(self) -> dict:
        """{label: its text's rectangle in the tracker view's scene (px)} of the visible labels (tests)."""
        return {lab: t.textItem.mapRectToScene(t.textItem.boundingRect()).adjusted(3, 3, -3, -3)
                for lab, t in self.texts.items() if t.isVisible()}

    def _picture_layout(self):
        kw = self.picture.kw
        return marker_label_layout(QtCore.QRectF(self.picture.rect()), kw.get("side", "right"),
                                   kw.get("marker_colors") or {})

    def picture_label_rects(self) -> dict:
        """{label: the rectangle its text takes in the hand picture (px)} (tests)."""
        return self._picture_layout()[2]

    def picture_marker_rects(self) -> dict:
        """{label: the square around its dot in the hand picture (px)} (tests)."""
        return {lab: QtCore.QRectF(c.x() - r, c.y() - r, 2 * r, 2 * r)
                for lab, (c, r) in self._picture_layout()[1].items()}

    def isComplete(self) -> bool:
        c = self.controller
        return c.marker_check.ready() and (c.devices.files_mode or c.all_markers_seen())
