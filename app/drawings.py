"""Pictures drawn with QPainter: the hand with its markers, how to measure it, each movement.

Geometry: the Buchholz proportions of `docs/references.md` (joint centres as fractions of
hand length HL and breadth HB), in the hand frame (x distal, y radial), drawn as a dorsal view with
the fingers up (a right hand's thumb on the left). `app/make_images.py` renders these to PNG files
in `assets/images/`; the wizard paints them live (the marker picture colours seen / missing).
"""
from __future__ import annotations

import math

from PySide6 import QtCore, QtGui

HL, HB = 190.0, 85.0
MCP = {2: (0.447, 0.251), 3: (0.446, 0.0), 4: (0.409, -0.206), 5: (0.368, -0.402)}
SEG = {2: (0.245, 0.143, 0.097), 3: (0.266, 0.170, 0.108), 4: (0.244, 0.165, 0.107), 5: (0.204, 0.117, 0.093)}
FAN = {2: 5.0, 3: 0.0, 4: -5.0, 5: -11.0}          # degrees, fingers touching
THUMB_CMC, THUMB_SEG, THUMB_DIR = (0.073, 0.196), (0.251, 0.196, 0.158), 52.0

SKIN = QtGui.QColor(246, 222, 200)
SKIN_EDGE = QtGui.QColor(170, 130, 105)
SEEN = QtGui.QColor(30, 150, 60)
MISSING = QtGui.QColor(210, 40, 40)
NEUTRAL = QtGui.QColor(40, 90, 190)
ACCENT = QtGui.QColor(230, 120, 0)


def hand_layout(spread: float = 0.0, thumb_dir: float = THUMB_DIR):
    """{'chains': {digit: [(x, y) joint points]}, 'markers': {label: (x, y)}} in mm, hand frame.

    spread: extra ab-ad in degrees (fingers fan out from the middle finger)."""
    chains, markers = {}, {"CAP": (0.20 * HL, 0.02 * HB)}
    for d in (2, 3, 4, 5):
        x, y = MCP[d][0] * HL, MCP[d][1] * HB
        ang = math.radians(FAN[d] + spread * (3 - d) * (1.0 if d != 3 else 0.0))
        pts = [(x, y)]
        for L in SEG[d]:
            x, y = x + L * HL * math.cos(ang), y + L * HL * math.sin(ang)
            pts.append((x, y))
        chains[d] = pts
        for lab, p in zip(("MCP", "PIP", "DIP"), pts[:3]):
            markers[f"{lab}{d}"] = p
        tip = pts[3]
        markers[f"TIP{d}"] = (tip[0] - 0.3 * SEG[d][2] * HL * math.cos(ang), tip[1] - 0.3 * SEG[d][2] * HL * math.sin(ang))
    x, y = THUMB_CMC[0] * HL, THUMB_CMC[1] * HB
    ang = math.radians(thumb_dir)
    pts = [(x, y)]
    for i, L in enumerate(THUMB_SEG):
        a = ang - math.radians(8 * i)
        x, y = x + L * HL * math.cos(a), y + L * HL * math.sin(a)
        pts.append((x, y))
    chains[1] = pts
    for lab, p in zip(("CMC1", "MCP1", "IP1"), pts[:3]):
        markers[lab] = p
    a = ang - math.radians(16)
    markers["TIP1"] = (pts[3][0] - 0.3 * THUMB_SEG[2] * HL * math.cos(a), pts[3][1] - 0.3 * THUMB_SEG[2] * HL * math.sin(a))
    return {"chains": chains, "markers": markers}


class _Mapper:
    """Hand frame (mm) -> widget pixels, fitted into rect; mirrored for a left hand."""

    def __init__(self, rect: QtCore.QRectF, side: str = "right", margin: float = 0.06):
        xs = (-0.02 * HL, 1.02 * HL)                  # distal extent
        ys = (-0.80 * HB, 1.25 * HB)                  # radial extent (thumb side)
        w, h = rect.width() * (1 - 2 * margin), rect.height() * (1 - 2 * margin)
        self.s = min(w / (ys[1] - ys[0]), h / (xs[1] - xs[0]))
        self.cx = rect.center().x()
        self.cy = rect.center().y()
        self.ymid = 0.5 * (ys[0] + ys[1])
        self.xmid = 0.5 * (xs[0] + xs[1])
        self.mirror = -1.0 if side == "right" else 1.0

    def __call__(self, p) -> QtCore.QPointF:
        x, y = p
        return QtCore.QPointF(self.cx + self.mirror * (y - self.ymid) * self.s, self.cy - (x - self.xmid) * self.s)


