"""Tracker source "files": the glove records live, each take's marker file comes from the lab's tracker.

The lab's files are the C3D files of a simulated session (one converted to TRC); the glove is the
simulator's. Screenshots of the changed pages go to tmp_path/screenshots (and $HANDCAL_SCREENSHOTS).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pytestqt")

from tests.helpers_sim_clock import WAIT_MS, pass_glove_check, pause, record_take  # noqa: E402
from tests.helpers_wizard import next_page, open_wizard, run_paused, simulator_session, to_devices  # noqa: E402
from tests.helpers_wizard import save_shot  # noqa: E402

SPEED = float("inf")          # unpaced: the tests step the simulated clock (tests/helpers_sim_clock.py)


@pytest.fixture(scope="module")
def lab_session(tmp_path_factory) -> Path:
    """A simulated session standing in for the lab tracker's exports (its .c3d files)."""
    return simulator_session(tmp_path_factory, "lab_session", duration_scale=0.6, validation_repeats=0)


def _record(page, c, qtbot, name):
    assert page.step.name == name
    record_take(page, c, qtbot)


def _lab_export(src: Path, dst: Path, seconds: float) -> Path:
    """The lab's file of a take: the first `seconds` of a simulated trial (started and stopped with the glove)."""
    from handcal.devices.files.c3d_io import write_c3d
    from handcal.devices.markers import MarkerData
    from handcal.devices.files.session_io import read_markers
    from handcal.devices.files.trc import write_trc
    m = read_markers(src)
    n = int(round(seconds * m.rate_hz)) + 1
    assert n <= m.points.shape[0], "the simulated trial is shorter than the glove take"
    cut = MarkerData(m.labels, m.points[:n], m.rate_hz)
    dst.parent.mkdir(parents=True, exist_ok=True)
    (write_trc if dst.suffix == ".trc" else write_c3d)(dst, cut)
    return dst


def _glove_seconds(c, name) -> float:
    from handcal.devices.files.session_io import load_session, load_trial_glove
    g = load_trial_glove(load_session(c.sessions.folder), c.takes.trials[name].trial.name)
    return float(g.time_s[-1] - g.time_s[0])


def _same(a, b) -> bool:
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


