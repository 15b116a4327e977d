"""Plain marker CSV: `<label>-X/_x/.x/ X` columns, optional time column, missing samples, units."""
import numpy as np
import pytest

from handcal.core.errors import InputError
from handcal.devices.files.marker_csv import read_marker_csv, write_marker_csv
from handcal.devices.markers import MarkerData
from handcal.devices.files.session_io import read_markers


def _m(n=40, labels=("CAP", "MCP2", "hand_top"), rate=120.0):
    pts = np.random.default_rng(2).normal(size=(n, len(labels), 3)) * 50 + 200
    pts[5:9, 1] = np.nan
    return MarkerData(tuple(labels), pts, rate)


@pytest.mark.parametrize("style", ["-X", "_x", ".x", " X"])
def test_round_trip_every_column_style(tmp_path, style):
    m = _m()
    p = tmp_path / "take.csv"
    write_marker_csv(p, m, time_column=True, style=style)
    back = read_marker_csv(p)
    assert back.labels == m.labels and back.rate_hz == pytest.approx(120.0)
    np.testing.assert_allclose(back.points, m.points, atol=1e-4, equal_nan=True)


def test_no_time_column_needs_the_rate_and_frames_are_k_over_rate(tmp_path):
    m = _m()
    p = tmp_path / "take.csv"
    write_marker_csv(p, m, time_column=False)
    with pytest.raises(InputError, match=r"take.csv: no time column .* tracker.rate_hz"):
        read_marker_csv(p)
    back = read_markers(p, rate_hz=60.0)
    assert back.rate_hz == 60.0 and back.n_frames == 40
    np.testing.assert_allclose(back.time_s[:3], [0, 1 / 60, 2 / 60])


def test_missing_samples_skipped_frames_and_units(tmp_path):
    p = tmp_path / "take.csv"
    p.write_text("Frame;Time;a X;a Y;a Z;b X;b Y;b Z\n"
                 "1;0.01;1;2;3;0;0;0\n"           # b all zero: missing
                 "2;0.02;1;2;3;;;\n"              # b empty: missing
                 "4;0.04;NaN;2;3;4;5;6\n"         # frame 3 skipped by the export; a NaN
                 "5;0.05;1;2;3;4;5;6\n")
    m = read_marker_csv(p, unit_scale=10.0)
    assert m.labels == ("a", "b") and m.rate_hz == pytest.approx(100.0)
    assert m.n_frames == 6                         # frame 0 (t = 0) before the first row, and frame 3, are NaN
    seen = np.isfinite(m.points).all(axis=2)
    assert seen[:, 0].tolist() == [False, True, True, False, False, True]
    assert seen[:, 1].tolist() == [False, False, False, False, True, True]
    np.testing.assert_allclose(m.points[5, 1], [40, 50, 60])   # cm -> mm


@pytest.mark.parametrize("text, words", [
    ("a-X,a-Y\n1,2\n", ["row 1", "'a'", "Z"]),
    ("time,a-X,a-Y,a-Z\n0,1,2,3\n0.01,1,x,3\n", ["row 3", "a-Y", "'x'"]),
    ("time,a-X,a-Y,a-Z\n0,1,2,3\n0.01,1,2\n", ["row 3", "fields"]),
    ("time,a-X,a-Y,a-Z\n0,1,2,3\n0.01,1,2,3\n0.005,1,2,3\n", ["row 4", "time", "increasing"]),
    ("time,a-X,a-Y,a-Z\n0,1,2,3\n0.01,1,2,3\n0.0249,1,2,3\n0.03,1,2,3\n", ["row 4", "grid"]),
    ("frame,u,v\n1,2,3\n", ["no marker columns"]),
    ("", ["empty"]),
])
def test_malformed_csv_names_row_and_column(tmp_path, text, words):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(InputError) as err:
        read_marker_csv(p, rate_hz=100.0 if "time" not in text else None)
    msg = str(err.value)
    assert msg.startswith(str(p))
    for w in words:
        assert w in msg, (w, msg)


def test_rate_from_the_times_must_agree_with_the_session(tmp_path):
    m = _m(rate=100.0)
    p = tmp_path / "take.csv"
    write_marker_csv(p, m)
    with pytest.raises(InputError, match=r"100.00 Hz\) but tracker.rate_hz is 60"):
        read_marker_csv(p, rate_hz=60.0)
    assert read_marker_csv(p, rate_hz=100.0).rate_hz == 100.0