def _capsule(painter, m, pts, width_mm):
    path = QtGui.QPainterPath(m(pts[0]))
    for p in pts[1:]:
        path.lineTo(m(p))
    pen = QtGui.QPen(SKIN_EDGE, width_mm * m.s + 3, QtCore.Qt.SolidLine, QtCore.Qt.RoundCap, QtCore.Qt.RoundJoin)
    painter.strokePath(path, pen)
    pen = QtGui.QPen(SKIN, width_mm * m.s, QtCore.Qt.SolidLine, QtCore.Qt.RoundCap, QtCore.Qt.RoundJoin)
    painter.strokePath(path, pen)


def paint_hand(painter: QtGui.QPainter, rect, side: str = "right", marker_colors: dict | None = None,
               labels: bool = True, spread: float = 0.0, thumb_dir: float = THUMB_DIR,
               highlight: tuple = (), ghost: bool = False):
    """A dorsal hand outline; marker_colors {label: QColor} draws those markers (None: none)."""
    rect = QtCore.QRectF(rect)
    m = _Mapper(rect, side)
    lay = hand_layout(spread, thumb_dir)
    painter.save()
    painter.setRenderHint(QtGui.QPainter.Antialiasing, True)
    if ghost:
        painter.setOpacity(0.35)
    palm = [(0.0, -0.44 * HB), (0.30 * HL, -0.47 * HB), (MCP[5][0] * HL, MCP[5][1] * HB - 4),
            (MCP[4][0] * HL + 6, MCP[4][1] * HB), (MCP[3][0] * HL + 8, 0.0), (MCP[2][0] * HL + 6, MCP[2][1] * HB + 3),
            (0.30 * HL, 0.36 * HB), (0.16 * HL, 0.52 * HB), (0.02 * HL, 0.40 * HB), (0.0, 0.38 * HB)]
    poly = QtGui.QPolygonF([m(p) for p in palm])
    painter.setPen(QtGui.QPen(SKIN_EDGE, 3, QtCore.Qt.SolidLine, QtCore.Qt.RoundCap, QtCore.Qt.RoundJoin))
    painter.setBrush(SKIN)
    painter.drawPolygon(poly)
    for d, pts in lay["chains"].items():
        if d == 1:                                   # the thumb leaves the palm a third along its metacarpal
            (x0, y0), (x1, y1) = pts[0], pts[1]
            pts = [(x0 + 0.4 * (x1 - x0), y0 + 0.4 * (y1 - y0))] + pts[1:]
        _capsule(painter, m, pts, 19.0 if d in (2, 3, 4) else (17.0 if d == 5 else 21.0))
    painter.setBrush(SKIN)
    painter.setPen(QtCore.Qt.NoPen)
    painter.drawPolygon(QtGui.QPolygonF([m(p) for p in palm[1:-1]]))
    painter.setPen(QtGui.QPen(SKIN_EDGE, 1.5, QtCore.Qt.DashLine))
    painter.drawLine(m((0.0, -0.50 * HB)), m((0.0, 0.46 * HB)))          # distal wrist crease
    if highlight:
        pen = QtGui.QPen(ACCENT, max(2.0, 0.012 * rect.height()))
        painter.setPen(pen)
        painter.setBrush(QtCore.Qt.NoBrush)
        r = 9.0 * m.s
        for lab in highlight:
            if lab in lay["markers"]:
                painter.drawEllipse(m(lay["markers"][lab]), r, r)
    painter.setOpacity(1.0)
    if marker_colors:
        font, dots, places = marker_label_layout(rect, side, marker_colors, spread, thumb_dir, labels)
        painter.setFont(font)
        fm = QtGui.QFontMetricsF(font)
        for lab, col in marker_colors.items():
            if lab not in dots:
                continue
            c, r = dots[lab]
            painter.setPen(QtGui.QPen(QtCore.Qt.white, 1.5))
            painter.setBrush(QtGui.QColor(col))
            painter.drawEllipse(c, r, r)
            if lab in places:
                box = places[lab]
                painter.setPen(QtGui.QColor(col).darker(140))
                painter.drawText(QtCore.QPointF(box.left(), box.top() + fm.ascent()), lab)
    painter.restore()