def test_files_tracker_end_to_end(qtbot, qapp, tmp_path, lab_session):
    from handcal.devices.files.session_io import load_session, read_markers

    w = open_wizard(qtbot, qapp, tmp_path, speed=SPEED, duration_scale=0.6)
    c = w.controller
    try:
        dp = to_devices(w, qtbot, tracker="files")    # from the lab's tracker: only the glove must run
        assert c.devices.files_mode and c.devices.tracker is None and c.devices.files_label_map() == {}
        assert dp.preset.isEnabled()
        run_paused(w, qtbot)
        qtbot.waitUntil(dp.isComplete, timeout=WAIT_MS)
        assert "lab's tracker" in dp.tracker_box.status.text() and dp.files_hint.isVisible()
        assert "lab's own tracker software" in dp.files_hint.text()
        assert w.banner.isVisible() and w.banner.text().endswith("simulated glove, marker files")
        save_shot(w, "files_02_devices", tmp_path)
        next_page(w, qtbot)
        pass_glove_check(w, qtbot)                     # the glove is live: checked as with a live tracker
        next_page(w, qtbot)
        # Markers: no live check, the picture and a plain note; Next once a lab file's labels are checked
        mp = w.markers_page
        assert not mp.isComplete() and mp.files_note.isVisible() and not mp.view.isVisible()
        assert "cannot check them live" in mp.files_note.text()
        assert "Check a lab file's labels first" in mp.support.text() and not mp.check_btn.isHidden()
        mp.check_marker_file(lab_session / "static.c3d").use_btn.click()
        mp.poll()
        assert mp.isComplete() and "Every angle can be computed" in mp.support.text(), mp.support.text()
        save_shot(w, "files_03_markers", tmp_path)
        next_page(w, qtbot)

        # static: glove take, then a bad marker file, then the lab's C3D
        page = w.trial_pages["static"]
        assert w.currentPage() is page and page.files_box.isVisible()
        assert "same take" in page.files_box.note.text() and "\u00b10.5 s" in page.files_box.note.text()
        assert not page.files_box.choose_btn.isEnabled()                      # nothing recorded yet
        _record(page, c, qtbot, "static")
        st = c.takes.trials["static"]
        assert c.takes.needs_marker_file("static") and st.trial.markers is None and st.trial.glove
        assert page.files_box.choose_btn.isEnabled() and not page.isComplete()
        assert "choose this take's marker file" in page.quality.text()
        glove_csv = c.sessions.folder / st.trial.glove
        glove_bytes = glove_csv.read_bytes()

        bad = tmp_path / "bad.c3d"
        bad.write_text("this is not a C3D file\n")
        page.files_box.choose_marker_file(bad)
        msg = page.files_box.marker_msg.text()
        assert page.files_box.marker_msg.isVisible() and str(bad) in msg and "\n" not in msg
        assert c.takes.needs_marker_file("static") and not page.isComplete()
        assert glove_csv.read_bytes() == glove_bytes                 # the glove take stays
        saved = load_session(c.sessions.folder).trial(st.trial.name)
        assert saved.glove == st.trial.glove and saved.markers is None
        assert not (c.sessions.folder / f"{st.trial.name}.c3d").exists()
        save_shot(w, "files_04_static_bad_file", tmp_path)

        static_file = _lab_export(lab_session / "static.c3d", tmp_path / "lab_export" / "static.c3d",
                                  _glove_seconds(c, "static"))
        page.files_box.choose_marker_file(static_file)
        assert not page.files_box.marker_msg.isVisible() and not page.files_box.marker_warn.isVisible()
        assert st.trial.markers == f"{st.trial.name}.c3d"
        saved = load_session(c.sessions.folder).trial(st.trial.name)
        assert saved.markers == st.trial.markers and saved.glove == st.trial.glove
        assert saved.extra["markers_imported_from"] == str(static_file.resolve())
        imported = read_markers(c.sessions.folder / saved.markers)
        lab = read_markers(static_file)
        assert imported.labels == lab.labels and _same(imported.points, lab.points)
        assert st.report is not None and st.report.ok, (st.error, st.report and st.report.messages)
        assert page.files_box.marker_path.text().endswith("static.c3d") and page.isComplete()
        save_shot(w, "files_04_static", tmp_path)
        next_page(w, qtbot)

        # mcp_fe: the lab's file as TRC, set through the controller (the page follows)
        page = w.trial_pages["mcp_fe"]
        assert w.currentPage() is page
        _record(page, c, qtbot, "mcp_fe")
        trc = _lab_export(lab_session / "mcp_fe.c3d", tmp_path / "lab_export" / "mcp_fe.trc",
                          _glove_seconds(c, "mcp_fe"))
        state = c.markers.import_file("mcp_fe", trc)
        assert state.marker_error is None and state.trial.markers == f"{state.trial.name}.c3d"
        assert state.report is not None and state.report.ok, (state.error, state.report and state.report.messages)
        qtbot.waitUntil(lambda: "Recording looks good" in page.quality.text(), timeout=WAIT_MS)   # page polls
        assert page.isComplete() and page.files_box.marker_path.text() == str(trc.resolve())
        assert not page.files_box.marker_warn.isVisible() and "No marker angles live" in page.angles_note.text()
        save_shot(w, "files_05_mcp_fe", tmp_path)
        session = load_session(c.sessions.folder)
        assert [(t.kind, t.markers is not None, t.glove is not None) for t in session.trials] == [
            ("static", True, True), ("mcp_fe", True, True)]
        assert session.tracker.model.startswith("lab tracker") and session.tracker.rate_hz == lab.rate_hz
        assert session.extra["wizard"]["tracker_source"] == "files"
        assert not (c.sessions.folder / ".recording").exists() or not any((c.sessions.folder / ".recording").iterdir())
    finally:
        c.shutdown()


