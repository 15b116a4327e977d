"""A 2-D drawing of a hand posed by joint angles, for where OpenGL is absent ("Try it live"), and the
per-joint difference bars beside it.

`HandSketch.set_angles({column: degrees})` draws two views of one hand (right-hand conventions of
angles.md, a left hand drawn mirrored):
- from above (dorsal, fingers up): each finger leaves its knuckle at its ab-ad angle, each phalanx drawn
  at its length times the cosine of the flexion up to it (the hand seen from above, so a bent finger
  looks shorter and a fist shows the knuckles only);
- from the side (radial side, fingers to the right): the four fingers' MCP, PIP and DIP flexion as bent
  chains in their digit colours, the thumb's CMC, MCP and IP below them.
Proportions are those of `handcal.app.drawings` (Buchholz, fractions of hand length). A joint whose angle is
unknown (NaN: the glove has no thumb MCP sensor, say) is drawn straight and the rest of that digit pale. The fingers' ab-ad comes from the
spreads between neighbours (what the glove measures), the middle finger along the hand: the same for
the glove and the mocap hand, so the two drawings compare like with like.

`DifferenceBars.set_values({column: degrees})`: one row per joint, a bar of the RMS difference coloured
as the review's verdict (<= 5 deg green, <= 8 amber, beyond red).
"""
from __future__ import annotations

import math

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

from handcal.app.drawings import FAN, HB, HL, MCP, SEG, SKIN, SKIN_EDGE, THUMB_CMC, THUMB_DIR, THUMB_SEG
from handcal.app.live_plots.style import DIGIT_COLOURS

FINGER_DIGIT = {"index": 2, "middle": 3, "ring": 4, "little": 5}
GREEN, AMBER, RED = QtGui.QColor(30, 140, 60), QtGui.QColor(215, 140, 0), QtGui.QColor(190, 30, 30)
GOOD_DEG, FAIR_DEG = 5.0, 8.0          # handcal.calibration.checks.verdict's green and amber RMS limits


def finger_abad(values: dict) -> dict:
    """{finger: ab-ad degrees} from the spreads (index_middle_abad, ...), the middle finger at 0; a finger
    without its spread keeps its own `<finger>_mcp_abad` (NaN if neither)."""
    def v(key):
        x = values.get(key)
        return float(x) if x is not None and np.isfinite(x) else math.nan
    im, mr, rl = v("index_middle_abad"), v("middle_ring_abad"), v("ring_little_abad")
    out = {"middle": 0.0 if np.isfinite(im) or np.isfinite(mr) else v("middle_mcp_abad"),
           "index": im if np.isfinite(im) else v("index_mcp_abad"),
           "ring": -mr if np.isfinite(mr) else v("ring_mcp_abad")}
    out["little"] = out["ring"] - rl if np.isfinite(rl) and np.isfinite(out["ring"]) else v("little_mcp_abad")
    return out


def _deg(values, key) -> float:
    x = values.get(key)
    return float(x) if x is not None and np.isfinite(x) else math.nan


def finger_pose(values: dict) -> dict:
    """{digit name: (ab-ad, [flexions])} degrees, NaN unknown: fingers MCP, PIP, DIP; thumb CMC, MCP, IP
    (its ab-ad: thumb_cmc_abad)."""
    abad = finger_abad(values)
    out = {f: (abad[f], [_deg(values, f"{f}_{j}_fe") for j in ("mcp", "pip", "dip")]) for f in FINGER_DIGIT}
    out["thumb"] = (_deg(values, "thumb_cmc_abad"),
                    [_deg(values, "thumb_cmc_fe"), _deg(values, "thumb_mcp_fe"), _deg(values, "thumb_ip_fe")])
    return out


def _pen(colour, width, dashed=False):
    pen = QtGui.QPen(QtGui.QColor(*colour) if isinstance(colour, tuple) else colour, width,
                     QtCore.Qt.DashLine if dashed else QtCore.Qt.SolidLine, QtCore.Qt.RoundCap, QtCore.Qt.RoundJoin)
    return pen