_THUMB_LABELS = ("MCP1", "CMC1", "IP1", "TIP1")
_DORSUM_LABELS = ("MCP2", "MCP3", "MCP4", "MCP5", "CAP")
MIN_LABEL_PX = 7
LABEL_GAP_PX = 4            # the least space between two labels side by side


def marker_label_layout(rect, side: str = "right", marker_colors=None, spread: float = 0.0,
                        thumb_dir: float = THUMB_DIR, labels: bool = True):
    """Where paint_hand draws each marker and its label: (font, {label: (centre QPointF, radius px)},
    {label: label QRectF}). Each label goes to the first of its candidate places (its usual side first,
    then the others around the dot) that overlaps no other label, no marker and stays inside rect; when
    some label finds no such place the font shrinks (down to MIN_LABEL_PX) and all are placed again."""
    rect = QtCore.QRectF(rect)
    m = _Mapper(rect, side)
    lay = hand_layout(spread, thumb_dir)
    r = max(3.0, 4.2 * m.s)
    dots = {lab: (m(lay["markers"][lab]), r) for lab in (marker_colors or {}) if lab in lay["markers"]}
    size = int(max(9, min(16, 7.5 * m.s)))
    font = QtGui.QFont()
    font.setBold(True)
    if not labels:
        font.setPixelSize(size)
        return font, dots, {}
    dot_rects = {lab: QtCore.QRectF(c.x() - r - 1, c.y() - r - 1, 2 * r + 2, 2 * r + 2) for lab, (c, _) in dots.items()}
    while True:
        font.setPixelSize(size)
        places, ok = _place_labels(QtGui.QFontMetricsF(font), dots, dot_rects, rect, side)
        if ok or size <= MIN_LABEL_PX:
            return font, dots, places
        size -= 1


def _place_labels(fm, dots, dot_rects, bounds, side):
    placed, all_free = {}, True
    for lab, (c, r) in dots.items():
        w, h = fm.horizontalAdvance(lab), fm.height()
        gap = 2.0
        right = QtCore.QRectF(c.x() + r + gap, c.y() - h / 2, w, h)
        left = QtCore.QRectF(c.x() - r - gap - w, c.y() - h / 2, w, h)
        below = QtCore.QRectF(c.x() - w / 2, c.y() + r + 1, w, h)
        above = QtCore.QRectF(c.x() - w / 2, c.y() - r - 1 - h, w, h)
        corners = [QtCore.QRectF(c.x() + dx * (r + gap) + (0 if dx > 0 else -w),
                                 c.y() + dy * (r + 1) + (0 if dy > 0 else -h), w, h)
                   for dx, dy in ((1, -1), (1, 1), (-1, -1), (-1, 1))]
        outward = left if side == "right" else right             # the thumb's outer side
        inward = right if side == "right" else left
        if lab in _THUMB_LABELS:
            order = [outward, above, below, inward]
        elif lab in _DORSUM_LABELS:
            order = [below, above, inward, outward]
        else:
            order = [inward, outward, above, below]
        order += corners
        best, best_cost = None, None
        for box in order:
            spaced = box.adjusted(-LABEL_GAP_PX, -1, LABEL_GAP_PX, 1)          # "MCP2 MCP3", never "MCP2MCP3"
            cost = sum(_area(spaced, o) for o in placed.values()) + \
                sum(_area(box, d) for k, d in dot_rects.items()) + \
                (0.0 if bounds.contains(box) else 1e-3 + w * h - _area(box, bounds))
            if best_cost is None or cost < best_cost:
                best, best_cost = box, cost
            if cost == 0.0:
                break
        all_free &= best_cost == 0.0
        placed[lab] = best
    return placed, all_free


def _area(a: QtCore.QRectF, b: QtCore.QRectF) -> float:
    i = a.intersected(b)
    return max(i.width(), 0.0) * max(i.height(), 0.0) if a.intersects(b) else 0.0


def _arrow(painter, a: QtCore.QPointF, b: QtCore.QPointF, color=ACCENT, width=3.0, both=True):
    painter.setPen(QtGui.QPen(color, width, QtCore.Qt.SolidLine, QtCore.Qt.RoundCap))
    painter.drawLine(a, b)
    ang = math.atan2(b.y() - a.y(), b.x() - a.x())
    size = 4 * width + 4

    def head(tip, theta):
        p1 = QtCore.QPointF(tip.x() - size * math.cos(theta - 0.4), tip.y() - size * math.sin(theta - 0.4))
        p2 = QtCore.QPointF(tip.x() - size * math.cos(theta + 0.4), tip.y() - size * math.sin(theta + 0.4))
        painter.setBrush(color)
        painter.drawPolygon(QtGui.QPolygonF([tip, p1, p2]))
    head(b, ang)
    if both:
        head(a, ang + math.pi)


