"""session.json validation, save/load round trip, trial loading with label maps, atomic writes."""
import errno
import json
import os
from pathlib import Path

import numpy as np
import pytest

from handcal.core import atomic
from handcal.core.errors import InputError
from handcal.devices.glove import GloveData
from handcal.devices.glove_5dt import SENSORS_5DT14
from handcal.devices.markers import MarkerData
from handcal.core.records import GloveInfo, Session, Subject, TrackerInfo, Trial
from handcal.devices.files.session_io import (check_labels, load_session, load_trial_glove, load_trial_markers, read_markers,
                                save_session, session_from_dict, session_to_dict)


def _doc(**over):
    d = {
        "format": "handcal-session", "version": 1,
        "subject": {"id": "S01", "side": "right", "hand_length_mm": 204.0, "palm_width_mm": 90.0},
        "glove": {"model": "5DT Data Glove 14 Ultra", "serial": "X1", "sensors": list(SENSORS_5DT14)},
        "tracker": {"model": "cams", "rate_hz": 60.0},
        "labels": {"CAP": "hand_top"},
        "trials": [
            {"name": "static", "kind": "static", "markers": "static.c3d", "glove": "static.glove.csv"},
            {"name": "flexion_v1", "kind": "flexion", "markers": "flexion_v1.c3d", "validation": True},
        ],
    }
    d.update(over)
    return d


def _write(folder: Path, doc) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    text = doc if isinstance(doc, str) else json.dumps(doc, indent=2)
    (folder / "session.json").write_text(text)
    return folder


def test_load_valid_and_round_trip_keeps_unknown_keys(tmp_path):
    doc = _doc(lab_extra={"who": "me"})
    doc["trials"][0]["comment"] = "first take"
    s = load_session(_write(tmp_path / "s", doc))
    assert s.subject.id == "S01" and s.tracker.rate_hz == 60.0 and s.glove.sensors == SENSORS_5DT14
    assert [t.name for t in s.trials] == ["static", "flexion_v1"]
    assert s.trials[1].validation and s.trials[1].glove is None
    assert dict(s.labels) == {"CAP": "hand_top"}
    assert s.extra["lab_extra"] == {"who": "me"} and s.trials[0].extra["comment"] == "first take"
    (tmp_path / "t").mkdir()
    save_session(tmp_path / "t", s)
    again = load_session(tmp_path / "t")
    assert again.trials == s.trials and again.subject == s.subject and dict(again.extra) == dict(s.extra)
    assert again.trials[0].extra["comment"] == "first take"
    assert session_from_dict(session_to_dict(s)).trials == s.trials
    assert not [p for p in (tmp_path / "t").iterdir() if p.name != "session.json"]  # no temp files left


def test_save_session_from_records(tmp_path):
    sess = Session(subject=Subject("S2", "left", 190.0, 85.0), glove=GloveInfo(), tracker=TrackerInfo(),
                   trials=(Trial("static", "static", "static.c3d", None),), extra={"wizard": {"a": 1}})
    save_session(tmp_path, sess)
    back = load_session(tmp_path)
    assert back.subject.side == "left" and back.trials == sess.trials and back.extra["wizard"] == {"a": 1}
    assert back.path == tmp_path


