"""`TakeRecorder`: the protocol's steps and their takes (no Qt).

A take is recorded on the live sources' own clock (`handcal.devices.live.recorder.TrialRecorder`: its window starts
and stops at source time stamps, never the wall clock), named so that no earlier take is overwritten,
then quality-checked (`handcal.calibration.checks.trial_quality.check_trial`, with marker-chain angles zeroed on the static
take, else the live estimator's). A redone step keeps its earlier takes on disk (listed as discarded);
a cancelled take is still written; a take interrupted by quitting is kept as its step's take, marked
`interrupted` (`interrupt_recording`). Each step's state is a `TrialState`.
"""
from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np

from handcal.core.errors import InputError
from handcal.core.records import Session, Trial

from handcal.app.protocol import Step

log = logging.getLogger(__name__)


@dataclass
class TrialState:
    """What the wizard knows about one step: its Trial record (once recorded) and quality report."""

    step: Step
    trial: Trial | None = None
    report: object | None = None          # handcal.calibration.checks.trial_quality.QualityReport
    accepted: bool = False                # quality ok, or the operator kept it anyway
    error: str | None = None
    problems: tuple = ()                  # the recording window's findings, e.g. "the tracker sent nothing
                                          # for the first 2.3 s of the take" (the take should be redone)
    marker_error: str | None = None       # files mode: why the chosen marker file was refused (one line)
    marker_warning: str | None = None     # files mode: the imported file may not cover the same take
    labels_problem: str | None = None     # files mode: the file's labels do not map (a labels problem, not a redo)
    labels_fixable: bool = True           # ... and the file has labels no map uses yet (a map may fix it)
    marker_path: str | None = None        # files mode: the last file chosen for this take (imported or not)
    marker_notes: tuple = ()              # files mode: what the import found about the markers (units, side, ...)


