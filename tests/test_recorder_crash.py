"""Crash safety: SIGKILL a recording child process (tests/helpers_crash.py), then recover; disk full while finalising."""
import errno
import json
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from handcal.devices.live.recorder import JOURNAL_DIR, RecordingError, TrialRecorder, list_journals, read_journal_rows, recover
from handcal.devices.live.replay import ReplayClock, ReplayGlove, ReplayMarkers

HELPER = Path(__file__).with_name("helpers_record.py")
_spec = importlib.util.spec_from_file_location("helpers_record", HELPER)
helpers_record = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(helpers_record)

sys.path.insert(0, str(Path(__file__).parent))
from test_recorder import _glove, _markers, _read_back, _record_replay, make_session  # noqa: E402
from helpers_crash import kill_once_flushed  # noqa: E402


def _has_simulator():
    try:
        from handcal.devices.simulator.live import SimulatedGlove, SimulatedTracker  # noqa: F401
        return True
    except Exception:
        return False


@pytest.mark.skipif(os.name != "posix", reason="SIGKILL")
@pytest.mark.parametrize("mode", ["replay", pytest.param("sim", marks=pytest.mark.skipif(
    not _has_simulator(), reason="handcal.devices.simulator.live not available"))])
def test_sigkill_during_recording_then_recover(tmp_path, mode):
    """Killed once the journal on disk holds 2 s of samples (flushed by the recorder on its own, several
    times): every row on disk then comes back from recovery, exactly, and nothing the sources did not send."""
    folder = make_session(tmp_path / "sess")
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    child = subprocess.Popen([sys.executable, str(HELPER), str(folder), mode], env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    on_disk = kill_once_flushed(child, lambda: folder / JOURNAL_DIR / "crash",
                                lambda kind: Path(f"{folder}.emitted.{kind}.bin"), died=lambda: child.stderr.read().decode()[-2000:])
    must = {k: n for k, (n, _) in on_disk.items()}
    assert must["markers"] >= 100 and must["glove"] >= 140, must

    assert len(list_journals(folder)) == 1
    names = recover(folder)
    assert names == ["crash"]
    session, trial, m, g = _read_back(folder, "crash")
    info = session.extra["recordings"]["crash"]
    assert info["recovered"] is True and trial.kind == "flexion"
    assert json.loads((folder / "session.json").read_text())["trials"][0].get("recovered") is True
    # what the sources emitted (the child's own unbuffered dump of every block, made before the recorder got it)
    n_lab = len(m.labels)
    em, _ = read_journal_rows(Path(f"{folder}.emitted.markers.bin"), 1 + 3 * n_lab)
    eg, _ = read_journal_rows(Path(f"{folder}.emitted.glove.bin"), 1 + len(g.sensors))
    emitted = {"markers": len(em), "glove": len(eg)}
    # recovered: at least every row that was on disk before the kill, frame for frame on the trial grid
    origin = info["origin_source_clock_s"]
    k = np.rint((em[:, 0] - origin) * m.rate_hz).astype(int)
    n_m = int(np.sum(k < m.n_frames))
    assert must["markers"] <= n_m <= emitted["markers"], (must, n_m, emitted)
    assert m.n_frames == k[n_m - 1] + 1
    np.testing.assert_allclose(m.points[k[:n_m]], em[:n_m, 1:].reshape(n_m, n_lab, 3), atol=1e-3, equal_nan=True)
    assert must["glove"] <= g.n_samples <= emitted["glove"], (must, g.n_samples, emitted)
    np.testing.assert_array_equal(g.raw, eg[:g.n_samples, 1:])
    np.testing.assert_allclose(g.time_s + origin, eg[:g.n_samples, 0], atol=1e-6)
    if mode == "replay":                                     # the script itself, independently
        script_m, script_g = helpers_record.script_markers(), helpers_record.script_glove()
        np.testing.assert_allclose(m.points, script_m.points[:m.n_frames], atol=1e-3, equal_nan=True)
        np.testing.assert_array_equal(g.raw, script_g.raw[:g.n_samples])
        np.testing.assert_allclose(g.time_s, script_g.time_s[:g.n_samples], atol=1e-6)
    assert not (folder / JOURNAL_DIR / "crash").exists()
    print(f"{mode}: sources emitted {emitted}; on disk before the kill {must}; "
          f"recovered markers {n_m}, glove {g.n_samples}")


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


@pytest.mark.parametrize("target", ["handcal.devices.files.c3d_io.write_c3d", "handcal.devices.files.glove_csv.write_glove_csv",
                                    "handcal.devices.files.session_io.save_session"])
def test_disk_full_while_finalising(tmp_path, monkeypatch, target):
    folder = make_session(tmp_path / "sess")
    _record_replay(folder, "static", _markers(), _glove(), kind="static")   # an earlier trial
    before = _snapshot(folder)
    md, gd = _markers(n=90), _glove(n=70)

    def full(*a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    module, name = target.rsplit(".", 1)
    monkeypatch.setattr(importlib.import_module(module), name, full)
    with pytest.raises(RecordingError) as err:
        _record_replay(folder, "flex", md, gd)
    msg = str(err.value)
    assert "No space left on device" in msg and "'flex'" in msg and str(folder / JOURNAL_DIR / "flex") in msg
    assert "\n" not in msg
    assert (folder / JOURNAL_DIR / "flex" / "markers.bin").exists()       # journal kept
    assert _snapshot(folder) == before                                      # earlier files intact, no orphans
    monkeypatch.undo()
    assert recover(folder) == ["flex"]
    session, trial, m, g = _read_back(folder, "flex")
    np.testing.assert_allclose(m.points, md.points, atol=1e-3, equal_nan=True)
    np.testing.assert_array_equal(g.raw, gd.raw)
    assert [t.name for t in session.trials] == ["static", "flex"]
    _, _, m0, _ = _read_back(folder, "static")
    assert m0.n_frames == 150


def test_disk_full_while_recording_keeps_samples_in_memory(tmp_path, monkeypatch):
    """The journal cannot be written (ENOSPC on flush): the trial is still saved from memory."""
    folder = make_session(tmp_path / "sess")
    md, gd = _markers(n=120), _glove(n=90)
    clock = ReplayClock(float("inf"))
    ms, gs = ReplayMarkers(md, clock=clock), ReplayGlove(gd, clock=clock)
    rec = TrialRecorder(folder, "tight", "flexion", marker_source=ms, glove_source=gs, buffering=0)
    rec.start()

    class FullFile:
        def __init__(self, f):
            self.f = f

        def write(self, b):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def __getattr__(self, k):
            return getattr(self.f, k)

    for s in rec._streams.values():
        s.file = FullFile(s.file)
    ms.start(), gs.start()
    ms.wait(5), gs.wait(5)
    assert any("journal write failed" in w for w in rec.warnings)
    trial = rec.stop()
    session, _, m, g = _read_back(folder, trial.name)
    np.testing.assert_allclose(m.points, md.points, atol=1e-3, equal_nan=True)
    np.testing.assert_array_equal(g.raw, gd.raw)
    assert session.extra["recordings"]["tight"]["journal_errors"]