BAD = [
    ('{"format": "handcal-session",\n "version": 1,,}', ["line 2, column 15", "invalid JSON"]),
    (_doc(format="other"), ["format", "'other'", "handcal-session"]),
    (_doc(version=2), ["version", "2", "expected 1"]),
    (_doc(version=True), ["version", "true"]),
    ({k: v for k, v in _doc().items() if k != "subject"}, ["subject", "missing"]),
    (_doc(subject={"id": "S01", "side": "right", "hand_length_mm": 200}), ["subject.palm_width_mm", "missing"]),
    (_doc(subject={"id": "../evil", "side": "right", "hand_length_mm": 200, "palm_width_mm": 90}),
     ["subject.id", "'../evil'", "safe folder name"]),
    (_doc(subject={"id": "S1", "side": "up", "hand_length_mm": 200, "palm_width_mm": 90}), ["subject.side", "'up'"]),
    (_doc(subject={"id": "S1", "side": "left", "hand_length_mm": "big", "palm_width_mm": 90}),
     ["subject.hand_length_mm", "'big'"]),
    ({k: v for k, v in _doc().items() if k != "trials"}, ["trials", "missing"]),
    (_doc(trials={"a": 1}), ["trials", "expected a list"]),
    (_doc(trials=[{"kind": "static"}]), ["trials[0].name", "missing"]),
    (_doc(trials=[{"name": "static"}]), ["trials[0].kind", "missing"]),
    (_doc(trials=[{"name": "a", "kind": "static"}, {"name": "b", "kind": "foo"}]),
     ["trials[1].kind", "unknown trial kind 'foo'", "static, mcp_fe"]),
    (_doc(trials=[{"name": "a", "kind": "static"}, {"name": "b", "kind": "static", "markers": "../x.c3d"}]),
     ["trials[1].markers", "'../x.c3d' points outside the session folder"]),
    (_doc(trials=[{"name": "a", "kind": "static", "glove": "/etc/passwd"}]),
     ["trials[0].glove", "absolute path"]),
    (_doc(trials=[{"name": "a", "kind": "static", "glove": "C:\\data\\g.csv"}]), ["trials[0].glove", "absolute"]),
    (_doc(trials=[{"name": "a", "kind": "static", "markers": "sub/../../x.c3d"}]),
     ["trials[0].markers", "outside the session folder"]),
    (_doc(trials=[{"name": "a", "kind": "static", "markers": "sub\\..\\..\\x.c3d"}]),
     ["trials[0].markers", "outside the session folder"]),
    (_doc(trials=[{"name": "a", "kind": "static", "markers": "a.xyz"}]), ["trials[0].markers", ".c3d"]),
    (_doc(trials=[{"name": "a", "kind": "static"}, {"name": "A", "kind": "flexion"}]),
     ["trials[1].name", "'A'", "trials[0]"]),
    (_doc(trials=[{"name": "../a", "kind": "static"}]), ["trials[0].name", "safe file name"]),
    (_doc(trials=[{"name": "a", "kind": "static", "validation": "yes"}]), ["trials[0].validation", "'yes'"]),
    (_doc(labels={"FOO": "x"}), ["labels.FOO", "not a marker label"]),
    (_doc(labels={"CAP": "x", "MCP2": "X"}), ["labels.MCP2", "already the file label of CAP"]),
    (_doc(tracker={"rate_hz": -5}), ["tracker.rate_hz", "-5"]),
    (_doc(glove={"sensors": ["a", 3]}), ["glove.sensors"]),
    ("[1, 2]", ["expected an object"]),
]


@pytest.mark.parametrize("doc,parts", BAD, ids=[str(i) for i in range(len(BAD))])
def test_malformed_session_json(tmp_path, doc, parts):
    folder = _write(tmp_path / "s", doc)
    with pytest.raises(InputError) as err:
        load_session(folder)
    msg = str(err.value)
    assert msg.startswith(str(folder / "session.json")), msg
    assert "\n" not in msg
    for p in parts:
        assert p in msg, (p, msg)


def test_missing_session_json(tmp_path):
    with pytest.raises(InputError, match="session.json: not found"):
        load_session(tmp_path)


def test_symlink_out_of_folder_is_rejected(tmp_path):
    outside = tmp_path / "outside.c3d"
    outside.write_bytes(b"")
    folder = _write(tmp_path / "s", _doc(trials=[{"name": "a", "kind": "static", "markers": "link.c3d"}]))
    (folder / "link.c3d").symlink_to(outside)
    with pytest.raises(InputError, match=r"trials\[0\].markers: 'link.c3d' points outside .*symbolic link"):
        load_session(folder)


def test_save_rejects_invalid_session_and_keeps_old_file(tmp_path):
    folder = _write(tmp_path / "s", _doc())
    before = (folder / "session.json").read_bytes()
    s = load_session(folder)
    import dataclasses
    bad = dataclasses.replace(s, trials=(Trial("x", "nope"),))
    with pytest.raises(InputError, match=r"trials\[0\].kind: unknown trial kind 'nope'"):
        save_session(folder, bad)
    assert (folder / "session.json").read_bytes() == before


