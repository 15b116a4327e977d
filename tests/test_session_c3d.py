"""C3D read/write: round trip, missing samples as residual -1, units, garbage input never crashes."""
import subprocess
import sys

import numpy as np
import pytest

from handcal.devices.files.c3d_io import read_c3d, write_c3d
from handcal.core.errors import InputError
from handcal.devices.markers import MarkerData
from handcal.hand_model.marker_labels import SPEC_LABELS


def _markers(n=200, labels=SPEC_LABELS, seed=1, rate=60.0):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(n, len(labels), 3)) * 100 + 300
    pts[10:25, 3] = np.nan
    pts[50, :] = np.nan
    return MarkerData(tuple(labels), pts, rate)


def test_round_trip_with_gaps(tmp_path):
    m = _markers()
    write_c3d(tmp_path / "t.c3d", m)
    back = read_c3d(tmp_path / "t.c3d")
    assert back.labels == m.labels and back.rate_hz == 60.0 and back.points.shape == m.points.shape
    np.testing.assert_array_equal(np.isnan(back.points), np.isnan(m.points))
    np.testing.assert_allclose(back.points, m.points, atol=1e-3, equal_nan=True)
    assert back.source == str(tmp_path / "t.c3d")


def test_missing_written_as_negative_residual(tmp_path):
    import ezc3d
    m = _markers(n=60)
    write_c3d(tmp_path / "t.c3d", m)
    c = ezc3d.c3d(str(tmp_path / "t.c3d"))
    res = c["data"]["meta_points"]["residuals"][0]  # (n, frames)
    assert (res[3, 10:25] < 0).all() and (res[:, 50] < 0).all() and (res[0, :50] >= 0).all()
    assert list(c["parameters"]["POINT"]["UNITS"]["value"]) == ["mm"]
    assert float(c["parameters"]["POINT"]["RATE"]["value"][0]) == 60.0


@pytest.mark.parametrize("unit,factor", [("m", 1000.0), ("cm", 10.0), ("mm", 1.0)])
def test_units_converted_to_mm(tmp_path, unit, factor):
    import ezc3d
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("A", "B")
    c["parameters"]["POINT"]["UNITS"]["value"] = [unit]
    data = np.ones((4, 2, 5))
    data[:3] = np.arange(30).reshape(3, 2, 5) * 0.25
    c["data"]["points"] = data
    c.write(str(tmp_path / "u.c3d"))
    m = read_c3d(tmp_path / "u.c3d")
    np.testing.assert_allclose(m.points, np.transpose(data[:3], (2, 1, 0)) * factor, rtol=1e-6)


def test_bad_unit(tmp_path):
    import ezc3d
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("A",)
    c["parameters"]["POINT"]["UNITS"]["value"] = ["furlong"]
    c["data"]["points"] = np.ones((4, 1, 3))
    c.write(str(tmp_path / "u.c3d"))
    with pytest.raises(InputError, match=r"u.c3d: POINT:UNITS 'furlong'"):
        read_c3d(tmp_path / "u.c3d")


def test_garbage_files_raise_input_error(tmp_path):
    good = tmp_path / "good.c3d"
    write_c3d(good, _markers(n=600))
    raw = good.read_bytes()
    cases = {
        "empty.c3d": (b"", "not a C3D file"),
        "random.c3d": (np.random.default_rng(0).integers(0, 256, 5000).astype(np.uint8).tobytes(), "not a C3D file"),
        "text.c3d": (b"hello, this is text\n" * 50, "not a C3D file"),
        "short.c3d": (raw[:300], "truncated C3D file"),
        "cut_params.c3d": (raw[:800], "truncated C3D file"),
        "cut_data.c3d": (raw[: len(raw) // 2], "truncated C3D file"),
        "cut_last_frames.c3d": (raw[:-1024], "truncated C3D file"),
    }
    for name, (data, expect) in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(InputError) as err:
            read_c3d(tmp_path / name)
        msg = str(err.value)
        assert msg.startswith(str(tmp_path / name)) and expect in msg, msg


FUZZ = r"""
import sys, numpy as np
from handcal.devices.files.c3d_io import read_c3d
from handcal.core.errors import InputError
base = open(sys.argv[1], 'rb').read()
tmp = sys.argv[2]
ok = err = 0
for i in range(int(sys.argv[3])):
    rng = np.random.default_rng(i)
    b = bytearray(base)
    if i % 3 == 2:
        b = b[:rng.integers(0, len(b))]
    else:
        for _ in range(rng.integers(1, 12)):
            b[rng.integers(0, 1536)] = rng.integers(0, 256)
    open(tmp, 'wb').write(b)
    try:
        read_c3d(tmp); ok += 1
    except InputError as e:
        assert str(e).startswith(tmp), str(e); err += 1
print(ok, err)
"""


def test_corrupted_files_never_crash_the_process(tmp_path):
    """ezc3d segfaults on some corrupted parameter sections; the pre-check must catch them all."""
    good = tmp_path / "good.c3d"
    write_c3d(good, _markers(n=300))
    out = subprocess.run([sys.executable, "-c", FUZZ, str(good), str(tmp_path / "f.c3d"), "300"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, (out.returncode, out.stderr[-2000:])
    ok, err = map(int, out.stdout.split())
    assert ok + err == 300 and err > 100


def test_ten_minute_trial_round_trips(tmp_path):
    """36000 frames (10 min at 60 Hz) x 21 markers, gaps included; its read time: benchmarks/file_io_speed.py."""
    m = _markers(n=36000, seed=2)
    write_c3d(tmp_path / "long.c3d", m)
    back = read_c3d(tmp_path / "long.c3d")
    assert back.n_frames == 36000 and back.labels == m.labels and back.rate_hz == m.rate_hz
    np.testing.assert_array_equal(np.isnan(back.points), np.isnan(m.points))
    np.testing.assert_allclose(back.points, m.points, atol=1e-3, equal_nan=True)
