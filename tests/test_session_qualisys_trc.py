"""Qualisys TSV import (the real DFKI recording and small synthetic files) and OpenSim TRC round trip."""
from pathlib import Path

import numpy as np
import pytest

from handcal.core.errors import InputError
from handcal.devices.labels import QUALISYS_DFKI_GLOVE
from handcal.devices.markers import MarkerData
from handcal.devices.files.qualisys_tsv import read_qualisys_tsv
from handcal.devices.files.session_io import read_markers
from handcal.devices.files.trc import read_trc, write_trc


def _shared_data() -> Path | None:
    for base in (Path(__file__).resolve().parents[2] / "shared" / "data", Path("/work/shared/data")):
        f = base / "qualisys-dfki-grasp" / "recording.tsv"
        if f.is_file():
            return f
    return None


REAL = _shared_data()


@pytest.mark.skipif(REAL is None, reason="shared/data/qualisys-dfki-grasp not available")
def test_real_qualisys_recording_with_preset():
    raw = read_qualisys_tsv(REAL)
    assert raw.points.shape == (6000, 21, 3) and raw.rate_hz == 100.0
    missing = np.isnan(raw.points).any(axis=2).mean(axis=0)
    frac = dict(zip(raw.labels, missing))
    # README: thumb_tip 8.2 %, middle_tip 1.3 %, ring_tip 0.7 %, the rest complete
    assert abs(frac["thumb_tip"] - 0.082) < 0.0005
    assert abs(frac["middle_tip"] - 0.013) < 0.0005 and abs(frac["ring_tip"] - 0.007) < 0.0005
    assert sum(v > 0 for v in frac.values()) == 3
    # NaN in whole samples only; first frame's first values as in the file
    assert (np.isnan(raw.points).any(axis=2) == np.isnan(raw.points).all(axis=2)).all()
    np.testing.assert_allclose(raw.get("hand_top")[0], [110.406, 135.075, 460.584])

    m = read_markers(REAL, QUALISYS_DFKI_GLOVE)
    assert m.labels[:11] == ("CAP", "PIP2", "PIP3", "PIP4", "PIP5", "TIP2", "TIP3", "TIP4", "TIP5", "MCP1", "TIP1")
    # the preset's dorsum cluster follows the spec labels, renamed; the rest keep their names
    assert m.labels[11:13] == ("dorsum:hand_left", "dorsum:hand_right")
    assert set(m.labels[13:]) == {"right_elbow", "back_top", "back_left", "back_right",
                                  "right_shoulder", "pillow_top", "pillow_left", "pillow_right"}
    np.testing.assert_array_equal(m.get("TIP1"), raw.get("thumb_tip"))  # gaps stay NaN
    assert abs(np.isnan(m.get("TIP1")).any(axis=1).mean() - 0.082) < 0.0005
    assert not m.filled.any()


def _tsv(tmp_path, body_rows, names=("a", "b"), header_line=True, frame_cols=True, frames=None):
    lines = [f"NO_OF_FRAMES\t{len(body_rows) if frames is None else frames}", "NO_OF_CAMERAS\t7",
             f"NO_OF_MARKERS\t{len(names)}", "FREQUENCY\t200", "MARKER_NAMES\t" + "\t".join(names)]
    if header_line:
        cols = (["Frame", "Time"] if frame_cols else []) + [f"{n} {a}" for n in names for a in "XYZ"]
        lines.append("\t".join(cols) + "\t")
    for k, row in enumerate(body_rows):
        lead = [str(k + 1), f"{k / 200:.5f}"] if frame_cols else []
        lines.append("\t".join(lead + row))
    p = tmp_path / "x.tsv"
    p.write_text("\n".join(lines) + "\n")
    return p


@pytest.mark.parametrize("header_line,frame_cols", [(True, True), (False, True), (False, False)])
def test_synthetic_tsv_missing_forms(tmp_path, header_line, frame_cols):
    rows = [["1", "2", "3", "4", "5", "6"], ["nan", "nan", "nan", "7", "8", "9"],
            ["", "", "", "0.000", "0.000", "0.000"], ["1.5", "2.5", "3.5", "4", "5", "6"]]
    m = read_qualisys_tsv(_tsv(tmp_path, rows, header_line=header_line, frame_cols=frame_cols))
    assert m.labels == ("a", "b") and m.rate_hz == 200.0 and m.n_frames == 4
    assert np.isnan(m.points[1, 0]).all() and np.isnan(m.points[2]).all()
    np.testing.assert_array_equal(m.points[3], [[1.5, 2.5, 3.5], [4, 5, 6]])