def paint_measure_length(painter: QtGui.QPainter, rect, side: str = "right"):
    """Hand length: distal wrist crease to the tip of the middle finger."""
    rect = QtCore.QRectF(rect)
    paint_hand(painter, rect, side)
    m = _Mapper(rect, side)
    lay = hand_layout()
    painter.save()
    painter.setRenderHint(QtGui.QPainter.Antialiasing, True)
    tip = lay["chains"][3][-1]
    off = -0.78 * HB
    a, b = m((0.0, off)), m((tip[0] + 2, off))
    _arrow(painter, a, b, width=max(2.0, rect.height() / 120))
    painter.setPen(QtGui.QPen(ACCENT, 1.5, QtCore.Qt.DashLine))
    painter.drawLine(m((0.0, 0.45 * HB)), m((0.0, off - 4)))
    painter.drawLine(m((tip[0] + 2, 0.0)), m((tip[0] + 2, off - 4)))
    painter.restore()


def paint_measure_width(painter: QtGui.QPainter, rect, side: str = "right"):
    """Palm width: across the palm at the MCP joints, fingers together."""
    rect = QtCore.QRectF(rect)
    paint_hand(painter, rect, side)
    m = _Mapper(rect, side)
    painter.save()
    painter.setRenderHint(QtGui.QPainter.Antialiasing, True)
    x = 0.40 * HL
    _arrow(painter, m((x, MCP[5][1] * HB - 10)), m((x, MCP[2][1] * HB + 11)), width=max(2.0, rect.height() / 120))
    painter.restore()


FINGER_MM = (45.0, 27.0, 19.0)     # the side views' phalanges (proximal, middle, distal), in drawing units
FINGER_W, PALM_L, PALM_T = 15.0, 62.0, 24.0     # a finger's thickness, the palm's length and thickness (units)
_SIDE = {   # kind: (the finger's resting pose, its moved pose: MCP, PIP, DIP flexion in deg), arc about which joint
    "mcp_fe": ((0, 0, 0), (70, 0, 0), 0), "pip_dip_fe": ((45, 0, 0), (45, 85, 55), 1),
    "flexion": ((0, 0, 0), (70, 90, 50), 0), "fist": (None, (80, 100, 60), None),
    "grasp_cylinder": (None, (45, 55, 35), None)}
_ARC = {0: 55.0, 1: 40.0}          # the arc's radius about the MCP (0) or the PIP (1), units


def _finger_points(origin, scale: float, angles_deg) -> list:
    """The joint points (QPointF) of a side-view finger from `origin` (pointing right), flexed by angles (deg)."""
    x, y, a = origin.x(), origin.y(), 0.0
    pts = [QtCore.QPointF(x, y)]
    for L, q in zip(FINGER_MM, angles_deg):
        a += math.radians(q)
        x, y = x + L * scale * math.cos(a), y + L * scale * math.sin(a)
        pts.append(QtCore.QPointF(x, y))
    return pts


def _side_finger(painter, origin: QtCore.QPointF, scale: float, angles_deg, color, width):
    """A finger from the side: 3 segments from `origin` (pointing right), flexed by angles (deg)."""
    pts = _finger_points(origin, scale, angles_deg)
    path = QtGui.QPainterPath(pts[0])
    for p in pts[1:]:
        path.lineTo(p)
    painter.strokePath(path, QtGui.QPen(color, width, QtCore.Qt.SolidLine, QtCore.Qt.RoundCap, QtCore.Qt.RoundJoin))
    return pts


