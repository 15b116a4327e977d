"""SessionStore on its own (no Qt, no controller): subjects, session.json round trip, take names, resume."""
from pathlib import Path

import pytest

from handcal.app.services.session_store import SessionStore
from handcal.core.errors import InputError
from handcal.core.records import GloveInfo, Subject, TrackerInfo, Trial
from handcal.devices.files.session_io import load_session

GLOVE = GloveInfo("5DT Data Glove 14 Ultra (simulated)", None, ("thumb_near",))
TRACKER = TrackerInfo("simulated tracker", 100.0)


def _store(tmp_path, subject_id="S01"):
    store = SessionStore(tmp_path / "data", recover=False)
    store.set_subject(Subject(subject_id, "right", 185.0, 85.0))
    return store


def test_subject_stored_and_listed(tmp_path):
    store = _store(tmp_path)
    again = SessionStore(tmp_path / "data", recover=False)
    assert again.known_subjects() == ["S01"]
    assert again.load_subject("S01") == Subject("S01", "right", 185.0, 85.0)
    assert again.load_subject("nobody") is None
    assert store.subject_history("S01") == (0, 0)


def test_session_round_trip_and_discarded_takes(tmp_path):
    store = _store(tmp_path)
    made = []
    folder = store.ensure_folder(on_new=lambda: made.append(store.folder))
    assert store.ensure_folder(on_new=lambda: made.append("again")) == folder
    assert made == [folder] and folder.is_dir()
    first = Trial("static", "static", markers="static.c3d", glove="static.glove.csv")
    store.save([first], GLOVE, TRACKER, {"marker_set": "reference", "simulated": True})
    s = load_session(folder)
    assert [t.name for t in s.trials] == ["static"]
    assert s.subject.id == "S01" and s.extra["wizard"] == {"marker_set": "reference", "simulated": True}
    assert s.tracker.rate_hz == 100.0
    (folder / "static.c3d").write_bytes(b"")       # a file on disk blocks the name too
    assert store.take_name("static") == "static_2"
    assert store.take_name("abad") == "abad"
    redo = Trial("static_2", "static", markers="static_2.c3d", glove="static_2.glove.csv")
    store.save([redo], GLOVE, TRACKER, {"marker_set": "ik"})
    s = load_session(folder)
    assert [t.name for t in s.trials] == ["static_2"]
    assert [d["name"] for d in s.extra["discarded_takes"]] == ["static"]
    assert s.extra["wizard"]["marker_set"] == "ik"
    assert store.take_name("static") == "static_3"       # the discarded take keeps its name


def test_resume_opens_the_interrupted_session(tmp_path):
    store = _store(tmp_path)
    folder = store.ensure_folder()
    store.save([Trial("static", "static", markers="static.c3d", glove="static.glove.csv")], GLOVE, TRACKER, {})
    later = SessionStore(tmp_path / "data", recover=False)         # the next run of the wizard
    later.set_subject(Subject("S01", "right", 185.0, 85.0))
    assert later.resumable_session("S01") == folder
    assert later.take_names(folder) == ["static"]
    session = later.open_for_resume(folder)
    assert later.folder == folder and later.resumed_from == folder
    assert [t.name for t in session.trials] == ["static"]
    other = SessionStore(tmp_path / "data", recover=False)
    other.set_subject(Subject("S02", "left", 170.0, 80.0))
    with pytest.raises(InputError, match="is not the subject"):
        other.open_for_resume(folder)
    assert other.folder is None


def test_new_subject_closes_the_open_session(tmp_path):
    store = _store(tmp_path)
    store.ensure_folder()
    assert store.set_subject(Subject("S01", "right", 186.0, 85.0)) is False    # same subject: stays
    assert store.folder is not None
    assert store.set_subject(Subject("S02", "left", 170.0, 80.0)) is True
    assert store.folder is None
    store.ensure_folder()
    with pytest.raises(RuntimeError):                   # a running session stays in its data folder
        store.set_data_root(tmp_path / "other")
    with pytest.raises(InputError, match="subject"):
        SessionStore(tmp_path / "d2", recover=False).ensure_folder()
    assert isinstance(store.data_root, Path)