def _chain(painter, pts, known, colour, width):
    """Segments pts[i] -> pts[i+1]; in the digit's colour while the joints up to it are known, pale and
    thinner after an unknown one (drawn straight there)."""
    pale = QtGui.QColor(*colour) if isinstance(colour, tuple) else QtGui.QColor(colour)
    pale = QtGui.QColor(pale.red(), pale.green(), pale.blue(), 70)
    for i in range(len(pts) - 1):
        ok = all(known[: i + 1])
        painter.setPen(_pen(colour, width) if ok else _pen(pale, 0.6 * width))
        painter.drawLine(pts[i], pts[i + 1])
    painter.setPen(QtCore.Qt.NoPen)
    painter.setBrush(QtGui.QColor(60, 60, 60))
    for p in pts[1:-1]:
        painter.drawEllipse(p, width * 0.28, width * 0.28)


def paint_top_view(painter: QtGui.QPainter, rect: QtCore.QRectF, pose: dict, side: str = "right") -> None:
    """The hand from above, fingers up (a right hand's thumb on the left), posed by `finger_pose(...)`."""
    xs, ys = (-0.02 * HL, 1.02 * HL), (-0.70 * HB, 1.35 * HB)          # distal, radial extents (mm)
    s = min(rect.width() / (ys[1] - ys[0]), rect.height() / (xs[1] - xs[0])) * 0.94
    mirror = -1.0 if side == "right" else 1.0
    cx, cy = rect.center().x(), rect.center().y()
    xm, ym = 0.5 * sum(xs), 0.5 * sum(ys)

    def m(x, y):
        return QtCore.QPointF(cx + mirror * (y - ym) * s, cy - (x - xm) * s)

    palm = [(0.0, -0.44 * HB), (0.30 * HL, -0.47 * HB), (MCP[5][0] * HL, MCP[5][1] * HB - 4),
            (MCP[3][0] * HL + 6, 0.0), (MCP[2][0] * HL, MCP[2][1] * HB + 4), (0.30 * HL, 0.36 * HB),
            (0.16 * HL, 0.52 * HB), (0.0, 0.38 * HB)]
    painter.setPen(_pen(SKIN_EDGE, 2))
    painter.setBrush(SKIN)
    painter.drawPolygon(QtGui.QPolygonF([m(*p) for p in palm]))
    width = max(3.0, 11.0 * s)
    for f, d in FINGER_DIGIT.items():
        abad, flex = pose[f]
        ang = math.radians(FAN[d] + (abad if np.isfinite(abad) else 0.0))
        x, y = MCP[d][0] * HL, MCP[d][1] * HB
        pts, cum = [m(x, y)], 0.0
        for L, q in zip(SEG[d], flex):
            cum += q if np.isfinite(q) else 0.0
            proj = L * HL * math.cos(math.radians(cum))
            x, y = x + proj * math.cos(ang), y + proj * math.sin(ang)
            pts.append(m(x, y))
        _chain(painter, pts, [np.isfinite(abad)] + [np.isfinite(q) for q in flex][:2], DIGIT_COLOURS[f], width)
    abad, flex = pose["thumb"]
    base = math.radians(THUMB_DIR + (abad if np.isfinite(abad) else 0.0))
    x, y = THUMB_CMC[0] * HL, THUMB_CMC[1] * HB
    pts, cum = [m(x, y)], 0.0
    for L, q in zip(THUMB_SEG, flex):
        cum += q if np.isfinite(q) else 0.0
        a = base - math.radians(0.6 * cum)                 # a flexing thumb swings across the palm
        proj = L * HL * max(0.25, math.cos(math.radians(0.5 * cum)))
        x, y = x + proj * math.cos(a), y + proj * math.sin(a)
        pts.append(m(x, y))
    _chain(painter, pts, [np.isfinite(q) for q in flex], DIGIT_COLOURS["thumb"], width)