def test_disk_full_keeps_old_session_json(tmp_path, monkeypatch):
    folder = _write(tmp_path / "s", _doc())
    before = (folder / "session.json").read_bytes()
    s = load_session(folder)

    real_open = open

    class Full:
        def __init__(self, f):
            self.f = f

        def write(self, data):
            self.f.write(data[: len(data) // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def __getattr__(self, k):
            return getattr(self.f, k)

        def __enter__(self):
            return self

        def __exit__(self, *a):
            self.f.close()

    monkeypatch.setattr(atomic, "open", lambda *a, **k: Full(real_open(*a, **k)), raising=False)
    with pytest.raises(OSError) as err:
        save_session(folder, s)
    assert err.value.errno == errno.ENOSPC and str(folder / "session.json") in str(err.value)
    assert "disk full" in str(err.value)
    assert (folder / "session.json").read_bytes() == before
    assert sorted(p.name for p in folder.iterdir()) == ["session.json"]  # temp file removed


def test_atomic_path_failure_removes_temp(tmp_path):
    target = tmp_path / "f.bin"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic.atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("writer crashed")
    assert target.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["f.bin"]
    atomic.atomic_write_text(target, "new")
    assert target.read_text() == "new" and oct(target.stat().st_mode & 0o777) != "0o600"


def test_publish_files_all_or_none(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.csv").write_text("old a")

    def crash(path):
        raise RuntimeError("writer crashed")

    with pytest.raises(RuntimeError):
        atomic.publish_files(out, {"a.csv": lambda p: p.write_text("new a"), "b.csv": crash})
    assert (out / "a.csv").read_text() == "old a" and sorted(p.name for p in out.iterdir()) == ["a.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]          # no temp folder left
    written = atomic.publish_files(out, {"a.csv": lambda p: p.write_text("new a"),
                                         "b.csv": lambda p: p.write_text("b")})
    assert written == [out / "a.csv", out / "b.csv"] and (out / "a.csv").read_text() == "new a"


def test_angle_table_csv_goes_through_the_atomic_writer(tmp_path, monkeypatch):
    from handcal.calibration.angles.angle_table import AngleTable

    tab = AngleTable(np.arange(3) / 60.0, ("index_mcp_fe",), np.array([[1.0], [np.nan], [2.5]]), np.zeros(1))
    seen = []
    real = atomic.atomic_write_text
    monkeypatch.setattr("handcal.calibration.angles.angle_table.atomic_write_text", lambda p, t: (seen.append(p), real(p, t)))
    tab.to_csv(tmp_path / "t.csv")
    assert seen == [tmp_path / "t.csv"]
    assert (tmp_path / "t.csv").read_text() == "time_s,index_mcp_fe\n0.000000,1.0000\n0.016667,nan\n0.033333,2.5000\n"


def _markers(labels, n=20, rate=60.0, seed=0):
    pts = np.random.default_rng(seed).normal(size=(n, len(labels), 3)) * 40
    pts[3:6, 0] = np.nan
    return MarkerData(tuple(labels), pts, rate)


def test_load_trial_markers_label_map_case_and_extras(tmp_path):
    from handcal.devices.files.c3d_io import write_c3d
    doc = _doc(labels={"CAP": "hand_top", "tip2": "Index_Tip"},
               trials=[{"name": "static", "kind": "static", "markers": "static.c3d"}])
    folder = _write(tmp_path / "s", doc)
    src = _markers(["elbow", "mcp2", "INDEX_TIP", "Hand_Top", "MCP3"])
    write_c3d(folder / "static.c3d", src)
    s = load_session(folder)
    m = load_trial_markers(s, "static")
    assert m.labels == ("CAP", "MCP2", "MCP3", "TIP2", "elbow")
    for spec, orig in [("CAP", "Hand_Top"), ("MCP2", "mcp2"), ("MCP3", "MCP3"), ("TIP2", "INDEX_TIP"),
                       ("elbow", "elbow")]:
        np.testing.assert_allclose(m.get(spec), src.get(orig), atol=1e-4, equal_nan=True)
    check_labels(m, ("CAP", "MCP2"), "static")
    with pytest.raises(InputError) as err:
        check_labels(m, ("CAP", "MCP4", "DIP2"), str(folder / "static.c3d"))
    assert str(err.value).startswith(str(folder / "static.c3d")) and "MCP4, DIP2" in str(err.value)


def test_label_map_conflict_and_duplicates(tmp_path):
    from handcal.devices.labels import apply_label_map
    with pytest.raises(InputError, match=r"x.c3d: label 'CAP' is in the file, but the label map takes CAP from"):
        apply_label_map(_markers(["CAP", "hand_top"]), {"CAP": "hand_top"}, where="x.c3d")
    with pytest.raises(InputError, match=r"x.c3d: label 'MCP2' appears more than once"):
        apply_label_map(_markers(["MCP2", "mcp2"]), None, where="x.c3d")


def test_load_trial_errors_name_file_and_field(tmp_path):
    folder = _write(tmp_path / "s", _doc())
    s = load_session(folder)
    with pytest.raises(InputError) as err:
        load_trial_markers(s, "static")
    assert str(err.value).startswith(str(folder / "static.c3d")) and "trials[0].markers" in str(err.value)
    with pytest.raises(InputError, match=r"trials\[1\].glove: trial 'flexion_v1' has no glove file"):
        load_trial_glove(s, "flexion_v1")
    with pytest.raises(InputError, match="trial 'nope'"):
        load_trial_markers(s, "nope")
    with pytest.raises(InputError, match=r"unknown marker file type '.xyz'"):
        read_markers(tmp_path / "a.xyz")


def test_load_trial_glove_checks_session_sensors(tmp_path):
    from handcal.devices.files.glove_csv import write_glove_csv
    folder = _write(tmp_path / "s", _doc())
    s = load_session(folder)
    t = np.arange(5) / 75.0
    sensors = list(SENSORS_5DT14)
    write_glove_csv(folder / "static.glove.csv", GloveData(t, tuple(reversed(sensors)), np.ones((5, 14)) * np.arange(14)))
    g = load_trial_glove(s, "static")
    assert g.sensors == SENSORS_5DT14  # session order
    np.testing.assert_array_equal(g.column("thumb_near"), np.full(5, 13.0))
    write_glove_csv(folder / "static.glove.csv", GloveData(t, tuple(sensors[:13]), np.ones((5, 13))))
    with pytest.raises(InputError) as err:
        load_trial_glove(s, "static")
    assert str(err.value).startswith(str(folder / "static.glove.csv") + ": row 1") and "'little_far'" in str(err.value)


def test_broken_sensors_sensor_map_started_operator_round_trip(tmp_path):
    doc = _doc(operator="A. Nurse", notes="left thumb nail varnished")
    doc["glove"]["broken_sensors"] = {"ring_far": "flat at 1234 counts, accepted at the glove check"}
    doc["glove"]["sensor_map"] = {"index_far": "middle_far", "middle_far": "index_far"}
    doc["trials"][0]["started"] = "2026-12-24T09:30:00+01:00"
    s = load_session(_write(tmp_path / "s", doc))
    assert dict(s.glove.broken_sensors) == {"ring_far": "flat at 1234 counts, accepted at the glove check"}
    assert s.glove.sensor_map["index_far"] == "middle_far"
    assert s.trials[0].started == "2026-12-24T09:30:00+01:00" and s.trials[1].started is None
    assert (s.operator, s.notes) == ("A. Nurse", "left thumb nail varnished")
    again = session_from_dict(session_to_dict(s))
    assert again.glove == s.glove and again.trials == s.trials and again.operator == s.operator


@pytest.mark.parametrize("where,value,msg", [
    ("broken", {"no_such": "x"}, "glove.broken_sensors.no_such"),
    ("broken", ["ring_far"], "glove.broken_sensors"),
    ("map", {"index_far": "middle_far"}, "not a reordering"),
    ("started", "2026-12-24T09:30:00", "time zone"),
    ("started", "yesterday", "time zone"),
    ("operator", 3, "operator"),
])
def test_new_session_keys_bad_input_named(tmp_path, where, value, msg):
    doc = _doc()
    if where == "broken":
        doc["glove"]["broken_sensors"] = value
    elif where == "map":
        doc["glove"]["sensor_map"] = value
    elif where == "started":
        doc["trials"][0]["started"] = value
    else:
        doc["operator"] = value
    with pytest.raises(InputError, match=msg):
        load_session(_write(tmp_path / "s", doc))
