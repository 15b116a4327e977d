"""A fake 5DT glove (handcal.devices.live.fake_hid) worn on the wizard's simulated hand (no tests here).

`WornFakeGlove(movement, dead=None, product_id=0, wiring=None)`: the real USB back-end (hid_5dt.Glove5DT) reads
it; each report's counts follow what the subject is asked to do now (`movement()`: the simulated hand's
movement kind, which the glove check sets): a fist moves the bend sensors, a spread the spread sensors, a
single movement "check:<sensor>" that sensor only (and its neighbour a little). `fast_glove_clock` runs the
glove's clock `factor` times faster than the wall clock, so the glove check's ~90 s take a few seconds.
"""
from __future__ import annotations

import time

import numpy as np

from handcal.devices.live.fake_hid import FakeGlove
from handcal.devices.glove_5dt import SENSORS_5DT14
from handcal.devices.live.hid_5dt import encode_report

SPREAD = ("thumb_index", "index_middle", "middle_ring", "ring_little")


class WornFakeGlove(FakeGlove):
    def __init__(self, movement, dead=None, product_id=0x0000, wiring=None, rate_hz=75.0, cycle_reports=126):
        super().__init__(np.zeros((1, 14), int), rate_hz, loop=True, product_id=product_id)
        self.cycle_reports = float(cycle_reports)          # reports per repetition of a movement
        self.movement = movement
        self.dead = dead
        self.wiring = dict(wiring or {})
        self._base = np.random.default_rng(3).uniform(700, 1500, 14)
        self.sent_counts = []                       # the counts of every report sent, in the glove's order

    def _report(self, i: int) -> bytes:
        kind = self.movement() or "static"
        amp = np.zeros(14)
        if kind == "flexion":                  # a fist moves the spread sensors a little too
            amp[:] = [60.0 if s in SPREAD else 700.0 for s in SENSORS_5DT14]
        elif kind == "abad":
            amp[[j for j, s in enumerate(SENSORS_5DT14) if s in SPREAD]] = 500.0
        elif kind.startswith("check:"):
            j = SENSORS_5DT14.index(kind[6:])
            amp[j] = 700.0
            amp[(j + 1) % 14] = 100.0
        x = self._base + amp * 0.5 * (1.0 - np.cos(2 * np.pi * i / self.cycle_reports))
        x = x + np.random.default_rng([i, 5]).integers(-6, 7, 14)        # each report its own (never repeats)
        if self.dead is not None:
            x[SENSORS_5DT14.index(self.dead)] = 1234
        hw = [SENSORS_5DT14.index(self.wiring.get(s, s)) for s in SENSORS_5DT14]
        counts = np.round(x[hw]).astype(int)
        self.sent_counts.append(counts)
        return encode_report(counts, self.byte_order)


def worn_on(controller):
    """movement() for a WornFakeGlove: the wizard's simulated hand's movement (its tracker is simulated)."""
    def movement():
        hand = controller.devices.simulated_hand
        return hand.movement_kind if hand is not None else "static"
    return movement


def fast_glove_clock(monkeypatch, factor: float = 4.0):
    """The 5DT source's time stamps run `factor` times the wall clock (reports come factor x as often)."""
    from handcal.devices.live.hid_5dt import Glove5DT
    t0 = time.monotonic()
    monkeypatch.setattr(Glove5DT, "clock", staticmethod(lambda: t0 + factor * (time.monotonic() - t0)))
