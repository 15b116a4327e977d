"""The valid range of every number a user types or a session file states: the one place that decides them.

Every layer reports a value outside its range in these words (`InputRange.problem`): the records
(`handcal.core.records.Subject`, `session.json`: `InputError` naming the field), the hand model
(`HandModel.anthropometric`: ValueError), the wizard's Subject page (beside the field, from the
controller's `set_subject`) and the CLI (its one error line). It sits at the bottom of the layering
because the hand model checks the measurements too; it imports nothing.

    hand length   100-300 mm   wrist crease (palm side) to the tip of the middle finger (adults: ~150-230)
    palm width     50-150 mm   across the palm at the knuckles (adults: ~70-100), smaller than the length
    rates         > 0 Hz       a tracker's or glove's sample rate

The length units a marker file may be in (and their scale to mm) are `handcal.core.units`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

UNIT_WORDS = {"mm": "millimetres", "Hz": "hertz"}


def is_number(value) -> bool:
    """A real number (int or float, not a bool) that is finite."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class InputRange:
    """[lo, hi] in `unit` (hi = inf: no upper bound; lo_open: lo itself not allowed) for the input `what`."""

    what: str
    unit: str
    lo: float
    hi: float = math.inf
    lo_open: bool = False

    def describe(self) -> str:
        if math.isinf(self.hi):
            return f"{'above' if self.lo_open else 'at least'} {self.lo:g} {self.unit}"
        return f"{self.lo:g}-{self.hi:g} {self.unit}"

    def problem(self, value) -> str | None:
        """None if `value` is valid, else what is wrong in plain words (without the field's name)."""
        if not is_number(value):
            return f"{value!r} is not a number of {UNIT_WORDS.get(self.unit, self.unit)} (a {self.what}, {self.describe()})"
        low = value <= self.lo if self.lo_open else value < self.lo
        if low or value > self.hi:
            where = "not" if math.isinf(self.hi) else "outside"
            return f"{value:g} {self.unit} is {where} {self.describe()} (a {self.what})"
        return None


HAND_LENGTH_MM = InputRange("hand length", "mm", 100.0, 300.0)
PALM_WIDTH_MM = InputRange("palm width", "mm", 50.0, 150.0)
RATE_HZ = InputRange("sample rate", "Hz", 0.0, lo_open=True)


def hand_problems(hand_length_mm, palm_width_mm) -> dict[str, str]:
    """{field: problem} of a subject's two measurements ('hand_length_mm', 'palm_width_mm'); {} if both are
    valid. The palm must also be narrower than the hand is long."""
    out = {k: p for k, p in (("hand_length_mm", HAND_LENGTH_MM.problem(hand_length_mm)),
                             ("palm_width_mm", PALM_WIDTH_MM.problem(palm_width_mm))) if p}
    if not out and palm_width_mm >= hand_length_mm:
        out["palm_width_mm"] = f"{palm_width_mm:g} mm: a palm width must be smaller than the hand length ({hand_length_mm:g} mm)"
    return out
