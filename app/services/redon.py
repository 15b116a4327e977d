"""`RedonRun`: the wizard's re-donning of a subject with an earlier calibration (no Qt; `docs/redon.md`).

    run = RedonRun(calibration_path, folder, glove_source)   # a new glove-only session folder (session.json)
    run.steps                                                # the takes to record: [RedonStep]
    run.start(name); ...; run.stop()                         # records one glove take (crash-safe, handcal.devices.live.recorder)
    run.live.poll()                                          # the calibrated angles live (handcal.app.services.try_live_compare)
    result = run.finish()                                    # handcal redon on the takes: RedonResult (verdict)
    run.export()                                             # <folder>.redon/calibration.json + report.html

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

    def __init__(self, calibration_path, folder, glove_source):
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
        session = Session(subject=Subject(sub["id"], sub["side"], sub["hand_length_mm"], sub["palm_width_mm"]),
                          glove=GloveInfo(model=gl.get("model") or GloveInfo.model, serial=gl.get("serial"),
                                          sensors=tuple(glove_source.names)),
                          tracker=TrackerInfo(), trials=(), calibration=ref)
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
        self.result = redon_session(self.calibration_path, self.folder)
        return self.result

    def export(self, out_dir=None) -> tuple[Path, Path]:
        """Write calibration.json and report.html (default `<folder>.redon`)."""
        from handcal.calibration.redon.session import write_redon

        if self.result is None:
            self.finish()
        out = Path(out_dir) if out_dir is not None else self.folder.with_name(self.folder.name + ".redon")
        return write_redon(self.result, out)
