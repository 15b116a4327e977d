"""`DeviceManager`: the wizard's two live sources, the glove and the tracker (no Qt).

Glove: 'simulated', '5dt' (a 5DT Data Glove 14 Ultra over hidapi) or 'replay'. Tracker: 'simulated',
'replay' (both streams from one recorded session, on one clock), 'files' (no live tracker: each take's
marker file comes from the lab's own software, read with the label map, units and rate kept here) or
'lsl' (a marker stream of the lab's Lab Streaming Layer bridge, through its label map). The simulated
glove and tracker share one virtual subject (created once, sized as the subject; its glove warms as
`glove_drift` says, `SimulatedHand`). Also: reconnecting,
the sources' problems in plain words, the movement the simulator (or a replay) performs, and which
markers the tracker sees.
"""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Callable

import numpy as np

from handcal.core.errors import InputError
from handcal.core.options import check_choice
from handcal.core.units import UNIT_TO_MM
from handcal.devices.glove_5dt import MODEL_14, SENSORS_5DT14
from handcal.core.records import GloveInfo, TrackerInfo

log = logging.getLogger(__name__)

GLOVE_CHOICES = ("simulated", "5dt", "replay")
TRACKER_CHOICES = ("simulated", "replay", "files", "lsl")
FILES_TRACKER_MODEL = "lab tracker (marker files imported)"
LSL_FIND_TIMEOUT_S = 1.0          # how long a search for LSL marker streams listens (s)
LSL_OPEN_TIMEOUT_S = 5.0          # how long opening a chosen stream may wait for it (s)