def test_import_applies_the_label_preset_and_checks_the_take(tmp_path, lab_session):
    """Controller only: the preset's label map is applied, a file before its glove take is refused,
    a file much shorter than the glove take gets a warning, a redo waits for its own file."""
    from handcal.app.controller import WizardController
    from handcal.devices.files.c3d_io import write_c3d
    from handcal.devices.labels import PRESETS
    from handcal.devices.markers import MarkerData
    from handcal.devices.files.session_io import load_session, read_markers

    c = WizardController(tmp_path / "data", simulate=True, speed=SPEED, validation_repeats=0,
                         glove_enumerator=lambda: [], recover=False)
    try:
        c.set_subject("S02", "right", 190, 85)
        c.devices.set_glove("simulated")
        clock = pause(c)
        with pytest.raises(Exception, match="unknown preset"):
            c.devices.set_tracker("files", labels_preset="no-such-preset")
        c.devices.set_tracker("files", labels_preset="qualisys-dfki-glove")
        assert c.devices.files_mode and c.devices.source_problems() == []
        preset = PRESETS["qualisys-dfki-glove"]
        # the lab's static file with the DFKI glove's labels for the mapped markers
        lab = read_markers(lab_session / "static.c3d")
        file_labels = tuple(preset.get(lab_, lab_) for lab_ in lab.labels)
        exported = tmp_path / "static_dfki.c3d"
        write_c3d(exported, MarkerData(file_labels, lab.points, lab.rate_hz))

        before = c.markers.import_file("static", exported)           # no glove take yet
        assert before.marker_error and before.trial is None

        clock.step(0.5)
        c.start_recording("static")
        clock.step(7.0)                                              # 7 s of subject time
        c.stop_recording()
        assert c.takes.needs_marker_file("static") and c.takes.trials["static"].report is None
        st = c.markers.import_file("static", exported)
        assert st.marker_error is None and not c.takes.needs_marker_file("static")
        imported = read_markers(c.sessions.folder / st.trial.markers)
        assert "CAP" in imported.labels and "hand_top" not in imported.labels   # preset applied
        assert _same(imported.get("CAP"), lab.get("CAP"))
        assert load_session(c.sessions.folder).extra["wizard"]["labels_preset"] == "qualisys-dfki-glove"

        # a 0.5-s piece of the take: not the same take, said plainly (but imported)
        short = tmp_path / "short.c3d"
        n = int(0.5 * lab.rate_hz)
        write_c3d(short, MarkerData(file_labels, lab.points[:n], lab.rate_hz))
        st = c.markers.import_file("static", short)
        assert st.marker_error is None and st.marker_warning and "same take" in st.marker_warning

        # unknown extension: one line naming the file, the take keeps its markers
        other = tmp_path / "markers.xyz"
        other.write_text("1 2 3\n")
        kept = st.trial
        st = c.markers.import_file("static", other)
        assert str(other) in st.marker_error and "\n" not in st.marker_error and st.trial == kept

        # a redo is a new glove take that needs its own marker file; the first stays on disk
        c.start_recording("static")
        clock.step(5.0)
        c.stop_recording()
        assert c.takes.trials["static"].trial.name == "static_2" and c.takes.needs_marker_file("static")
        assert (c.sessions.folder / "static.c3d").is_file()
        assert c.takes.trials["static"].marker_error is None and c.takes.trials["static"].marker_warning is None
    finally:
        c.shutdown()


