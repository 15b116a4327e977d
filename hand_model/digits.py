"""The digits of a hand and their numbers: the one home of these names.

Digits are numbered as in the marker labels (`docs/markers.md`): thumb 1, index 2, middle 3, ring 4,
little 5. The numbers are strings, as they appear in a label (`"MCP" + FINGER_NUMBER["index"]` = MCP2).
"""
from __future__ import annotations

DIGITS = ("thumb", "index", "middle", "ring", "little")
FINGERS = DIGITS[1:]                                   # the four long fingers (not the thumb)
DIGIT_NUMBER = {d: str(k) for k, d in enumerate(DIGITS, start=1)}
FINGER_NUMBER = {f: DIGIT_NUMBER[f] for f in FINGERS}