def _side_view_bounds(kind: str) -> QtCore.QRectF:
    """What a side view of `kind` covers, in drawing units about the MCP (scale 1): palm, fingers, arc, cylinder."""
    base, bent, about = _SIDE[kind]
    o = QtCore.QPointF(0.0, 0.0)
    box = QtCore.QRectF(-PALM_L, -FINGER_W / 2, PALM_L + 2, PALM_T)
    for pose in (base, bent):
        if pose is not None:
            for p in _finger_points(o, 1.0, pose):
                box = box.united(QtCore.QRectF(p.x() - FINGER_W / 2, p.y() - FINGER_W / 2, FINGER_W, FINGER_W))
    if about is not None:
        c, r = _finger_points(o, 1.0, base)[about], _ARC[about]
        for t in (math.radians(d) for d in range(10, 71, 10)):
            box = box.united(QtCore.QRectF(c.x() + r * math.cos(t) - 2, c.y() + r * math.sin(t) - 2, 4, 4))
    if kind == "grasp_cylinder":
        box = box.united(QtCore.QRectF(28 - 24, 26 - 24, 48, 48))
    return box


def paint_movement(painter: QtGui.QPainter, rect, kind: str, side: str = "right"):
    """What the subject does in a trial of `kind` (static, mcp_fe, ..., flexion); the side views (a finger's
    movement, the held poses) fitted whole, palm included, into rect."""
    rect = QtCore.QRectF(rect)
    painter.save()
    painter.setRenderHint(QtGui.QPainter.Antialiasing, True)
    if kind in _SIDE:
        base, bent, about = _SIDE[kind]
        box = _side_view_bounds(kind)
        pad = 4.0 + 0.04 * min(rect.width(), rect.height())      # the pens' widths and a margin
        scale = min((rect.width() - 2 * pad) / box.width(), (rect.height() - 2 * pad) / box.height())
        o = rect.center() - box.center() * scale                 # the MCP: the drawing centred in rect
        w = FINGER_W * scale
        painter.setPen(QtGui.QPen(SKIN_EDGE, 2))
        painter.setBrush(SKIN)
        painter.drawRoundedRect(QtCore.QRectF(o.x() - PALM_L * scale, o.y() - w / 2, (PALM_L + 2) * scale,
                                              PALM_T * scale), w / 2, w / 2)
        if kind == "grasp_cylinder":               # the bottle, end on
            painter.setPen(QtGui.QPen(ACCENT, 3))
            painter.setBrush(QtCore.Qt.NoBrush)
            painter.drawEllipse(QtCore.QPointF(o.x() + 28 * scale, o.y() + 26 * scale), 22 * scale, 22 * scale)
        if base is not None:
            _side_finger(painter, o, scale, base, SKIN_EDGE.lighter(150), w)
        _side_finger(painter, o, scale, bent, SKIN_EDGE, w)
        _side_finger(painter, o, scale, bent, SKIN, max(w - 4, 1.0))
        if about is not None:
            painter.setPen(QtGui.QPen(ACCENT, 3))
            painter.setBrush(QtCore.Qt.NoBrush)
            c, r = _finger_points(o, scale, base)[about], _ARC[about] * scale
            painter.drawArc(QtCore.QRectF(c.x() - r, c.y() - r, 2 * r, 2 * r), -10 * 16, -60 * 16)
    elif kind in ("abad", "static", "thumb_circumduction", "thumb_mcp_ip_fe"):
        if kind == "abad":
            paint_hand(painter, rect, side, spread=12.0, thumb_dir=THUMB_DIR + 15, ghost=True)
            paint_hand(painter, rect, side, spread=0.0, thumb_dir=THUMB_DIR - 25)
        elif kind == "static":
            paint_hand(painter, rect, side)
        else:
            paint_hand(painter, rect, side, highlight=("CMC1",) if kind == "thumb_circumduction" else ("MCP1", "IP1"))
        if kind == "thumb_circumduction":
            m = _Mapper(rect, side)
            lay = hand_layout()
            c = m(lay["chains"][1][-1])
            r = 0.08 * rect.height()
            painter.setPen(QtGui.QPen(ACCENT, 3))
            painter.setBrush(QtCore.Qt.NoBrush)
            painter.drawArc(QtCore.QRectF(c.x() - r, c.y() - r, 2 * r, 2 * r), 30 * 16, 300 * 16)
    painter.restore()


def render_png(path, painter_fn, size=(360, 420), **kw) -> None:
    """Paint `painter_fn(painter, rect, **kw)` onto a white image and save it as PNG."""
    img = QtGui.QImage(size[0], size[1], QtGui.QImage.Format_ARGB32)
    img.fill(QtGui.QColor("white"))
    p = QtGui.QPainter(img)
    painter_fn(p, QtCore.QRectF(0, 0, size[0], size[1]), **kw)
    p.end()
    if not img.save(str(path)):
        raise OSError(f"{path}: could not write PNG")
