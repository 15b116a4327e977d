"""The real third-party Qualisys recording (DFKI, BSD-3-Clause) assembled into a session by hand."""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from calibration.cli import main
from devices.labels import QUALISYS_DFKI_GLOVE
from devices.session_io import load_session, load_trial_markers


def _data_dir() -> Path | None:
    for base in (Path(__file__).resolve().parents[2] / "shared", Path("/work/shared")):
        d = base / "data" / "qualisys-dfki-grasp"
        if (d / "recording.tsv").is_file():
            return d
    return None


@pytest.fixture
def real_session(tmp_path):
    src = _data_dir()
    if src is None:
        pytest.skip("shared/data not present")
    folder = tmp_path / "dfki"
    folder.mkdir()
    for name in ("recording.tsv", "LICENSE"):        # the licence travels with the copy
        shutil.copy(src / name, folder / name)
    meta = {"format": "handcal-session", "version": 1,
            "subject": {"id": "DFKI01", "side": "right", "hand_length_mm": 190.0, "palm_width_mm": 85.0},
            "glove": {"model": "none", "sensors": []}, "tracker": {"model": "Qualisys", "rate_hz": 100.0},
            "labels": dict(QUALISYS_DFKI_GLOVE),
            "trials": [{"name": "static", "kind": "static", "markers": "recording.tsv"},
                       {"name": "grasp", "kind": "flexion", "markers": "recording.tsv"}]}
    (folder / "session.json").write_text(json.dumps(meta))
    return folder


def test_real_recording_loads_through_the_session_with_labels_and_gaps(real_session):
    session = load_session(real_session)
    m = load_trial_markers(session, "grasp")
    assert m.n_frames == 6000 and m.rate_hz == 100.0
    assert m.labels[:3] == ("CAP", "PIP2", "PIP3")     # spec labels first, mapped
    tip1 = m.get("TIP1")
    assert 0.07 < np.isnan(tip1[:, 0]).mean() < 0.09   # the README's 8.2 % gaps stay NaN
    assert not np.isnan(m.get("CAP")).any()


def test_cli_explains_which_markers_the_real_recording_lacks(real_session, capsys):
    for method in ("reference", "ik"):
        assert main(["angles", str(real_session), "--method", method]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "recording.tsv" in err[0] and "MCP2" in err[0]
    assert not (real_session.parent / "dfki.angles-reference").exists()
