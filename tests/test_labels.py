"""Label maps: presets, subject prefixes, the dorsum cluster, suggestions, labels problems, `handcal labels`."""
import json

import numpy as np
import pytest

from handcal.app.cli.main import main
from handcal.core.errors import InputError
from handcal.devices.labels import (PRESETS, LabelsProblem, apply_label_map, guess_spec_label, hand_frame_problem,
                            labels_problem, match_labels, resolve_labels, suggest_label_map)
from handcal.devices.markers import MarkerData, rigid_labels
from handcal.devices.files.session_io import load_session, save_session
from handcal.hand_model.marker_labels import SPEC_LABELS


def _markers(labels, n=30):
    pts = np.random.default_rng(0).normal(size=(n, len(labels), 3)) * 30
    return MarkerData(tuple(labels), pts, 100.0, source="take.c3d")


def test_prefixed_labels_match_ignoring_case_and_the_mapping_is_reported():
    file_labels = ["Sub01:cap", "Sub01:MCP2", "Sub01:Mcp3", "elbow", "Sub01:TIP2"]
    m = match_labels(file_labels)
    assert dict(m.mapping) == {"CAP": "Sub01:cap", "MCP2": "Sub01:MCP2", "MCP3": "Sub01:Mcp3", "TIP2": "Sub01:TIP2"}
    assert set(m.how.values()) == {"prefix dropped"} and not m.all_as_named
    assert m.unused == ("elbow",) and "MCP4" in m.missing
    assert "CAP <- Sub01:cap" in m.describe()
    out = apply_label_map(_markers(file_labels))
    assert out.labels == ("CAP", "MCP2", "MCP3", "TIP2", "elbow")
    # two subjects in one file: the prefix cannot decide
    with pytest.raises(InputError, match="'A:CAP', 'B:CAP' all match CAP"):
        match_labels(["A:CAP", "B:CAP"])
    # exactly named spec labels are taken as they are
    assert match_labels(list(SPEC_LABELS)).all_as_named


def test_a_preset_by_name_and_the_dorsum_cluster():
    lmap, name = resolve_labels("Qualisys-DFKI-Glove", "session.json: labels")
    assert name == "qualisys-dfki-glove" and lmap["dorsum"] == ("hand_left", "hand_right")
    with pytest.raises(InputError, match=r"labels: unknown label preset 'nope' .*qualisys-dfki-glove"):
        resolve_labels("nope", "session.json: labels")
    with pytest.raises(InputError, match=r"labels.dorsum"):
        resolve_labels({"dorsum": "hand_left"}, "labels")
    labels = ["hand_top", "hand_left", "hand_right", "index_middle", "index_tip", "pillow"]
    out = apply_label_map(_markers(labels), lmap)
    assert out.labels == ("CAP", "PIP2", "TIP2", "dorsum:hand_left", "dorsum:hand_right", "pillow")
    assert rigid_labels(out.labels) == ("CAP", "dorsum:hand_left", "dorsum:hand_right")
    assert out.extra["labels"].map_absent == {"PIP3": "middle_middle", "PIP4": "ring_middle",
                                              "PIP5": "little_middle", "TIP3": "middle_tip", "TIP4": "ring_tip",
                                              "TIP5": "little_tip", "MCP1": "thumb_middle", "TIP1": "thumb_tip"}
    # a converted file keeps its cluster: read again, the renamed labels are still the cluster
    again = apply_label_map(MarkerData(out.labels, out.points, 100.0))
    assert rigid_labels(again.labels) == ("CAP", "dorsum:hand_left", "dorsum:hand_right")


def test_session_labels_as_preset_name_round_trip(tmp_path):
    doc = {"format": "handcal-session", "version": 1,
           "subject": {"id": "S1", "side": "right", "hand_length_mm": 190.0, "palm_width_mm": 85.0},
           "tracker": {"rate_hz": 100.0, "markers_are": "skin", "units": "cm"}, "labels": "qualisys-dfki-glove",
           "trials": [{"name": "static", "kind": "static", "markers": "a.tsv", "window_s": [1, 3.5]}]}
    (tmp_path / "session.json").write_text(json.dumps(doc))
    s = load_session(tmp_path)
    assert s.labels_preset == "qualisys-dfki-glove" and s.labels["CAP"] == "hand_top"
    assert s.tracker.units == "cm" and s.tracker.unit_scale == 10.0 and s.tracker.markers_are == "skin"
    assert s.trials[0].window_s == (1.0, 3.5)
    save_session(tmp_path, s)
    back = json.loads((tmp_path / "session.json").read_text())
    assert back["labels"] == "qualisys-dfki-glove" and back["trials"][0]["window_s"] == [1.0, 3.5]
    assert back["tracker"]["units"] == "cm"
    for bad, field in (({"units": "inch"}, "tracker.units"), ({"markers_are": "bones"}, "tracker.markers_are")):
        d = json.loads(json.dumps(doc))
        d["tracker"].update(bad)
        (tmp_path / "session.json").write_text(json.dumps(d))
        with pytest.raises(InputError, match=field):
            load_session(tmp_path)
    for window in ([3, 1], [1], "1-3", [-1, 2]):
        d = json.loads(json.dumps(doc))
        d["trials"][0]["window_s"] = window
        (tmp_path / "session.json").write_text(json.dumps(d))
        with pytest.raises(InputError, match=r"trials\[0\].window_s"):
            load_session(tmp_path)


