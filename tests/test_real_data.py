"""The real third-party Qualisys recording (DFKI, BSD-3-Clause) assembled into a session by hand.

It has three dorsum markers (hand_top, hand_left, hand_right), a PIP and a tip marker per finger and two
thumb markers: the hand frame comes from the three, the MCP angles from the PIP markers, the thumb's CMC
angles from its MCP marker; PIP, DIP and the thumb's MCP/IP stay NaN, each said once."""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from handcal.calibration.angles.angle_table import AngleTable
from handcal.app.cli.main import main
from handcal.devices.labels import QUALISYS_DFKI_GLOVE
from handcal.devices.files.session_io import load_session, load_trial_markers
from handcal.hand_model.digits import FINGERS


def _data_dir() -> Path | None:
    for base in (Path(__file__).resolve().parents[2] / "shared", Path("/work/shared")):
        d = base / "data" / "qualisys-dfki-grasp"
        if (d / "recording.tsv").is_file():
            return d
    return None


def _session(folder: Path, labels) -> Path:
    src = _data_dir()
    if src is None:
        pytest.skip("shared/data not present")
    folder.mkdir()
    for name in ("recording.tsv", "LICENSE"):        # the licence travels with the copy
        shutil.copy(src / name, folder / name)
    meta = {"format": "handcal-session", "version": 1,
            "subject": {"id": "DFKI01", "side": "right", "hand_length_mm": 190.0, "palm_width_mm": 85.0},
            "glove": {"model": "none", "sensors": []}, "tracker": {"model": "Qualisys", "rate_hz": 100.0},
            "trials": [{"name": "static", "kind": "static", "markers": "recording.tsv", "window_s": [0, 2]},
                       {"name": "grasp", "kind": "flexion", "markers": "recording.tsv"}]}
    if labels is not None:
        meta["labels"] = labels
    (folder / "session.json").write_text(json.dumps(meta))
    return folder


@pytest.fixture
def real_session(tmp_path):
    return _session(tmp_path / "dfki", "qualisys-dfki-glove")


def test_real_recording_loads_through_the_session_with_labels_gaps_and_window(real_session):
    session = load_session(real_session)
    assert session.labels_preset == "qualisys-dfki-glove" and dict(session.labels) == {
        k: v for k, v in QUALISYS_DFKI_GLOVE.items()}
    m = load_trial_markers(session, "grasp")
    assert m.n_frames == 6000 and m.rate_hz == 100.0
    assert m.labels[:3] == ("CAP", "PIP2", "PIP3")     # spec labels first, mapped
    assert m.labels[11:13] == ("dorsum:hand_left", "dorsum:hand_right")
    tip1 = m.get("TIP1")
    assert 0.07 < np.isnan(tip1[:, 0]).mean() < 0.09   # the README's 8.2 % gaps stay NaN
    assert not np.isnan(m.get("CAP")).any()
    st = load_trial_markers(session, "static")
    assert st.n_frames == 201 and np.array_equal(st.points, m.points[:201], equal_nan=True)