class DeviceManager:
    """The glove and tracker in use and how they were chosen. `speed` > 1 runs the simulator (and a replay)
    faster. subject(): the current Subject or None (the virtual hand's size); recording(): a take is being
    recorded (a replay then keeps its trial); settings_changed(): called when a setting kept in
    session.json changed (files reading, label maps, the LSL stream).

    glove_enumerator: stands in for `handcal.devices.live.hid_5dt.enumerate_gloves`; hid_module: stands in for
    hidapi's `hid` module (e.g. handcal.devices.live.fake_hid.FakeHidModule in tests); None = the real hidapi."""

    FILE_UNITS = UNIT_TO_MM

    def __init__(self, speed: float = 1.0, glove_enumerator=None, hid_module=None,
                 subject: Callable = lambda: None, recording: Callable[[], bool] = lambda: False,
                 settings_changed: Callable[[], None] = lambda: None):
        self.speed = float(speed)
        self._enumerate = glove_enumerator
        self._hid = hid_module
        self._subject = subject
        self._recording = recording
        self._settings_changed = settings_changed
        self.glove = None
        self.tracker = None
        self.glove_choice = None
        self.tracker_choice = None
        self.replay_folder: Path | None = None
        self.files_labels_preset: str | None = None   # tracker 'files': handcal.devices.labels.PRESETS key or None
        self.files_labels_map: dict | None = None     # tracker 'files': a map edited in the wizard (wins)
        self.files_rate_hz: float | None = None       # tracker 'files': the rate of the last imported file
        self.files_units = "mm"                       # tracker 'files': units of files that do not state them
        self.files_csv_rate_hz: float | None = None   # tracker 'files': the rate of CSV files without times
        self.lsl_stream = None                        # tracker 'lsl': the LslStreamRecord in use (or last chosen)
        self.lsl_labels_map: dict | None = None       # tracker 'lsl': the map the operator settled on
        self.source_message: str | None = None        # the latest problem switching a source (replay), one line
        self._simulation = None                       # (tracker, glove) of the shared virtual subject
        self.glove_drift: float | None = None         # the simulated glove's warm-up, counts (None: drawn; 0: warm)
        self._replay_session = None
        self._replay_kind = None
        self.gloves_found = self.find_gloves()

    def find_gloves(self) -> list:
        try:
            if self._enumerate is not None:
                return list(self._enumerate())
            from handcal.devices.live.hid_5dt import enumerate_gloves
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
            from handcal.devices.simulator.live import simulated_devices
            from handcal.devices.simulator.subject import VirtualSubject
            virtual = None
            subject = self._subject()
            if subject is not None:            # the virtual hand has the entered size and side
                virtual = VirtualSubject(0, subject.hand_length_mm, subject.palm_width_mm, subject.side)
            self._simulation = simulated_devices(seed=0, speed=self.speed, subject=virtual, occlusion=0.0,
                                                 glove_drift=self.glove_drift)
        return self._simulation

    def set_glove(self, choice: str, replay_folder=None, glove_index: int = 0) -> None:
        """Choose the glove source: 'simulated', '5dt' (the n-th glove found) or 'replay' (a session).

        Replay drives both streams from one recorded session (one clock), so it sets the tracker too."""
        check_choice(choice, GLOVE_CHOICES, "glove")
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
            from handcal.devices.live.hid_5dt import Glove5DT
            path = self.gloves_found[glove_index].path if self.gloves_found else None
            src = Glove5DT(path, hid_module=self._hid, auto_reconnect=True)
        self.glove, self.glove_choice = src, choice
        self._stop_source(old)
        src.start()

    def set_tracker(self, choice: str, replay_folder=None, labels_preset: str | None = None,
                    lsl_source=None) -> None:
        """Choose the tracker source: 'simulated', 'replay' (a recorded session folder, sets the glove too),
        'files' (the lab records markers with its own software; each take's marker file is imported
        after the glove take, see `import_marker_file`; labels_preset: a handcal.devices.labels.PRESETS key) or
        'lsl' (a marker stream of the lab's LSL bridge: lsl_source from `open_lsl_source`, started here;
        None = no stream chosen yet, the tracker is then none)."""
        check_choice(choice, TRACKER_CHOICES, "tracker")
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

    def _leave_replay(self) -> None:
        """A tracker of its own ends a replay, which drove both streams: the glove becomes simulated."""
        if self.glove_choice == "replay":
            self._stop_replay()
            if self.glove is None:
                self.set_glove("simulated")

    def _use_files_tracker(self, labels_preset: str | None) -> None:
        from handcal.devices.labels import PRESETS
        if labels_preset is not None and labels_preset not in PRESETS:
            raise InputError("label preset", f"unknown preset {labels_preset!r} (expected one of "
                                             f"{', '.join(PRESETS)} or none)")
        self._leave_replay()
        old, self.tracker = self.tracker, None
        self.tracker_choice = "files"
        self.files_labels_preset = labels_preset
        self._stop_source(old)

    def files_label_map(self) -> dict:
        """The label map applied to imported marker files (spec label -> file label; {} = none): the one
        set with `set_files_label_map`, else the preset's."""
        from handcal.devices.labels import PRESETS
        if self.files_labels_map is not None:
            return dict(self.files_labels_map)
        return dict(PRESETS[self.files_labels_preset]) if self.files_labels_preset else {}

    def set_files_reading(self, units: str = "mm", csv_rate_hz: float | None = None) -> None:
        """Files mode: how the lab's files are read where they do not say: their units ('mm', 'cm', 'm':
        Qualisys TSV, plain CSV) and the rate of a CSV without a time column (Hz; None: none given).
        InputError naming the field. Kept in session.json `wizard.files_units` / `files_csv_rate_hz`."""
        check_choice(units, self.FILE_UNITS, "units")
        if csv_rate_hz is not None:
            try:
                csv_rate_hz = float(csv_rate_hz)
            except (TypeError, ValueError):
                raise InputError("CSV rate", f"{csv_rate_hz!r} is not a number (expected Hz)") from None
            if not (0.0 < csv_rate_hz <= 10000.0):
                raise InputError("CSV rate", f"{csv_rate_hz:g} Hz (expected 0 - 10000 Hz)")
        self.files_units, self.files_csv_rate_hz = units, csv_rate_hz
        self._settings_changed()

    def survey_marker_file(self, path, rate_hz: float | None = None, unit_scale: float | None = None,
                           window_s=None):
        """Files mode, the mapping table: what a marker file holds (labels, rate, frames, gaps) and the
        suggested map, starting from the current one (handcal.devices.files.marker_survey.MarkerSurvey). InputError for a
        file that cannot be read. rate_hz: for a CSV without a time column (default: the last imported
        file's rate); unit_scale: mm per file unit where the file does not say; window_s: only that part."""
        from handcal.devices.files.marker_survey import survey_marker_file
        scale = unit_scale if unit_scale is not None else self.FILE_UNITS[self.files_units]
        if window_s is not None and window_s[1] is None:          # to the end of the file
            window_s = (window_s[0], float("inf"))
        return survey_marker_file(path, self.files_label_map() or None, scale,
                                  rate_hz or self.files_csv_rate_hz or self.files_rate_hz, window_s)

    def set_files_label_map(self, mapping) -> dict:
        """Files mode: the map the operator settled on (spec label -> file label, `dorsum` a list; None goes
        back to the preset). Validated (InputError naming the entry); kept with the session (session.json
        `wizard.files_label_map`) and applied to every marker file imported from now on."""
        self.files_labels_map = _checked_label_map(mapping)
        self._settings_changed()
        return self.files_label_map()

    # lsl: a live marker stream from the lab tracker's Lab Streaming Layer bridge ----------
    @property
    def lsl_mode(self) -> bool:
        """True when the tracker is (to be) a marker stream of the lab's LSL bridge."""
        return self.tracker_choice == "lsl"

    def find_lsl_streams(self, timeout: float = LSL_FIND_TIMEOUT_S) -> list:
        """The marker streams on the network (handcal.devices.live.lsl_markers.LslStreamRecord: name, type, channel_count,
        rate_hz, host, source_id, marker_labels). Blocks `timeout` s listening: call it from a worker.
        LslUnavailable if pylsl cannot be loaded."""
        from handcal.devices.live.lsl_markers import list_marker_streams
        return list_marker_streams(timeout)

    def open_lsl_source(self, stream, labels_map=None, timeout: float = LSL_OPEN_TIMEOUT_S):
        """An LslMarkerSource for `stream` (an LslStreamRecord), not started, its labels through labels_map
        (default: `lsl_label_map()`). Blocks while it resolves the stream: call it from a worker, then hand
        the source to `set_tracker("lsl", lsl_source=...)` on the GUI thread. Reads no controller state
        but the map."""
        from handcal.devices.live.lsl_markers import LslMarkerSource
        lmap = self.lsl_label_map() if labels_map is None else dict(labels_map)
        return LslMarkerSource(stream=stream, labels_map=lmap or None, timeout=timeout)

    def take_lsl_source(self, source) -> bool:
        """The LslMarkerSource `open_lsl_source` made in a worker becomes the tracker if the LSL tracker is
        still the choice (True); else (the operator chose another tracker meanwhile) it is stopped unused (False)."""
        if not self.lsl_mode:
            source.stop()
            return False
        self.set_tracker("lsl", lsl_source=source)
        return True

    def _use_lsl_tracker(self, source) -> None:
        self._leave_replay()
        old, self.tracker = self.tracker, source
        self.tracker_choice = "lsl"
        if source is not None:
            self.lsl_stream = source.stream
        self._stop_source(old)
        if source is not None:
            source.start()
        self._settings_changed()

    def lsl_label_map(self) -> dict:
        """The label map the LSL stream's labels go through (spec label -> stream label; {} = none)."""
        return dict(self.lsl_labels_map) if self.lsl_labels_map is not None else {}

    def set_lsl_label_map(self, mapping) -> dict:
        """LSL mode: the map the operator settled on (as `set_files_label_map`; kept in session.json under
        `wizard.lsl_label_map`). The running source keeps its labels until it is reopened with it
        (`open_lsl_source`): the recorded C3D files then carry spec labels."""
        self.lsl_labels_map = _checked_label_map(mapping)
        self._settings_changed()
        return self.lsl_label_map()

    def lsl_labels(self) -> tuple[str, ...]:
        """The marker labels of the LSL stream in use (as the stream spells them), () without one."""
        src = self.tracker if self.lsl_mode else None
        if src is not None:
            return tuple(src.layout.labels)
        return tuple(self.lsl_stream.marker_labels) if self.lsl_stream is not None else ()

    def lsl_notes(self) -> tuple[str, ...]:
        """LSL mode: how the stream is read (its rate, units, channels set aside, repeated names, and that
        default names `Marker0...` can only be matched in the label map table), one sentence each."""
        if not self.lsl_mode:
            return ()
        src = self.tracker
        if src is not None:
            return tuple(src.notes)
        return tuple(self.lsl_stream.notes) if self.lsl_stream is not None else ()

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

    # the mapping table's back end (files and LSL) ----------------------------------------
    def label_presets(self) -> tuple[str, ...]:
        from handcal.devices.labels import PRESETS
        return tuple(PRESETS)

    def suggest_labels(self, labels, given=None):
        """handcal.devices.labels.suggest_label_map: a LabelSuggestion for these file or stream labels, starting from
        `given` (a map or a preset name; None: the best preset if most of its labels are there)."""
        from handcal.devices.labels import suggest_label_map
        return suggest_label_map(tuple(labels), given or None)

    def check_label_map_for(self, labels, mapping):
        """The map applied to these labels (handcal.devices.labels.match_labels -> LabelMatch); InputError naming the
        entry if the map is not valid or does not fit them."""
        from handcal.devices.labels import check_label_map, match_labels
        check_label_map(mapping, "label map")
        return match_labels(tuple(labels), mapping or None, "label map")

    # replay: both streams from one recorded session, trial by trial -------
    def _start_replay(self, folder, kind: str = "static") -> None:
        from handcal.devices.files.session_io import load_session
        folder = folder if folder is not None else self.replay_folder
        if folder is None:
            raise InputError("replay", "choose a recorded session folder to replay")
        session = load_session(folder)              # InputError names the file and field
        self.replay_folder = Path(folder)
        self._replay_session = session
        self._replay_kind = None
        self._replay_trial(kind)

    def _replay_trial(self, kind: str) -> None:
        from handcal.devices.live.replay import ReplayClock, ReplayGlove, ReplayMarkers
        from handcal.devices.files.session_io import load_trial_glove, load_trial_markers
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
        if self.glove_choice == "replay" and self._replay_kind != kind and not self._recording():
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

    def markers_seen(self, need, window_s: float = 0.5) -> dict[str, bool]:
        """{label of `need`: seen in >= 80 % of the last `window_s` of tracker frames}."""
        if self.tracker is None:
            return {lab: False for lab in need}
        n = max(2, int(window_s * self.tracker.rate_hz))
        _, pts = self.tracker.buffer.latest(n)
        upper = [lab.upper() for lab in self.tracker.names]
        if pts.shape[0] == 0:
            return {lab: False for lab in need}
        ok = np.isfinite(pts).all(axis=2).mean(axis=0) >= 0.8
        return {lab: (lab.upper() in upper and bool(ok[upper.index(lab.upper())])) for lab in need}

    # ------------------------------------------------------------ what session.json says of the devices
    def glove_info(self) -> GloveInfo:
        glove = self.glove
        sensors = tuple(glove.names) if glove is not None else SENSORS_5DT14
        serial = getattr(glove, "serial", None)
        model = MODEL_14 + (" (simulated)" if glove is not None and glove.simulated else "")
        return GloveInfo(model, serial, sensors)

    def tracker_info(self) -> TrackerInfo:
        tracker = self.tracker
        return (TrackerInfo(FILES_TRACKER_MODEL, self.files_rate_hz) if self.files_mode else
                TrackerInfo(getattr(tracker, "description", None), tracker.rate_hz if tracker is not None else None))

    def wizard_record(self) -> dict:
        """The sources' part of session.json `extra.wizard`: how they were chosen and read."""
        return {"glove_source": self.glove_choice, "tracker_source": self.tracker_choice,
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

    def source_time(self) -> float | None:
        """The newest time stamp the live sources have emitted (their clock, s); None before any.

        Everything that times a take (countdown, window, elapsed time, auto-stop) uses this clock,
        never the wall clock: a source that runs late, or a simulator slower than its speed, is cut right."""
        ts = [s.newest_time for s in (self.glove, self.tracker) if s is not None]
        ts = [t for t in ts if t is not None]
        return max(ts) if ts else None

    def stop_all(self) -> None:
        """Stop both sources (each once), logging what fails."""
        for src in {id(s): s for s in (self.glove, self.tracker) if s is not None}.values():
            try:
                src.stop()
            except Exception:
                log.exception("stopping %r", src)


def _checked_label_map(mapping):
    """An operator's label map validated (InputError naming the entry), lists for the dorsum cluster, as
    session.json keeps it; None stays None (back to the preset)."""
    from handcal.devices.labels import check_label_map
    if mapping is None:
        return None
    checked = check_label_map(mapping, "label map")
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in checked.items()}