@pytest.mark.parametrize("label, spec", [("R_Index_PIP", "PIP2"), ("RThumbIP", "IP1"), ("LMCP5", "MCP5"),
                                         ("Sub:R.ring.tip", "TIP4"), ("pinky_dip", "DIP5"), ("thumb_cmc", "CMC1"),
                                         ("capitate", "CAP"), ("D3_MCP", "MCP3"), ("index_middle", None),
                                         ("hand_left", None), ("RWRA", None)])
def test_label_words_name_spec_labels_only_when_unambiguous(label, spec):
    assert guess_spec_label(label) == spec


def test_suggestion_starts_from_the_best_preset_then_names_then_words():
    dfki = ["hand_top", "hand_left", "hand_right", "thumb_tip", "thumb_middle", "little_tip", "little_middle",
            "ring_tip", "ring_middle", "middle_middle", "middle_tip", "index_tip", "index_middle", "right_elbow"]
    s = suggest_label_map(dfki)
    assert s.preset == "qualisys-dfki-glove" and s.mapping["CAP"] == "hand_top"
    assert s.hand_frame_labels == ("CAP", "hand_left", "hand_right") and s.unused == ("right_elbow",)
    assert "DIP2" in s.missing and "IP1" in s.missing
    assert s.to_map()["dorsum"] == ["hand_left", "hand_right"]
    vicon = ["Sub:CAP", "Sub:MCP2", "Sub:MCP3", "Sub:MCP5", "R_Index_PIP", "R_Index_DIP", "R_Index_Tip", "X"]
    s = suggest_label_map(vicon)
    assert s.preset is None
    assert s.mapping["MCP2"] == "Sub:MCP2" and s.how["MCP2"] == "prefix dropped"
    assert s.mapping["PIP2"] == "R_Index_PIP" and s.how["PIP2"].startswith("words")
    assert s.unused == ("X",)
    # a given map wins over the rest
    s = suggest_label_map(vicon, {"PIP2": "X"})
    assert s.mapping["PIP2"] == "X" and s.how["PIP2"] == "given"


def test_labels_problem_says_not_in_the_file_names_ten_labels_and_how_to_map():
    labels = [f"marker{i}" for i in range(15)]
    p = hand_frame_problem(apply_label_map(_markers(labels)), "take.tsv")
    assert isinstance(p, LabelsProblem) and p.missing == ("CAP", "MCP2", "MCP3", "MCP4", "MCP5")
    text = str(p)
    assert text.startswith("take.tsv: marker labels CAP, MCP2, MCP3, MCP4, MCP5 not in the file")
    assert "marker0, marker1" in text and "marker9, ..." in text and "marker10" not in text and "(15 labels)" in text
    assert "labels" in text and "--labels" in text and "handcal labels" in text
    ok = apply_label_map(_markers(["CAP", "MCP2", "MCP5", "PIP2"]))
    assert hand_frame_problem(ok) is None
    assert labels_problem(ok, ("CAP", "PIP2")) is None
    assert labels_problem(ok, ("CAP", "DIP2", "TIP2")).missing == ("DIP2", "TIP2")


def test_cli_labels_lists_the_file_and_writes_a_usable_map(tmp_path, capsys):
    from handcal.devices.files.marker_csv import write_marker_csv

    labels = ["Sub:CAP", "Sub:MCP2", "Sub:MCP3", "Sub:MCP5", "R_Index_PIP", "R_Index_DIP", "R_Index_Tip"]
    pts = np.random.default_rng(1).normal(size=(50, len(labels), 3)) * 30 + 100
    pts[10:20, 6] = np.nan
    path = tmp_path / "take.csv"
    write_marker_csv(path, MarkerData(tuple(labels), pts, 120.0), time_column=False)
    out = tmp_path / "map.json"
    assert main(["labels", str(path), "--rate", "120", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "plain marker CSV, 120 Hz, 50 frames (0.42 s), 7 labels" in text
    assert "R_Index_Tip" in text and "0.08 s" in text           # a gap of 10 frames at 120 Hz
    assert "PIP2  <- R_Index_PIP" in text and "hand frame: CAP, MCP2, MCP3, MCP5" in text
    assert "missing: MCP4" in text
    saved = json.loads(out.read_text())
    assert saved["PIP2"] == "R_Index_PIP" and saved["CAP"] == "Sub:CAP"
    # the map is valid as session.json labels
    resolve_labels(saved, "labels")
    # without the rate a CSV without times is refused, naming the setting
    assert main(["labels", str(path)]) == 2
    err = capsys.readouterr().err
    assert "take.csv" in err and "rate" in err and len(err.strip().splitlines()) == 1
    assert main(["labels", str(path), "--rate", "120", "--labels", "nope"]) == 2
    assert "nope" in capsys.readouterr().err
    assert sorted(PRESETS) == ["qualisys-dfki-glove"]
