"""fit_glove: pairing at glove time - lag, lingering weights, CV model selection, skipped sensors."""
import numpy as np
import pytest

from handcal.calibration.glove.fit import fit_glove, lingering_weights, sample_at
from handcal.devices.glove import GloveData
from test_glove_synthetic import K_TRUE, eq10, make_trial


def test_sample_at_interpolates_and_propagates_gaps():
    t = np.arange(6) / 60.0
    v = np.array([0.0, 1.0, 2.0, np.nan, 4.0, 5.0])
    out = sample_at(t, v, np.array([-0.01, 0.5 / 60, 1 / 60, 2.5 / 60, 3.5 / 60, 4.5 / 60, 5 / 60, 0.2]))
    assert out[0] != out[0] and out[-1] != out[-1]                 # outside -> NaN
    assert out[1] == pytest.approx(0.5) and out[2] == pytest.approx(1.0)
    assert np.isnan(out[3]) and np.isnan(out[4])                     # next to a missing frame
    assert out[5] == pytest.approx(4.5) and out[6] == pytest.approx(5.0)


def test_lingering_weights_balance_the_angle_range():
    # half the samples linger at 0 deg, the rest sweep 0..60: weighted, every 2-deg bin counts alike
    a = np.r_[np.zeros(1000), np.linspace(0, 60, 1000)]
    w = lingering_weights(a)
    assert w.mean() == pytest.approx(1.0)
    assert w[:1000].mean() < 0.2 * w[1000:].mean()
    assert np.average(a, weights=w) == pytest.approx(30.0, abs=3.0)
    assert np.all(lingering_weights(np.full(5, np.nan)) == 1.0)


def _pairs(curves, n_trials, seed, lag=0.03, **kw):
    rng = np.random.default_rng(seed)
    return [(f"t{i}",) + make_trial(rng, curves, lag_s=lag, duration=12, **kw) for i in range(n_trials)]


def test_selection_picks_eq10_for_eq10_data_and_spline_for_another_curve():
    curves = {
        "index_near": lambda R: eq10(R, K_TRUE),                       # the paper's curve
        "index_far": lambda R: 95 * np.tanh((R - 1500) / 1400),        # S-shaped, not Eq. 10
    }
    pairs = _pairs(curves, 3, seed=10)
    cal = fit_glove(pairs, lag_s=0.03, sensors={"index_near": "index_mcp_fe", "index_far": "index_pip_fe"},
                    candidates=("loglinear", "spline"))
    near, far = cal.sensors["index_near"], cal.sensors["index_far"]
    assert near.model_type == "loglinear", near.candidates
    assert far.model_type == "spline", far.candidates
    assert far.candidates["spline"] < far.candidates["loglinear"]
    assert near.cv_method == "leave-one-trial-out" and near.trials == ("t0", "t1", "t2")
    assert near.fit_rms_deg < 1.0 and near.cv_rms_deg < 1.5
    lo, hi = near.raw_range
    raw = np.concatenate([g.column("index_near") for _, g, _ in pairs])
    assert lo == raw.min() and hi == raw.max()


def test_wrong_lag_costs_accuracy():
    pairs = _pairs({"index_near": lambda R: eq10(R, K_TRUE)}, 2, seed=11, lag=0.05)
    good = fit_glove(pairs, 0.05, sensors={"index_near": "index_mcp_fe"}).sensors["index_near"]
    bad = fit_glove(pairs, -0.05, sensors={"index_near": "index_mcp_fe"}).sensors["index_near"]
    assert bad.fit_rms_deg > 2 * good.fit_rms_deg


def test_single_trial_uses_blocks_and_bad_sensors_are_skipped_not_fatal():
    rng = np.random.default_rng(12)
    glove, table = make_trial(rng, {"index_near": lambda R: eq10(R, K_TRUE)}, duration=12, nan_fraction=0.1)
    raw = np.column_stack([glove.raw[:, 0], np.full(glove.n_samples, 1234.0), glove.raw[:, 0]])
    g3 = GloveData(glove.time_s, ("index_near", "index_far", "middle_near"), raw, source="g.csv")
    sensors = {"index_near": "index_mcp_fe", "index_far": "index_mcp_fe", "middle_near": "middle_mcp_fe",
               "ring_near": "ring_mcp_fe"}
    cal = fit_glove([("only", g3, table)], 0.035, sensors=sensors)
    assert cal.sensors["index_near"].cv_method.endswith("contiguous blocks")
    flat = cal.sensors["index_far"]                                  # a dead sensor: fitted, and said so
    ang, flag = flat.predict_glove(g3)
    assert ang.shape == (g3.n_samples,) and np.all(np.isfinite(ang)) and not flag.any()
    assert any("one distinct raw value" in n for n in flat.notes)
    assert "middle_mcp_fe" in cal.skipped["middle_near"]             # no such angle in the table
    assert cal.skipped["ring_near"] == "not in any glove file"
    assert cal.lag_s == 0.035 and cal.trials == ("only",)


def test_progress_and_cancel():
    pairs = _pairs({"index_near": lambda R: eq10(R, K_TRUE)}, 1, seed=13)
    seen = []
    fit_glove(pairs, 0.03, sensors={"index_near": "index_mcp_fe"}, progress=lambda f, m: seen.append(f))
    assert seen[-1] == 1.0
    with pytest.raises(Exception, match="ancel"):
        fit_glove(pairs, 0.03, sensors={"index_near": "index_mcp_fe"}, cancel=lambda: True)
