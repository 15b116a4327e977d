"""Live angles: fast, sensible, left hands read like right hands."""

import numpy as np
import pytest

from calibration.live_angles import LiveAngleEstimator
from hand_model.angles import ANGLE_COLUMNS


@pytest.fixture(scope="module")
def trials():
    from devices.simulator.session import simulate_trial
    from devices.simulator.glove_model import GloveModel
    from devices.simulator.subject import VirtualSubject

    subj = VirtualSubject(2)
    glove = GloveModel(2, 2)
    rng = np.random.default_rng(0)
    st = simulate_trial(subj, glove, "static", 3.0, 20, rng, occlusion=0.0)
    fl = simulate_trial(subj, glove, "flexion", 8.0, 21, rng, occlusion=0.0)
    return subj, st, fl


def test_live_angles_follow_the_truth(trials):
    """In blocks of 10 frames, as the live view feeds it; its speed: benchmarks/live_speed.py."""
    subj, st, fl = trials
    est = LiveAngleEstimator(subj.hand_length_mm, subj.palm_width_mm, "right", st.markers)
    pts, labels = fl.markers.points, fl.markers.labels
    out = np.concatenate([est.update(pts[i:i + 10], labels) for i in range(0, pts.shape[0], 10)])
    assert out.shape == (pts.shape[0], len(ANGLE_COLUMNS))
    c = ANGLE_COLUMNS.index("index_mcp_fe")
    err = out[:, c] - fl.true_angles_deg[:, c]
    assert np.sqrt(np.nanmean(err ** 2)) < 12.0              # anthropometric model, one marker: rough
    assert np.corrcoef(out[:, c], fl.true_angles_deg[:, c])[0, 1] > 0.95


def test_live_without_static_uses_first_complete_frame(trials):
    subj, _, fl = trials
    est = LiveAngleEstimator(subj.hand_length_mm, subj.palm_width_mm, "right")
    pts = fl.markers.points.copy()
    pts[:5, 0] = np.nan                       # CAP hidden at first: no hand frame yet
    first = est.update(pts[:5], fl.markers.labels)
    assert np.isnan(first).all()
    later = est.update(pts[5:40], fl.markers.labels)
    assert np.isfinite(later[:, ANGLE_COLUMNS.index("middle_mcp_fe")]).all()


def test_left_hand_reads_like_right(trials):
    subj, st, fl = trials
    right = LiveAngleEstimator(subj.hand_length_mm, subj.palm_width_mm, "right", st.markers)
    left = LiveAngleEstimator(subj.hand_length_mm, subj.palm_width_mm, "left", st.markers.mirrored())
    mirrored = fl.markers.points.copy()
    mirrored[..., 0] *= -1
    a = right.update(fl.markers.points[100:130], fl.markers.labels)
    b = left.update(mirrored[100:130], fl.markers.labels)
    assert np.allclose(a, b, equal_nan=True, atol=1e-6)
