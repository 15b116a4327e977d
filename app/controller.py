"""`WizardController`: builds the wizard's services, wires them to each other, and shuts them down.

Pages never touch a device, a file or another page: they call the services this object holds, as public
attributes (each concept has its home in `handcal.app.services`):

    sessions     SessionStore     data folder, subject, session folder, session.json, resume
    devices      DeviceManager    glove and tracker sources (simulator, replay, 5DT, files, LSL)
    takes        TakeRecorder     the protocol's takes: recording on source time, naming, quality gate
    markers      MarkerImporter   files mode: each take's marker file from the lab's software
    marker_check MarkerCheck      before the first take: what the markers allow for the method, the consent
    glove_checks GloveCheckState  the glove check before the first take
    live         LiveView         the live angle estimator and its geometry refresh worker
    processing   Processing       pipeline run, export, verdict, warnings, report path
    outputs      LiveOutputs      "Try it live" and the LSL angle stream

This class keeps the wizard's marker-set choice, wires the services together (who is told when a take
or a setting changes), and holds the few steps that change two or more services at once (a new subject,
a take's start and stop with its live angles, resuming a session, a glove-check or marker decision that
session.json keeps, a re-donning, quitting). Everything else is called on the service itself, e.g.
`controller.devices.set_glove("simulated")`, `controller.takes.trials[name]`, `controller.processing.export()`.
"""
from __future__ import annotations

import logging
from pathlib import Path

from handcal.core.errors import InputError
from handcal.core.records import Subject
from handcal.core.trial_kinds import HELD_KINDS

from handcal.app.background import SHUTDOWN_WAIT_S as BACKGROUND_WAIT_S, BackgroundPool
from handcal.app.protocol import MARKER_SETS, held_poses_chosen, make_protocol
from handcal.app.services.device_manager import DeviceManager
from handcal.app.services.glove_check import GloveCheckState
from handcal.app.services.live_view import LiveView
from handcal.app.services.marker_check import MarkerCheck
from handcal.app.services.marker_import import MarkerImporter
from handcal.app.services.processing import Processing
from handcal.app.services.session_store import SessionStore
from handcal.app.services.take_recorder import TakeRecorder, TrialState
from handcal.app.services.try_live import LiveOutputs

log = logging.getLogger(__name__)
SHUTDOWN_WAIT_S = 30.0          # a guard: the live geometry's worker takes 0.15-2 s


