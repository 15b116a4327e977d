"""`GloveCheckState`: the glove check before the first take (no Qt).

Every sensor of the glove must respond (min/max over bending and spreading) and the glove must be for
the subject's hand (`calibration.glove_check`); a sensor found dead, stuck, noisy or saturated can be
accepted as broken (the check then passes without it and the quality gate does not judge it). The check
is made anew for another glove or subject side, and stays passed for the glove and side it passed for.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from devices.errors import InputError


class GloveCheckState:
    """The check of `devices.glove` (a DeviceManager) for subject().side; recording(): a take runs (the
    movement asked for is then left alone)."""

    def __init__(self, devices, subject: Callable = lambda: None, recording: Callable[[], bool] = lambda: False):
        self._devices = devices
        self._subject = subject
        self._recording = recording
        self._gc = None                      # calibration.glove_check.GloveCheck of the current glove
        self._gc_for = (None, None)          # (glove source, subject side) it checks
        self._gc_seq = 0
        self._gc_report = None
        self._gc_passed_for = None           # (glove source, subject side) once it passed
        self.accepted_broken: dict[str, str] = {}   # sensor -> the finding the operator accepted

    @property
    def glove(self):
        return self._devices.glove

    def _side(self):
        subject = self._subject()
        return subject.side if subject is not None else None

    def check(self):
        """The glove check of the current glove and subject side (calibration.glove_check.GloveCheck), made
        anew when either changed; None without a glove."""
        side = self._side()
        if self.glove is None:
            return None
        if self._gc is None or self._gc_for[0] is not self.glove or self._gc_for[1] != side:
            self.restart()
        return self._gc

    def restart(self) -> None:
        """Start the glove check again (e.g. after re-seating the glove): min/max, findings and acceptances."""
        from calibration.glove_check import GloveCheck, glove_side
        g = self.glove
        side = self._side()
        self._gc = GloveCheck(g.names, side, glove_side(g)) if g is not None else None
        self._gc_for = (g, side)
        self._gc_seq = g.buffer.seq if g is not None else 0
        self._gc_report = None
        self._gc_passed_for = None
        self.accepted_broken = {}

    def poll(self):
        """Feed the glove's samples since the last call to the check; its report (GloveCheckReport), or None."""
        check = self.check()
        if check is None:
            return None
        self._gc_seq, t, raw, _ = self.glove.buffer.read_since(self._gc_seq)
        if t.size or self._gc_report is None:
            if t.size:
                check.feed(t, raw.reshape(t.size, -1))
            self._gc_report = check.report()
        if self._ok(self._gc_report):
            self._gc_passed_for = self._gc_for
        return self._gc_report

    def latest_counts(self) -> dict:
        """{sensor: the glove's newest reading (counts)}; {} before any sample."""
        if self.glove is None:
            return {}
        _, raw = self.glove.buffer.latest(1)
        if raw.shape[0] == 0:
            return {}
        return dict(zip(self.glove.names, (float(v) for v in np.asarray(raw[-1]).ravel())))

    @property
    def report(self):
        """The last GloveCheckReport (None before the first poll)."""
        return self._gc_report

    def _ok(self, report) -> bool:
        from calibration.glove_check import MIN_SAMPLES
        if report is None or report.side_ok is False or report.n_samples < MIN_SAMPLES:
            return False
        return all(s.ok or s.sensor in self.accepted_broken for s in report.sensors)

    def passed(self) -> bool:
        """Every sensor of the current glove responded (or was accepted as broken) and its side is not the
        other hand's; stays passed for this glove and subject side once it did."""
        side = self._side()
        p = self._gc_passed_for
        return p is not None and p[0] is self.glove and self.glove is not None and p[1] == side

    def accept_broken(self, sensor: str, accept: bool = True) -> None:
        """The operator accepts a sensor the check found dead, stuck, noisy or saturated as broken: the check
        passes without it, the quality gate does not judge it, and session.json records it
        (extra.wizard.glove_check.accepted_broken). accept=False takes that back."""
        if not accept:
            self.accepted_broken.pop(sensor, None)
            if not self._ok(self._gc_report):
                self._gc_passed_for = None
            return
        found = {s.sensor: s for s in (self._gc_report.problems() if self._gc_report is not None else ())}
        if sensor not in found:
            raise InputError("glove check", f"{sensor!r} has no finding to accept (only a dead, stuck, noisy "
                                            "or saturated sensor can be accepted as broken)")
        self.accepted_broken[sensor] = found[sensor].message
        if self._ok(self._gc_report):
            self._gc_passed_for = self._gc_for

    def ask_movement(self, phase: str) -> None:
        """What the subject is asked to do now ('bend': fists and an open hand, 'spread': the fingers apart
        and together); the simulator (and a replay) perform it."""
        if phase not in ("bend", "spread"):
            raise ValueError(f"phase {phase!r} (expected 'bend' or 'spread')")
        if not self._recording():
            self._devices.set_movement("flexion" if phase == "bend" else "abad")

    def record(self) -> dict | None:
        """The glove check's outcome for session.json (extra.wizard.glove_check), None if none ran."""
        r, check = self._gc_report, self._gc
        if r is None or check is None or self._gc_for[0] is not self.glove:
            return None

        def num(x):
            return round(float(x), 1) if np.isfinite(x) else None
        return {"passed": self.passed(), "glove_side": check.glove_side,
                "subject_side": check.subject_side,
                "sensors": {s.sensor: {"state": s.state, "min": num(s.minimum), "max": num(s.maximum),
                                       "range": num(s.range)} for s in r.sensors},
                "accepted_broken": [{"sensor": k, "finding": v} for k, v in self.accepted_broken.items()]}
