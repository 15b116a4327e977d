"""Glove-to-tracker lag: recovered within 5 ms on synthetic and simulated trials."""
import numpy as np
import pytest

from handcal.calibration.glove.lag import average_ranks, estimate_lag
from test_glove_synthetic import K_TRUE, eq10, make_table, make_trial

CURVES = {
    "index_near": lambda R: eq10(R, K_TRUE),
    "index_far": lambda R: 90 * np.tanh((R - 1500) / 1500),
    "middle_near": lambda R: eq10(R, (-250, 0.04, 35, 1000)),
}


def test_average_ranks_share_ties():
    assert average_ranks(np.array([3.0, 1.0, 3.0, 2.0])).tolist() == [2.5, 0.0, 2.5, 1.0]


@pytest.mark.parametrize("lag", [-0.02, 0.0, 0.023, 0.047, 0.09])
def test_lag_recovered_on_synthetic_trials(lag):
    rng = np.random.default_rng(int(lag * 1000) + 100)
    pairs = [(f"t{i}",) + make_trial(rng, CURVES, lag_s=lag, duration=10) for i in range(2)]
    found, est = estimate_lag(pairs)
    assert abs(found - lag) < 0.005, (found, lag)
    assert est.n_series == 6 and est.peak_correlation > 0.9
    assert 0 < est.stderr_s < 0.005
    assert est.score.max() == pytest.approx(1.0, abs=0.05)
    assert est.to_dict()["method"]


def test_lag_needs_movement():
    rng = np.random.default_rng(5)
    glove, table = make_trial(rng, {"index_near": lambda R: eq10(R, K_TRUE)}, angle_ranges={"index_near": (10, 12)})
    with pytest.raises(ValueError, match="moved"):
        estimate_lag([("still", glove, table)])


def test_lag_recovered_on_simulated_session():
    sim = pytest.importorskip("handcal.devices.simulator.session")
    from handcal.devices.simulator.glove_model import GloveModel
    from handcal.devices.simulator.subject import VirtualSubject
    from handcal.hand_model.angles import ANGLE_COLUMNS

    errors = []
    for seed in (1, 4):
        subject, glove = VirtualSubject(seed), GloveModel(seed, seed)
        pairs = []
        for k, (name, kind, validation, dur) in enumerate(sim.session_plan(0.5)):
            if validation or kind not in ("flexion", "mcp_fe", "pip_dip_fe", "thumb_mcp_ip_fe"):
                continue
            tr = sim.simulate_trial(subject, glove, kind, dur, seed * 1000 + k,
                                    np.random.default_rng([seed, k, 3301]), 0.02, 0.0, name)
            pairs.append((name, tr.glove, make_table(tr.markers.time_s, ANGLE_COLUMNS, tr.true_angles_deg)))
        found, est = estimate_lag(pairs)
        errors.append(found - glove.lag_s)
    assert np.max(np.abs(errors)) < 0.005, errors


def test_lag_not_biased_by_tracker_noise():
    """Differentiated tracker noise must not scramble the hysteresis term (it then reads as lag)."""
    sim = pytest.importorskip("handcal.devices.simulator.session")
    from handcal.devices.simulator.glove_model import GloveModel
    from handcal.devices.simulator.subject import VirtualSubject
    from handcal.hand_model.angles import ANGLE_COLUMNS

    errors = []
    for seed in (1, 5):
        subject, glove = VirtualSubject(seed), GloveModel(seed, seed)
        noise = np.random.default_rng(seed + 77)
        pairs = []
        for k, (name, kind, validation, dur) in enumerate(sim.session_plan(0.5)):
            if validation or kind == "static":
                continue
            tr = sim.simulate_trial(subject, glove, kind, dur, seed * 1000 + k,
                                    np.random.default_rng([seed, k, 3301]), 0.02, 0.0, name)
            seen = tr.true_angles_deg + noise.normal(0.0, 0.2, tr.true_angles_deg.shape)   # like marker angles
            pairs.append((name, tr.glove, make_table(tr.markers.time_s, ANGLE_COLUMNS, seen)))
        found, est = estimate_lag(pairs)
        errors.append(found - glove.lag_s)
    assert np.max(np.abs(errors)) < 0.0025, errors


def test_coarse_to_fine_search_equals_the_dense_grid():
    from handcal.calibration.glove.lag import estimate_lag_full

    rng = np.random.default_rng(21)
    pairs = [(f"t{i}",) + make_trial(rng, CURVES, lag_s=0.031, duration=10, nan_fraction=0.01) for i in range(2)]
    fast = estimate_lag_full(pairs)
    dense = estimate_lag_full(pairs, coarse_step_s=0.001)          # every 1 ms lag evaluated
    assert dense.lags_s.size == 301 and fast.lags_s.size < 120
    assert fast.lag_s == pytest.approx(dense.lag_s, abs=1e-9)
    assert fast.stderr_s == pytest.approx(dense.stderr_s, rel=1e-6)
    assert [p[2] for p in fast.per_series] == pytest.approx([p[2] for p in dense.per_series], abs=1e-9)
    common = np.isin(dense.lags_s, fast.lags_s)
    assert np.allclose(fast.score, dense.score[common])
