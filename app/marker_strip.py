"""`MarkerStrip`: one thin row of chips, one per marker the take needs, green while the tracker sees it and
red while it is missing (as the vendors' live views show), with the count seen.

    strip = MarkerStrip()
    strip.set_seen({"CAP": True, "MCP2": False, ...})     # e.g. controller.markers_seen(0.25)

Cheap on the live path: `set_seen` compares the new state with the shown one and repaints only when a
marker changed (a dict of ~21 booleans per poll; nothing per frame); the paint is ~21 rectangles and texts.
`benchmarks/marker_strip.py` measures it.
"""
from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from handcal.app.drawings import MISSING, SEEN

HEIGHT_PX = 20


class MarkerStrip(QtWidgets.QWidget):
    def __init__(self, parent=None):
        super().__init__(parent)
        self.seen: dict[str, bool] = {}
        self.setFixedHeight(HEIGHT_PX)
        self.setSizePolicy(QtWidgets.QSizePolicy.Ignored, QtWidgets.QSizePolicy.Fixed)   # never widens the page
        self.repaints = 0                     # how often a change was painted (tests, the benchmark)

    def set_seen(self, seen: dict) -> bool:
        """Show {label: seen now}; repaints only if something changed. True if it changed."""
        seen = {str(k): bool(v) for k, v in seen.items()}
        if seen == self.seen:
            return False
        self.seen = seen
        missing = [k for k, v in seen.items() if not v]
        self.setToolTip("Missing now: " + ", ".join(missing) if missing else "Every marker seen")
        self.repaints += 1
        self.update()
        return True

    def summary(self) -> str:
        """'19 of 21 markers seen' ('' before any)."""
        n = len(self.seen)
        return f"{sum(self.seen.values())} of {n} markers seen" if n else ""

    def minimumSizeHint(self):
        return QtCore.QSize(10, HEIGHT_PX)

    def paintEvent(self, event):
        p = QtGui.QPainter(self)
        r = self.rect()
        p.fillRect(r, self.palette().window())
        if not self.seen:
            p.end()
            return
        font = p.font()
        font.setPointSizeF(max(6.5, font.pointSizeF() * 0.8))
        p.setFont(font)
        fm = QtGui.QFontMetrics(font)
        head = f"{sum(self.seen.values())}/{len(self.seen)} seen:"
        head_w = fm.horizontalAdvance(head) + 6
        p.setPen(QtGui.QColor(40, 40, 40))
        p.drawText(QtCore.QRect(0, 0, head_w, r.height()), QtCore.Qt.AlignVCenter | QtCore.Qt.AlignLeft, head)
        n = len(self.seen)
        w = max(1.0, (r.width() - head_w) / n)
        widest = max(fm.horizontalAdvance(label) for label in self.seen)
        small = QtGui.QFont(font)                   # the chips' text shrinks to fit a narrow window
        size = font.pointSizeF()
        while widest > w - 3 and size > 5.0:
            size -= 0.5
            small.setPointSizeF(size)
            widest = max(QtGui.QFontMetrics(small).horizontalAdvance(label) for label in self.seen)
        p.setFont(small)
        white = QtGui.QColor("white")
        for i, (label, ok) in enumerate(self.seen.items()):
            cell = QtCore.QRectF(head_w + i * w + 1, 2, w - 2, r.height() - 4)
            p.fillRect(cell, SEEN if ok else MISSING)
            p.setPen(white)
            p.drawText(cell, QtCore.Qt.AlignCenter, label)
        p.end()