def paint_side_view(painter: QtGui.QPainter, rect: QtCore.QRectF, pose: dict) -> None:
    """The fingers from the radial side (fingers to the right, back of the hand up): flexion only."""
    # a fixed frame (no zooming with the pose): 0.35 HL above the knuckles for extension, 0.7 HL below
    s = min(rect.width() / (1.12 * HL), rect.height() / (1.05 * HL))
    x0 = rect.center().x() - 0.54 * HL * s
    y0 = rect.top() + 0.35 * HL * s + 0.5 * (rect.height() - 1.05 * HL * s)
    width = max(3.0, 8.0 * s)
    painter.setPen(_pen(SKIN_EDGE, 2))
    painter.setBrush(SKIN)
    painter.drawRoundedRect(QtCore.QRectF(x0, y0 - 9 * s, 0.45 * HL * s, 20 * s), 6 * s, 6 * s)
    for f in ("little", "ring", "middle", "index"):          # the index nearest the viewer, drawn last
        d = FINGER_DIGIT[f]
        x, y, a = x0 + MCP[d][0] * HL * s, y0, 0.0
        pts = [QtCore.QPointF(x, y)]
        flex = pose[f][1]
        for L, q in zip(SEG[d], flex):
            a += math.radians(q) if np.isfinite(q) else 0.0
            x, y = x + L * HL * s * math.cos(a), y + L * HL * s * math.sin(a)
            pts.append(QtCore.QPointF(x, y))
        _chain(painter, pts, [np.isfinite(q) for q in flex], DIGIT_COLOURS[f], width)
    x, y, a = x0 + THUMB_CMC[0] * HL * s, y0 + 14 * s, math.radians(25.0)
    pts = [QtCore.QPointF(x, y)]
    flex = pose["thumb"][1]
    for L, q in zip(THUMB_SEG, flex):
        a += math.radians(q) if np.isfinite(q) else 0.0
        x, y = x + L * HL * s * math.cos(a), y + L * HL * s * math.sin(a)
        pts.append(QtCore.QPointF(x, y))
    _chain(painter, pts, [np.isfinite(q) for q in flex], DIGIT_COLOURS["thumb"], width)


class HandSketch(QtWidgets.QWidget):
    """One hand, from above and from the side, posed by `set_angles({column: degrees})`."""

    def __init__(self, title: str, side: str = "right", parent=None):
        super().__init__(parent)
        self.title = title
        self.side = side
        self.angles: dict = {}
        self.note = ""
        self.last_layout: dict = {}                     # layout_rects of the last paint (tests read it)
        self.setMinimumSize(150, 260)
        self.setSizePolicy(QtWidgets.QSizePolicy.Expanding, QtWidgets.QSizePolicy.Expanding)

    def set_angles(self, angles: dict, note: str = "") -> None:
        self.angles = dict(angles)
        self.note = note
        self.update()

    def paintEvent(self, event):
        p = QtGui.QPainter(self)
        p.setRenderHint(QtGui.QPainter.Antialiasing, True)
        r = QtCore.QRectF(self.rect())
        p.fillRect(r, QtGui.QColor("white"))
        font = p.font()
        font.setBold(True)
        p.setFont(font)
        fm = QtGui.QFontMetricsF(font)
        p.setPen(QtGui.QColor(40, 40, 40))
        p.drawText(QtCore.QPointF(r.left() + 8, r.top() + fm.ascent() + 4), self.title)
        top = r.top() + fm.height() + 8
        if not self.angles:
            font.setBold(False)
            p.setFont(font)
            p.setPen(QtGui.QColor(120, 120, 120))
            p.drawText(QtCore.QRectF(r.left() + 8, top, r.width() - 16, r.height() - top),
                       QtCore.Qt.AlignCenter | QtCore.Qt.TextWordWrap, self.note or "no angles yet")
            p.end()
            return
        pose = finger_pose(self.angles)
        font.setBold(False)
        small = QtGui.QFontMetricsF(font)
        self.last_layout = lay = self.layout_rects(r, top, small)
        paint_top_view(p, lay["top view"], pose, self.side)
        p.setPen(_pen((215, 215, 215), 1))
        rule = lay["from the thumb's side"].top() - 2
        p.drawLine(QtCore.QPointF(r.left() + 8, rule), QtCore.QPointF(r.right() - 8, rule))
        paint_side_view(p, lay["side view"], pose)
        p.setFont(font)
        p.setPen(QtGui.QColor(120, 120, 120))
        for text in ("from above", "from the thumb's side"):
            p.drawText(lay[text], QtCore.Qt.AlignRight | QtCore.Qt.AlignTop, text)
        p.end()

    @staticmethod
    def layout_rects(r: QtCore.QRectF, top: float, small: QtGui.QFontMetricsF) -> dict:
        """Where each part goes below the title (`top`, px): the captions "from above" and "from the thumb's
        side", each on its own line at the right, and under each the view it names ("top view", "side view"),
        so a caption never lies over the hand."""
        h, line = r.bottom() - top, small.height()

        def caption(text, y):
            w = small.horizontalAdvance(text)
            return QtCore.QRectF(r.right() - 8 - w, y, w, line)
        side_top = top + 0.57 * h
        return {"from above": caption("from above", top),
                "top view": QtCore.QRectF(r.left(), top + line, r.width(), side_top - top - line),
                "from the thumb's side": caption("from the thumb's side", side_top + 2),
                "side view": QtCore.QRectF(r.left() + 6, side_top + 2 + line, r.width() - 12,
                                           r.bottom() - side_top - 2 - line)}


