"""The live plots' shared look: the digits' colours, the sensor's grey, the smallest ranges shown, the
small plots' title font."""
from __future__ import annotations

from PySide6 import QtGui

from handcal.hand_model.digits import DIGITS


DIGIT_COLOURS = {"thumb": (200, 40, 40), "index": (230, 130, 0), "middle": (40, 150, 60),
                 "ring": (30, 90, 200), "little": (140, 60, 170), "other": (90, 90, 90)}
SENSOR_COLOUR = (70, 70, 70)
MIN_SPAN = {"angle": 20.0, "raw": 60.0}   # a still joint looks still, not like noise filling the plot
TITLE_PT = 9
TITLE_ROW_PX = 18


def title_width(text: str) -> int:
    font = QtGui.QFont()
    font.setPointSize(TITLE_PT)
    return QtGui.QFontMetrics(font).horizontalAdvance(text)


def digit_of(name: str) -> str:
    d = name.split("_", 1)[0]
    return d if d in DIGITS else "other"