class TakeRecorder:
    """The steps' takes of the current session.

    store: a SessionStore (subject, session folder, take names, takes read back); devices: a DeviceManager
    (the sources recorded from). Callbacks: ensure_folder() -> the session folder (made and saved at the
    first take); save_session() writes session.json; take_changed() after a new take was saved and checked;
    coupling() -> the processed DIP-PIP coupling per finger ({} = the paper's); accepted_broken() ->
    {sensor: finding} the quality gate leaves out; expected_labels() -> the marker labels the takes should
    hold (the method's set, or the reduced one agreed; None: every label a movement needs); live_take(step
    name) -> (values (n, C) degrees, columns, {column: why not shown}, rate Hz) of the step's last take as
    the live plot showed it, or None."""

    def __init__(self, steps: Sequence[Step], store, devices, *, ensure_folder: Callable,
                 save_session: Callable[[], None], take_changed: Callable[[], None] = lambda: None,
                 coupling: Callable[[], dict] = dict, accepted_broken: Callable[[], Mapping] = dict,
                 expected_labels: Callable[[], Sequence[str] | None] = lambda: None,
                 live_take: Callable = lambda name: None):
        self.steps = list(steps)
        self._store = store
        self._devices = devices
        self._ensure_folder = ensure_folder
        self._save_session = save_session
        self._take_changed = take_changed
        self._coupling = coupling
        self._accepted_broken = accepted_broken
        self._expected_labels = expected_labels
        self._live_take = live_take
        self.trials: dict[str, TrialState] = {}
        self._recorder = None
        self._recording_step: Step | None = None
        self.reset()

    def set_steps(self, steps: Sequence[Step]) -> None:
        """The protocol changed (the held poses chosen or not): a step kept keeps its take, a new one has none."""
        self.steps = list(steps)
        self.trials = {s.name: self.trials.get(s.name) or TrialState(s) for s in self.steps}

    def reset(self) -> None:
        """Forget every step's take (they stay on disk)."""
        self.trials = {s.name: TrialState(s) for s in self.steps}

    def current_trials(self) -> tuple[Trial, ...]:
        """The current take of every recorded step, in protocol order (session.json `trials`)."""
        return tuple(t.trial for t in self.trials.values() if t.trial is not None)

    def latest_takes(self, session: Session) -> dict[str, Trial]:
        """{step name: `session`'s latest take of it} (name `<step>`, `<step>_2`, ..., `<step>_recovered`; same
        kind and validation flag), in protocol order: what `adopt` would continue with."""
        out = {}
        for step in self.steps:
            pattern = re.compile(rf"^{re.escape(step.name)}(_\d+|_recovered\d*)?$")
            takes = [t for t in session.trials if pattern.match(t.name) and t.kind == step.kind
                     and bool(t.validation) == step.validation]
            if takes:
                out[step.name] = takes[-1]              # session.json lists the newest take last
        return out

    def session_take_titles(self, folder) -> list[str]:
        """The steps an interrupted session folder has a take of, by the titles the wizard shows, in protocol
        order ('Knuckles (MCP) (interrupted)' for a take cut short by quitting); InputError if unreadable."""
        from handcal.devices.files.session_io import load_session
        out = []
        for name, trial in self.latest_takes(load_session(folder)).items():
            step = self.step(name)
            note = (" (interrupted)" if trial.extra.get("interrupted") else
                    " (recovered)" if trial.extra.get("recovered") else "")
            out.append((step.short or step.title) + note)
        return out

    def adopt(self, session: Session) -> list[str]:
        """Each step gets `session`'s latest take of it (`latest_takes`), quality-checked again. Returns the
        step names that have a take."""
        self.reset()
        found = []
        latest = self.latest_takes(session)
        for name, state in self.trials.items():
            if name in latest:
                state.trial = latest[name]
                rec = (session.extra.get("recordings") or {}).get(state.trial.name) or {}
                window = rec.get("window") if isinstance(rec, dict) else None
                state.problems = tuple(window.get("problems") or ()) if isinstance(window, dict) else ()
                found.append(name)
        for name in found:                             # static first: the others are judged against it
            self.check_quality(name)
        return found

    def failed_trial(self, message: str) -> str | None:
        """The step whose file a (processing) error message names, e.g. '.../flexion.glove.csv: row 5'."""
        hits = []
        for name, state in self.trials.items():
            t = state.trial
            for f in (t.markers, t.glove) if t is not None else ():
                if f and re.search(rf"(^|[/\\\s]){re.escape(f)}\b", message):
                    hits.append((len(f), name))
        return max(hits)[1] if hits else None

    def needs_marker_file(self, name: str) -> bool:
        """Files mode: the step has a glove take whose marker file was not imported yet."""
        t = self.trials[name].trial
        return self._devices.files_mode and t is not None and t.glove is not None and t.markers is None

    def gate_estimator(self):
        """A LiveAngleEstimator for the current subject (posed relative to the static trial if recorded)."""
        from handcal.calibration.live.live_angles import LiveAngleEstimator
        s = self._store.subject
        static = None
        st = self.trials.get("static")
        if st is not None and st.trial is not None and self._store.folder is not None:
            try:
                static = self.trial_markers("static")
            except Exception as exc:          # the live view must never stop the wizard
                log.warning("static trial not usable for live angles: %s", exc)
        return LiveAngleEstimator(s.hand_length_mm, s.palm_width_mm, s.side, static=static,
                                  coupling=self._coupling())

    def step(self, name: str) -> Step:
        return self.trials[name].step

    @property
    def recording_step(self) -> str | None:
        """The name of the step being recorded (None if none)."""
        return self._recording_step.name if self._recording_step is not None else None

    @property
    def recording(self) -> bool:
        return self._recorder is not None

    def recording_elapsed_s(self) -> float:
        """Seconds of the take so far on the sources' clock (0 if not recording)."""
        rec = self._recorder
        return rec.elapsed_s if rec is not None else 0.0

    def recording_counts(self) -> tuple[int, int]:
        """(marker frames, glove samples) of the take being recorded so far ((0, 0) if none)."""
        rec = self._recorder
        return (rec.n_marker_frames, rec.n_glove_samples) if rec is not None else (0, 0)

    def start_recording(self, name: str, t_start: float | None = None) -> None:
        """Start recording step `name` (an earlier take of it is replaced only when this one stops).

        t_start: the take's start on the sources' clock (default: their newest time stamp now); samples
        from then on that the sources already emitted are part of the take."""
        from handcal.devices.live.recorder import TrialRecorder
        if self.recording:
            raise RuntimeError("already recording")
        dev = self._devices
        if dev.glove is None or (dev.tracker is None and not dev.files_mode):
            raise InputError("devices", "choose a glove and a tracker first")
        folder = self._ensure_folder()
        step = self.step(name)
        rec = TrialRecorder(folder, self._store.take_name(step.name), step.kind, dev.tracker, dev.glove,
                            validation=step.validation)
        rec.start(t_start)                   # raises before anything is recorded: not recording then
        self._recorder = rec
        self._recording_step = step

    def stop_recording(self, duration_s: float | None = None) -> TrialState:
        """Stop, write the trial's files and session.json, run the quality gate. Returns its state.

        The take ends at the sources' newest time stamp now, or `duration_s` after its start (source
        clock) when given (the page's auto-stop); the recorder waits for both streams to get there."""
        rec, step = self._recorder, self._recording_step
        if rec is None:
            raise RuntimeError("not recording")
        self._recorder = None
        self._recording_step = None
        t_stop = rec.t_start + duration_s if duration_s is not None and rec.t_start is not None else None
        trial = rec.stop(t_stop)             # files written, trial appended to session.json
        info = self._devices.tracker_clock_info()
        if info is not None:                 # an LSL tracker: its stream and clock go with the take
            self._store.note_lsl_clock(trial.name, info)
        state = self.trials[step.name]
        state.problems = tuple(rec.problems)
        state.trial, state.report, state.accepted, state.error = trial, None, False, None
        state.marker_error = state.marker_warning = state.labels_problem = None
        state.marker_path, state.marker_notes = None, ()
        self._save_session()
        self.check_quality(step.name)
        self._take_changed()                 # processing is stale; the live angles rest on this take too
        return state

    def interrupt_recording(self, why: str = "handcal was quit during the recording") -> TrialState | None:
        """Stop the running take and keep it as its step's take, marked interrupted (`trials[].interrupted` in
        session.json: why, and the seconds recorded of the step's suggested duration): what quitting during
        a take does. The quality gate judges it when the session is continued. None if not recording."""
        import dataclasses
        rec, step = self._recorder, self._recording_step
        if rec is None:
            return None
        seconds = rec.elapsed_s
        self._recorder = None
        self._recording_step = None
        try:
            trial = rec.stop()               # files written, trial appended to session.json
        except Exception:
            log.exception("saving the interrupted take (its journal is kept for recover)")
            return None
        mark = {"why": why, "recorded_s": round(float(seconds), 2), "suggested_s": float(step.duration_s)}
        trial = dataclasses.replace(trial, extra={**dict(trial.extra), "interrupted": mark})
        state = self.trials[step.name]
        state.trial, state.report, state.accepted, state.error = trial, None, False, None
        state.problems = tuple(rec.problems)
        state.marker_error = state.marker_warning = state.labels_problem = None
        state.marker_path, state.marker_notes = None, ()
        self._save_session()                 # a real trial entry (the step's current take), not discarded
        return state

    def cancel_recording(self) -> None:
        """Stop without using the take (its files are still written: nothing recorded is lost)."""
        if self._recorder is not None:
            rec, self._recorder, self._recording_step = self._recorder, None, None
            try:
                rec.stop()
            except Exception:
                log.exception("saving the cancelled take (its journal is kept for recover)")
                return
            self._save_session()             # the take stays on disk, listed as discarded

    def check_quality(self, name: str) -> TrialState:
        """Run handcal.calibration.checks.trial_quality.check_trial on the recorded take; sets .report and .accepted."""
        from handcal.calibration.checks.trial_quality import check_trial
        state = self.trials[name]
        if state.trial is not None and state.trial.markers is None and self._devices.files_mode:
            state.report, state.accepted, state.error = None, False, None   # waits for its marker file
            return state
        try:
            markers = self.trial_markers(name)
            live, why = self._live_angles(name)
            report = check_trial(state.step.kind, markers, self._trial_angles(name, markers),
                                 glove=self.gate_glove(name), expected_duration_s=state.step.duration_s,
                                 labels=self._expected_labels(), live=live, live_untrusted=why)
        except InputError as exc:
            state.report, state.accepted, state.error = None, False, str(exc)
            return state
        state.report, state.accepted = report, bool(report.ok) and not state.problems
        return state

    def _trial_angles(self, name: str, markers):
        """AngleTable of a take for the quality gate: marker-chain angles zeroed on the static take (no
        inverse-kinematics ambiguity), else the live estimator's, else None (only gaps are judged)."""
        from handcal.calibration.angles.angle_table import AngleTable
        from handcal.calibration.angles.marker_angles import marker_chain_angles
        static_name = next((n for n, t in self.trials.items() if t.step.kind == "static" and t.trial is not None), None)
        try:
            static = markers if name == static_name else self.trial_markers(static_name)
            if self._store.subject.side == "left":
                static, markers_r = static.mirrored(), markers.mirrored()
            else:
                markers_r = markers
            return marker_chain_angles(static, markers_r, self._store.subject.hand_length_mm)
        except Exception as exc:                  # reduced marker set or no static take yet
            log.info("marker-chain angles of %s not available (%s); using the live estimator", name, exc)
        try:
            est = self.gate_estimator() if name != "static" else self._estimator_from(markers)
            values = est.update(markers.points, markers.labels, markers.time_s)
        except Exception as exc:                  # the gap check still runs
            log.warning("angles of %s not available for the quality check: %s", name, exc)
            return None
        return AngleTable(markers.time_s, tuple(est.columns), values)

    def _live_angles(self, name: str):
        """(AngleTable, {column: why not shown}) of the step's take as the live plot showed it, (None, {}) if
        it was not watched live (files mode, a take adopted from disk)."""
        from handcal.calibration.angles.angle_table import AngleTable
        got = None if self._devices.files_mode else self._live_take(name)
        if got is None:
            return None, {}
        values, columns, why, rate = got
        return AngleTable(np.arange(values.shape[0]) / rate, columns, values, np.zeros(len(columns))), why

    def _estimator_from(self, static):
        from handcal.calibration.live.live_angles import LiveAngleEstimator
        s = self._store.subject
        return LiveAngleEstimator(s.hand_length_mm, s.palm_width_mm, s.side, static=static)

    def accept_anyway(self, name: str) -> None:
        """The operator keeps a take the quality gate did not pass."""
        if self.trials[name].trial is not None:
            self.trials[name].accepted = True

    def trial_markers(self, name: str):
        """MarkerData of the current take of step `name` (its trial may be named `<name>_2`, ...)."""
        state = self.trials.get(name)
        take = state.trial.name if state is not None and state.trial is not None else name
        return self._store.take_markers(take)

    def recorded(self, name: str) -> bool:
        return self.trials[name].trial is not None

    def all_recorded(self) -> bool:
        """Every step has its take (an optional step, the held poses, may have none)."""
        optional = {s.name for s in self.steps if s.optional}
        return all(t.trial is not None or n in optional for n, t in self.trials.items())

    def gate_glove(self, name: str):
        """The take's GloveData for the quality gate, without the sensors accepted as broken; None if the take
        has no glove file (InputError if it cannot be read)."""
        from handcal.devices.glove import GloveData
        t = self.trials[name].trial
        if t is None or not t.glove:
            return None
        g = self._store.take_glove(t.name)
        broken = self._accepted_broken()
        keep = [i for i, s in enumerate(g.sensors) if s not in broken]
        if len(keep) < len(g.sensors):
            g = GloveData(g.time_s, tuple(g.sensors[i] for i in keep), g.raw[:, keep], g.source)
        return g

    def take_fraction(self, name: str) -> float:
        """How much of its suggested duration the current take of step `name` lasted (0-1; 0 without a take,
        1 when its duration is not known)."""
        st = self.trials[name]
        if st.trial is None:
            return 0.0
        d = (st.report.figures or {}).get("duration_s") if st.report is not None else None
        if d is None or not st.step.duration_s:
            return 1.0
        return float(min(1.0, max(0.0, d / st.step.duration_s)))


    def quit_warning(self, exported: bool) -> str | None:
        """What quitting now would mean, plainly, or None when nothing has been recorded (no question to ask).
        Nothing is lost either way: every take is on disk as it is recorded. exported: the calibration is saved."""
        folder = self._store.folder
        if self.recording:
            return ("A recording is running. Quitting stops it; the samples recorded so far are saved as this "
                    f"step's take (marked as cut short), and every earlier take stays in {folder}. Pick the "
                    "subject again at the next start to continue.")
        if folder is None or not any(t.trial is not None for t in self.trials.values()):
            return None
        n = sum(1 for t in self.trials.values() if t.trial is not None)
        if exported:
            return f"The calibration is saved in {folder}."
        subject = self._store.subject
        who = subject.id if subject is not None else "the subject"
        return (f"Nothing is lost: the {n} recording(s) of this session are saved in {folder}. "
                f"To continue later, start handcal and pick {who} again.")
