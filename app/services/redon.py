"""`RedonRun`: the wizard's re-donning of a subject with an earlier calibration (no Qt; `docs/redon.md`).

    earlier = calibration_sensor_map(calibration_path)       # the order the calibration read the glove in
    order_note(result, applied, earlier, names)              # the glove check's order found against it, in words
    run = RedonRun(calibration_path, folder, glove_source,   # a new glove-only session folder (session.json) with
                   glove_check=record, broken_sensors=...)   # the glove check's record and the order in use
    run.steps                                                # the takes to record: [RedonStep]
    run.start(name); ...; run.stop()                         # records one glove take (crash-safe, handcal.devices.live.recorder)
    run.live.poll()                                          # the calibrated angles live (handcal.app.services.try_live_compare)
    result = run.finish()                                    # handcal redon on the takes: RedonResult (verdict)
    run.export()                                             # <folder>.redon/calibration.json + report.html
    run.go_live()                                            # Try it live: run.live on the new calibration

After each take the live angles use the best calibration the takes so far support: after the static, the
offsets (re-zero); once the movements and held poses are in, the whole re-donning fit — so the subject's
calibrated angles are seen to improve while recording.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from handcal.core.errors import InputError
from handcal.core.trial_kinds import HELD_KINDS, REDON_MIN_S

_TEXT = {
    "static": "Hand flat, palm down, fingers together, thumb spread in the plane of the palm: hold still.",
    "flexion": "Open and close the hand fully, several times, at uneven speeds.",
    "abad": "Fingers straight: spread the fingers and the thumb apart and close them, several times.",
    "thumb_circumduction": "Draw wide circles with the straight thumb from its base, both directions.",
    "fist": "A tight fist, the thumb across the middle segments of index and middle: hold still.",
    "grasp_cylinder": "Hold the same 50-mm bottle as in the calibration session with the whole hand: hold still.",
}


@dataclass(frozen=True)
class RedonStep:
    name: str
    kind: str
    seconds: float          # suggested (the shortest accepted is REDON_MIN_S)
    text: str


class RedonRun:
    """One re-donning in the wizard: the earlier calibration, a new glove-only session folder, the running glove."""

    def __init__(self, calibration_path, folder, glove_source, glove_check: dict | None = None,
                 broken_sensors=None):
        """glove_check: the glove check's record (session.json extra.wizard.glove_check); broken_sensors: sensor ->
        why, accepted at it. The glove's sensor order in use (`StreamSource.set_sensor_map`, applied by the glove
        check) is kept as the session's glove.sensor_map."""
        from handcal.calibration.output.calibration_file import load_calibration
        from handcal.app.services.try_live_compare import LiveCalibratedGlove
        from handcal.core.records import GloveInfo, Session, Subject, TrackerInfo
        from handcal.devices.files.session_io import save_session

        self.calibration_path = Path(calibration_path)
        self.calibration = load_calibration(calibration_path)
        self.folder = Path(folder)
        if (self.folder / "session.json").exists():
            raise InputError(self.folder, "already holds a session (choose a new folder)")
        if glove_source is None:
            raise InputError("devices", "no glove is running (Devices page)")
        self.glove = glove_source
        sub, gl = self.calibration["subject"], self.calibration["glove"]
        if set(glove_source.names) != set(gl["sensors"]):
            raise InputError("glove", "the running glove's sensors are not the calibrated glove's")
        poses = (self.calibration.get("redon_anchors") or {}).get("poses") or {}
        kinds = ["static", "flexion", "abad", "thumb_circumduction"] + [k for k in HELD_KINDS if k in poses]
        self.steps = tuple(RedonStep(k, k, max(REDON_MIN_S[k] + 2.0, REDON_MIN_S[k] * 1.3), _TEXT[k]) for k in kinds)
        try:
            rel = Path(self.calibration_path.resolve()).relative_to(self.folder.resolve().parent)
            ref = (Path("..") / rel).as_posix()      # session.json keeps "/" on every platform
        except ValueError:
            ref = str(self.calibration_path.resolve())
        from types import MappingProxyType
        extra = {"wizard": {"glove_check": glove_check}} if glove_check is not None else {}
        session = Session(subject=Subject(sub["id"], sub["side"], sub["hand_length_mm"], sub["palm_width_mm"]),
                          glove=GloveInfo(model=gl.get("model") or GloveInfo.model, serial=gl.get("serial"),
                                          sensors=tuple(glove_source.names),
                                          broken_sensors=MappingProxyType(dict(broken_sensors or {})),
                                          sensor_map=MappingProxyType(dict(glove_source.sensor_map or {}))),
                          tracker=TrackerInfo(), trials=(), calibration=ref, extra=extra)
        self.folder.mkdir(parents=True, exist_ok=True)
        save_session(self.folder, session)
        self.live = LiveCalibratedGlove(self.calibration, glove_source)
        self.recorder = None
        self.recorded: dict[str, object] = {}       # step name -> Trial
        self.result = None
        self.stage = "earlier calibration"           # what the live angles use now

    def start(self, name: str) -> None:
        from handcal.devices.live.recorder import TrialRecorder

        step = next((s for s in self.steps if s.name == name), None)
        if step is None:
            raise InputError("re-donning", f"no step {name!r}")
        if self.recorder is not None:
            raise InputError("re-donning", "a take is being recorded")
        self.recorder = TrialRecorder(self.folder, step.name, step.kind, glove_source=self.glove)
        self.recorder.start()

    def stop(self):
        """Finish the take; then the live angles follow the best calibration the takes so far give."""
        rec, self.recorder = self.recorder, None
        if rec is None:
            raise InputError("re-donning", "no take is being recorded")
        trial = rec.stop()
        self.recorded[trial.name] = trial
        self._improve()
        return trial

    @property
    def missing(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.steps if s.name not in self.recorded)

    def _improve(self) -> None:
        from handcal.calibration.redon.carry_over import RedonEstimator
        from handcal.calibration.live.stream import BlockCalibrator
        from handcal.devices.files.session_io import load_session, load_trial_glove

        ses = load_session(self.folder)
        takes = [(t.kind, load_trial_glove(ses, t)) for t in ses.trials if t.glove]
        if not any(k == "static" for k, _ in takes):
            return
        full = not self.missing
        est = RedonEstimator() if full else RedonEstimator(free=("offset",))
        est.fit(self.calibration, takes if full else [(k, g) for k, g in takes if k == "static"])
        cal = est.calibration(self.calibration, source_file=str(self.calibration_path), session=str(self.folder),
                              trials=[])
        self.live.calibrator = BlockCalibrator(cal, self.live.calibrator.sensors, self.live.calibrator.source)
        self.stage = "re-donned (every take)" if full else "re-zeroed on the static take"

    def finish(self):
        """handcal redon on the recorded takes -> handcal.calibration.redon.session.RedonResult (its verdict)."""
        from handcal.calibration.redon.session import redon_session

        if self.missing:
            raise InputError("re-donning", "record " + ", ".join(self.missing) + " first")
        self._keep_glove_order()
        self.result = redon_session(self.calibration_path, self.folder)
        return self.result

    def _keep_glove_order(self) -> None:
        """session.json's glove.sensor_map as the glove reads now (the operator may have used the order found after
        the session was written); `redon_session` carries it into the new calibration."""
        import dataclasses
        from types import MappingProxyType

        from handcal.devices.files.session_io import load_session, save_session

        order = dict(self.glove.sensor_map or {})
        session = load_session(self.folder)
        if dict(session.glove.sensor_map or {}) != order:
            glove = dataclasses.replace(session.glove, sensor_map=MappingProxyType(order))
            save_session(self.folder, dataclasses.replace(session, glove=glove))

    def go_live(self) -> None:
        """Try it live: the live angles from the new calibration as exported (its re-zero starts from it)."""
        from handcal.app.services.try_live_compare import LiveCalibratedGlove
        if self.result is None:
            raise InputError("re-donning", "no verdict yet")
        self.live = LiveCalibratedGlove(self.result.calibration, self.glove)
        self.stage = "the re-donned calibration as exported"

    def export(self, out_dir=None) -> tuple[Path, Path]:
        """Write calibration.json and report.html (default `<folder>.redon`)."""
        from handcal.calibration.redon.session import write_redon

        if self.result is None:
            self.finish()
        out = Path(out_dir) if out_dir is not None else self.folder.with_name(self.folder.name + ".redon")
        return write_redon(self.result, out)


