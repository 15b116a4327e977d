"""`WizardController`: the wizard's session state, its two live sources and the recorder.

Pages never touch a device, a file or another page: they call this object. It is plain Python (no
Qt), so it can be driven from a test or a script. Heavy back-end modules are imported lazily.

State: data folder, subject, marker set, the glove and tracker sources, the session folder (created
at the first recording, never reused), recorded trials (name -> Trial), quality reports, and the last
processing result. Every recorded trial is written into session.json at once (nothing is lost).
"""
from __future__ import annotations

import logging
import re
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from devices.errors import InputError
from devices.glove_5dt import MODEL_14, SENSORS_5DT14
from devices.records import GloveInfo, Session, Subject, TrackerInfo, Trial
from devices.storage import DataFolder

from app.protocol import MARKER_SETS, Step, make_protocol

log = logging.getLogger(__name__)

GLOVE_CHOICES = ("simulated", "5dt", "replay")
TRACKER_CHOICES = ("simulated", "replay", "files", "lsl")
FILES_TRACKER_MODEL = "lab tracker (marker files imported)"
LSL_FIND_TIMEOUT_S = 1.0          # how long a search for LSL marker streams listens (s)
LSL_OPEN_TIMEOUT_S = 5.0          # how long opening a chosen stream may wait for it (s)


@dataclass
class TrialState:
    """What the wizard knows about one step: its Trial record (once recorded) and quality report."""

    step: Step
    trial: Trial | None = None
    report: object | None = None          # calibration.quality.QualityReport
    accepted: bool = False                # quality ok, or the operator kept it anyway
    error: str | None = None
    problems: tuple = ()                  # the recording window's findings, e.g. "the tracker sent nothing
                                          # for the first 2.3 s of the take" (the take should be redone)
    marker_error: str | None = None       # files mode: why the chosen marker file was refused (one line)
    marker_warning: str | None = None     # files mode: the imported file may not cover the same take
    labels_problem: str | None = None     # files mode: the file's labels do not map (a labels problem, not a redo)
    marker_path: str | None = None        # files mode: the last file chosen for this take (imported or not)
    marker_notes: tuple = ()              # files mode: what the import found about the markers (units, side, ...)


@dataclass
class ProcessState:
    result: object | None = None          # calibration.pipeline.ProcessResult
    stale: bool = True                    # a trial changed since the last run
    exported: tuple = field(default_factory=tuple)   # (calibration_path, report_path)