def test_cli_labels_on_the_real_file_suggests_the_preset(tmp_path, capsys):
    src = _data_dir()
    if src is None:
        pytest.skip("shared/data not present")
    out = tmp_path / "map.json"
    assert main(["labels", str(src / "recording.tsv"), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Qualisys TSV, 100 Hz, 6000 frames (60.00 s), 21 labels" in text
    assert "thumb_tip" in text and "91.8%" in text
    assert "(from preset qualisys-dfki-glove)" in text and "hand frame: CAP, hand_left, hand_right" in text
    assert "missing: MCP2, MCP3, MCP4, MCP5, DIP2, DIP3, DIP4, DIP5, CMC1, IP1" in text
    assert "reference method: 13 of 23 angles" in text
    assert json.loads(out.read_text()) == {**{k: v for k, v in QUALISYS_DFKI_GLOVE.items() if k != "dorsum"},
                                           "dorsum": ["hand_left", "hand_right"]}


def test_without_a_map_the_error_says_not_in_the_file_and_how_to_map(tmp_path, capsys):
    folder = _session(tmp_path / "dfki", None)
    for method in ("reference", "ik"):
        assert main(["angles", str(folder), "--method", method]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1, err
        line = err[0]
        assert "recording.tsv" in line and "CAP, MCP2, MCP3, MCP4, MCP5 not in the file" in line
        assert "hand_top, hand_left, hand_right" in line and "(21 labels)" in line and "pillow_right" not in line
        assert "--labels" in line and "handcal labels" in line
    assert not (tmp_path / "dfki.angles-reference").exists()
    # the same session with --labels PRESET works, and with the map `handcal labels -o` wrote
    assert main(["angles", str(folder), "--method", "reference", "--labels", "qualisys-dfki-glove"]) == 0
    map_json = tmp_path / "map.json"
    assert main(["labels", str(folder / "recording.tsv"), "-o", str(map_json)]) == 0
    capsys.readouterr()
    assert main(["angles", str(folder), "--method", "reference", "--labels", str(map_json),
                 "-o", str(tmp_path / "with_map")]) == 0
    a = AngleTable.read_csv(tmp_path / "with_map" / "grasp.csv")
    b = AngleTable.read_csv(tmp_path / "dfki.angles-reference" / "grasp.csv")
    np.testing.assert_array_equal(a.values, b.values)
    # a window on the command line in place of session.json's
    assert main(["angles", str(folder), "--method", "reference", "--labels", str(map_json), "--trial", "grasp",
                 "--window", "static=1:3", "-o", str(tmp_path / "w13")]) == 0
    c = AngleTable.read_csv(tmp_path / "w13" / "grasp.csv")
    assert np.nanmax(np.abs(c.values - b.values)) > 0.1          # another zero pose
    assert main(["angles", str(folder), "--method", "reference", "--window", "static=3"]) == 2
    assert "--window" in capsys.readouterr().err


def test_three_dorsum_markers_give_mcp_and_thumb_cmc_angles_and_nan_for_the_rest(real_session, capsys):
    assert main(["angles", str(real_session), "--method", "reference"]) == 0
    err = capsys.readouterr().err.splitlines()
    warnings = [line for line in err if line.startswith("handcal: warning:")]
    assert len(warnings) == 5, err
    for d in "2345":
        assert any(f"DIP{d} not in the file" in w and "NaN in every trial" in w for w in warnings)
    assert any("thumb_mcp_fe, thumb_ip_fe" in w and "IP1 not in the file" in w for w in warnings)
    assert any("hand frame from CAP, dorsum:hand_left, dorsum:hand_right" in line for line in err)
    grasp = AngleTable.read_csv(real_session.parent / "dfki.angles-reference" / "grasp.csv")
    for f in FINGERS:
        for col in (f"{f}_mcp_fe", f"{f}_mcp_abad"):
            assert np.isfinite(grasp.column(col)).all(), col
        assert np.isnan(grasp.column(f"{f}_pip_fe")).all() and np.isnan(grasp.column(f"{f}_dip_fe")).all()
    for col in ("thumb_cmc_fe", "thumb_cmc_abad"):
        assert np.isfinite(grasp.column(col)).all()
    assert np.isnan(grasp.column("thumb_mcp_fe")).all() and np.isnan(grasp.column("thumb_ip_fe")).all()
    # the grasp bends the knuckles: MCP flexion spans tens of degrees, and it is the PIP markers' own motion
    # (r > 0.99 with their elevation seen from hand_top, computed here from the raw points)
    from handcal.devices.files.qualisys_tsv import read_qualisys_tsv

    raw = read_qualisys_tsv(_data_dir() / "recording.tsv")
    top, left, right = raw.get("hand_top"), raw.get("hand_left"), raw.get("hand_right")
    o = 0.5 * (left + right)
    x = top - o
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    n = np.cross(x, left - right)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    for f in FINGERS:
        p = raw.get(f"{f}_middle") - top
        el = np.degrees(np.arctan2(-(p * n).sum(1), np.linalg.norm(p - n * (p * n).sum(1, keepdims=True), axis=1)))
        el -= np.median(el[:201])
        est = grasp.column(f"{f}_mcp_fe")
        assert np.corrcoef(est, el)[0, 1] > 0.99, f
        assert 20 < np.percentile(est, 99) - np.percentile(est, 1) < 60, f
    assert main(["angles", str(real_session), "--method", "ik"]) == 0
    err = capsys.readouterr().err
    assert "DIP2 not in the file" in err and "IP1 not in the file" in err
