"""`WizardController`: the one object the wizard's pages talk to, a thin coordinator of plain services.

Pages never touch a device, a file or another page: they call this object. It is plain Python (no Qt),
so it can be driven from a test or a script. Each concept has its home in `handcal.app.services`:

    sessions   SessionStore     data folder, subject, session folder, session.json, resume
    devices    DeviceManager    glove and tracker sources (simulator, replay, 5DT, files, LSL)
    takes      TakeRecorder     the protocol's takes: recording on source time, naming, quality gate
    markers    MarkerImporter   files mode: each take's marker file from the lab's software
    marker_check MarkerCheck    before the first take: what the markers allow for the method, the consent
    glove_checks GloveCheckState the glove check before the first take
    live       LiveView         the live angle estimator and its geometry refresh worker
    processing Processing       pipeline run, export, verdict, warnings, report path
    outputs    LiveOutputs      "Try it live" and the LSL angle stream

This class keeps the wizard's marker-set choice, wires the services together (who is told when a take
or a setting changes) and delegates every call; the names are the pages' and tests' API.
"""
from __future__ import annotations

from pathlib import Path

from handcal.core.records import Subject

from handcal.app.protocol import MARKER_SETS, Step, make_protocol
from handcal.app.services.device_manager import (FILES_TRACKER_MODEL, GLOVE_CHOICES, LSL_FIND_TIMEOUT_S,  # noqa: F401
                                         LSL_OPEN_TIMEOUT_S, TRACKER_CHOICES, DeviceManager)
from handcal.app.services.glove_check import GloveCheckState
from handcal.app.services.live_view import LiveView
from handcal.app.services.marker_check import MarkerCheck
from handcal.app.services.marker_import import MarkerImporter
from handcal.app.services.processing import Processing, ProcessState  # noqa: F401  (ProcessState: re-exported)
from handcal.app.services.session_store import SessionStore
from handcal.app.services.take_recorder import TakeRecorder, TrialState
from handcal.app.services.try_live import LiveOutputs


def _forward(service: str, name: str, doc: str | None = None, writable: bool = False) -> property:
    """A property reading (and, if writable, setting) `self.<service>.<name>`."""
    def get(self):
        return getattr(getattr(self, service), name)

    def put(self, value):
        setattr(getattr(self, service), name, value)
    return property(get, put if writable else None, doc=doc or f"`{service}.{name}`")