class DifferenceBars(QtWidgets.QWidget):
    """Per joint: name, a bar of |difference| (0-15 deg), the value; `set_values({column: deg})`."""

    SCALE_DEG = 15.0

    def __init__(self, parent=None):
        super().__init__(parent)
        self.values: dict = {}
        self.order: tuple = ()
        self.setMinimumWidth(220)

    def set_values(self, values: dict, order=None) -> None:
        self.values = dict(values)
        order = tuple(order) if order is not None else tuple(values)
        if order != self.order:
            self.order = order
            self.setMinimumHeight(int(QtGui.QFontMetricsF(self.font()).height() + 1) * max(1, len(order)) + 8)
            self.updateGeometry()
        self.update()

    def _row_h(self) -> float:
        """Row height: the font's plus a little, less if the widget got less room (never drawn outside it)."""
        want = QtGui.QFontMetricsF(self.font()).height() + 6
        return min(want, (self.height() - 8) / max(1, len(self.order)))

    def sizeHint(self):
        return QtCore.QSize(300, int(QtGui.QFontMetricsF(self.font()).height() + 6) * max(1, len(self.order)) + 8)

    def paintEvent(self, event):
        from handcal.calibration.vocabulary import angle_short
        p = QtGui.QPainter(self)
        p.setRenderHint(QtGui.QPainter.Antialiasing, True)
        r = QtCore.QRectF(self.rect())
        p.fillRect(r, QtGui.QColor("white"))
        fm = QtGui.QFontMetricsF(self.font())
        rh = self._row_h()
        names = [angle_short(c) for c in self.order]
        label_w = max([fm.horizontalAdvance(n) for n in names] + [40]) + 10
        value_w = fm.horizontalAdvance("88.8\u00b0") + 8
        bar_w = max(20.0, r.width() - label_w - value_w - 8)
        for i, (col, name) in enumerate(zip(self.order, names)):
            y = r.top() + 4 + i * rh
            v = self.values.get(col, math.nan)
            p.setPen(QtGui.QColor(50, 50, 50))
            p.drawText(QtCore.QRectF(r.left() + 4, y, label_w, rh), QtCore.Qt.AlignVCenter, name)
            pad = min(3.0, 0.15 * rh)
            p.fillRect(QtCore.QRectF(r.left() + label_w, y + pad, bar_w, rh - 2 * pad), QtGui.QColor(238, 238, 238))
            if np.isfinite(v):
                colour = GREEN if v <= GOOD_DEG else AMBER if v <= FAIR_DEG else RED
                p.fillRect(QtCore.QRectF(r.left() + label_w, y + pad, bar_w * min(1.0, abs(v) / self.SCALE_DEG),
                                         rh - 2 * pad), colour)
                text = f"{v:.1f}\u00b0"
            else:
                text = "\u2013"
            p.setPen(QtGui.QColor(50, 50, 50))
            p.drawText(QtCore.QRectF(r.left() + label_w + bar_w + 6, y, value_w, rh), QtCore.Qt.AlignVCenter, text)
        p.setPen(_pen((170, 170, 170), 1, True))
        for lim in (GOOD_DEG, FAIR_DEG):
            x = r.left() + label_w + bar_w * lim / self.SCALE_DEG
            p.drawLine(QtCore.QPointF(x, r.top() + 2), QtCore.QPointF(x, r.top() + 4 + len(self.order) * rh))
        p.end()