def test_a_files_session_processes_to_a_calibration(tmp_path):
    """Controller only, every step in files mode. The lab's tracker is the simulator's tracker running
    beside the glove (same virtual hand, same clock); each take's marker file is cut from its stream
    with a known start offset, as an operator starting the lab's software a little early or late would
    make it. Processing must find every take's own offset and calibrate as well as a live session."""
    import json
    import threading

    import jsonschema

    from handcal.app.controller import WizardController
    from handcal.calibration.output.calibration_file import schema
    from handcal.calibration.pipeline import ProcessOptions, process_session
    from handcal.devices.files.c3d_io import write_c3d
    from handcal.devices.markers import MarkerData
    from handcal.devices.files.session_io import load_session, load_trial_glove
    from tests.test_take_alignment import BOUND_MS

    c = WizardController(tmp_path / "data", simulate=True, speed=SPEED, validation_repeats=1,
                         glove_enumerator=lambda: [], recover=False, duration_scale=0.6)
    lab_tracker = None
    blocks, lock = [], threading.Lock()

    def capture(t, data):
        with lock:
            blocks.append((np.asarray(t, float).copy(), np.asarray(data, float).copy()))

    start_offsets = [0.2, -0.12, 0.25, 0.0, -0.2, 0.1, 0.3, -0.06, 0.15, -0.1]   # s: lab file start - take start
    true = {}
    try:
        c.set_subject("S03", "right", 190, 85)
        c.devices.set_glove("simulated")
        c.devices.set_tracker("files")
        clock = pause(c)
        lab_tracker = c.devices._simulation_pair()[0]        # the lab's own tracker: not the wizard's
        lab_tracker.add_sink(capture)
        lab_tracker.start()
        for k, (name, state) in enumerate(c.takes.trials.items()):
            c.devices.set_movement(state.step.kind)
            clock.step(0.6)                           # the 0.5-s blend into the movement
            c.start_recording(name)
            clock.step(state.step.duration_s)
            take = c.stop_recording().trial.name
            clock.step(0.3)                           # the lab file may run on a little after the take
            session = load_session(c.sessions.folder)
            origin = session.extra["recordings"][take]["origin_source_clock_s"]
            glove = load_trial_glove(session, session.trial(take))
            with lock:
                t = np.concatenate([b[0] for b in blocks])
                pts = np.concatenate([b[1] for b in blocks]).reshape(t.size, -1, 3)
            sel = (t >= origin + start_offsets[k]) & (t <= origin + start_offsets[k] + glove.time_s[-1])
            lab_file = tmp_path / "lab" / f"{name}.c3d"
            lab_file.parent.mkdir(exist_ok=True)
            write_c3d(lab_file, MarkerData(tuple(lab_tracker.names), pts[sel], lab_tracker.rate_hz))
            true[name] = c.devices.glove.lag_s + (t[sel][0] - origin)     # glove t shows the file's t - this
            st = c.markers.import_file(name, lab_file)
            assert st.marker_error is None and st.marker_warning is None, (name, st.marker_error, st.marker_warning)
            if not (st.report and st.report.ok):
                c.takes.accept_anyway(name)
        assert c.takes.all_recorded() and not any(c.takes.needs_marker_file(n) for n in c.takes.trials)
        lab_tracker.stop()
        result = c.processing.run()
        cal_path, report_path = c.processing.export()
        cal = json.loads(Path(cal_path).read_text())
        jsonschema.validate(cal, schema())
        assert report_path.is_file() and "per-take offsets" in report_path.read_text()
        # every take its own offset (a take where nothing moved would get the median, and say so)
        offsets = cal["lag"]["take_offsets_s"]
        assert set(offsets) == set(c.takes.trials) and cal["lag_s"] == 0.0
        errors_ms = {n: 1000 * (offsets[n] - true[n]) for n in offsets if c.takes.trials[n].step.kind != "static"}
        # the bounds of the offline test (measured through the wizard: flexing 13 ms, ab-ad 23, thumb 45)
        assert all(abs(e) < BOUND_MS[n.split("_v")[0]] for n, e in errors_ms.items()), \
            " ".join(f"{n}={e:.0f}" for n, e in errors_ms.items())
        assert "per-take offsets" in result.summary_text
        rms = {k: s["validation"]["rms_deg"] for k, s in cal["sensors"].items()}
        assert max(rms.values()) < 5.0 and float(np.median(list(rms.values()))) < 2.5, rms
        # one lag for every take instead (the median offset) calibrates the same session worse
        one_lag = process_session(c.sessions.folder, ProcessOptions(
            calibrate_against=c.processing.options().calibrate_against, lag=float(np.median(list(offsets.values())))))
        rms_one = {k: s["validation"]["rms_deg"] for k, s in one_lag.calibration["sensors"].items()}
        assert float(np.median(list(rms_one.values()))) > 1.3 * float(np.median(list(rms.values()))), (rms, rms_one)
    finally:
        if lab_tracker is not None:
            lab_tracker.stop()
        c.shutdown()