class WizardController:
    """Session state + sources + recorder. `speed` > 1 runs the simulator (and the protocol) faster."""

    def __init__(self, data_root=None, simulate: bool | None = None, speed: float = 1.0,
                 validation_repeats: int = 2, glove_enumerator=None, duration_scale: float = 1.0,
                 hid_module=None, recover: bool = True):
        """hid_module: stands in for hidapi's `hid` module (enumerate(), device()) for the 5DT glove,
        e.g. devices.fake_hid.FakeHidModule in tests; None = the real hidapi (imported lazily).
        recover: turn unfinished recordings of earlier runs into trials now (see `recoveries`)."""
        self.data = DataFolder(data_root)
        self.speed = float(speed)
        self.steps = make_protocol(validation_repeats, duration_scale)
        self.trials: dict[str, TrialState] = {s.name: TrialState(s) for s in self.steps}
        self.subject: Subject | None = None
        self.marker_set = "reference"
        self.session_folder: Path | None = None
        self.process = ProcessState()
        self.glove = None
        self.tracker = None
        self.glove_choice = None
        self.tracker_choice = None
        self.replay_folder: Path | None = None
        self.files_labels_preset: str | None = None   # tracker 'files': devices.labels.PRESETS key or None
        self.files_labels_map: dict | None = None     # tracker 'files': a map edited in the wizard (wins)
        self._files_rate_hz: float | None = None
        self.files_units = "mm"                       # tracker 'files': units of files that do not state them
        self.files_csv_rate_hz: float | None = None   # tracker 'files': the rate of CSV files without times
        self.lsl_stream = None                        # tracker 'lsl': the LslStreamRecord in use (or last chosen)
        self.lsl_labels_map: dict | None = None       # tracker 'lsl': the map the operator settled on
        self.try_live = None                          # app.try_live_session.TryLiveSession while "Try it live" runs
        self.angle_stream = None                      # calibration.stream.BackgroundAngleStream while streaming
        self._simulation = None               # the shared virtual subject of the simulated sources
        self._replay_session = None
        self._replay_kind = None
        self._recorder = None
        self._recording_step: Step | None = None
        self._enumerate = glove_enumerator
        self._hid = hid_module
        self.source_message: str | None = None   # the latest problem switching a source (replay), one line
        self.resumed_from: Path | None = None
        self.recoveries = self.data.recover_unfinished() if recover else []
        self._init_wizard_ui()
        self.gloves_found = self._find_gloves()
        if simulate is None:
            simulate = not self.gloves_found
        self.default_glove = "simulated" if simulate else "5dt"
        self.default_tracker = "simulated" if simulate else "replay"

    # ---------------------------------------------------------------- subject
    def set_data_root(self, root) -> None:
        """Use another data folder (subjects, sessions, calibrations); recovers what a crash left there.
        Only before a session has started: a running session stays in its folder."""
        if self.session_folder is not None:
            raise RuntimeError("a session is already recording into " + str(self.session_folder))
        self.data = DataFolder(root)
        self.recoveries = self.data.recover_unfinished()

    def known_subjects(self) -> list[str]:
        return self.data.list_subjects()

    def load_subject(self, subject_id: str) -> Subject | None:
        """The stored details of an existing subject, or None if there is none (InputError if damaged)."""
        if not self.data.has_subject(subject_id):
            return None
        return self.data.load_subject(subject_id)

    def set_subject(self, subject_id, side, hand_length_mm, palm_width_mm) -> Subject:
        """Validate (InputError naming the field), store subject.json. A new subject starts a new session."""
        subject = Subject(subject_id, side, float(hand_length_mm), float(palm_width_mm))
        if self.subject is not None and self.subject.id != subject.id and self.session_folder is not None:
            self.reset_session()
        self.subject = subject
        self.data.save_subject(subject)
        if self.session_folder is not None:
            self._save_session()
        return subject

    def reset_session(self) -> None:
        """Forget the recorded trials (they stay on disk in the old session folder)."""
        self.session_folder = None
        self.trials = {s.name: TrialState(s) for s in self.steps}
        self.process = ProcessState()

    def resumable_session(self, subject_id: str) -> Path | None:
        """The subject's newest session if it has recordings but no calibration (an interrupted run)."""
        try:
            return self.data.resumable_session(subject_id)
        except InputError:
            return None

    def recovered_in(self, folder) -> tuple[str, ...]:
        """Trials recovered at start-up in this session folder."""
        return tuple(n for r in self.recoveries if r.session == Path(folder) for n in r.trials)

    def resume_session(self, folder) -> list[str]:
        """Continue an interrupted run: its session folder becomes the current one and each step gets
        that session's latest take of it (name `<step>`, `<step>_2`, ..., `<step>_recovered`; same kind
        and validation flag), quality-checked again. Returns the step names that have a take.
        InputError (one line) if session.json is unreadable or belongs to another subject."""
        from devices.session_io import load_session
        folder = Path(folder)
        session = load_session(folder)
        if self.subject is not None and session.subject.id != self.subject.id:
            raise InputError(f"{folder / 'session.json'}: subject.id",
                             f"{session.subject.id!r} is not the subject {self.subject.id!r}")
        self.session_folder = folder
        self.trials = {s.name: TrialState(s) for s in self.steps}
        self.process = ProcessState()
        self.resumed_from = folder
        found = []
        for name, state in self.trials.items():
            pattern = re.compile(rf"^{re.escape(name)}(_\d+|_recovered\d*)?$")
            takes = [t for t in session.trials if pattern.match(t.name) and t.kind == state.step.kind
                     and bool(t.validation) == state.step.validation]
            if takes:
                state.trial = takes[-1]                 # session.json lists the newest take last
                rec = (session.extra.get("recordings") or {}).get(state.trial.name) or {}
                window = rec.get("window") if isinstance(rec, dict) else None
                state.problems = tuple(window.get("problems") or ()) if isinstance(window, dict) else ()
                found.append(name)
        for name in found:                             # static first: the others are judged against it
            self.check_quality(name)
        self.refresh_live_geometry()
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

    def previous_calibrations(self) -> list[Path]:
        return self.data.calibrations(self.subject.id) if self.subject else []

    def unfinished_recordings(self) -> dict:
        return self.data.unfinished_recordings(self.subject.id if self.subject else None)

    def ensure_session_folder(self) -> Path:
        if self.subject is None:
            raise InputError("subject", "enter the subject first")
        if self.session_folder is None:
            self.session_folder = self.data.new_session_folder(self.subject.id)
            self._save_session()
        return self.session_folder

    # ---------------------------------------------------------------- devices
    def _find_gloves(self) -> list:
        try:
            if self._enumerate is not None:
                return list(self._enumerate())
            from devices.hid_5dt import enumerate_gloves
            return list(enumerate_gloves(self._hid))
        except Exception as exc:            # no hidapi, no permission: no glove
            log.info("no 5DT glove found: %s", exc)
            return []

    @property
    def simulated(self) -> bool:
        """True if either live source is simulated (the window says so)."""
        return any(s is not None and s.simulated for s in (self.glove, self.tracker))

    @property
    def simulated_hand(self):
        """The virtual hand behind the simulated sources in use (its clock: `.clock`), or None."""
        sim = self._simulation
        if sim is not None and any(s is self.glove or s is self.tracker for s in sim):
            return getattr(sim[0], "hand", None)
        return None

    def _simulation_pair(self):
        """The simulated tracker and glove, sharing one virtual subject (created once)."""
        if self._simulation is None:
            from devices.simulator.live import simulated_devices
            from devices.simulator.subject import VirtualSubject
            virtual = None
            if self.subject is not None:       # the virtual hand has the entered size and side
                virtual = VirtualSubject(0, self.subject.hand_length_mm, self.subject.palm_width_mm,
                                         self.subject.side)
            self._simulation = simulated_devices(seed=0, speed=self.speed, subject=virtual, occlusion=0.0)
        return self._simulation

    def set_glove(self, choice: str, replay_folder=None, glove_index: int = 0) -> None:
        """Choose the glove source: 'simulated', '5dt' (the n-th glove found) or 'replay' (a session).

        Replay drives both streams from one recorded session (one clock), so it sets the tracker too."""
        if choice not in GLOVE_CHOICES:
            raise InputError("glove", f"{choice!r} (expected one of {', '.join(GLOVE_CHOICES)})")
        if choice == "replay":
            self._start_replay(replay_folder)
            return
        if choice == self.glove_choice and self.glove is not None:
            return
        if self.tracker_choice == "replay":            # leave replay: the tracker becomes simulated
            self._stop_replay()
        old = self.glove
        if choice == "simulated":
            src = self._simulation_pair()[1]
        else:
            from devices.hid_5dt import Glove5DT
            path = self.gloves_found[glove_index].path if self.gloves_found else None
            src = Glove5DT(path, hid_module=self._hid, auto_reconnect=True)
        self.glove, self.glove_choice = src, choice
        self._stop_source(old)
        src.start()

    def set_tracker(self, choice: str, replay_folder=None, labels_preset: str | None = None,
                    lsl_source=None) -> None:
        """Choose the tracker source: 'simulated', 'replay' (a recorded session folder, sets the glove too),
        'files' (the lab records markers with its own software; each take's marker file is imported
        after the glove take, see `import_marker_file`; labels_preset: a devices.labels.PRESETS key) or
        'lsl' (a marker stream of the lab's LSL bridge: lsl_source from `open_lsl_source`, started here;
        None = no stream chosen yet, the tracker is then none)."""
        if choice not in TRACKER_CHOICES:
            raise InputError("tracker", f"{choice!r} (expected one of {', '.join(TRACKER_CHOICES)})")
        if choice == "replay":
            self._start_replay(replay_folder)
            return
        if choice == "files":
            self._use_files_tracker(labels_preset)
            return
        if choice == "lsl":
            self._use_lsl_tracker(lsl_source)
            return
        if choice == self.tracker_choice and self.tracker is not None:
            return
        if self.glove_choice == "replay":
            self._stop_replay()
        old = self.tracker
        self.tracker, self.tracker_choice = self._simulation_pair()[0], choice
        self._stop_source(old)
        self.tracker.start()

    # files: no live tracker; each take's marker file comes from the lab's software
    @property
    def files_mode(self) -> bool:
        """True when the markers come as files from the lab's own tracker software (no live tracker)."""
        return self.tracker_choice == "files"

    def _use_files_tracker(self, labels_preset: str | None) -> None:
        from devices.labels import PRESETS
        if labels_preset is not None and labels_preset not in PRESETS:
            raise InputError("label preset", f"unknown preset {labels_preset!r} (expected one of "
                                             f"{', '.join(PRESETS)} or none)")
        if self.glove_choice == "replay":             # replay drove both streams: the glove becomes simulated
            self._stop_replay()
            if self.glove is None:
                self.set_glove("simulated")
        old, self.tracker = self.tracker, None
        self.tracker_choice = "files"
        self.files_labels_preset = labels_preset
        self._stop_source(old)

    def files_label_map(self) -> dict:
        """The label map applied to imported marker files (spec label -> file label; {} = none): the one
        set with `set_files_label_map`, else the preset's."""
        from devices.labels import PRESETS
        if self.files_labels_map is not None:
            return dict(self.files_labels_map)
        return dict(PRESETS[self.files_labels_preset]) if self.files_labels_preset else {}

    FILE_UNITS = {"mm": 1.0, "cm": 10.0, "m": 1000.0}

    def set_files_reading(self, units: str = "mm", csv_rate_hz: float | None = None) -> None:
        """Files mode: how the lab's files are read where they do not say: their units ('mm', 'cm', 'm':
        Qualisys TSV, plain CSV) and the rate of a CSV without a time column (Hz; None: none given).
        InputError naming the field. Kept in session.json `wizard.files_units` / `files_csv_rate_hz`."""
        if units not in self.FILE_UNITS:
            raise InputError("units", f"{units!r} (expected one of {', '.join(self.FILE_UNITS)})")
        if csv_rate_hz is not None:
            try:
                csv_rate_hz = float(csv_rate_hz)
            except (TypeError, ValueError):
                raise InputError("CSV rate", f"{csv_rate_hz!r} is not a number (expected Hz)") from None
            if not (0.0 < csv_rate_hz <= 10000.0):
                raise InputError("CSV rate", f"{csv_rate_hz:g} Hz (expected 0 - 10000 Hz)")
        self.files_units, self.files_csv_rate_hz = units, csv_rate_hz
        if self.session_folder is not None and (self.session_folder / "session.json").is_file():
            self._save_session()

    def survey_marker_file(self, path, rate_hz: float | None = None, unit_scale: float | None = None,
                           window_s=None):
        """Files mode, the mapping table: what a marker file holds (labels, rate, frames, gaps) and the
        suggested map, starting from the current one (devices.marker_survey.MarkerSurvey). InputError for a
        file that cannot be read. rate_hz: for a CSV without a time column (default: the last imported
        file's rate); unit_scale: mm per file unit where the file does not say; window_s: only that part."""
        from devices.marker_survey import survey_marker_file
        scale = unit_scale if unit_scale is not None else self.FILE_UNITS[self.files_units]
        if window_s is not None and window_s[1] is None:          # to the end of the file
            window_s = (window_s[0], float("inf"))
        return survey_marker_file(path, self.files_label_map() or None, scale,
                                  rate_hz or self.files_csv_rate_hz or self._files_rate_hz, window_s)

    def set_files_label_map(self, mapping) -> dict:
        """Files mode: the map the operator settled on (spec label -> file label, `dorsum` a list; None goes
        back to the preset). Validated (InputError naming the entry); kept with the session (session.json
        `wizard.files_label_map`) and applied to every marker file imported from now on."""
        from devices.labels import check_label_map
        if mapping is None:
            self.files_labels_map = None
        else:
            checked = check_label_map(mapping, "label map")
            self.files_labels_map = {k: (list(v) if isinstance(v, tuple) else v) for k, v in checked.items()}
        if self.session_folder is not None and (self.session_folder / "session.json").is_file():
            self._save_session()
        return self.files_label_map()

    def needs_marker_file(self, name: str) -> bool:
        """Files mode: the step has a glove take whose marker file was not imported yet."""
        t = self.trials[name].trial
        return self.files_mode and t is not None and t.glove is not None and t.markers is None

    def import_marker_file(self, name: str, path, window_s=None, rate_hz: float | None = None,
                           unit_scale: float | None = None) -> TrialState:
        """Files mode: the lab tracker's marker file (.c3d / .tsv / .trc / .csv) of step `name`'s current take.

        Read with the label map (`files_label_map`), only `window_s` (start, end) s of it if given (end None:
        to the end of the file), written as
        `<session>/<take>.c3d`, set as the take's markers in session.json (atomically), then the quality gate
        runs (rate_hz: the tracker's rate, for a CSV without times). A bad file sets `.marker_error` (its one-line InputError) and changes nothing: the glove take
        stays. A file whose labels do not map (no hand frame, or labels the step needs not in the file) sets
        `.labels_problem` instead, and the quality gate does not run: a labels problem, never a redo. Another
        file may be imported for the same take later (it replaces the converted copy; the lab's file is
        never touched). unit_scale: mm per file unit for files that do not state their units (TSV, CSV;
        default `files_units`); rate_hz default `files_csv_rate_hz`, else the last imported file's.
        What the checks of `calibration.plausibility` that need no other take find (size and units, side,
        label order, identical digits) goes to `.marker_notes`; markers a unit factor off are refused."""
        import dataclasses
        from calibration.quality import RULES
        from devices.c3d_io import write_c3d
        from devices.labels import labels_problem
        from devices.session_io import check_window, read_markers
        state = self.trials[name]
        state.marker_error = state.labels_problem = None
        state.marker_notes = ()
        if state.trial is None or state.trial.glove is None:
            state.marker_error = "Record the glove take first, then choose its marker file."
            return state
        path = Path(path)
        state.marker_path = str(path)
        try:
            scale = unit_scale if unit_scale is not None else self.FILE_UNITS[self.files_units]
            markers = read_markers(path, self.files_label_map(), unit_scale=scale,
                                   rate_hz=rate_hz or self.files_csv_rate_hz or self._files_rate_hz)
            if window_s is not None and window_s[1] is None:      # to the end of the file
                window_s = (window_s[0], (markers.points.shape[0] - 1) / markers.rate_hz)
            window = check_window(window_s, f"{path}: window") if window_s is not None else None
            if window is not None:
                markers = markers.window(*window)
            if markers.points.shape[0] < 2:
                raise InputError(path, f"{markers.points.shape[0]} marker frame(s) (expected a recorded take)")
            problem = labels_problem(markers, RULES.get(state.step.kind, ((),))[0], str(path))
            if problem is not None:
                state.labels_problem = str(problem)
                return state
            notes = self._import_findings(state.step.kind, markers, path)
        except InputError as exc:
            state.marker_error = str(exc)
            return state
        except OSError as exc:                    # unreadable (permissions, vanished): still one line
            state.marker_error = str(InputError(path, f"cannot be read ({exc.strerror or exc})"))
            return state
        take = state.trial.name
        target = self.session_folder / f"{take}.c3d"
        write_c3d(target, markers)                # atomic (temp file + os.replace)
        extra = {**dict(state.trial.extra), "markers_imported_from": str(path.resolve()),
                 **({"markers_window_s": list(window)} if window is not None else {})}
        state.trial = dataclasses.replace(state.trial, markers=target.name, extra=extra)
        self._files_rate_hz = float(markers.rate_hz)
        state.marker_warning = self._coverage_warning(markers, take)
        state.marker_notes = notes
        self.process.stale = True
        self._save_session()
        self.check_quality(name)
        return state

    def _coverage_warning(self, markers, take: str) -> str | None:
        """A line if the marker file's duration differs clearly from the glove take's (not the same take?)."""
        from devices.session_io import load_session, load_trial_glove
        try:
            glove = load_trial_glove(load_session(self.session_folder), take)
        except InputError:
            return None
        g = float(glove.time_s[-1] - glove.time_s[0]) if glove.time_s.size > 1 else 0.0
        m = (markers.points.shape[0] - 1) / markers.rate_hz
        if abs(m - g) > max(1.0, 0.2 * g):
            return (f"The marker file lasts {m:.1f} s, the glove take {g:.1f} s: is it the same take, "
                    "started together with the glove?")
        return None

    def _import_findings(self, kind: str, markers, path) -> tuple[str, ...]:
        """The plausibility checks one imported take allows (`calibration.plausibility`), as plain lines:
        a static take against the subject's hand size (an InputError, i.e. refused, when a unit factor off)
        and its label order; a movement take's side against the subject's, given an imported static
        take; two digits moving as one. Processing runs them all again on the whole session."""
        from calibration.hand_frame import DorsumFrame
        from calibration.plausibility import identical_digits, knuckle_order, scale_check, side_check
        from devices.notices import Warnings
        s = self.subject
        w = Warnings()
        flip = (lambda m: m.mirrored()) if s.side == "left" else (lambda m: m)
        where = str(path)
        static = None
        if kind == "static":
            static = flip(markers)
            try:
                scale_check(static, s.hand_length_mm, s.palm_width_mm, where, w,
                            units_stated=bool(markers.extra.get("units_stated")))
            except InputError as exc:
                text = str(exc)
                text = text[len(where) + 2:] if text.startswith(where + ": ") else text
                raise InputError(path, text.replace("set tracker.units: ", "choose its units: ")
                                 .replace(" in session.json", "") + " (the units choice is beside the file; "
                                 "or check the subject's hand size)") from None
        else:
            st = self.trials.get(next((n for n, t in self.trials.items() if t.step.kind == "static"), ""))
            if st is not None and st.trial is not None and st.trial.markers:
                try:
                    static = flip(self.trial_markers(st.step.name))
                except InputError:
                    static = None
        try:
            frame = DorsumFrame.fit(static, s.hand_length_mm) if static is not None else None
            if frame is not None and kind == "static":
                knuckle_order(frame, static, where, w)
            elif frame is not None:
                side_check(frame, [flip(markers)], s.side, where, w, field="Subject page: side")
        except InputError as exc:                  # unmistakably the other hand: said, processing refuses it
            log.info("import side check of %s: %s", path, exc)
            other = "left" if s.side == "right" else "right"
            w.warn(f"{Path(path).name} looks like a {other} hand (the fingers flex toward its back), but the "
                   f"{s.side} hand is being calibrated: check the side (Subject page), or swapped index and "
                   "little finger labels", topic="side")
        except Exception as exc:                   # a frame the markers cannot give: the quality gate says why
            log.info("no hand frame for the import checks of %s: %s", path, exc)
        identical_digits([markers], w)
        return tuple(n.message for n in w)

    # lsl: a live marker stream from the lab tracker's Lab Streaming Layer bridge ----------
    @property
    def lsl_mode(self) -> bool:
        """True when the tracker is (to be) a marker stream of the lab's LSL bridge."""
        return self.tracker_choice == "lsl"

    def find_lsl_streams(self, timeout: float = LSL_FIND_TIMEOUT_S) -> list:
        """The marker streams on the network (devices.lsl_markers.LslStreamRecord: name, type, channel_count,
        rate_hz, host, source_id, marker_labels). Blocks `timeout` s listening: call it from a worker.
        LslUnavailable if pylsl cannot be loaded."""
        from devices.lsl_markers import list_marker_streams
        return list_marker_streams(timeout)

    def open_lsl_source(self, stream, labels_map=None, timeout: float = LSL_OPEN_TIMEOUT_S):
        """An LslMarkerSource for `stream` (an LslStreamRecord), not started, its labels through labels_map
        (default: `lsl_label_map()`). Blocks while it resolves the stream: call it from a worker, then hand
        the source to `set_tracker("lsl", lsl_source=...)` on the GUI thread. Reads no controller state
        but the map."""
        from devices.lsl_markers import LslMarkerSource
        lmap = self.lsl_label_map() if labels_map is None else dict(labels_map)
        return LslMarkerSource(stream=stream, labels_map=lmap or None, timeout=timeout)

    def _use_lsl_tracker(self, source) -> None:
        if self.glove_choice == "replay":             # replay drove both streams: the glove becomes simulated
            self._stop_replay()
            if self.glove is None:
                self.set_glove("simulated")
        old, self.tracker = self.tracker, source
        self.tracker_choice = "lsl"
        if source is not None:
            self.lsl_stream = source.stream
        self._stop_source(old)
        if source is not None:
            source.start()
        if self.session_folder is not None and (self.session_folder / "session.json").is_file():
            self._save_session()

    def lsl_label_map(self) -> dict:
        """The label map the LSL stream's labels go through (spec label -> stream label; {} = none)."""
        return dict(self.lsl_labels_map) if self.lsl_labels_map is not None else {}

    def set_lsl_label_map(self, mapping) -> dict:
        """LSL mode: the map the operator settled on (as `set_files_label_map`; kept in session.json under
        `wizard.lsl_label_map`). The running source keeps its labels until it is reopened with it
        (`open_lsl_source`): the recorded C3D files then carry spec labels."""
        from devices.labels import check_label_map
        if mapping is None:
            self.lsl_labels_map = None
        else:
            checked = check_label_map(mapping, "label map")
            self.lsl_labels_map = {k: (list(v) if isinstance(v, tuple) else v) for k, v in checked.items()}
        if self.session_folder is not None and (self.session_folder / "session.json").is_file():
            self._save_session()
        return self.lsl_label_map()

    def lsl_labels(self) -> tuple[str, ...]:
        """The marker labels of the LSL stream in use (as the stream spells them), () without one."""
        src = self.tracker if self.lsl_mode else None
        if src is not None:
            return tuple(src.layout.labels)
        return tuple(self.lsl_stream.marker_labels) if self.lsl_stream is not None else ()

    def lsl_label_seen(self, window_s: float = 2.0) -> dict[str, float]:
        """{stream label: share of the last `window_s` of frames in which the marker was seen}."""
        src = self.tracker if self.lsl_mode else None
        if src is None:
            return {}
        _, pts = src.buffer.latest(max(2, int(window_s * src.rate_hz)))
        if pts.shape[0] == 0:
            return {lab: 0.0 for lab in src.stream_labels}
        seen = np.isfinite(pts).all(axis=2).mean(axis=0)
        return {lab: float(seen[i]) for i, lab in enumerate(src.stream_labels)}

    def tracker_clock_info(self) -> dict | None:
        """LSL mode: the stream's identity and clock figures (`LslMarkerSource.clock_info()`: clock_offset_s,
        clock_offset_jitter_s, timestamp_jitter_s, lsl_minus_source_s, ...); None otherwise."""
        src = self.tracker
        if self.lsl_mode and src is not None and hasattr(src, "clock_info"):
            return src.clock_info()
        return None

    def _note_lsl_clock(self, take: str) -> None:
        """Keep the LSL stream and its clock with the take (session.json `recordings.<take>.lsl`): the
        glove's LSL-corrected time of a row of `<take>.glove.csv` is `time_s + lsl_time_origin_s`
        (this machine's LSL clock; the same holds for the C3D's frame k at k / rate), and
        `lsl_minus_source_s` is the offset applied (0 where both clocks are one)."""
        import dataclasses
        from devices.session_io import load_session, save_session
        info = self.tracker_clock_info()
        if info is None:
            return
        session = load_session(self.session_folder)
        recs = dict(session.extra.get("recordings") or {})
        rec = dict(recs.get(take) or {})
        origin = rec.get("origin_source_clock_s")
        offset = float(info["lsl_minus_source_s"])
        rec["lsl"] = {**info, "lsl_time_origin_s": origin + offset if origin is not None else None}
        rec["lsl_minus_source_s"] = offset
        recs[take] = rec
        save_session(self.session_folder, dataclasses.replace(session, extra={**dict(session.extra),
                                                                              "recordings": recs}))

    # the mapping table's back end (files and LSL) ----------------------------------------
    def label_presets(self) -> tuple[str, ...]:
        from devices.labels import PRESETS
        return tuple(PRESETS)

    def suggest_labels(self, labels, given=None):
        """devices.labels.suggest_label_map: a LabelSuggestion for these file or stream labels, starting from
        `given` (a map or a preset name; None: the best preset if most of its labels are there)."""
        from devices.labels import suggest_label_map
        return suggest_label_map(tuple(labels), given or None)

    def check_label_map_for(self, labels, mapping):
        """The map applied to these labels (devices.labels.match_labels -> LabelMatch); InputError naming the
        entry if the map is not valid or does not fit them."""
        from devices.labels import check_label_map, match_labels
        check_label_map(mapping, "label map")
        return match_labels(tuple(labels), mapping or None, "label map")

    # replay: both streams from one recorded session, trial by trial -------
    def _start_replay(self, folder, kind: str = "static") -> None:
        from devices.session_io import load_session
        folder = folder if folder is not None else self.replay_folder
        if folder is None:
            raise InputError("replay", "choose a recorded session folder to replay")
        session = load_session(folder)              # InputError names the file and field
        self.replay_folder = Path(folder)
        self._replay_session = session
        self._replay_kind = None
        self._replay_trial(kind)

    def _replay_trial(self, kind: str) -> None:
        from devices.replay import ReplayClock, ReplayGlove, ReplayMarkers
        from devices.session_io import load_trial_glove, load_trial_markers
        session = self._replay_session
        trials = (session.of_kind(kind, validation=False) or session.of_kind(kind)
                  or tuple(t for t in session.trials if t.markers and t.glove))
        if not trials:
            raise InputError(f"{self.replay_folder}: session.json: trials", "no trial with markers and glove to replay")
        trial = trials[0]
        if not (trial.markers and trial.glove):
            raise InputError(f"{self.replay_folder}: trial {trial.name!r}", "needs both markers and glove to replay")
        clock = ReplayClock(self.speed)
        tracker = ReplayMarkers(load_trial_markers(session, trial), loop=True, clock=clock,
                                description=f"replay of {trial.name}")
        glove = ReplayGlove(load_trial_glove(session, trial), loop=True, clock=clock,
                            description=f"replay of {trial.name}")
        olds = (self.glove, self.tracker)
        self.tracker, self.glove = tracker, glove
        self.glove_choice = self.tracker_choice = "replay"
        self._replay_kind = kind
        for old in olds:
            self._stop_source(old)
        tracker.start()
        glove.start()

    def _stop_replay(self) -> None:
        for src in (self.glove, self.tracker):
            if src is not None and not (self._simulation is not None and src in self._simulation):
                src.stop()
        self.glove = self.tracker = None
        self.glove_choice = self.tracker_choice = None
        if self._simulation is not None:
            self.tracker, self.glove = self._simulation
            self.tracker_choice = self.glove_choice = "simulated"
            for src in self._simulation:
                src.start()

    def _stop_source(self, src) -> None:
        """Stop a source no longer used by either slot (the shared simulated pair stays if one is in use)."""
        if src is None or src is self.glove or src is self.tracker:
            return
        src.stop()

    def reconnect(self, which: str) -> None:
        """Re-open a source ('glove', 'tracker' or 'both'); a recording goes on with the same take."""
        for name in (("glove", "tracker") if which == "both" else (which,)):
            src = self.glove if name == "glove" else self.tracker
            if src is not None and (which != "both" or src.state != "running"):
                src.reconnect()

    def source_problems(self) -> list[str]:
        """Plain-words problems of the live sources, e.g. 'Glove disconnected - plug it back in'."""
        out = []
        for what, src in (("Glove", self.glove), ("Tracker", self.tracker)):
            if src is None and what == "Tracker" and self.files_mode:
                continue                           # markers come as files after each take
            if src is None:
                out.append(f"{what}: none chosen (Devices page)")
            elif src.state == "disconnected" and what == "Tracker" and self.lsl_mode:
                out.append("Tracker stream lost - is the lab's LSL bridge still running? (it is picked up again "
                           "when it is back)")
            elif src.state == "disconnected":
                out.append(f"{what} disconnected - plug it back in")
            elif src.state == "error":
                out.append(f"{what} failed: {src.status_text}")
            elif src.state == "stopped":
                out.append(f"{what} stopped - press Reconnect")
        return out

    def set_movement(self, kind: str) -> None:
        """Simulator: the virtual subject performs `kind`; replay: the session's trial of that kind."""
        if self.glove_choice == "replay" and self._replay_kind != kind and not self.recording:
            try:
                self._replay_trial(kind)
                self.source_message = None
            except InputError as exc:          # the old streams go on; the page says why
                log.warning("replay: %s", exc)
                self.source_message = f"Cannot replay the {kind} trial: {exc}"
            return
        for src in (self.tracker, self.glove):
            if src is not None and src.simulated and hasattr(src, "set_movement"):
                src.set_movement(kind)
                return

    def required_markers(self) -> tuple[str, ...]:
        return MARKER_SETS[self.marker_set]

    def markers_seen(self, window_s: float = 0.5) -> dict[str, bool]:
        """{required label: seen in >= 80 % of the last `window_s` of tracker frames}."""
        need = self.required_markers()
        if self.tracker is None:
            return {lab: False for lab in need}
        n = max(2, int(window_s * self.tracker.rate_hz))
        _, pts = self.tracker.buffer.latest(n)
        upper = [lab.upper() for lab in self.tracker.names]
        if pts.shape[0] == 0:
            return {lab: False for lab in need}
        ok = np.isfinite(pts).all(axis=2).mean(axis=0) >= 0.8
        return {lab: (lab.upper() in upper and bool(ok[upper.index(lab.upper())])) for lab in need}

    def all_markers_seen(self) -> bool:
        seen = self.markers_seen()
        return bool(seen) and all(seen.values())

    def live_angle_estimator(self):
        """A LiveAngleEstimator for the current subject (posed relative to the static trial if recorded)."""
        from calibration.live_angles import LiveAngleEstimator
        s = self.subject
        static = None
        st = self.trials.get("static")
        if st is not None and st.trial is not None and self.session_folder is not None:
            try:
                static = self.trial_markers("static")
            except Exception as exc:          # the live view must never stop the wizard
                log.warning("static trial not usable for live angles: %s", exc)
        return LiveAngleEstimator(s.hand_length_mm, s.palm_width_mm, s.side, static=static,
                                  coupling=self._fitted_coupling())

    def _fitted_coupling(self) -> dict:
        """The processed session's DIP-PIP coupling per finger (the live DIP follows it), else {} (the paper's)."""
        from calibration.live_angles import fitted_coupling
        result = self.process.result
        return fitted_coupling(result.personalised) if result is not None else {}

    # -------------------------------------------------------------- recording
    def step(self, name: str) -> Step:
        return self.trials[name].step

    @property
    def recording(self) -> bool:
        return self._recorder is not None

    def source_time(self) -> float | None:
        """The newest time stamp the live sources have emitted (their clock, s); None before any.

        Everything that times a take (countdown, window, elapsed time, auto-stop) uses this clock,
        never the wall clock: a source that runs late, or a simulator slower than its speed, is cut right."""
        ts = [s.newest_time for s in (self.glove, self.tracker) if s is not None]
        ts = [t for t in ts if t is not None]
        return max(ts) if ts else None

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
        from devices.recorder import TrialRecorder
        if self.recording:
            raise RuntimeError("already recording")
        if self.glove is None or (self.tracker is None and not self.files_mode):
            raise InputError("devices", "choose a glove and a tracker first")
        folder = self.ensure_session_folder()
        step = self.step(name)
        rec = TrialRecorder(folder, self._take_name(step.name), step.kind, self.tracker, self.glove,
                            validation=step.validation)
        rec.start(t_start)                   # raises before anything is recorded: not recording then
        self._recorder = rec
        self._recording_step = step

    def _take_name(self, step_name: str) -> str:
        """`<step>` for the first take, then `<step>_2`, `<step>_3`, ...: a name neither in session.json
        (current or discarded takes) nor on disk (files or an unfinished journal), so no take is overwritten."""
        from devices.session_io import load_session
        folder = self.session_folder
        taken = set()
        if (folder / "session.json").is_file():
            session = load_session(folder)
            taken = {t.name for t in session.trials}
            taken |= {d.get("name") for d in session.extra.get("discarded_takes", ()) if isinstance(d, dict)}
            taken |= set(session.extra.get("recordings", {}) or {})
        n = 1
        while True:
            name = step_name if n == 1 else f"{step_name}_{n}"
            if name not in taken and not any((folder / f).exists() for f in (
                    f"{name}.c3d", f"{name}.glove.csv", f".recording/{name}")):
                return name
            n += 1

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
        if self.lsl_mode:
            self._note_lsl_clock(trial.name)
        state = self.trials[step.name]
        state.problems = tuple(rec.problems)
        state.trial, state.report, state.accepted, state.error = trial, None, False, None
        state.marker_error = state.marker_warning = state.labels_problem = None
        state.marker_path, state.marker_notes = None, ()
        self.process.stale = True
        self._save_session()
        self.check_quality(step.name)
        self.refresh_live_geometry()           # the next pages' live angles rest on this take too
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
        """Run calibration.quality.check_trial on the recorded take; sets .report and .accepted."""
        from calibration.quality import check_trial
        state = self.trials[name]
        if state.trial is not None and state.trial.markers is None and self.files_mode:
            state.report, state.accepted, state.error = None, False, None   # waits for its marker file
            return state
        try:
            markers = self.trial_markers(name)
            report = check_trial(state.step.kind, markers, self._trial_angles(name, markers),
                                 glove=self._gate_glove(name), expected_duration_s=state.step.duration_s)
        except InputError as exc:
            state.report, state.accepted, state.error = None, False, str(exc)
            return state
        state.report, state.accepted = report, bool(report.ok) and not state.problems
        return state

    def _trial_angles(self, name: str, markers):
        """AngleTable of a take for the quality gate: marker-chain angles zeroed on the static take (no
        inverse-kinematics ambiguity), else the live estimator's, else None (only gaps are judged)."""
        from calibration.angle_table import AngleTable
        from calibration.marker_angles import marker_chain_angles
        static_name = next((n for n, t in self.trials.items() if t.step.kind == "static" and t.trial is not None), None)
        try:
            static = markers if name == static_name else self.trial_markers(static_name)
            if self.subject.side == "left":
                static, markers_r = static.mirrored(), markers.mirrored()
            else:
                markers_r = markers
            return marker_chain_angles(static, markers_r, self.subject.hand_length_mm)
        except Exception as exc:                  # reduced marker set or no static take yet
            log.info("marker-chain angles of %s not available (%s); using the live estimator", name, exc)
        try:
            est = self.live_angle_estimator() if name != "static" else self._estimator_from(markers)
            values = est.update(markers.points, markers.labels)
        except Exception as exc:                  # the gap check still runs
            log.warning("angles of %s not available for the quality check: %s", name, exc)
            return None
        return AngleTable(markers.time_s, tuple(est.columns), values)

    def _estimator_from(self, static):
        from calibration.live_angles import LiveAngleEstimator
        s = self.subject
        return LiveAngleEstimator(s.hand_length_mm, s.palm_width_mm, s.side, static=static)

    def accept_anyway(self, name: str) -> None:
        """The operator keeps a take the quality gate did not pass."""
        if self.trials[name].trial is not None:
            self.trials[name].accepted = True

    def trial_markers(self, name: str):
        """MarkerData of the current take of step `name` (its trial may be named `<name>_2`, ...)."""
        from devices.session_io import load_session, load_trial_markers
        session = load_session(self.session_folder)
        state = self.trials.get(name)
        take = state.trial.name if state is not None and state.trial is not None else name
        return load_trial_markers(session, session.trial(take))

    def recorded(self, name: str) -> bool:
        return self.trials[name].trial is not None

    def all_recorded(self) -> bool:
        return all(t.trial is not None for t in self.trials.values())

    def session_record(self, previous: Session | None = None) -> Session:
        """session.json contents: subject, devices, the CURRENT take of every recorded step.

        Earlier takes of a redone step leave `trials` (their files stay on disk) and are listed in
        extra.discarded_takes; extra keys written by others (the recorder's `recordings`) are kept."""
        glove = self.glove
        sensors = tuple(glove.names) if glove is not None else SENSORS_5DT14
        serial = getattr(glove, "serial", None)
        model = MODEL_14 + (" (simulated)" if glove is not None and glove.simulated else "")
        tracker = self.tracker
        tracker_info = (TrackerInfo(FILES_TRACKER_MODEL, self._files_rate_hz) if self.files_mode else
                        TrackerInfo(getattr(tracker, "description", None),
                                    tracker.rate_hz if tracker is not None else None))
        trials = tuple(t.trial for t in self.trials.values() if t.trial is not None)
        extra = dict(previous.extra) if previous is not None else {}
        if previous is not None:
            current = {t.name for t in trials}
            discarded = list(extra.get("discarded_takes", []))
            known = {d["name"] for d in discarded}
            for t in previous.trials:
                if t.name not in current and t.name not in known:
                    discarded.append({"name": t.name, "kind": t.kind, "markers": t.markers, "glove": t.glove,
                                      "validation": t.validation})
            if discarded:
                extra["discarded_takes"] = discarded
        extra["wizard"] = {"marker_set": self.marker_set, "glove_source": self.glove_choice,
                           "tracker_source": self.tracker_choice,
                           **({"labels_preset": self.files_labels_preset} if self.files_mode else {}),
                           **({"files_label_map": self.files_labels_map}
                              if self.files_mode and self.files_labels_map is not None else {}),
                           **({"files_units": self.files_units, "files_csv_rate_hz": self.files_csv_rate_hz}
                              if self.files_mode else {}),
                           **({"lsl_stream": {"name": self.lsl_stream.name, "source_id": self.lsl_stream.source_id,
                                              "host": self.lsl_stream.host, "type": self.lsl_stream.type}}
                              if self.lsl_mode and self.lsl_stream is not None else {}),
                           **({"lsl_label_map": self.lsl_labels_map}
                              if self.lsl_mode and self.lsl_labels_map is not None else {}),
                           "simulated": bool(self.simulated)}
        glove_check = self.glove_check_record()
        if glove_check is not None:
            extra["wizard"]["glove_check"] = glove_check
        labels = previous.labels if previous is not None else {}
        return Session(subject=self.subject, glove=GloveInfo(model, serial, sensors),
                       tracker=tracker_info,
                       trials=trials, labels=labels, extra=extra, path=self.session_folder)

    def _save_session(self) -> None:
        from devices.session_io import load_session, save_session
        previous = None
        if (self.session_folder / "session.json").is_file():
            previous = load_session(self.session_folder)
        save_session(self.session_folder, self.session_record(previous))

    # ------------------------------------------------------------- processing
    def process_options(self):
        from calibration.pipeline import ProcessOptions
        method = "reference" if self.marker_set == "reference" else "ik"
        return ProcessOptions(calibrate_against={"fingers": method, "thumb": method})

    def run_processing(self, progress=None, cancel=None):
        """The pipeline on the session folder (call from a worker thread). Stores and returns the result."""
        from contextlib import nullcontext

        from calibration.pipeline import process_session
        hand = self.simulated_hand
        # the simulated subject waits meanwhile (its clock stands still), not competing for the CPU
        with hand.hold() if hand is not None else nullcontext():
            result = process_session(self.session_folder, self.process_options(), progress=progress, cancel=cancel)
        self.process.result, self.process.stale, self.process.exported = result, False, ()
        return result

    def export(self) -> tuple[Path, Path]:
        """calibration.json + report.html into the session folder (write_outputs, atomic)."""
        from calibration.pipeline import write_outputs
        if self.process.result is None:
            raise RuntimeError("nothing processed yet")
        paths = tuple(Path(p) for p in write_outputs(self.process.result, self.session_folder))
        self.process.exported = paths
        return paths

    # -------------------------------------------- wizard pages (issue 12): live angles, glove check, review
    def _init_wizard_ui(self) -> None:
        self._live = None                    # the LiveAngleEstimator the recording pages plot
        self._live_key = None
        self._live_gen = 0
        self._live_lock = threading.Lock()
        self._live_threads: list[threading.Thread] = []
        self.live_error: str | None = None   # why the last geometry update failed (the plot goes on)
        self._gc = None                      # calibration.glove_check.GloveCheck of the current glove
        self._gc_for = (None, None)          # (glove source, subject side) it checks
        self._gc_seq = 0
        self._gc_report = None
        self._gc_passed_for = None           # (glove source, subject side) once it passed
        self.glove_accepted_broken: dict[str, str] = {}   # sensor -> the finding the operator accepted
        self._verdict = (None, None)         # (ProcessResult, its ReviewVerdict)
        self.shut_down = False               # True once shutdown() ran: sources stopped, takes on disk

    # live angles: the session's own geometry, refreshed in a worker after each take
    def live_estimator(self):
        """The live angle estimator the recording pages plot (calibration.live_angles.LiveAngleEstimator),
        one per subject, marker set, session and processing result; None without a subject. Made with the
        default geometry and at once refreshed from the session's takes (`refresh_live_geometry`)."""
        if self.subject is None:
            return None
        result = self.process.result
        key = (self.subject, self.marker_set, self.session_folder, id(result) if result is not None else None)
        if self._live is None or key != self._live_key:
            from calibration.live_angles import LiveAngleEstimator
            s = self.subject
            coupling = self._fitted_coupling() if getattr(result, "personalised", None) is not None else {}
            self._live = LiveAngleEstimator(s.hand_length_mm, s.palm_width_mm, s.side, marker_set=self.marker_set,
                                            coupling=coupling)
            self._live_key = key
            self.refresh_live_geometry()
        return self._live

    def refresh_live_geometry(self) -> bool:
        """Recompute the live estimator's geometry from the session's takes so far in a worker thread
        (`LiveGeometry.from_session`, 0.15-2 s) and swap it in (`set_geometry`: one attribute, the plots go on
        meanwhile). A newer request wins over an older one still running. False if there is nothing to
        build from (no estimator or session yet, or marker files from the lab's tracker)."""
        est, folder = self._live, self.session_folder
        if est is None or folder is None or self.files_mode or not (folder / "session.json").is_file():
            return False
        marker_set = self.marker_set
        with self._live_lock:
            self._live_gen += 1
            gen = self._live_gen

        def work():                          # worker thread: plain Python, no Qt
            from calibration.live_angles import LiveGeometry
            try:
                geometry = LiveGeometry.from_session(folder, marker_set)
            except Exception as exc:         # the live view must never stop the wizard
                log.warning("live angles: geometry of %s not updated: %s", folder, exc)
                self.live_error = str(exc)
                return
            with self._live_lock:
                if gen == self._live_gen and est is self._live:
                    est.set_geometry(geometry)
                    self.live_error = None

        th = threading.Thread(target=work, name="live-geometry", daemon=True)
        self._live_threads = [t for t in self._live_threads if t.is_alive()] + [th]
        th.start()
        return True

    @property
    def live_geometry_pending(self) -> bool:
        """A geometry update is still being computed."""
        return any(t.is_alive() for t in self._live_threads)

    def wait_live_geometry(self, timeout_s: float = 60.0) -> bool:
        """Wait for the geometry updates under way (tests, shutdown); True if none is left running."""
        for t in list(self._live_threads):
            t.join(timeout_s)
        return not self.live_geometry_pending

    def live_angles_text(self) -> str:
        """Plain words under the live plots: what the angles rest on, and whether an update is coming."""
        est = self._live
        if est is None:
            return ""
        text = est.description
        if self.live_geometry_pending:
            text += " Updating from the latest take..."
        elif self.live_error:
            text += " (The latest take could not be used for the live angles.)"
        return text

    # glove check: before the first take, every sensor responds and the glove is for the subject's hand
    def glove_check(self):
        """The glove check of the current glove and subject side (calibration.glove_check.GloveCheck), made
        anew when either changed; None without a glove."""
        side = self.subject.side if self.subject is not None else None
        if self.glove is None:
            return None
        if self._gc is None or self._gc_for[0] is not self.glove or self._gc_for[1] != side:
            self.restart_glove_check()
        return self._gc

    def restart_glove_check(self) -> None:
        """Start the glove check again (e.g. after re-seating the glove): min/max, findings and acceptances."""
        from calibration.glove_check import GloveCheck, glove_side
        g = self.glove
        side = self.subject.side if self.subject is not None else None
        self._gc = GloveCheck(g.names, side, glove_side(g)) if g is not None else None
        self._gc_for = (g, side)
        self._gc_seq = g.buffer.seq if g is not None else 0
        self._gc_report = None
        self._gc_passed_for = None
        self.glove_accepted_broken = {}

    def poll_glove_check(self):
        """Feed the glove's samples since the last call to the check; its report (GloveCheckReport), or None."""
        check = self.glove_check()
        if check is None:
            return None
        self._gc_seq, t, raw, _ = self.glove.buffer.read_since(self._gc_seq)
        if t.size or self._gc_report is None:
            if t.size:
                check.feed(t, raw.reshape(t.size, -1))
            self._gc_report = check.report()
        if self._glove_check_ok(self._gc_report):
            self._gc_passed_for = self._gc_for
        return self._gc_report

    def glove_latest_counts(self) -> dict:
        """{sensor: the glove's newest reading (counts)}; {} before any sample."""
        if self.glove is None:
            return {}
        _, raw = self.glove.buffer.latest(1)
        if raw.shape[0] == 0:
            return {}
        return dict(zip(self.glove.names, (float(v) for v in np.asarray(raw[-1]).ravel())))

    @property
    def glove_check_report(self):
        return self._gc_report

    def _glove_check_ok(self, report) -> bool:
        from calibration.glove_check import MIN_SAMPLES
        if report is None or report.side_ok is False or report.n_samples < MIN_SAMPLES:
            return False
        return all(s.ok or s.sensor in self.glove_accepted_broken for s in report.sensors)

    def glove_check_passed(self) -> bool:
        """Every sensor of the current glove responded (or was accepted as broken) and its side is not the
        other hand's; stays passed for this glove and subject side once it did."""
        side = self.subject.side if self.subject is not None else None
        p = self._gc_passed_for
        return p is not None and p[0] is self.glove and self.glove is not None and p[1] == side

    def accept_broken_sensor(self, sensor: str, accept: bool = True) -> None:
        """The operator accepts a sensor the check found dead, stuck, noisy or saturated as broken: the check
        passes without it, the quality gate does not judge it, and session.json records it
        (extra.wizard.glove_check.accepted_broken). accept=False takes that back."""
        if not accept:
            self.glove_accepted_broken.pop(sensor, None)
            if not self._glove_check_ok(self._gc_report):
                self._gc_passed_for = None
            return
        found = {s.sensor: s for s in (self._gc_report.problems() if self._gc_report is not None else ())}
        if sensor not in found:
            raise InputError("glove check", f"{sensor!r} has no finding to accept (only a dead, stuck, noisy "
                                            "or saturated sensor can be accepted as broken)")
        self.glove_accepted_broken[sensor] = found[sensor].message
        if self._glove_check_ok(self._gc_report):
            self._gc_passed_for = self._gc_for

    def glove_check_movement(self, phase: str) -> None:
        """What the subject is asked to do now ('bend': fists and an open hand, 'spread': the fingers apart
        and together); the simulator (and a replay) perform it."""
        if phase not in ("bend", "spread"):
            raise ValueError(f"phase {phase!r} (expected 'bend' or 'spread')")
        if not self.recording:
            self.set_movement("flexion" if phase == "bend" else "abad")

    def glove_check_record(self) -> dict | None:
        """The glove check's outcome for session.json (extra.wizard.glove_check), None if none ran."""
        r, check = self._gc_report, self._gc
        if r is None or check is None or self._gc_for[0] is not self.glove:
            return None

        def num(x):
            return round(float(x), 1) if np.isfinite(x) else None
        return {"passed": self.glove_check_passed(), "glove_side": check.glove_side,
                "subject_side": check.subject_side,
                "sensors": {s.sensor: {"state": s.state, "min": num(s.minimum), "max": num(s.maximum),
                                       "range": num(s.range)} for s in r.sensors},
                "accepted_broken": [{"sensor": k, "finding": v} for k, v in self.glove_accepted_broken.items()]}

    # quality gate: the take's glove and duration
    def _gate_glove(self, name: str):
        """The take's GloveData for the quality gate, without the sensors accepted as broken; None if the take
        has no glove file (InputError if it cannot be read)."""
        from devices.glove import GloveData
        from devices.session_io import load_session, load_trial_glove
        t = self.trials[name].trial
        if t is None or not t.glove:
            return None
        g = load_trial_glove(load_session(self.session_folder), t.name)
        keep = [i for i, s in enumerate(g.sensors) if s not in self.glove_accepted_broken]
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

    # review and export
    def review_verdict(self):
        """calibration.verdict.review_verdict of the last processing result (once per result), or None."""
        r = self.process.result
        if r is None:
            return None
        if self._verdict[0] is not r:
            from calibration.verdict import review_verdict
            self._verdict = (r, review_verdict(r))
        return self._verdict[1]

    def run_warnings(self) -> list:
        """What the last processing run found (devices.notices.Notice: warnings, then notes)."""
        w = getattr(self.process.result, "warnings", None)
        return list(w.warnings) + list(w.notes) if w is not None else []

    @property
    def report_path(self) -> Path | None:
        """report.html of the last export, or None."""
        paths = self.process.exported
        return Path(paths[1]) if len(paths) > 1 else None

    def quit_warning(self) -> str | None:
        """What quitting now would mean, plainly, or None when nothing has been recorded (no question to ask).
        Nothing is lost either way: every take is on disk as it is recorded. None after `shutdown()`."""
        if self.shut_down:
            return None
        if self.recording:
            return ("A recording is running. Quitting stops it; the samples recorded so far are saved, and "
                    f"every earlier take stays in {self.session_folder}.")
        if self.session_folder is None or not any(t.trial is not None for t in self.trials.values()):
            return None
        n = sum(1 for t in self.trials.values() if t.trial is not None)
        if self.process.exported:
            return f"The calibration is saved in {self.session_folder}."
        who = self.subject.id if self.subject is not None else "the subject"
        return (f"Nothing is lost: the {n} recording(s) of this session are saved in {self.session_folder}. "
                f"To continue later, start handcal and pick {who} again.")

    # ------------------------------------------------------------ try it live
    def calibration_path(self) -> Path | None:
        """The calibration.json this session exported (None before Export)."""
        paths = self.process.exported
        return Path(paths[0]) if paths else None

    def prepare_try_live(self):
        """(slow, ~1-2 s: call from a worker) -> app.try_live_session.TryLiveParts: the exported calibration
        and the mocap angle estimator on the whole session's geometry (`LiveGeometry.from_session`, with the
        processed DIP-PIP coupling). InputError if nothing was exported or the glove does not match it."""
        from app.try_live_session import TryLiveParts
        path = self.calibration_path()
        if path is None:
            raise InputError("calibration", "save the calibration first (Export page)")
        from calibration.calibration_file import load_calibration
        from calibration.live_angles import LiveAngleEstimator, LiveGeometry
        calibration = load_calibration(path)
        s = self.subject
        estimator = None
        if self.tracker is not None and self.session_folder is not None:
            geometry = LiveGeometry.from_session(self.session_folder, self.marker_set)
            estimator = LiveAngleEstimator(s.hand_length_mm, s.palm_width_mm, s.side, geometry=geometry,
                                           coupling=self._fitted_coupling())
        return TryLiveParts(calibration, path, estimator)

    def start_try_live(self, parts):
        """Begin "Try it live" on the running glove (and tracker, if live) with prepared parts; returns the
        TryLiveSession the page polls (`poll()` -> TryLiveView)."""
        from app.try_live_session import TryLiveSession
        self.stop_try_live()
        if self.glove is None:
            raise InputError("devices", "no glove is running (Devices page)")
        tracker = self.tracker if parts.estimator is not None else None
        self.try_live = TryLiveSession(parts, self.glove, tracker)
        return self.try_live

    def stop_try_live(self) -> None:
        self.try_live = None

    def start_angle_stream(self, name: str | None = None) -> str:
        """Publish the calibrated glove as an LSL `JointAngles` stream (as `handcal stream`) on its own thread;
        returns the stream's name (default `handcal <subject id>`). InputError for a bad name or before Export."""
        from calibration.calibration_file import load_calibration
        from calibration.stream import BackgroundAngleStream
        from devices.lsl_clock import check_stream_name
        self.stop_angle_stream()
        path = self.calibration_path()
        if path is None:
            raise InputError("calibration", "save the calibration first (Export page)")
        if self.glove is None:
            raise InputError("devices", "no glove is running (Devices page)")
        name = check_stream_name(name if name else f"handcal {self.subject.id}", "stream name")
        self.angle_stream = BackgroundAngleStream(load_calibration(path), self.glove, name)
        return name

    def stop_angle_stream(self) -> None:
        stream, self.angle_stream = self.angle_stream, None
        if stream is not None:
            stream.stop()

    # --------------------------------------------------------------- shutdown
    def shutdown(self) -> None:
        """Finish a running recording (files are written), stop the angle stream and both sources."""
        self.shut_down = True                   # quitting asks nothing any more (quit_warning: None)
        try:
            if self._recorder is not None:
                self.cancel_recording()
            self.stop_try_live()
            self.stop_angle_stream()
        finally:
            for src in {id(s): s for s in (self.glove, self.tracker) if s is not None}.values():
                try:
                    src.stop()
                except Exception:
                    log.exception("stopping %r", src)
