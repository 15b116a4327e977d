"""Glove CSV: round trip, every malformed input named by file, row and column, speed."""

import numpy as np
import pytest

from handcal.core.errors import InputError
from handcal.devices.glove import GloveData
from handcal.devices.glove_5dt import SENSORS_5DT14
from handcal.devices.files.glove_csv import read_glove_csv, write_glove_csv


def _glove(n=100, seed=0):
    rng = np.random.default_rng(seed)
    t = 0.01 + np.cumsum(rng.uniform(0.010, 0.016, n))
    raw = rng.integers(0, 4096, (n, 14)).astype(float)
    return GloveData(t, SENSORS_5DT14, raw)


def test_round_trip_integers(tmp_path):
    g = _glove()
    write_glove_csv(tmp_path / "g.glove.csv", g)
    text = (tmp_path / "g.glove.csv").read_text()
    assert text.splitlines()[0] == "time_s," + ",".join(SENSORS_5DT14)
    assert "." not in text.splitlines()[1].split(",", 1)[1]  # counts are integers
    back = read_glove_csv(tmp_path / "g.glove.csv")
    assert back.sensors == SENSORS_5DT14 and back.source == str(tmp_path / "g.glove.csv")
    np.testing.assert_array_equal(back.raw, g.raw)
    np.testing.assert_allclose(back.time_s, g.time_s, atol=5e-7)


def test_reorders_to_requested_sensors_and_keeps_extras(tmp_path):
    p = tmp_path / "g.csv"
    p.write_text("b,time_s,a,extra\n1,0.0,2,3\n4,0.1,5,6\n")
    g = read_glove_csv(p, sensors=("a", "b"))
    assert g.sensors == ("a", "b", "extra")
    np.testing.assert_array_equal(g.raw, [[2, 1, 3], [5, 4, 6]])
    np.testing.assert_array_equal(g.time_s, [0.0, 0.1])


HEAD = "time_s,a,b\n"
BAD = [
    ("", ["empty file"]),
    ("\n\n", ["empty file"]),
    ("a,b\n1,2\n", ["row 1", "no time_s column"]),
    ("time_s,a,a\n0,1,2\n", ["row 1, column 3", "'a' appears twice"]),
    ("time_s,a,,b\n0,1,2,3\n", ["row 1, column 3", "empty column name"]),
    (HEAD, ["no data rows"]),
    (HEAD + "0,1,2\n0.1,1\n", ["row 3", "2 fields (expected 3"]),
    (HEAD + "0,1,2\n0.1,1,2,3\n", ["row 3", "4 fields"]),
    (HEAD + "0,1,2\n0.1,x7,2\n", ["row 3, column 'a'", "'x7' is not a number"]),
    (HEAD + "0,1,2\n\n0.1,3,\n", ["row 4, column 'b'", "empty cell"]),
    (HEAD + "0,1,2\n0.1,nan,2\n", ["row 3, column 'a'", "'nan' is not a finite number"]),
    (HEAD + "0,1,2\n0.1,1,2\n0.1,1,2\n", ["row 4, column 'time_s'", "repeats"]),
    (HEAD + "0,1,2\n0.2,1,2\n0.1,1,2\n", ["row 4, column 'time_s'", "goes back"]),
    (HEAD + ",1,2\n", ["row 2, column 'time_s'", "empty cell"]),
]


@pytest.mark.parametrize("text,parts", BAD, ids=[str(i) for i in range(len(BAD))])
def test_malformed(tmp_path, text, parts):
    p = tmp_path / "t.glove.csv"
    p.write_text(text)
    with pytest.raises(InputError) as err:
        read_glove_csv(p)
    msg = str(err.value)
    assert msg.startswith(str(p)) and "\n" not in msg, msg
    for part in parts:
        assert part in msg, (part, msg)


def test_missing_sensor_column(tmp_path):
    p = tmp_path / "t.glove.csv"
    p.write_text(HEAD + "0,1,2\n")
    with pytest.raises(InputError, match=r"t.glove.csv: row 1: missing column 'c'"):
        read_glove_csv(p, sensors=("a", "b", "c"))


def test_row_numbers_count_blank_lines_in_large_file(tmp_path):
    g = _glove(n=2000)
    p = tmp_path / "t.glove.csv"
    write_glove_csv(p, g)
    lines = p.read_text().splitlines()
    lines.insert(5, "")
    lines[1500] = lines[1500].replace(",", ",?", 1)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"row 1501, column 'thumb_near'"):
        read_glove_csv(p)


def test_not_found(tmp_path):
    with pytest.raises(InputError, match="nope.csv: not found"):
        read_glove_csv(tmp_path / "nope.csv")


def test_ten_minutes_at_75_hz_round_trip(tmp_path):
    """45000 samples (10 min at 75 Hz); its read time: benchmarks/file_io_speed.py."""
    g = _glove(n=45000, seed=3)
    write_glove_csv(tmp_path / "long.glove.csv", g)
    back = read_glove_csv(tmp_path / "long.glove.csv")
    assert back.n_samples == 45000
    np.testing.assert_array_equal(back.raw, g.raw)
    np.testing.assert_allclose(back.time_s, g.time_s, atol=5e-7)
