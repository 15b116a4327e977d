"""Length units of marker data: the one place that names them and their scale to mm.

Inside handcal every position is mm; a file or stream in other units is scaled once, where it is read.

    UNITS            ("mm", "cm", "m"): what `tracker.units`, `handcal labels --units` and the wizard take
    UNIT_TO_MM       {unit: mm per unit} of UNITS
    C3D_UNIT_NAMES   the spellings of C3D `POINT:UNITS` read (any case; "" = not stated) -> a unit of UNITS
    STREAM_UNIT_NAMES  the words LSL bridges write in a stream's description -> a unit of UNITS ("" = mm)
    unit_scale(units) -> mm per unit (None: mm)
"""
from __future__ import annotations

UNITS = ("mm", "cm", "m")
UNIT_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
C3D_UNIT_NAMES = {"mm": "mm", "millimeter": "mm", "millimeters": "mm", "cm": "cm", "m": "m", "meter": "m",
                  "meters": "m"}
STREAM_UNIT_NAMES = {"": "mm", **{u: u for u in UNITS},
                     **{w + e: u for u, w in (("mm", "millimet"), ("cm", "centimet"), ("m", "met"))
                        for e in ("er", "ers", "re", "res")}}


def unit_scale(units: str | None) -> float:
    """mm per `units` (one of UNITS; None: not stated, mm)."""
    return UNIT_TO_MM[units or "mm"]