def calibration_sensor_map(calibration_path) -> dict:
    """The sensor order an earlier calibration read its glove in (calibration.json glove.sensor_map: read name ->
    real sensor; {} for the driver's order). InputError (one line) if the file cannot be read."""
    from handcal.calibration.output.calibration_file import load_calibration
    return dict(load_calibration(calibration_path)["glove"].get("sensor_map") or {})


def order_note(result, applied, earlier, names) -> tuple[list[str], str] | None:
    """The glove check's order against the earlier calibration's, in plain words, for the re-donning dialog:
    (lines, state: 'ok' / 'warn' / 'bad') once the one-movement-at-a-time step is through, None before.

    result: the check's OrderResult (its sensor_map relative to what the glove reads now); applied: the glove
    source's sensor map now (`StreamSource.sensor_map`); earlier: `calibration_sensor_map`; names: the sensors."""
    from handcal.calibration.checks.glove_check import ORDER_PROMPTS
    from handcal.calibration.vocabulary import sensor_name
    from handcal.devices.sensor_map import compose

    if result is None or not result.complete:
        return None
    found = compose(applied or {}, result.sensor_map, names)      # the glove's whole order as the check found it
    if found == earlier:
        if result.sensor_map:
            return ["This is the order the earlier calibration read this glove in: use it."], "warn"
        return ["\u2713 The same order as in the earlier calibration."], "ok"
    words = {p.sensor: p.movement for p in ORDER_PROMPTS}

    def plain(read):
        name = sensor_name(read)
        return (name[:-len(" sensor")] if name.endswith(" sensor") else name).lower()
    changed = [n for n in names if found.get(n, n) != earlier.get(n, n)]
    if not earlier:
        lines = ["In the earlier calibration this glove's values came in its driver's order: the order has changed "
                 "since (is it the same glove, or was it repaired?)."]
    else:
        lines = ["The glove's values come in another order than in the earlier calibration:"]
        shown = changed if len(changed) <= 4 else changed[:3]
        lines += [f"the value read as {plain(read)} answered to the {words.get(earlier.get(read, read), read)} then, "
                  f"and answers to the {words.get(found.get(read, read), read)} now." for read in shown]
        if len(shown) < len(changed):
            lines.append(f"... {len(changed)} values in all.")
    if result.sensor_map:
        return lines, "bad"          # the panel says: press 'Use the order found'
    lines.append("The order found is in use, and the new calibration keeps it: the earlier calibration follows each "
                 "sensor by its real name.")
    return lines, "warn"