@pytest.mark.parametrize("rows,kw,parts", [
    ([["1", "2", "3", "4", "x", "6"]], {}, ["row 7, column 'b Y'", "'x' is not a number"]),
    ([["1", "2", "3", "4"]], {}, ["row 7", "fields"]),
    ([["1", "2", "3", "4", "5", "6"]], {"frames": 5}, ["NO_OF_FRAMES 5 but 1 data rows"]),
    ([], {}, ["no data rows"]),
])
def test_malformed_tsv(tmp_path, rows, kw, parts):
    p = _tsv(tmp_path, rows, **kw)
    with pytest.raises(InputError) as err:
        read_qualisys_tsv(p)
    msg = str(err.value)
    assert msg.startswith(str(p)), msg
    for part in parts:
        assert part in msg, (part, msg)


@pytest.mark.parametrize("key,line,message", [
    ("MARKER_NAMES", "MARKER_NAMES\ta\t\tc", "row 5: marker 2 of MARKER_NAMES has no name (after 'a')"),
    ("MARKER_NAMES", "MARKER_NAMES\ta\tb", "row 3: NO_OF_MARKERS '3' but MARKER_NAMES lists 2 names"),
    ("NO_OF_MARKERS", "NO_OF_MARKERS\t", "row 3: NO_OF_MARKERS (no value) but MARKER_NAMES lists 3 names"),
    ("FREQUENCY", "FREQUENCY\tfast", "row 4: FREQUENCY 'fast' (expected a rate in Hz)"),
])
def test_tsv_header_line_named_with_its_row_and_value(tmp_path, key, line, message):
    """A bad header line: its row, its value as written (not a Python list), a marker without a name said so."""
    p = _tsv(tmp_path, [["1"] * 9], names=("a", "b", "c"))
    lines = p.read_text().split("\n")
    lines[next(k for k, x in enumerate(lines) if x.startswith(key + "\t"))] = line
    p.write_text("\n".join(lines))
    with pytest.raises(InputError) as err:
        read_qualisys_tsv(p)
    assert str(err.value) == f"{p}: {message}"


def test_tsv_wrong_column_header(tmp_path):
    p = _tsv(tmp_path, [["1", "2", "3", "4", "5", "6"]])
    text = p.read_text().replace("b Y", "c Y")
    p.write_text(text)
    with pytest.raises(InputError, match=r"x.tsv: row 6, column 7: 'c Y' \(expected 'b Y'"):
        read_qualisys_tsv(p)


def test_not_a_tsv(tmp_path):
    p = tmp_path / "x.tsv"
    p.write_text("hello\tworld\n")
    with pytest.raises(InputError, match=r"x.tsv: no FREQUENCY line"):
        read_qualisys_tsv(p)


def test_trc_round_trip(tmp_path):
    rng = np.random.default_rng(5)
    pts = rng.normal(size=(50, 3, 3)) * 100
    pts[5:9, 1] = np.nan
    m = MarkerData(("CAP", "MCP2", "TIP2"), pts, 120.0)
    write_trc(tmp_path / "t.trc", m)
    head = (tmp_path / "t.trc").read_text().splitlines()
    assert head[0].startswith("PathFileType\t4") and head[2].split("\t")[4] == "mm"
    back = read_markers(tmp_path / "t.trc")
    assert back.labels == m.labels and back.rate_hz == 120.0
    np.testing.assert_allclose(back.points, pts, atol=1e-5, equal_nan=True)


def test_trc_metres_and_malformed(tmp_path):
    m = MarkerData(("A",), np.ones((3, 1, 3)), 10.0)
    p = tmp_path / "t.trc"
    write_trc(p, m)
    lines = p.read_text().splitlines()
    lines[2] = lines[2].replace("\tmm\t", "\tm\t")
    p.write_text("\n".join(lines) + "\n")
    np.testing.assert_allclose(read_trc(p).points, 1000.0)
    lines[-1] = lines[-1].replace("1.00000", "abc", 1)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"t.trc: row 9, column 'A X': 'abc' is not a number"):
        read_trc(p)
    p.write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(InputError, match=r"t.trc: NumFrames 3 but 2 data rows"):
        read_trc(p)
    p.write_text("nothing\n")
    with pytest.raises(InputError, match=r"t.trc: row 1"):
        read_trc(p)
