"""Gap filling: rigid dorsum from the cluster, short gaps interpolated, long gaps untouched, exact mask."""
import numpy as np
import pytest

from handcal.devices.gapfill import fill_gaps, gap_report, reference_shape
from handcal.devices.markers import MarkerData
from handcal.hand_model.geometry import kabsch_weighted
from handcal.hand_model.marker_labels import DORSUM_LABELS

RATE = 60.0
# a dorsum like the hand's: CAP proximal, MCP heads on a dorsal arch (mm)
SHAPE = np.array([[0, 0, 0], [70, 25, -3], [75, 5, 6], [70, -15, 4], [62, -33, -6.0]])


def _rotations(t):
    from scipy.spatial.transform import Rotation
    return Rotation.from_rotvec(np.column_stack([0.8 * np.sin(0.7 * t), 0.5 * np.sin(1.1 * t + 1),
                                                 0.9 * np.sin(0.4 * t)])).as_matrix()


def _trial(frames=2400, noise=0.1, seed=0):
    t = np.arange(frames) / RATE
    r = _rotations(t)
    trans = np.column_stack([200 * np.sin(0.3 * t), 100 * np.cos(0.5 * t), 30 * t])
    dorsum = np.einsum("fjk,ik->fij", r, SHAPE) + trans[:, None]
    tip = (np.column_stack([60 * np.sin(1.3 * t), 40 * np.cos(0.9 * t), 20 * np.sin(0.6 * t)]) + [150, 0, 0])[:, None]
    truth = np.concatenate([dorsum, tip], axis=1)
    noisy = truth + np.random.default_rng(seed).normal(0, noise, truth.shape)
    return truth, noisy


def test_kabsch_recovers_known_pose():
    rng = np.random.default_rng(1)
    ref = rng.normal(size=(5, 3)) * 30
    r_true = _rotations(np.linspace(0, 9, 40))
    t_true = rng.normal(size=(40, 3)) * 100
    tgt = np.einsum("fjk,ik->fij", r_true, ref) + t_true[:, None]
    w = np.ones((40, 5))
    w[::3, 1] = 0
    tgt[::3, 1] = np.nan  # ignored where the weight is 0
    r, t = kabsch_weighted(ref, tgt, w)
    np.testing.assert_allclose(r, r_true, atol=1e-9)
    np.testing.assert_allclose(t, t_true, atol=1e-8)
    assert np.allclose(np.linalg.det(r), 1.0)


def test_reference_shape_is_motion_invariant():
    _, noisy = _trial(noise=0.1)
    shape = reference_shape(noisy[:, :5])
    d_est = np.linalg.norm(shape[:, None] - shape[None], axis=2)
    d_true = np.linalg.norm(SHAPE[:, None] - SHAPE[None], axis=2)
    assert np.abs(d_est - d_true).max() < 0.05


def test_rigid_fill_close_to_truth_and_mask_exact():
    truth, noisy = _trial()
    pts = noisy.copy()
    pts[500:520, 2] = np.nan            # MCP3, 4 others present
    pts[505:515, 3] = np.nan            # MCP4 too: MCP3 and MCP4 from the 3 others
    pts[900:1500, 1] = np.nan           # MCP2, a 10-s gap: rigid fill does not depend on length
    m = MarkerData(DORSUM_LABELS + ("TIP2",), pts, RATE)
    f = fill_gaps(m)
    expect = np.isnan(pts).any(axis=2)
    np.testing.assert_array_equal(f.filled, expect)
    err = np.linalg.norm(f.points - truth, axis=2)
    assert err[expect].max() < 0.5, err[expect].max()
    np.testing.assert_array_equal(f.points[~expect], pts[~expect])     # measured samples untouched
    assert not np.isnan(f.points).any()
    assert not m.filled.any() and np.isnan(m.points).any()              # input not modified


def test_cap_from_the_four_mcp_markers():
    """CAP is 70 mm from the nearly collinear MCP row: the fill is less precise (documented)."""
    truth, noisy = _trial()
    pts = noisy.copy()
    pts[100:400, 0] = np.nan
    f = fill_gaps(MarkerData(DORSUM_LABELS + ("TIP2",), pts, RATE))
    err = np.linalg.norm(f.points[100:400, 0] - truth[100:400, 0], axis=1)
    assert f.filled[100:400, 0].all() and np.sqrt((err ** 2).mean()) < 1.0 and err.max() < 2.5