class WizardController:
    """The services of one wizard run, wired together. `speed` > 1 runs the simulator (and the protocol) faster."""

    def __init__(self, data_root=None, simulate: bool | None = None, speed: float = 1.0,
                 validation_repeats: int = 2, glove_enumerator=None, duration_scale: float = 1.0,
                 hid_module=None, recover: bool = True, held_poses: bool = False):
        """hid_module: stands in for hidapi's `hid` module (enumerate(), device()) for the 5DT glove,
        e.g. handcal.devices.live.fake_hid.FakeHidModule in tests; None = the real hidapi (imported lazily).
        recover: turn unfinished recordings of earlier runs into trials now (see `sessions.recoveries`).
        held_poses: the protocol offers the two held poses (optional steps) for later re-donnings (`docs/redon.md`);
        the start-up flag `--held-poses`, which presets the Subject page's choice (`set_held_poses`)."""
        self.marker_set = "reference"
        self.held_poses_preset = bool(held_poses)
        self.held_poses = bool(held_poses)
        # every step the protocol can have (the held poses too): the wizard makes a page for each; `steps` are
        # those of the protocol chosen now, the same Step objects
        self.all_steps = make_protocol(validation_repeats, duration_scale, held_poses=True)
        self.steps = self._protocol_steps(self.held_poses)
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
        self.background = BackgroundPool()  # the pages' blocking calls (a stream search, opening it, Try it live)
        if simulate is None:
            simulate = not self.devices.gloves_found
        self.default_glove = "simulated" if simulate else "5dt"
        self.default_tracker = "simulated" if simulate else "replay"

    # ------------------------------------------------------------ wiring
    def _save_session(self) -> None:
        """session.json from the current takes, the devices and the wizard's settings (SessionStore.save)."""
        wizard = {"marker_set": self.marker_set, "held_poses": self.held_poses, **self.devices.wizard_record()}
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

    # ------------------------------------------------------------ subject and session
    def set_subject(self, subject_id, side, hand_length_mm, palm_width_mm) -> Subject:
        """Validate (InputError naming the field), store subject.json. A new subject starts a new session."""
        subject = Subject(subject_id, side, float(hand_length_mm), float(palm_width_mm))
        if self.sessions.set_subject(subject):
            self.reset_session()
        if self.sessions.folder is not None:
            self._save_session()
        return subject

    def set_operator(self, operator: str | None, notes: str | None = None) -> None:
        """Who runs the session and their notes (free text), saved in session.json and shown in the report."""
        self.sessions.set_operator(operator, notes)
        if self.sessions.folder is not None:
            self._save_session()

    def reset_session(self) -> None:
        """Forget the recorded trials (they stay on disk in the old session folder)."""
        self.sessions.folder = None
        self.takes.reset()
        self.processing.reset()

    def resume_session(self, folder, held_poses: bool | None = None) -> list[str]:
        """Continue an interrupted run: its session folder becomes the current one and each step gets
        that session's latest take of it (`TakeRecorder.adopt`), quality-checked again. Returns the step
        names that have a take. InputError (one line) if session.json is unreadable or another subject's.
        held_poses: the protocol's held poses (None: as the session chose them, `protocol.held_poses_chosen`);
        a session with a take of a held pose keeps them either way."""
        session = self.sessions.open_for_resume(folder)
        held = bool(held_poses) if held_poses is not None else bool(held_poses_chosen(session))
        held = held or any(t.kind in HELD_KINDS for t in session.trials)
        self.held_poses = held
        self.steps = self._protocol_steps(held)
        self.takes.set_steps(self.steps)
        self.processing.reset()
        found = self.takes.adopt(session)
        self.live.refresh()
        return found

    # ------------------------------------------------------------ the protocol's steps (the held poses or not)
    def _protocol_steps(self, held_poses: bool) -> tuple:
        return tuple(s for s in self.all_steps if held_poses or s.kind not in HELD_KINDS)

    def session_held_poses(self, folder) -> bool | None:
        """Whether the session in `folder` chose the held poses (None: it does not say; InputError if unreadable)."""
        from handcal.devices.files.session_io import load_session
        return held_poses_chosen(load_session(folder))

    def set_held_poses(self, on: bool) -> None:
        """The operator's choice (Subject page): the protocol offers the two held poses (fist, bottle grasp), the
        anchors of a later re-donning without markers, or not. The steps are rebuilt (a step kept keeps its take;
        the wizard's side panel follows `steps`); session.json keeps the choice (extra.wizard.held_poses).
        InputError when leaving them out would drop a recorded take of one, or during a take."""
        on = bool(on)
        if on == self.held_poses:
            return
        if self.takes.recording:
            raise InputError("held poses", "a take is being recorded")
        if not on and any(self.takes.recorded(s.name) for s in self.steps if s.kind in HELD_KINDS):
            raise InputError("held poses", "a held pose is already recorded in this session, so they stay in it "
                                           "(start a new session to leave them out)")
        self.held_poses = on
        self.steps = self._protocol_steps(on)
        self.takes.set_steps(self.steps)
        self._settings_changed()

    def ensure_session_folder(self) -> Path:
        """The current session folder, made (and session.json written) on first use."""
        return self.sessions.ensure_folder(on_new=self._save_session)

    # ------------------------------------------------------------ the marker set and what the markers allow
    def required_markers(self) -> tuple[str, ...]:
        """The labels of the chosen marker set (the method's)."""
        return MARKER_SETS[self.marker_set]

    def expected_markers(self) -> tuple[str, ...]:
        """The labels each take should hold: the marker set's, or those of it there are when a reduced
        calibration was agreed (MarkerCheck)."""
        return self.marker_check.expected_labels(self.required_markers())

    def marker_support_for(self, labels, mapping):
        """What the method could compute from these file or stream labels under `mapping` (the label table)."""
        from handcal.calibration.checks.marker_support import marker_support
        match = self.devices.check_label_map_for(labels, mapping)
        return marker_support(tuple(match.mapping), self.marker_set, tuple(match.dorsum))

    def accept_reduced_markers(self, yes: bool = True) -> None:
        """The operator agrees (or no longer agrees) to a reduced calibration; session.json keeps it."""
        self.marker_check.accept_reduced(yes)
        if self.sessions.has_session_file:
            self._save_session()

    def markers_seen(self, window_s: float = 0.5) -> dict[str, bool]:
        """{expected label: seen in >= 80 % of the last `window_s` of tracker frames}."""
        return self.devices.markers_seen(self.expected_markers(), window_s)

    def all_markers_seen(self) -> bool:
        seen = self.markers_seen()
        return bool(seen) and all(seen.values())

    # ------------------------------------------------------------ takes with their live angles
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

    def quit_warning(self) -> str | None:
        """What quitting now would mean, plainly, or None when nothing has been recorded (or after `shutdown()`).
        Nothing is lost either way: every take is on disk as it is recorded."""
        if self.shut_down:
            return None
        return self.takes.quit_warning(exported=bool(self.processing.state.exported))

    # ------------------------------------------------------------ glove check decisions session.json keeps
    def accept_broken_sensor(self, sensor: str, accept: bool = True) -> None:
        self.glove_checks.accept_broken(sensor, accept)
        self._settings_changed()                 # glove.broken_sensors, once there is a session.json

    def apply_glove_order(self) -> dict:
        """Use the sensor order the glove check found (the glove reorders every block; session.json keeps it)."""
        sensor_map = self.glove_checks.apply_order()
        self._settings_changed()
        return sensor_map

    # ------------------------------------------------------------ re-donning (handcal.app.services.redon)
    def start_redon(self, calibration_path):
        """A re-donning of the current subject from an earlier calibration: a new glove-only session folder of the
        subject (listed with its donnings), on the running glove (the default glove is opened if none runs), with
        the glove check's record, its accepted broken sensors and the order it applied (the dialog runs the check
        first: `glove_checks`, the glove's order through `StreamSource.set_sensor_map`)."""
        from handcal.app.services.redon import RedonRun
        if self.sessions.subject is None:
            raise InputError("subject", "choose the subject first")
        if self.devices.glove is None:
            self.devices.set_glove(self.default_glove)
        folder = self.sessions.data.new_session_folder(self.sessions.subject.id)
        return RedonRun(calibration_path, folder, self.devices.glove, glove_check=self.glove_checks.record(),
                        broken_sensors=self.glove_checks.accepted_broken)

    # ------------------------------------------------------------ shutdown
    def shutdown(self) -> None:
        """Finish a running recording (files are written; the take is kept as its step's take, marked
        interrupted), stop the angle stream and both sources (their threads joined), wait for the live
        geometry's worker, and close the pages' background pool: its calls not started cancelled, the running
        ones waited for (`app.background.SHUTDOWN_WAIT_S`), its threads joined (no thread of this wizard
        outlives it)."""
        self.shut_down = True                   # quitting asks nothing any more (quit_warning: None)
        try:
            if self.takes.recording:
                self.takes.interrupt_recording()
            self.outputs.stop_try_live()
            self.outputs.stop_angle_stream()
        finally:
            try:
                self.devices.stop_all()
            finally:
                try:
                    if not self.live.wait(SHUTDOWN_WAIT_S):
                        log.warning("the live geometry's worker still runs after %g s", SHUTDOWN_WAIT_S)
                finally:
                    if not self.background.shutdown():
                        log.warning("a background call still runs after %g s", BACKGROUND_WAIT_S)
