"""`MarkerImporter`: files mode, a take's marker file from the lab's own tracker software (no Qt).

After the glove take, the operator picks the lab's file (.c3d / .tsv / .trc / .csv); it is read with the
label map, units and rate the DeviceManager keeps, cut to a window if given, written into the session as
`<take>.c3d` (atomically), set as the take's markers in session.json, and quality-checked. What the
plausibility checks one take allows find (units, side, label order, identical digits) is said in plain
lines; a labels problem is reported as such (never a redo); a bad file changes nothing.
"""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Callable

from handcal.core.errors import InputError

from handcal.app.services.take_recorder import TrialState

log = logging.getLogger(__name__)


class MarkerImporter:
    """store: SessionStore; devices: DeviceManager (files reading settings); takes: TakeRecorder (the steps'
    takes and their quality gate). take_changed(): a take's data changed (processing is stale);
    save_session() writes session.json."""

    def __init__(self, store, devices, takes, *, save_session: Callable[[], None],
                 take_changed: Callable[[], None] = lambda: None, expected_labels: Callable = lambda: None):
        self._expected_labels = expected_labels      # () -> the labels the takes should hold, None: all
        self._store = store
        self._devices = devices
        self._takes = takes
        self._save_session = save_session
        self._take_changed = take_changed

    def import_file(self, name: str, path, window_s=None, rate_hz: float | None = None,
                    unit_scale: float | None = None) -> TrialState:
        """Files mode: the lab tracker's marker file (.c3d / .tsv / .trc / .csv) of step `name`'s current take.

        Read with the label map (`files_label_map`), only `window_s` (start, end) s of it if given (end None:
        to the end of the file), written as
        `<session>/<take>.c3d`, set as the take's markers in session.json (atomically), then the quality gate
        runs (rate_hz: the tracker's rate, for a CSV without times). A bad file sets `.marker_error` (its
        one-line InputError) and changes nothing: the glove take stays. A file whose labels do not map (no hand frame, or labels the step needs not in the file) sets
        `.labels_problem` instead, and the quality gate does not run: a labels problem, never a redo. Another
        file may be imported for the same take later (it replaces the converted copy; the lab's file is
        never touched). unit_scale: mm per file unit for files that do not state their units (TSV, CSV;
        default `files_units`); rate_hz default `files_csv_rate_hz`, else the last imported file's.
        What the checks of `handcal.calibration.checks.plausibility` that need no other take find (size and units, side,
        label order, identical digits) goes to `.marker_notes`; markers a unit factor off are refused."""
        import dataclasses
        from handcal.calibration.checks.trial_quality import RULES
        from handcal.devices.files.c3d_io import write_c3d
        from handcal.devices.labels import labels_problem
        from handcal.devices.files.session_io import check_window, read_markers
        state = self._takes.trials[name]
        dev = self._devices
        state.marker_error = state.labels_problem = None
        state.labels_fixable = True
        state.marker_notes = ()
        if state.trial is None or state.trial.glove is None:
            state.marker_error = "Record the glove take first, then choose its marker file."
            return state
        path = Path(path)
        state.marker_path = str(path)
        try:
            scale = unit_scale if unit_scale is not None else dev.FILE_UNITS[dev.files_units]
            markers = read_markers(path, dev.files_label_map(), unit_scale=scale,
                                   rate_hz=rate_hz or dev.files_csv_rate_hz or dev.files_rate_hz)
            if window_s is not None and window_s[1] is None:      # to the end of the file
                window_s = (window_s[0], (markers.points.shape[0] - 1) / markers.rate_hz)
            window = check_window(window_s, f"{path}: window") if window_s is not None else None
            if window is not None:
                markers = markers.window(*window)
            if markers.points.shape[0] < 2:
                raise InputError(path, f"{markers.points.shape[0]} marker frame(s) (expected a recorded take)")
            need = RULES.get(state.step.kind, ((),))[0]
            expected = self._expected_labels()
            if expected is not None:
                need = tuple(lab for lab in need if lab in set(expected))
            problem = labels_problem(markers, need, str(path))
            if problem is not None:
                from handcal.devices.labels import is_cluster_label
                from handcal.hand_model.marker_labels import SPEC_LABELS
                spec = {lab.upper() for lab in SPEC_LABELS}
                unused = [lab for lab in markers.labels if lab.upper() not in spec and not is_cluster_label(lab)]
                state.labels_problem = str(problem)
                state.labels_fixable = bool(unused)      # labels left that a map could take as the missing ones
                return state
            notes = self._import_findings(state.step.kind, markers, path)
        except InputError as exc:
            state.marker_error = str(exc)
            return state
        except OSError as exc:                    # unreadable (permissions, vanished): still one line
            state.marker_error = str(InputError(path, f"cannot be read ({exc.strerror or exc})"))
            return state
        take = state.trial.name
        target = self._store.folder / f"{take}.c3d"
        write_c3d(target, markers)                # atomic (temp file + os.replace)
        extra = {**dict(state.trial.extra), "markers_imported_from": str(path.resolve()),
                 **({"markers_window_s": list(window)} if window is not None else {})}
        state.trial = dataclasses.replace(state.trial, markers=target.name, extra=extra)
        dev.files_rate_hz = float(markers.rate_hz)
        state.marker_warning = self._coverage_warning(markers, take)
        state.marker_notes = notes
        self._take_changed()
        self._save_session()
        self._takes.check_quality(name)
        return state

    def _coverage_warning(self, markers, take: str) -> str | None:
        """A line if the marker file's duration differs clearly from the glove take's (not the same take?)."""
        try:
            glove = self._store.take_glove(take)
        except InputError:
            return None
        g = float(glove.time_s[-1] - glove.time_s[0]) if glove.time_s.size > 1 else 0.0
        m = (markers.points.shape[0] - 1) / markers.rate_hz
        if abs(m - g) > max(1.0, 0.2 * g):
            return (f"The marker file lasts {m:.1f} s, the glove take {g:.1f} s: is it the same take, "
                    "started together with the glove?")
        return None

    def _import_findings(self, kind: str, markers, path) -> tuple[str, ...]:
        """The plausibility checks one imported take allows (`handcal.calibration.checks.plausibility`), as plain lines:
        a static take against the subject's hand size (an InputError, i.e. refused, when a unit factor off)
        and its label order; a movement take's side against the subject's, given an imported static
        take; two digits moving as one. Processing runs them all again on the whole session."""
        from handcal.calibration.personalised.hand_frame import DorsumFrame
        from handcal.calibration.checks.plausibility import identical_digits, knuckle_order, scale_check, side_check
        from handcal.core.notices import Warnings
        s = self._store.subject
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
            trials = self._takes.trials
            st = trials.get(next((n for n, t in trials.items() if t.step.kind == "static"), ""))
            if st is not None and st.trial is not None and st.trial.markers:
                try:
                    static = flip(self._takes.trial_markers(st.step.name))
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