class WizardController:
    """Session state + sources + recorder. `speed` > 1 runs the simulator (and the protocol) faster."""

    def __init__(self, data_root=None, simulate: bool | None = None, speed: float = 1.0,
                 validation_repeats: int = 2, glove_enumerator=None, duration_scale: float = 1.0,
                 hid_module=None, recover: bool = True, held_poses: bool = False):
        """hid_module: stands in for hidapi's `hid` module (enumerate(), device()) for the 5DT glove,
        e.g. handcal.devices.live.fake_hid.FakeHidModule in tests; None = the real hidapi (imported lazily).
        recover: turn unfinished recordings of earlier runs into trials now (see `recoveries`).
        held_poses: the protocol offers the two held poses (optional steps) for later re-donnings (`docs/redon.md`)."""
        self.marker_set = "reference"
        self.steps = make_protocol(validation_repeats, duration_scale, held_poses)
        self.shut_down = False               # True once shutdown() ran: sources stopped, takes on disk
        self.sessions = SessionStore(data_root, recover=recover)
        self.devices = DeviceManager(speed, glove_enumerator, hid_module, subject=lambda: self.sessions.subject,
                                     recording=lambda: self.takes.recording,
                                     settings_changed=self._settings_changed)
        self.processing = Processing(lambda: self.sessions.folder, lambda: self.marker_set,
                                     lambda: self.devices.simulated_hand)
        self.glove_checks = GloveCheckState(self.devices, lambda: self.sessions.subject,
                                            lambda: self.takes.recording)
        self.marker_check = MarkerCheck(self.devices, lambda: self.marker_set)
        self.takes = TakeRecorder(self.steps, self.sessions, self.devices,
                                  ensure_folder=self.ensure_session_folder, save_session=self._save_session,
                                  take_changed=self._take_changed, coupling=self.processing.fitted_coupling,
                                  accepted_broken=lambda: self.glove_checks.accepted_broken,
                                  expected_labels=self.expected_markers,
                                  live_take=lambda name: self._live_takes.get(name))
        self.markers = MarkerImporter(self.sessions, self.devices, self.takes, save_session=self._save_session,
                                      take_changed=self.processing.mark_stale, expected_labels=self.expected_markers)
        self._live_takes: dict = {}          # step name -> its last take's live angles (LiveView.end_take)
        self.live = LiveView(lambda: self.sessions.subject, lambda: self.marker_set, lambda: self.sessions.folder,
                             lambda: self.devices.files_mode, lambda: self.processing.state.result)
        self.outputs = LiveOutputs(self.sessions, self.devices, self.processing, lambda: self.marker_set)
        if simulate is None:
            simulate = not self.gloves_found
        self.default_glove = "simulated" if simulate else "5dt"
        self.default_tracker = "simulated" if simulate else "replay"

    # ------------------------------------------------------------ wiring
    def _save_session(self) -> None:
        """session.json from the current takes, the devices and the wizard's settings (SessionStore.save)."""
        wizard = {"marker_set": self.marker_set, **self.devices.wizard_record()}
        glove_check = self.glove_checks.record()
        if glove_check is not None:
            wizard["glove_check"] = glove_check
        marker_check = self.marker_check.record()
        if marker_check is not None:
            wizard["marker_check"] = marker_check
        self.sessions.save(self.takes.current_trials(), self.glove_checks.glove_info(self.devices.glove_info()),
                           self.devices.tracker_info(), wizard)

    def _settings_changed(self) -> None:
        """A device setting session.json keeps changed: rewrite it once there is one."""
        if self.sessions.has_session_file:
            self._save_session()

    def _take_changed(self) -> None:
        """A new take was saved and checked: processing is stale; the live angles rest on it too."""
        self.processing.mark_stale()
        self.live.refresh()

    # ------------------------------------------------------------ subject and session (SessionStore)
    data = _forward("sessions", "data", "handcal.devices.files.storage.DataFolder in use")
    data_root = _forward("sessions", "data_root", "the data folder")
    subject = _forward("sessions", "subject", "the current Subject or None")
    session_folder = _forward("sessions", "folder", "the current session folder (None before the first take)",
                              writable=True)
    resumed_from = _forward("sessions", "resumed_from")
    recoveries = _forward("sessions", "recoveries")

    def set_data_root(self, root) -> None:
        """Use another data folder (subjects, sessions, calibrations); recovers what a crash left there.
        Only before a session has started: a running session stays in its folder."""
        self.sessions.set_data_root(root)

    def known_subjects(self) -> list[str]:
        return self.sessions.known_subjects()

    def load_subject(self, subject_id: str) -> Subject | None:
        """The stored details of an existing subject, or None if there is none (InputError if damaged)."""
        return self.sessions.load_subject(subject_id)

    def subject_history(self, subject_id: str) -> tuple[int, int]:
        """(earlier calibrations kept, unfinished recordings that can be recovered) of a stored subject."""
        return self.sessions.subject_history(subject_id)

    def set_subject(self, subject_id, side, hand_length_mm, palm_width_mm) -> Subject:
        """Validate (InputError naming the field), store subject.json. A new subject starts a new session."""
        subject = Subject(subject_id, side, float(hand_length_mm), float(palm_width_mm))
        if self.sessions.set_subject(subject):
            self.reset_session()
        if self.session_folder is not None:
            self._save_session()
        return subject

    def set_operator(self, operator: str | None, notes: str | None = None) -> None:
        """Who runs the session and their notes (free text), saved in session.json and shown in the report."""
        self.sessions.set_operator(operator, notes)
        if self.session_folder is not None:
            self._save_session()

    operator = _forward("sessions", "operator", "who runs the session (session.json `operator`) or None")
    notes = _forward("sessions", "notes", "the operator's notes (session.json `notes`) or None")

    def reset_session(self) -> None:
        """Forget the recorded trials (they stay on disk in the old session folder)."""
        self.sessions.folder = None
        self.takes.reset()
        self.processing.reset()

    def resumable_session(self, subject_id: str) -> Path | None:
        """The subject's newest session if it has recordings but no calibration (an interrupted run)."""
        return self.sessions.resumable_session(subject_id)

    def session_take_titles(self, folder) -> list[str]:
        """The steps an interrupted session folder has a take of, by the titles the wizard shows, in protocol
        order ('Knuckles (MCP) (interrupted)' for a take cut short by quitting); InputError if unreadable."""
        from handcal.devices.files.session_io import load_session
        out = []
        for name, trial in self.takes.latest_takes(load_session(folder)).items():
            step = self.takes.step(name)
            note = (" (interrupted)" if trial.extra.get("interrupted") else
                    " (recovered)" if trial.extra.get("recovered") else "")
            out.append((step.short or step.title) + note)
        return out

    def session_take_names(self, folder) -> list[str]:
        """The takes a session folder's session.json lists (InputError, one line, if it cannot be read)."""
        return self.sessions.take_names(folder)

    def recovered_in(self, folder) -> tuple[str, ...]:
        """Trials recovered at start-up in this session folder."""
        return self.sessions.recovered_in(folder)

    def resume_session(self, folder) -> list[str]:
        """Continue an interrupted run: its session folder becomes the current one and each step gets
        that session's latest take of it (`TakeRecorder.adopt`), quality-checked again. Returns the step
        names that have a take. InputError (one line) if session.json is unreadable or another subject's."""
        session = self.sessions.open_for_resume(folder)
        self.processing.reset()
        found = self.takes.adopt(session)
        self.live.refresh()
        return found

    def donnings(self, subject_id: str) -> list:
        """The subject's donnings with a calibration: [(calibration.json, 'markers' | 're-donned, ...')]."""
        return self.sessions.donnings(subject_id)

    def previous_calibrations(self) -> list[Path]:
        return self.sessions.previous_calibrations()

    def unfinished_recordings(self) -> dict:
        return self.sessions.unfinished_recordings()

    def ensure_session_folder(self) -> Path:
        return self.sessions.ensure_folder(on_new=self._save_session)

    # ------------------------------------------------------------ devices (DeviceManager)
    FILE_UNITS = DeviceManager.FILE_UNITS
    speed = _forward("devices", "speed")
    glove = _forward("devices", "glove", "the glove source in use (handcal.devices.live.sources.StreamSource) or None")
    tracker = _forward("devices", "tracker", "the tracker source in use or None (files mode: none)")
    glove_choice = _forward("devices", "glove_choice")
    tracker_choice = _forward("devices", "tracker_choice")
    gloves_found = _forward("devices", "gloves_found")
    replay_folder = _forward("devices", "replay_folder", writable=True)
    files_labels_preset = _forward("devices", "files_labels_preset")
    files_labels_map = _forward("devices", "files_labels_map")
    files_units = _forward("devices", "files_units")
    files_csv_rate_hz = _forward("devices", "files_csv_rate_hz")
    lsl_stream = _forward("devices", "lsl_stream")
    lsl_labels_map = _forward("devices", "lsl_labels_map")
    source_message = _forward("devices", "source_message")
    simulated = _forward("devices", "simulated", "True if either live source is simulated (the window says so)")
    simulated_hand = _forward("devices", "simulated_hand", "the virtual hand behind the simulated sources, or None")
    files_mode = _forward("devices", "files_mode", "the markers come as files from the lab's tracker software")
    lsl_mode = _forward("devices", "lsl_mode", "the tracker is (to be) a marker stream of the lab's LSL bridge")
    _simulation = _forward("devices", "_simulation", "(tracker, glove) of the shared virtual subject (tests)",
                           writable=True)

    def _simulation_pair(self):
        return self.devices._simulation_pair()

    def set_glove(self, choice: str, replay_folder=None, glove_index: int = 0) -> None:
        """'simulated', '5dt' (the n-th glove found) or 'replay' (a session; sets the tracker too)."""
        self.devices.set_glove(choice, replay_folder, glove_index)

    def set_tracker(self, choice: str, replay_folder=None, labels_preset: str | None = None,
                    lsl_source=None) -> None:
        """'simulated', 'replay', 'files' (labels_preset: a handcal.devices.labels.PRESETS key) or 'lsl' (lsl_source
        from `open_lsl_source`); see DeviceManager.set_tracker."""
        self.devices.set_tracker(choice, replay_folder, labels_preset, lsl_source)

    def reconnect(self, which: str) -> None:
        """Re-open a source ('glove', 'tracker' or 'both'); a recording goes on with the same take."""
        self.devices.reconnect(which)

    def source_problems(self) -> list[str]:
        """Plain-words problems of the live sources, e.g. 'Glove disconnected - plug it back in'."""
        return self.devices.source_problems()

    def set_movement(self, kind: str) -> None:
        """Simulator: the virtual subject performs `kind`; replay: the session's trial of that kind."""
        self.devices.set_movement(kind)

    def source_time(self) -> float | None:
        """The newest time stamp the live sources have emitted (their clock, s); None before any."""
        return self.devices.source_time()

    def required_markers(self) -> tuple[str, ...]:
        """The labels of the chosen marker set (the method's)."""
        return MARKER_SETS[self.marker_set]

    def expected_markers(self) -> tuple[str, ...]:
        """The labels each take should hold: the marker set's, or those of it there are when a reduced
        calibration was agreed (MarkerCheck)."""
        return self.marker_check.expected_labels(self.required_markers())

    # what the markers allow, before the first take (MarkerCheck)
    def marker_support(self):
        """handcal.calibration.checks.marker_support.MarkerSupport of the tracker's labels and the chosen method, or None
        (files mode before a lab file was checked, or no tracker)."""
        return self.marker_check.support()

    def marker_support_for(self, labels, mapping):
        """What the method could compute from these file or stream labels under `mapping` (the label table)."""
        from handcal.calibration.checks.marker_support import marker_support
        match = self.devices.check_label_map_for(labels, mapping)
        return marker_support(tuple(match.mapping), self.marker_set, tuple(match.dorsum))

    def note_checked_marker_file(self, labels, where: str) -> None:
        self.marker_check.note_checked_file(labels, where)

    def accept_reduced_markers(self, yes: bool = True) -> None:
        self.marker_check.accept_reduced(yes)
        if self.sessions.has_session_file:
            self._save_session()

    def markers_ready(self) -> bool:
        """The first take may be recorded: every angle can be computed, or the reduced calibration is agreed."""
        return self.marker_check.ready()

    def markers_seen(self, window_s: float = 0.5) -> dict[str, bool]:
        """{expected label: seen in >= 80 % of the last `window_s` of tracker frames}."""
        return self.devices.markers_seen(self.expected_markers(), window_s)

    def all_markers_seen(self) -> bool:
        seen = self.markers_seen()
        return bool(seen) and all(seen.values())

    # files mode and the label mapping table
    def files_label_map(self) -> dict:
        return self.devices.files_label_map()

    def set_files_reading(self, units: str = "mm", csv_rate_hz: float | None = None) -> None:
        self.devices.set_files_reading(units, csv_rate_hz)

    def survey_marker_file(self, path, rate_hz: float | None = None, unit_scale: float | None = None,
                           window_s=None):
        return self.devices.survey_marker_file(path, rate_hz, unit_scale, window_s)

    def set_files_label_map(self, mapping) -> dict:
        return self.devices.set_files_label_map(mapping)

    def needs_marker_file(self, name: str) -> bool:
        return self.takes.needs_marker_file(name)

    def import_marker_file(self, name: str, path, window_s=None, rate_hz: float | None = None,
                           unit_scale: float | None = None) -> TrialState:
        """Files mode: the lab tracker's marker file of step `name`'s current take (MarkerImporter.import_file)."""
        return self.markers.import_file(name, path, window_s, rate_hz, unit_scale)

    def label_presets(self) -> tuple[str, ...]:
        return self.devices.label_presets()

    def suggest_labels(self, labels, given=None):
        return self.devices.suggest_labels(labels, given)

    def check_label_map_for(self, labels, mapping):
        return self.devices.check_label_map_for(labels, mapping)

    # LSL tracker
    def find_lsl_streams(self, timeout: float = LSL_FIND_TIMEOUT_S) -> list:
        return self.devices.find_lsl_streams(timeout)

    def open_lsl_source(self, stream, labels_map=None, timeout: float = LSL_OPEN_TIMEOUT_S):
        return self.devices.open_lsl_source(stream, labels_map, timeout)

    def lsl_label_map(self) -> dict:
        return self.devices.lsl_label_map()

    def set_lsl_label_map(self, mapping) -> dict:
        return self.devices.set_lsl_label_map(mapping)

    def lsl_labels(self) -> tuple[str, ...]:
        return self.devices.lsl_labels()

    def lsl_label_seen(self, window_s: float = 2.0) -> dict[str, float]:
        return self.devices.lsl_label_seen(window_s)

    def lsl_notes(self) -> tuple[str, ...]:
        return self.devices.lsl_notes()

    def tracker_clock_info(self) -> dict | None:
        return self.devices.tracker_clock_info()

    # ------------------------------------------------------------ takes (TakeRecorder)
    trials = _forward("takes", "trials", "step name -> TrialState")
    recording = _forward("takes", "recording", "a take is being recorded")

    def step(self, name: str) -> Step:
        return self.takes.step(name)

    def recording_elapsed_s(self) -> float:
        return self.takes.recording_elapsed_s()

    def recording_counts(self) -> tuple[int, int]:
        return self.takes.recording_counts()

    def start_recording(self, name: str, t_start: float | None = None) -> None:
        """Start recording step `name` at t_start on the sources' clock (default: their newest time now)."""
        self.takes.start_recording(name, t_start)
        tracker = self.devices.tracker
        self.live.begin_take(self.takes.step(name).kind, tracker.rate_hz if tracker is not None else 60.0)

    def stop_recording(self, duration_s: float | None = None) -> TrialState:
        """Stop (at the sources' newest time, or duration_s after the start), save, run the quality gate
        (which judges the take's live angles as the plots showed them too)."""
        name = self.takes.recording_step
        if name is not None:
            self._live_takes[name] = self.live.end_take()
        return self.takes.stop_recording(duration_s)

    def cancel_recording(self) -> None:
        """Stop without using the take (its files are still written: nothing recorded is lost)."""
        self.live.end_take()
        self.takes.cancel_recording()

    def live_tick(self) -> bool:
        """The recording page's timer during a take: the live angles refit the take's own centres as it goes."""
        return self.live.tick()

    def check_quality(self, name: str) -> TrialState:
        return self.takes.check_quality(name)

    def accept_anyway(self, name: str) -> None:
        self.takes.accept_anyway(name)

    def trial_markers(self, name: str):
        return self.takes.trial_markers(name)

    def recorded(self, name: str) -> bool:
        return self.takes.recorded(name)

    def all_recorded(self) -> bool:
        return self.takes.all_recorded()

    def take_fraction(self, name: str) -> float:
        return self.takes.take_fraction(name)

    def failed_trial(self, message: str) -> str | None:
        """The step whose file a (processing) error message names."""
        return self.takes.failed_trial(message)

    def live_angle_estimator(self):
        """A LiveAngleEstimator for the current subject (posed relative to the static trial if recorded)."""
        return self.takes.gate_estimator()

    def quit_warning(self) -> str | None:
        """What quitting now would mean, plainly, or None when nothing has been recorded (or after `shutdown()`).
        Nothing is lost either way: every take is on disk as it is recorded."""
        if self.shut_down:
            return None
        return self.takes.quit_warning(exported=bool(self.process.exported))

    # ------------------------------------------------------------ glove check (GloveCheckState)
    glove_accepted_broken = _forward("glove_checks", "accepted_broken", "sensor -> the finding accepted as broken")
    glove_check_report = _forward("glove_checks", "report")

    def glove_check(self):
        return self.glove_checks.check()

    def restart_glove_check(self) -> None:
        self.glove_checks.restart()

    def poll_glove_check(self):
        return self.glove_checks.poll()

    def glove_latest_counts(self) -> dict:
        return self.glove_checks.latest_counts()

    def glove_check_passed(self) -> bool:
        return self.glove_checks.passed()

    def accept_broken_sensor(self, sensor: str, accept: bool = True) -> None:
        self.glove_checks.accept_broken(sensor, accept)
        self._settings_changed()                 # glove.broken_sensors, once there is a session.json

    def glove_check_movement(self, phase: str) -> None:
        self.glove_checks.ask_movement(phase)

    glove_check_step = _forward("glove_checks", "phase", "the glove check's step: bend, spread, order, done")
    glove_check_reps = _forward("glove_checks", "reps", "repetitions of the fist / spread seen so far")

    def glove_order_progress(self):
        return self.glove_checks.order_progress()

    def glove_order_result(self):
        return self.glove_checks.order_result()

    def apply_glove_order(self) -> dict:
        """Use the sensor order the glove check found (the glove reorders every block; session.json keeps it)."""
        sensor_map = self.glove_checks.apply_order()
        self._settings_changed()
        return sensor_map

    def redo_glove_movement(self, sensor: str) -> None:
        self.glove_checks.redo_movement(sensor)

    glove_order_corrected = _forward("glove_checks", "order_corrected", "the order correction applied (read -> real)")
    glove_can_write_raw = _forward("glove_checks", "can_write_raw")
    glove_raw_log_path = _forward("glove_checks", "raw_log_path")

    def start_glove_raw_log(self, path):
        return self.glove_checks.start_raw_log(path)

    def stop_glove_raw_log(self) -> int:
        return self.glove_checks.stop_raw_log()

    def glove_check_record(self) -> dict | None:
        return self.glove_checks.record()

    # ------------------------------------------------------------ live angles (LiveView)
    live_error = _forward("live", "error")
    live_geometry_pending = _forward("live", "pending")

    def live_estimator(self):
        return self.live.estimator()

    def refresh_live_geometry(self) -> bool:
        return self.live.refresh()

    def wait_live_geometry(self, timeout_s: float = 60.0) -> bool:
        return self.live.wait(timeout_s)

    def live_angles_text(self) -> str:
        return self.live.text()

    # ------------------------------------------------------------ processing and export (Processing)
    process = _forward("processing", "state", "ProcessState: result, stale, exported")
    report_path = _forward("processing", "report_path", "report.html of the last export, or None")

    def process_options(self):
        return self.processing.options()

    def run_processing(self, progress=None, cancel=None):
        """The pipeline on the session folder (call from a worker thread). Stores and returns the result."""
        return self.processing.run(progress, cancel)

    def export(self) -> tuple[Path, Path]:
        return self.processing.export()

    def review_verdict(self):
        return self.processing.review_verdict()

    def run_warnings(self) -> list:
        return self.processing.run_warnings()

    def calibration_path(self) -> Path | None:
        return self.processing.calibration_path

    # ------------------------------------------------------------ try it live, angle stream (LiveOutputs)
    try_live = _forward("outputs", "try_live")
    angle_stream = _forward("outputs", "angle_stream")

    def prepare_try_live(self):
        return self.outputs.prepare_try_live()

    def start_try_live(self, parts):
        return self.outputs.start_try_live(parts)

    def stop_try_live(self) -> None:
        self.outputs.stop_try_live()

    def rezero_try_live(self) -> str:
        return self.outputs.rezero_try_live()

    # ------------------------------------------------------------ re-donning (handcal.app.services.redon)
    def start_redon(self, calibration_path):
        """A re-donning of the current subject from an earlier calibration: a new glove-only session folder of the
        subject (listed with its donnings), on the running glove (the default glove is opened if none runs)."""
        from handcal.app.services.redon import RedonRun
        if self.sessions.subject is None:
            from handcal.core.errors import InputError
            raise InputError("subject", "choose the subject first")
        if self.devices.glove is None:
            self.set_glove(self.default_glove)
        folder = self.sessions.data.new_session_folder(self.sessions.subject.id)
        return RedonRun(calibration_path, folder, self.devices.glove)

    def start_angle_stream(self, name: str | None = None, anonymous: bool = False) -> str:
        return self.outputs.start_angle_stream(name, anonymous)

    def stop_angle_stream(self) -> None:
        self.outputs.stop_angle_stream()

    # ------------------------------------------------------------ shutdown
    def shutdown(self) -> None:
        """Finish a running recording (files are written; the take is kept as its step's take, marked
        interrupted), stop the angle stream and both sources."""
        self.shut_down = True                   # quitting asks nothing any more (quit_warning: None)
        try:
            if self.takes.recording:
                self.takes.interrupt_recording()
            self.stop_try_live()
            self.stop_angle_stream()
        finally:
            self.devices.stop_all()
