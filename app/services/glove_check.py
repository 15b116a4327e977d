"""`GloveCheckState`: the glove check before the first take (no Qt).

Three steps, each waiting for the repetitions asked for (`handcal.calibration.checks.glove_check`):
  "bend"    make a fist and open the hand, three times: every bend sensor must move;
  "spread"  spread the fingers and bring them together, three times: the spread sensors;
  "order"   one movement at a time (each knuckle, each middle joint, each spread, the thumb's), twice each:
            which value answers to which movement (`OrderCheck`); a glove whose values come in another
            order is named in plain words and the operator can correct it (`apply_order`): the glove
            source then reorders every block (`StreamSource.set_sensor_map`), so the recorded files hold
            the corrected columns, and session.json / calibration.json keep it as `glove.sensor_map`;
  "done".
Every sensor must move MOVES_SHARE of its usual span over the whole check, and the glove must be for the
subject's hand. A sensor found dead, stuck, noisy or saturated can be accepted as broken (the check then
passes without it, and session.json records it as `glove.broken_sensors`, sensor -> why). The check is made
anew for another glove or subject side, and stays passed for the glove and side it passed for.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from handcal.core.errors import InputError
from handcal.core.options import check_choice

PHASES = ("bend", "spread", "order", "done")


class GloveCheckState:
    """The check of `handcal.devices.glove` (a DeviceManager) for subject().side; recording(): a take runs (the
    movement asked for is then left alone)."""

    def __init__(self, devices, subject: Callable = lambda: None, recording: Callable[[], bool] = lambda: False):
        self._devices = devices
        self._subject = subject
        self._recording = recording
        self._gc = None                      # handcal.calibration.checks.glove_check.GloveCheck of the current glove
        self._gc_for = (None, None)          # (glove, subject side) it checks: the glove as `_glove_key`
        self._gc_src = None                  # the source read from (a replay makes one per trial)
        self._gc_seq = 0
        self._gc_report = None
        self._gc_passed_for = None           # (glove source, subject side) once it passed
        self.accepted_broken: dict[str, str] = {}   # sensor -> the finding the operator accepted
        self.phase = "bend"
        self.order = None                    # handcal.calibration.checks.glove_check.OrderCheck during and after "order"
        self.order_corrected: dict[str, str] = {}   # the correction the operator applied (read -> real)
        self.reps = 0                        # repetitions of the current bend / spread step seen so far

    @property
    def glove(self):
        return self._devices.glove

    def _glove_key(self):
        """The glove being checked: the source itself, or for a replay its session folder (the replay makes
        a new source for every trial it plays)."""
        g = self.glove
        if g is None:
            return None
        if self._devices.glove_choice == "replay":
            return ("replay", str(self._devices.replay_folder))
        return g

    def _side(self):
        subject = self._subject()
        return subject.side if subject is not None else None

    def check(self):
        """The glove check of the current glove and subject side (handcal.calibration.checks.glove_check.GloveCheck), made
        anew when either changed; None without a glove."""
        side = self._side()
        if self.glove is None:
            return None
        if self._gc is None or self._gc_for[0] != self._glove_key() or self._gc_for[1] != side:
            self.restart()
        return self._gc

    def _now(self) -> float:
        g = self.glove
        t = g.newest_time if g is not None else None
        return float(t) if t is not None else -np.inf

    def restart(self) -> None:
        """Start the glove check again (e.g. after re-seating the glove): min/max, findings, acceptances and
        the order found; the glove's own order (the driver's) is used again until the check corrects it."""
        from handcal.calibration.checks.glove_check import GloveCheck, glove_side
        g = self.glove
        side = self._side()
        if g is not None and g.sensor_map and not self._recording():
            g.set_sensor_map(None)
        self._gc = GloveCheck(g.names, side, glove_side(g)) if g is not None else None
        self._gc_for = (self._glove_key(), side)
        self._gc_src = g
        self._gc_seq = g.buffer.seq if g is not None else 0
        self._gc_report = None
        self._gc_passed_for = None
        self.accepted_broken = {}
        self.order, self.order_corrected = None, {}
        self._set_phase("bend")

    def _set_phase(self, phase: str) -> None:
        from handcal.calibration.checks.glove_check import OrderCheck
        self.phase, self.reps = phase, 0
        now = self._now()
        if self._gc is not None:
            self._gc.start_window()
        if phase == "bend":
            self._move("flexion")
        elif phase == "spread":
            self._move("abad")
        elif phase == "order" and not self.order_needed:
            self.phase = "done"             # a replay: its order was settled when it was recorded
        elif phase == "order":
            self.order = OrderCheck(self._gc.sensors, skip=tuple(self.accepted_broken))
            self.order.start(now)
            self._move_to_prompt()

    @property
    def order_needed(self) -> bool:
        """The glove's values come in a hardware order to confirm (a 5DT over USB, or the simulated glove);
        a replay plays files recorded in an order already settled, and skips the order step."""
        g = self.glove
        if g is None or self._devices.glove_choice == "replay":
            return False
        return bool(g.simulated or g.reads_hardware_order)

    def _move(self, kind: str) -> None:
        if not self._recording():
            self._devices.set_movement(kind)

    def _move_to_prompt(self) -> None:
        p = self.order.current if self.order is not None else None
        if p is not None:
            self._move(f"check:{p.sensor}")
        else:
            self._move("flexion")

    def poll(self):
        """Feed the glove's samples since the last call to the check, move on to the next step once the
        repetitions asked for are seen; its report (GloveCheckReport), or None."""
        from handcal.calibration.checks.glove_check import REPS_RANGE, SPREAD_SENSORS
        check = self.check()
        if check is None:
            return None
        if self.glove is not self._gc_src:               # the replay's next trial: its own buffer
            self._gc_src, self._gc_seq = self.glove, 0
        self._gc_seq, t, raw, _ = self.glove.buffer.read_since(self._gc_seq)
        if t.size or self._gc_report is None:
            if t.size:
                x = raw.reshape(t.size, -1)
                check.feed(t, x)
                if self.phase == "order":
                    self.order.feed(t, x)
            self._gc_report = check.report()
        if self.phase in ("bend", "spread"):
            group = [s for s in check.sensors if (s in SPREAD_SENSORS) == (self.phase == "spread")
                     and s not in self.accepted_broken]
            self.reps = check.window_reps(group)
            if self.reps >= REPS_RANGE:
                self._set_phase("spread" if self.phase == "bend" else "order")
        elif self.phase == "order":
            self._advance_order()
        if self._ok(self._gc_report):
            self._gc_passed_for = self._gc_for
        return self._gc_report

    def _advance_order(self) -> None:
        oc = self.order
        while oc.current is not None and oc.current.sensor in self.accepted_broken:
            oc.pass_over(self._now())
        pr = oc.progress()
        if pr is not None and pr.done:
            oc.next(self._now())
            self._move_to_prompt()
        if oc.finished:
            self.phase = "done"

    def order_progress(self):
        """The movement asked for now (handcal.calibration.checks.glove_check.PromptProgress), None outside the order step."""
        return self.order.progress() if self.phase == "order" and self.order is not None else None

    def order_result(self):
        """What the order step found so far (handcal.calibration.checks.glove_check.OrderResult), None before it."""
        if self.order is None:
            return None
        return self.order.result(ignore=tuple(self.accepted_broken))

    def apply_order(self) -> dict:
        """The operator takes the order the check found: the glove source reorders every block from now on
        (recorded files hold the corrected columns), what the check has seen is reordered alike, and
        session.json records it as glove.sensor_map. Returns the glove's whole sensor map."""
        from handcal.devices.sensor_map import compose, sensor_order
        r = self.order_result()
        if r is None or not r.sensor_map:
            raise InputError("glove check", "no other sensor order was found to apply")
        if self._recording():
            raise InputError("glove check", "a take is being recorded")
        g = self.glove
        names = g.names
        total = compose(g.sensor_map, r.sensor_map, names)
        g.set_sensor_map(total)
        order = sensor_order(r.sensor_map, names)
        self._gc.remap(order)
        self.order.remap(order)
        self.order_corrected = compose(self.order_corrected, r.sensor_map, names)
        self._gc_seq = g.buffer.seq                 # blocks still buffered in the old order are not fed
        self._gc_report = self._gc.report()
        if self._ok(self._gc_report):
            self._gc_passed_for = self._gc_for
        return g.sensor_map

    def redo_movement(self, sensor: str) -> None:
        """Ask the single movement of `sensor` again (e.g. the subject made another one)."""
        if self.order is None:
            raise InputError("glove check", "the one-movement-at-a-time step has not started")
        self.order.redo(sensor, self._now())
        self.phase = "order"
        self._gc_passed_for = None
        self._move_to_prompt()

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
        from handcal.calibration.checks.glove_check import MIN_SAMPLES
        if report is None or report.side_ok is False or report.n_samples < MIN_SAMPLES:
            return False
        if self.phase != "done":
            return False
        r = self.order_result()
        if self.order_needed and (r is None or not r.confirmed):
            return False
        return all(s.ok or s.sensor in self.accepted_broken for s in report.sensors)

    def passed(self) -> bool:
        """Every step made, every sensor of the current glove responded (or was accepted as broken), the
        order confirmed (or corrected) and its side not the other hand's; stays passed for this glove and
        subject side once it did."""
        side = self._side()
        p = self._gc_passed_for
        return p is not None and self.glove is not None and p[0] == self._glove_key() and p[1] == side

    def accept_broken(self, sensor: str, accept: bool = True) -> None:
        """The operator accepts a sensor the check found dead, stuck, noisy or saturated as broken: the check
        passes without it, and session.json records it (glove.broken_sensors, sensor -> why; the back end
        fits nothing to it). accept=False takes that back."""
        if not accept:
            self.accepted_broken.pop(sensor, None)
            if not self._ok(self._gc_report):
                self._gc_passed_for = None
            return
        found = {s.sensor: s for s in (self._gc_report.problems() if self._gc_report is not None else ())}
        if sensor not in found:
            raise InputError("glove check", f"{sensor!r} has no finding to accept (only a dead, stuck, noisy "
                                            "or saturated sensor can be accepted as broken)")
        self.accepted_broken[sensor] = broken_reason(found[sensor])
        if self._ok(self._gc_report):
            self._gc_passed_for = self._gc_for

    def ask_movement(self, phase: str) -> None:
        """Ask the subject again for the movement of a step ('bend': fists and an open hand, 'spread': the
        fingers apart and together, 'order': the single movement asked for now, 'done': fists); the
        simulator (and a replay) perform it."""
        check_choice(phase, PHASES, what="phase ")
        if phase == "order":
            self._move_to_prompt()
        else:
            self._move("abad" if phase == "spread" else "flexion")

    # ------------------------------------------------------------ the raw reports of a 5DT glove
    @property
    def can_write_raw(self) -> bool:
        """The glove can write its raw USB reports to a file (a 5DT glove over USB)."""
        return hasattr(self.glove, "start_raw_log")

    def start_raw_log(self, path):
        """Write the glove's raw reports to `path` from now on (`handcal.devices.live.hid_5dt.RawReportLog`)."""
        if not self.can_write_raw:
            raise InputError("glove", "only a 5DT glove over USB has raw reports to write")
        return self.glove.start_raw_log(path)

    def stop_raw_log(self) -> int:
        return self.glove.stop_raw_log() if self.can_write_raw else 0

    @property
    def raw_log_path(self):
        return self.glove.raw_log_path if self.can_write_raw else None

    # ------------------------------------------------------------ session.json
    def glove_info(self, base):
        """session.json `glove`: `base` (handcal.core.records.GloveInfo from the device manager) with the sensors
        accepted as broken (sensor -> why) and the sensor order in use (the glove source's sensor map)."""
        import dataclasses
        from types import MappingProxyType
        g = self.glove
        smap = g.sensor_map if g is not None and g.kind == "glove" else {}
        return dataclasses.replace(base, broken_sensors=MappingProxyType(dict(self.accepted_broken)),
                                   sensor_map=MappingProxyType(dict(smap)))

    def record(self) -> dict | None:
        """The glove check's outcome for session.json (extra.wizard.glove_check), None if none ran."""
        r, check = self._gc_report, self._gc
        if r is None or check is None or self._gc_for[0] != self._glove_key():
            return None

        def num(x):
            return round(float(x), 1) if np.isfinite(x) else None
        out = {"passed": self.passed(), "glove_side": check.glove_side, "subject_side": check.subject_side,
               "step": self.phase,
               "sensors": {s.sensor: {"state": s.state, "min": num(s.minimum), "max": num(s.maximum),
                                      "range": num(s.range)} for s in r.sensors},
               "accepted_broken": [{"sensor": k, "finding": v} for k, v in self.accepted_broken.items()]}
        res = self.order_result()
        if res is not None:
            out["order"] = {"complete": res.complete, "confirmed": res.confirmed, "answers": res.answers,
                            "corrected": dict(self.order_corrected), "findings": list(res.findings)}
        return out


def broken_reason(finding) -> str:
    """session.json glove.broken_sensors[sensor]: the finding in a few words, e.g. 'flat at 1234 counts,
    accepted at the glove check'."""
    lo, hi = finding.minimum, finding.maximum
    where = (f"{lo:.0f}" if not np.isfinite(hi) or abs(hi - lo) < 0.5 else f"{lo:.0f}-{hi:.0f}")
    words = {"dead": f"flat at {where} counts" if np.isfinite(lo) else "no data",
             "stuck": f"hardly moves ({finding.range:.0f} counts, {where})",
             "noisy": f"noisy (jumps of about {finding.noise:.0f} counts)",
             "saturated": f"at its limit ({100 * finding.at_limit:.0f} % of the readings, {where})"}
    return words.get(finding.state, finding.state) + ", accepted at the glove check"
