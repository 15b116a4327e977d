"""The wizard's robustness promises (docs/robustness.md): a crash while recording is recovered at the
next start, an unplugged glove is said plainly and comes back, bad input gives a message (never a
crash), a failed quality gate blocks Next until Redo or "Keep anyway", and `handcal` with no
arguments starts on simulated devices.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pytestqt")

from PySide6 import QtWidgets  # noqa: E402

import handcal.app.pages.trial_page as trial_page  # noqa: E402
from tests.helpers_crash import kill_once_flushed  # noqa: E402
from tests.helpers_sim_clock import WAIT_MS, hurried, record_take, step  # noqa: E402
from tests.helpers_wizard import (enter_subject, next_page, open_wizard, simulator_session,  # noqa: E402
                                  to_devices, walk_to_trials)
from tests.helpers_wizard import save_shot  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
HELPER = Path(__file__).with_name("helpers_wizard_record.py")


# ----------------------------------------------------------------- 1. SIGKILL while recording
@pytest.mark.skipif(os.name != "posix", reason="SIGKILL")
def test_sigkill_while_recording_then_the_wizard_recovers_it_at_start(qtbot, qapp, tmp_path):
    """The child (tests/helpers_wizard_record.py) is killed once its take's journal on disk holds 2 s of
    samples, flushed by the recorder on its own (tests/helpers_crash.py): every sample on disk then is
    in the recovered take, exactly, on any machine."""
    from handcal.devices.live.recorder import JOURNAL_DIR, read_journal_rows
    from handcal.devices.files.session_io import load_session, load_trial_glove, load_trial_markers
    from handcal.devices.files.storage import DataFolder

    data, prefix = tmp_path / "data", str(tmp_path / "child")

    def journal():
        found = sorted(data.glob(f"S01/*/{JOURNAL_DIR}/static"))
        return found[0] if found else None

    env = dict(os.environ, PYTHONUNBUFFERED="1", QT_QPA_PLATFORM="offscreen")
    with open(tmp_path / "child.stderr", "wb") as err:
        child = subprocess.Popen([sys.executable, str(HELPER), str(data), prefix], env=env, cwd=str(ROOT),
                                 stdout=subprocess.DEVNULL, stderr=err)
        on_disk = kill_once_flushed(child, journal, lambda kind: Path(f"{prefix}.emitted.{kind}.bin"),
                                    died=lambda: (tmp_path / "child.stderr").read_text()[-2000:])
    session_folder = journal().parent.parent
    assert DataFolder(data).unfinished_recordings() == {session_folder: ["static"]}

    # a new wizard on the same data folder: recovered at start, said on the Subject page
    w = open_wizard(qtbot, qapp, tmp_path, data_root=data)
    c = w.controller
    try:
        assert [(r.session, r.trials, r.error) for r in c.sessions.recoveries] == [(session_folder, ("static",), None)]
        notice = w.subject_page.recovered
        assert not notice.isHidden()
        assert "Recovered" in notice.text() and "S01" in notice.text() and "static" in notice.text()
        assert DataFolder(data).unfinished_recordings() == {}
        save_shot(w, "robust_recovered_notice", tmp_path)
        # the take is in that subject's session, marked recovered
        session = load_session(session_folder)
        assert [t.name for t in session.trials] == ["static"]
        info = session.extra["recordings"]["static"]
        assert info["recovered"] is True
        m = load_trial_markers(session, session.trial("static"))
        g = load_trial_glove(session, session.trial("static"))
        # every sample that was on disk before the kill (the child's own dump of every block, from the take's
        # start on: the recording window opens at the end of the countdown, source clock), frame for frame
        em, _ = read_journal_rows(Path(f"{prefix}.emitted.markers.bin"), 1 + 3 * len(m.labels))
        eg, _ = read_journal_rows(Path(f"{prefix}.emitted.glove.bin"), 1 + len(g.sensors))
        start = info["window"]["start_s"]
        assert start is not None and info["window"]["problems"] == []
        em_ = em[(em[:, 0] >= start) & (em[:, 0] <= on_disk["markers"][1])]
        eg_ = eg[(eg[:, 0] >= start) & (eg[:, 0] <= on_disk["glove"][1])]
        assert len(em_) >= 100 and len(eg_) >= 120, (len(em_), len(eg_))
        origin = info["origin_source_clock_s"]
        k = np.rint((em_[:, 0] - origin) * m.rate_hz).astype(int)
        assert k.min() >= 0 and k.max() < m.n_frames
        np.testing.assert_allclose(m.points[k], em_[:, 1:].reshape(-1, len(m.labels), 3), atol=1e-3, equal_nan=True)
        tg = g.time_s + origin
        j = np.searchsorted(tg, eg_[:, 0] - 1e-6)
        assert j.max() < g.n_samples
        np.testing.assert_allclose(tg[j], eg_[:, 0], atol=1e-6)
        np.testing.assert_array_equal(g.raw[j], eg_[:, 1:])
        # and nothing the sources did not send: the take ends at the newest samples they emitted at the latest
        assert origin + (m.n_frames - 1) / m.rate_hz <= em[-1, 0] + 1e-6 and tg[-1] <= eg[-1, 0] + 1e-6
        lost_s = (em[-1, 0] - origin) - (m.n_frames - 1) / m.rate_hz     # in the buffer at the kill: said only
        # the subject's interrupted session is offered, and continued with the take listed as recorded
        enter_subject(w)
        assert not w.subject_page.resume.isHidden() and w.subject_page.resume.isChecked()
        assert "Static pose (recovered)" in w.subject_page.resume_detail.text()
        save_shot(w, "robust_resume_offered", tmp_path)
        next_page(w, qtbot)
        assert c.sessions.folder == session_folder and c.takes.recorded("static")
        assert c.takes.trials["static"].trial.name == "static"
        assert w.step_mark("static") in ("done", "recorded") and "Static pose" in w.steps.text()
        print(f"on disk before the kill {on_disk}, recovered {m.n_frames} frames / {g.n_samples} glove samples, "
              f"newest {lost_s:.3f} s lost")
    finally:
        c.shutdown()


# ----------------------------------------------------------------- 2. glove unplugged
def test_glove_unplugged_while_recording_is_said_and_reconnects(qtbot, qapp, tmp_path, monkeypatch):
    from handcal.devices.live.fake_hid import FakeHidModule
    from handcal.devices.files.session_io import load_session, load_trial_glove

    from tests.helpers_fake_glove import WornFakeGlove, worn_on
    monkeypatch.setattr(trial_page, "COUNTDOWN_S", 0.3)
    box = {}
    fake = WornFakeGlove(lambda: worn_on(box["c"])() if "c" in box else "static", cycle_reports=50)
    w = open_wizard(qtbot, qapp, tmp_path, simulate=None, hid_module=FakeHidModule([fake]), duration_scale=10.0)
    c = box["c"] = w.controller
    try:
        assert c.default_glove == "5dt" and len(c.devices.gloves_found) == 1
        dev = to_devices(w, qtbot, tracker="simulated")              # no live tracker here: the simulator
        qtbot.waitUntil(dev.isComplete, timeout=WAIT_MS)
        assert c.devices.glove_choice == "5dt" and not c.devices.glove.simulated
        fake.unplug()                                                 # on the Devices page
        qtbot.waitUntil(lambda: "Glove disconnected - plug it back in" in dev.glove_box.status.text(), timeout=WAIT_MS)
        assert not dev.isComplete() and not w.button(QtWidgets.QWizard.NextButton).isEnabled()
        save_shot(w, "robust_devices_glove_unplugged", tmp_path)
        fake.replug()                                                 # auto-reconnect (1 s interval)
        qtbot.waitUntil(dev.isComplete, timeout=WAIT_MS)
        next_page(w, qtbot)
        next_page(w, qtbot)                                               # glove check (the fake glove moves
        #                                                                   as the simulated subject is asked)
        next_page(w, qtbot)                                               # markers
        page = w.trial_pages["static"]
        page.record_btn.click()
        qtbot.waitUntil(lambda: c.takes.recording and c.takes.recording_counts()[1] >= 40, timeout=WAIT_MS)
        fake.unplug()                                                 # in the middle of the take
        qtbot.waitUntil(lambda: "Glove disconnected - plug it back in" in page.device_alert.text(), timeout=WAIT_MS)
        assert not page.device_alert.isHidden() and not page.reconnect_btn.isHidden()
        assert "samples so far are kept" in page.device_alert.text() and c.takes.recording
        n_before = c.takes.recording_counts()[1]
        qtbot.wait(400)
        assert c.takes.recording_counts()[1] == n_before
        save_shot(w, "robust_recording_glove_unplugged", tmp_path)
        fake.replug()
        page.reconnect_btn.click()
        qtbot.waitUntil(lambda: c.devices.glove.state == "running" and c.takes.recording_counts()[1] >= n_before + 40,
                        timeout=WAIT_MS)
        qtbot.waitUntil(lambda: page.device_alert.isHidden(), timeout=WAIT_MS)
        page.stop_btn.click()
        qtbot.waitUntil(lambda: c.takes.recorded("static") and not c.takes.recording, timeout=WAIT_MS)
        session = load_session(c.sessions.folder)
        g = load_trial_glove(session, session.trial("static"))
        assert g.n_samples >= n_before + 40
        assert np.diff(g.time_s).max() > 0.3                          # the unplugged gap, both sides kept
        counts = np.array(fake.sent_counts)
        first = int(np.flatnonzero(np.all(counts == g.raw[0], axis=1))[0])
        np.testing.assert_array_equal(g.raw[:n_before], counts[first:first + n_before])
    finally:
        c.shutdown()


# ----------------------------------------------------------------- 3. bad input in the wizard
@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    return simulator_session(tmp_path_factory, "recorded", seed=4, duration_scale=0.1, validation_repeats=1,
                             occlusion=0.0)


def _json_edit(fn):
    def mutate(s: Path):
        meta = json.loads((s / "session.json").read_text())
        fn(meta)
        (s / "session.json").write_text(json.dumps(meta))
    return mutate


def _glove_cell(name, row, col, value):
    def mutate(s: Path):
        lines = (s / name).read_text().splitlines()
        cells = lines[row].split(",")
        cells[col] = value
        lines[row] = ",".join(cells)
        (s / name).write_text("\n".join(lines) + "\n")
    return mutate


def _truncate(name, n):
    return lambda s: (s / name).write_bytes((s / name).read_bytes()[:n])


def _kind(name, kind):
    return _json_edit(lambda m: next(t for t in m["trials"] if t["name"] == name).update(kind=kind))


REPLAY_CASES = {      # case: (mutation, page that says it ("devices" or a trial step), words in the message)
    "session.json not JSON": (lambda s: (s / "session.json").write_text("{ not json"), "devices",
                              ["session.json", "line"]),
    "unknown trial kind": (_kind("mcp_fe", "wiggle"), "devices", ["session.json", "kind", "wiggle"]),
    "truncated C3D": (_truncate("static.c3d", 3000), "devices", ["static.c3d"]),
    "glove CSV non-numeric cell": (_glove_cell("static.glove.csv", 5, 3, "abc"), "devices",
                                   ["static.glove.csv", "row"]),
    "truncated C3D of a later trial": (_truncate("mcp_fe.c3d", 3000), "mcp_fe", ["mcp_fe.c3d"]),
}


@pytest.mark.parametrize("case", list(REPLAY_CASES))
def test_replay_of_a_bad_session_folder_gives_a_message(case, recorded, qtbot, qapp, tmp_path):
    mutate, where, words = REPLAY_CASES[case]
    folder = tmp_path / "bad"
    shutil.copytree(recorded, folder)
    mutate(folder)
    w = open_wizard(qtbot, qapp, tmp_path)
    c = w.controller
    try:
        dev = to_devices(w, qtbot)
        qtbot.waitUntil(dev.isComplete, timeout=WAIT_MS)
        box = dev.glove_box
        box.folder.setText(str(folder))
        box.buttons["replay"].setChecked(True)
        if where == "devices":
            msg = box.message.text()
            assert all(word in msg for word in words), msg
            assert "\n" not in msg and "Traceback" not in msg
            assert c.devices.glove_choice == c.devices.tracker_choice == "simulated"       # the running sources stay
            qtbot.waitUntil(lambda: box.buttons["simulated"].isChecked(), timeout=WAIT_MS)
            qtbot.waitUntil(dev.isComplete, timeout=WAIT_MS)
            if case == "truncated C3D":
                save_shot(w, "robust_replay_bad_c3d", tmp_path)
        else:
            assert box.message.text() == "" and c.devices.glove_choice == "replay"
            page = w.trial_pages[where]
            page.on_enter()                                                # its page asks for that trial
            page.poll()
            text = page.device_text()
            assert "Cannot replay the mcp_fe trial" in text and all(word in text for word in words), text
            assert "replay of static" in c.devices.tracker.description             # the streams go on
            page.leave()
    finally:
        c.shutdown()


def _resumable_data(recorded, data, mutate):
    """A data folder whose subject S01 has an interrupted session = a copy of `recorded`, mutated."""
    from handcal.core.records import Subject
    from handcal.devices.files.storage import DataFolder
    df = DataFolder(data)
    df.save_subject(Subject("S01", "right", 190.0, 85.0))
    session = data / "S01" / "20240102-030405"
    shutil.copytree(recorded, session)
    meta = json.loads((session / "session.json").read_text())
    meta["subject"]["id"] = "S01"
    (session / "session.json").write_text(json.dumps(meta))
    mutate(session)
    return session


def test_processing_a_session_with_a_bad_glove_csv_says_so_and_back_and_redo_work(recorded, qtbot, qapp,
                                                                                   tmp_path):
    session = _resumable_data(recorded, tmp_path / "data", _glove_cell("flexion.glove.csv", 5, 3, "abc"))
    w = open_wizard(qtbot, qapp, tmp_path, duration_scale=0.1)
    c = w.controller
    try:
        enter_subject(w)
        assert not w.subject_page.resume.isHidden()
        w.subject_page.resume.setChecked(True)
        next_page(w, qtbot)
        assert c.sessions.folder == session and c.takes.all_recorded()
        for st in c.takes.trials.values():                  # the gate's verdict is not what this test is about
            st.accepted = True
        next_page(w, qtbot)                               # devices
        with hurried(c):                                  # glove check: fists, spreads, single movements
            next_page(w, qtbot)
        next_page(w, qtbot)                               # markers
        for trial_step in c.steps:
            assert w.currentPage() is w.trial_pages[trial_step.name]
            next_page(w, qtbot)
        page = w.processing_page
        assert w.currentPage() is page
        qtbot.waitUntil(lambda: not page.running and "failed" in page.message.text(), timeout=60000)
        msg = page.message.text()
        assert "flexion.glove.csv" in msg and "row" in msg and "\n" not in msg, msg
        assert not w.button(QtWidgets.QWizard.NextButton).isEnabled()
        assert not page.redo_btn.isHidden() and "open and close" in page.redo_btn.text().lower()
        save_shot(w, "robust_processing_bad_glove_csv", tmp_path)
        page.rerun_btn.click()                        # Run again: the same message, no crash
        qtbot.waitUntil(lambda: not page.running and "failed" in page.message.text(), timeout=60000)
        page.redo_btn.click()                         # Redo: back to the trial the message names
        assert w.currentPage() is w.trial_pages["flexion"]
        assert c.takes.recorded("flexion")                  # its take is kept until a new one replaces it
        next_page(w, qtbot)
        w.back()                                      # Back from a later page works too
        assert w.currentPage() is w.trial_pages["flexion"]
    finally:
        c.shutdown()


# ----------------------------------------------------------------- 4. the quality gate's failure UI
def test_failed_quality_gate_offers_redo_and_keep_and_blocks_next(qtbot, qapp, tmp_path):
    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"), duration_scale=0.6)   # the test steps the clock
    c = w.controller
    nxt = w.button(QtWidgets.QWizard.NextButton)
    try:
        walk_to_trials(w, qtbot)

        def take(page, name):
            record_take(page, c, qtbot)
            assert c.takes.trials[name].report is not None, c.takes.trials[name].error

        take(w.trial_pages["static"], "static")
        assert c.takes.trials["static"].report.ok
        next_page(w, qtbot)
        page = w.trial_pages["mcp_fe"]
        assert w.currentPage() is page and c.devices.tracker.hand.movement_kind == "mcp_fe"
        c.devices.tracker.set_movement("static")              # the subject does not do what the page asks
        take(page, "mcp_fe")
        st = c.takes.trials["mcp_fe"]
        assert not st.report.ok and not st.accepted
        text = page.quality.text()
        assert text.startswith("Please redo this recording:") and "knuckles" in text.lower(), text
        assert not page.keep.isHidden() and not page.keep.isChecked()
        assert not page.redo_btn.isHidden() and page.redo_btn.isEnabled() and page.record_btn.isHidden()
        assert not page.gate_hint.isHidden() and "Keep this recording anyway" in page.gate_hint.text()
        assert not page.isComplete() and not nxt.isEnabled()
        save_shot(w, "robust_quality_gate_failed", tmp_path)
        page.keep.setChecked(True)                   # keep anyway: Next opens
        qtbot.waitUntil(nxt.isEnabled, timeout=WAIT_MS)
        assert st.accepted and page.gate_hint.isHidden()
        page.keep.setChecked(False)                  # changed one's mind: blocked again
        qtbot.waitUntil(lambda: not nxt.isEnabled(), timeout=WAIT_MS)
        first = st.trial.name
        c.devices.tracker.set_movement("mcp_fe")             # redo, properly this time
        take(page, "mcp_fe")
        assert st.report.ok and st.accepted and st.trial.name != first
        assert page.keep.isHidden() and page.gate_hint.isHidden()
        qtbot.waitUntil(nxt.isEnabled, timeout=WAIT_MS)
        from handcal.devices.files.session_io import load_session
        session = load_session(c.sessions.folder)
        assert first in {d["name"] for d in session.extra["discarded_takes"]}    # the failed take is kept
    finally:
        c.shutdown()


def test_a_tracker_silent_at_the_start_of_a_take_is_said_as_such(qtbot, qapp, tmp_path):
    """The take's window is on the sources' clock: a tracker that starts 2.3 s late is reported plainly,
    the take is cut to what both streams cover (no rows of 'hidden' markers) and Redo is asked for."""
    from handcal.devices.files.session_io import load_session
    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"), duration_scale=2.0)    # static take: 10 s
    c = w.controller
    try:
        walk_to_trials(w, qtbot)
        page = w.trial_pages["static"]
        c.devices.tracker.stop()                              # the lab's tracker is not streaming yet
        page.record_btn.click()
        step(c, trial_page.COUNTDOWN_S + 0.05)
        qtbot.waitUntil(lambda: c.takes.recording, timeout=WAIT_MS)
        step(c, 2.25)                                 # the take began 0.05 s before this pause (minus
        c.devices.tracker.start()                             # a glove period): the tracker starts 2.30-2.32 s in
        step(c, page.step.duration_s - 2.25 + 0.05)
        qtbot.waitUntil(lambda: c.takes.recorded("static") and not c.takes.recording, timeout=WAIT_MS)
        st = c.takes.trials["static"]
        assert st.problems[0] == "the tracker sent nothing for the first 2.3 s of the take"
        assert st.problems[1].startswith("the take was cut to the 7.") and not st.accepted
        assert st.report is not None and st.report.ok, st.report.messages   # no marker was hidden
        text = page.quality.text()
        assert text.startswith("Please redo this recording:\n- The tracker sent nothing for the first 2.3 s of the take.\n")
        assert "hidden" not in text and not page.keep.isHidden() and not page.isComplete()
        info = load_session(c.sessions.folder).extra["recordings"][st.trial.name]
        assert info["missing_frames"] == 0 and info["window"]["problems"] == list(st.problems)
        assert 2.29 < info["window"]["kept_s"][0] - info["window"]["start_s"] < 2.33
        save_shot(w, "robust_tracker_silent_at_start", tmp_path)
        page.keep.setChecked(True)                    # the operator may still keep it
        assert st.accepted and page.isComplete()
    finally:
        c.shutdown()


# ----------------------------------------------------------------- 5. `handcal` with no arguments
def _cli_env(tmp_path):
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen", HANDCAL_QUIT_AFTER_MS="300",
               XDG_DATA_HOME=str(tmp_path / "xdg"), HOME=str(tmp_path / "home"))
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    return env


def test_handcal_without_arguments_opens_the_wizard_on_simulated_devices(tmp_path):
    env = _cli_env(tmp_path)
    r = subprocess.run([sys.executable, "-m", "handcal.app.cli.main"], env=env, cwd=str(tmp_path),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "handcal: window title:" in r.stdout and "SIMULATED DEVICES" in r.stdout, r.stdout
    assert "running on SIMULATED devices" in r.stderr
    # the same entry point, checking what start-up imported
    probe = ("import runpy, sys, json\n"
             "sys.argv = ['handcal']\n"
             "try:\n"
             "    runpy.run_module('handcal.app.cli.main', run_name='__main__', alter_sys=True)\n"
             "    code = 0\n"
             "except SystemExit as e:\n"
             "    code = e.code\n"
             "mods = [m for m in ('scipy.signal', 'scipy.interpolate', 'scipy.optimize', 'trimesh', 'ezc3d',\n"
             "                    'pyqtgraph.opengl', 'PySide6.QtWidgets') if m in sys.modules]\n"
             "print('PROBE ' + json.dumps({'exit': code, 'modules': mods}))\n")
    r = subprocess.run([sys.executable, "-c", probe], env=env, cwd=str(tmp_path), capture_output=True, text=True,
                       timeout=60)
    line = next(x for x in r.stdout.splitlines() if x.startswith("PROBE "))
    probe_out = json.loads(line[len("PROBE "):])
    assert probe_out["exit"] == 0, r.stderr[-2000:]
    assert "PySide6.QtWidgets" in probe_out["modules"]            # it did open the wizard
    assert "scipy.signal" not in probe_out["modules"], probe_out


def test_the_wizard_logs_its_own_info_lines_and_no_other_librarys(tmp_path):
    probe = ("import logging\n"
             "from handcal.app.main import configure_logging\n"
             "configure_logging()\n"
             "logging.getLogger('OpenGL.acceleratesupport').info('No OpenGL_accelerate module loaded')\n"
             "logging.getLogger('handcal.app.gl_view').info('no OpenGL: ours')\n"
             "logging.getLogger('pyqtgraph').warning('a library warning')\n")
    r = subprocess.run([sys.executable, "-c", probe], env=_cli_env(tmp_path), cwd=str(tmp_path),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stderr.splitlines() == ["INFO handcal.app.gl_view: no OpenGL: ours",
                                     "WARNING pyqtgraph: a library warning"], r.stderr
