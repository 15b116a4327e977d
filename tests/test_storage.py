"""handcal.devices.files.storage: data folder layout, subject files, never-overwritten session folders."""
import json
from datetime import datetime
from pathlib import Path

import pytest

from handcal.core.errors import InputError
from handcal.core.records import Subject
from handcal.devices.files.storage import DataFolder, default_root


def test_default_root_per_platform(tmp_path):
    home = tmp_path / "home"
    assert default_root("linux", {}, home) == home / ".local/share/handcal"
    assert default_root("linux", {"XDG_DATA_HOME": "/x/data"}, home) == Path("/x/data/handcal")
    assert default_root("linux", {"XDG_DATA_HOME": "relative"}, home) == home / ".local/share/handcal"
    assert default_root("win32", {"APPDATA": "C:/Users/a/AppData/Roaming"}, home) == \
        Path("C:/Users/a/AppData/Roaming/handcal")
    assert default_root("darwin", {}, home) == home / "Library/Application Support/handcal"


def test_subject_round_trip_and_listing(tmp_path):
    df = DataFolder(tmp_path / "data")
    assert df.list_subjects() == []
    s = Subject("S01", "left", 204.0, 90.0)
    path = df.save_subject(s)
    assert path == tmp_path / "data/S01/subject.json"
    doc = json.loads(path.read_text())
    assert doc["format"] == "handcal-subject" and doc["version"] == 1
    assert df.load_subject("S01") == s
    df.save_subject(Subject("A2", "right", 180, 80))
    (tmp_path / "data/stray").mkdir()          # a folder without subject.json is not a subject
    assert df.list_subjects() == ["A2", "S01"]
    assert not list(path.parent.glob("*.tmp"))


def test_load_subject_errors_are_one_line(tmp_path):
    df = DataFolder(tmp_path)
    with pytest.raises(InputError, match="subject.json: no such subject file"):
        df.load_subject("nobody")
    with pytest.raises(InputError, match="safe folder name"):
        df.load_subject("../etc")
    (tmp_path / "S1").mkdir()
    (tmp_path / "S1/subject.json").write_text('{"format": "handcal-subject", "version": 7, "subject": {}}')
    with pytest.raises(InputError, match=r"version: 7 \(expected 1\)"):
        df.load_subject("S1")
    (tmp_path / "S1/subject.json").write_text(json.dumps(
        {"format": "handcal-subject", "version": 1,
         "subject": {"id": "S1", "side": "up", "hand_length_mm": 200, "palm_width_mm": 90}}))
    with pytest.raises(InputError) as info:
        df.load_subject("S1")
    assert "subject.json" in str(info.value) and "side" in str(info.value) and "\n" not in str(info.value)


def test_session_folders_are_never_reused(tmp_path):
    df = DataFolder(tmp_path)
    now = datetime(2024, 5, 6, 7, 8, 9)
    a = df.new_session_folder("S01", now)
    (a / "calibration.json").write_text("{}")
    b = df.new_session_folder("S01", now)
    c = df.new_session_folder("S01", now)
    assert (a.name, b.name, c.name) == ("20240506-070809", "20240506-070809-2", "20240506-070809-3")
    later = df.new_session_folder("S01", datetime(2024, 5, 7, 0, 0, 0))
    assert df.sessions("S01") == [a, b, c, later]
    assert (a / "calibration.json").read_text() == "{}"        # earlier donning kept
    assert df.calibrations("S01") == [a / "calibration.json"]


def test_unfinished_recordings_found(tmp_path):
    df = DataFolder(tmp_path)
    df.save_subject(Subject("S01", "right", 200, 90))
    s = df.new_session_folder("S01", datetime(2024, 1, 1, 12, 0, 0))
    assert df.unfinished_recordings() == {}
    (s / ".recording/flexion").mkdir(parents=True)
    assert df.unfinished_recordings() == {}                    # empty journal folder: nothing to recover
    (s / ".recording/flexion/markers.bin").write_bytes(b"x")
    assert df.unfinished_recordings() == {}                    # no header: not a journal
    (s / ".recording/flexion/header.json").write_text("{}")
    assert df.unfinished_recordings() == {s: ["flexion"]}
    assert df.unfinished_recordings("S01") == {s: ["flexion"]}


def _journal_left_behind(session, name="flexion", n=150):
    """Record a trial into `session` and abort: its journal stays, as after a crash."""
    import sys
    sys.path.insert(0, str(Path(__file__).parent))
    from test_recorder import _glove, _markers
    from handcal.devices.live.recorder import TrialRecorder
    from handcal.devices.live.replay import ReplayClock, ReplayGlove, ReplayMarkers
    clock = ReplayClock(float("inf"))
    ms, gs = ReplayMarkers(_markers(n=n), clock=clock), ReplayGlove(_glove(), clock=clock)
    rec = TrialRecorder(session, name, "flexion", marker_source=ms, glove_source=gs)
    rec.start()
    ms.start(), gs.start()
    assert ms.wait(10) and gs.wait(10)
    rec.abort()


def test_recover_unfinished_at_start_and_resumable_session(tmp_path):
    import sys
    sys.path.insert(0, str(Path(__file__).parent))
    from test_recorder import make_session
    df = DataFolder(tmp_path)
    df.save_subject(Subject("S01", "right", 190, 85))
    assert df.recover_unfinished() == [] and df.resumable_session("S01") is None
    s = df.new_session_folder("S01", datetime(2024, 1, 1, 12, 0, 0))
    make_session(s)
    assert df.resumable_session("S01") is None                 # no trials yet
    _journal_left_behind(s, n=150)
    assert df.unfinished_recordings() == {s: ["flexion"]}
    got = df.recover_unfinished()
    assert [(r.subject_id, r.session, r.trials, r.error) for r in got] == [("S01", s, ("flexion",), None)]
    assert got[0].seconds[0] == pytest.approx(1.5, abs=0.02)   # 150 frames at 100 Hz
    assert df.unfinished_recordings() == {} and (s / "flexion.c3d").is_file()
    assert df.recover_unfinished() == []                         # nothing twice
    assert df.resumable_session("S01") == s
    (s / "calibration.json").write_text("{}")                   # a finished run is not resumed
    assert df.resumable_session("S01") is None


def test_recover_unfinished_never_raises(tmp_path):
    df = DataFolder(tmp_path)
    df.save_subject(Subject("S01", "right", 190, 85))
    s = df.new_session_folder("S01", datetime(2024, 1, 1, 12, 0, 0))
    (s / ".recording/flexion").mkdir(parents=True)                # a journal, but no session.json
    (s / ".recording/flexion/header.json").write_text(json.dumps(
        {"format": "handcal-journal", "version": 1, "trial": "flexion", "kind": "flexion", "pid": -1,
         "markers": {"file": "markers.bin", "labels": ["CAP"], "rate_hz": 100.0, "n_columns": 4}, "glove": None}))
    (s / ".recording/flexion/markers.bin").write_bytes(b"\0" * 8 * 4 * 3)
    got = df.recover_unfinished()
    assert len(got) == 1 and got[0].trials == () and got[0].error and "\n" not in got[0].error
    assert (s / ".recording/flexion/markers.bin").exists()      # the journal is kept