def test_too_few_cluster_markers_falls_back_to_interpolation_rule():
    truth, noisy = _trial(noise=0.0)
    pts = noisy.copy()
    pts[800:806, :3] = np.nan           # only 2 dorsum markers left: 6 frames (0.1 s) interpolated
    pts[1000:1100, :3] = np.nan         # 100 frames: stays NaN
    f = fill_gaps(MarkerData(DORSUM_LABELS + ("TIP2",), pts, RATE))
    assert f.filled[800:806, :3].all() and not f.filled[1000:1100].any()
    assert np.isnan(f.points[1000:1100, :3]).all()
    assert np.linalg.norm(f.points[800:806, :3] - truth[800:806, :3], axis=2).max() < 1.0


@pytest.mark.parametrize("method,tol", [("cubic", 0.05), ("linear", 2.0)])
def test_short_gaps_interpolated_long_gaps_untouched(method, tol):
    truth, _ = _trial(noise=0.0)
    pts = truth.copy()
    pts[300:312, 5] = np.nan            # 12 frames = 0.2 s: filled
    pts[600:613, 5] = np.nan            # 13 frames > 0.2 s: not filled
    pts[:5, 5] = np.nan                 # at the start: no extrapolation
    pts[-3:, 5] = np.nan                # at the end: no extrapolation
    f = fill_gaps(MarkerData(DORSUM_LABELS + ("TIP2",), pts, RATE), method=method)
    expect = np.zeros(f.filled.shape, bool)
    expect[300:312, 5] = True
    np.testing.assert_array_equal(f.filled, expect)
    assert np.linalg.norm(f.points[300:312, 5] - truth[300:312, 5], axis=1).max() < tol
    assert np.isnan(f.points[600:613, 5]).all() and np.isnan(f.points[:5, 5]).all()
    assert np.isnan(f.points[-3:, 5]).all()
    f2 = fill_gaps(MarkerData(DORSUM_LABELS + ("TIP2",), pts, RATE), max_gap_s=0.3, method=method)
    assert f2.filled[600:613, 5].all()


def test_gap_report():
    _, noisy = _trial(frames=600)
    pts = noisy.copy()
    pts[10:40, 5] = np.nan              # 30 frames = 0.5 s
    pts[100:106, 5] = np.nan            # 6 frames = 0.1 s, filled
    pts[200:203, 2] = np.nan            # rigid-filled
    f = fill_gaps(MarkerData(DORSUM_LABELS + ("TIP2",), pts, RATE))
    rep = gap_report(f)
    assert rep["TIP2"].missing_fraction == pytest.approx(30 / 600)
    assert rep["TIP2"].filled_fraction == pytest.approx(6 / 600)
    assert rep["TIP2"].longest_gap_s == pytest.approx(0.5) and rep["TIP2"].n_gaps == 1
    assert rep["MCP3"].missing_fraction == 0 and rep["MCP3"].filled_fraction == pytest.approx(3 / 600)
    assert rep["CAP"].longest_gap_s == 0.0
    before = gap_report(MarkerData(DORSUM_LABELS + ("TIP2",), pts, RATE))
    assert before["TIP2"].n_gaps == 2 and before["TIP2"].longest_gap_s == pytest.approx(0.5)


def test_long_trial_is_filled():
    """36000 frames x 21 markers with 2 % missing; its speed: benchmarks/file_io_speed.py."""
    _, noisy = _trial(frames=36000)
    pts = np.concatenate([noisy] + [noisy[:, 5:6] + 10 * k for k in range(15)], axis=1)  # 21 markers
    rng = np.random.default_rng(3)
    miss = rng.random(pts.shape[:2]) < 0.02
    pts[miss] = np.nan
    labels = DORSUM_LABELS + tuple(f"M{k}" for k in range(16))
    f = fill_gaps(MarkerData(labels, pts, RATE))
    assert f.filled.sum() > 0.9 * miss.sum()
    assert np.isfinite(f.points[f.filled]).all() and not f.filled[~miss].any()
