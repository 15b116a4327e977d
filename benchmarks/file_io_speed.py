"""File and gap-filling speed on ten-minute trials (the timing checks that used to sit in the tests).

Prints the best of `repeats` runs of: reading a 36000-frame x 21-marker C3D (target <= 1.0 s), reading
a 45000-sample glove CSV (<= 1.0 s) and fill_gaps on 36000 x 21 frames with 2 % missing (<= 2.0 s).
The tests check what these produce (tests/test_session_c3d.py, test_session_glove_csv.py, test_gapfill.py).
Run: .venv/bin/python benchmarks/file_io_speed.py [repeats]
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TARGETS = {"read C3D, 36000 x 21": 1.0, "read glove CSV, 45000 x 14": 1.0, "fill_gaps, 36000 x 21, 2 % missing": 2.0}


def _best(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(repeats: int = 3) -> dict:
    import scipy.interpolate  # noqa: F401  (import time is not the fill's)

    from handcal.devices.files.c3d_io import read_c3d, write_c3d
    from handcal.devices.gapfill import fill_gaps
    from handcal.devices.glove import GloveData
    from handcal.devices.glove_5dt import SENSORS_5DT14
    from handcal.devices.files.glove_csv import read_glove_csv, write_glove_csv
    from handcal.devices.markers import MarkerData
    from handcal.hand_model.marker_labels import DORSUM_LABELS, SPEC_LABELS

    rng = np.random.default_rng(2)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        pts = rng.normal(size=(36000, len(SPEC_LABELS), 3)) * 100 + 300
        pts[10:25, 3] = np.nan
        write_c3d(tmp / "long.c3d", MarkerData(SPEC_LABELS, pts, 60.0))
        read_c3d(tmp / "long.c3d")                                     # warm the import
        out["read C3D, 36000 x 21"] = _best(lambda: read_c3d(tmp / "long.c3d"), repeats)

        t = 0.01 + np.cumsum(rng.uniform(0.010, 0.016, 45000))
        write_glove_csv(tmp / "long.glove.csv", GloveData(t, SENSORS_5DT14, rng.integers(0, 4096, (45000, 14))))
        out["read glove CSV, 45000 x 14"] = _best(lambda: read_glove_csv(tmp / "long.glove.csv"), repeats)

    f = np.arange(36000) / 60.0
    base = np.array([[0, 0, 0], [70, 25, -3], [75, 5, 6], [70, -15, 4], [62, -33, -6.0]])
    dorsum = base[None] + 20 * np.sin(0.5 * f)[:, None, None] + rng.normal(0, 0.1, (f.size, 5, 3))
    pts = np.concatenate([dorsum] + [dorsum[:, :1] + 10 * k for k in range(16)], axis=1)
    pts[rng.random(pts.shape[:2]) < 0.02] = np.nan
    markers = MarkerData(DORSUM_LABELS + tuple(f"M{k}" for k in range(16)), pts, 60.0)
    out["fill_gaps, 36000 x 21, 2 % missing"] = _best(lambda: fill_gaps(markers), repeats)
    for name, dt in out.items():
        print(f"{name:<36} {dt:6.3f} s  (target <= {TARGETS[name]:g} s, best of {repeats})")
    return out


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:2]))
