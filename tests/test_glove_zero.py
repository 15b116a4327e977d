"""The glove's zero pinned to its counts in the static pose (`fit.pinned_to_zero`), known answers."""
import numpy as np
import pytest

from handcal.calibration.glove.fit import fit_glove, pinned_to_zero, static_reading
from handcal.calibration.glove.models import CrossTalk, LogLinear, MonotoneSpline, model_from_dict
from test_glove_synthetic import K_TRUE, eq10, make_table, make_trial

SENSORS = {"index_near": "index_mcp_fe", "index_far": "index_pip_fe", "index_middle": "index_middle_abad"}
CURVES = {"index_near": lambda R: eq10(R, K_TRUE),
          "index_far": lambda R: 95 * np.tanh((R - 1500) / 1400),
          "index_middle": lambda R: 0.02 * (R - 1300.0)}
OFFSET = {"index_mcp_fe": 3.0, "index_pip_fe": -2.5, "index_middle_abad": 1.5}   # the target's zero error, deg
LAG = 0.03


def _session(seed=20):
    """[(name, glove, target)]: a static take (every angle 0) and three movements, the targets carrying OFFSET
    on every take (a zero error), and the true tables {name: AngleTable}."""
    rng = np.random.default_rng(seed)
    out, truth = [], {}
    for name in ("static", "t1", "t2", "t3"):
        ranges = {s: (0.0, 0.0) for s in CURVES} if name == "static" else {"index_middle": (0.0, 20.0)}
        glove, table = make_trial(rng, CURVES, lag_s=LAG, duration=6 if name == "static" else 12,
                                  angle_ranges=ranges)
        shift = np.array([OFFSET[c] for c in table.columns])
        out.append((name, glove, make_table(table.time_s, table.columns, table.values + shift)))
        truth[name] = (glove, table)
    return out, truth


def _mean_error(cal, truth, sensor):
    """Mean of calibration - truth (deg) of ``sensor`` over the movement takes."""
    d = []
    for name, (glove, table) in truth.items():
        if name == "static":
            continue
        sc = cal.sensors[sensor]
        a = sc.predict_glove(glove)[0]
        t = np.interp(glove.time_s - LAG, table.time_s, table.column(sc.angle))
        d.append(a - t)
    return float(np.mean(np.concatenate(d)))


def test_pinned_fit_recovers_the_true_zero_the_target_fit_inherits_the_offset():
    pairs, truth = _session()
    cal = fit_glove(pairs, LAG, sensors=SENSORS, candidates=("loglinear", "spline"))
    pinned = pinned_to_zero(cal, pairs, ["static"], keep=())
    for s, angle in SENSORS.items():
        assert _mean_error(cal, truth, s) == pytest.approx(OFFSET[angle], abs=0.4)     # the target's zero error
        assert _mean_error(pinned, truth, s) == pytest.approx(0.0, abs=0.4)            # the glove's own zero
        assert static_reading(pinned.sensors[s], pairs, {"static"}) == pytest.approx(0.0, abs=1e-9)
        assert pinned.sensors[s].model.notes_[-1].startswith("zero pinned to the static pose")
        # the fit RMS is against the (offset) target again: the pin moved the curve off it by about OFFSET
        assert pinned.sensors[s].fit_rms_deg > cal.sensors[s].fit_rms_deg + 0.5 * abs(OFFSET[angle])
        assert pinned.sensors[s].cv_rms_deg == cal.sensors[s].cv_rms_deg


def test_kept_sensors_and_takes_without_the_sensor_keep_the_curve():
    pairs, _ = _session(21)
    cal = fit_glove(pairs, LAG, sensors=SENSORS, candidates=("loglinear",))
    kept = pinned_to_zero(cal, pairs, ["static"])                      # the spread sensor keeps its target's level
    assert kept.sensors["index_middle"] is cal.sensors["index_middle"]
    assert kept.sensors["index_near"] is not cal.sensors["index_near"]
    assert pinned_to_zero(cal, pairs, ["no such take"]).sensors == cal.sensors


@pytest.mark.parametrize("model", ["loglinear", "spline", "crosstalk"])
def test_shifted_model_reads_every_angle_that_much_more_and_survives_json(model):
    rng = np.random.default_rng(3)
    r = rng.uniform(1300, 3000, 400)
    y = eq10(r, K_TRUE) + rng.normal(0, 0.5, r.size)
    if model == "crosstalk":
        X = np.column_stack([r, rng.uniform(500, 900, r.size)])
        m = CrossTalk(neighbours=("index_far",)).fit(X, y + 0.01 * (X[:, 1] - 700))
    else:
        X = r
        m = (LogLinear() if model == "loglinear" else MonotoneSpline()).fit(X, y)
    probe = X[:50]
    s = m.shifted(2.75)
    assert np.allclose(s.predict(probe)[0], m.predict(probe)[0] + 2.75)
    past = np.array([[5000.0, 700.0]]) if model == "crosstalk" else np.array([5000.0])
    assert np.allclose(s.predict(past)[0], m.predict(past)[0] + 2.75)        # the extrapolation too
    assert np.allclose(model_from_dict(s.to_dict()).predict(probe)[0], s.predict(probe)[0])
    assert np.allclose(m.predict(probe)[0], model_from_dict(m.to_dict()).predict(probe)[0])   # m unchanged


def test_a_static_take_the_drift_model_moved_counts_less():
    """Two static takes; the first's counts were moved by the warm-up drift model (its referral, here 60 counts off
    what the settled glove reads): the reading leans on the take the model left alone, in proportion."""
    import dataclasses

    pairs, _ = _session(22)
    rng = np.random.default_rng(23)
    glove, table = make_trial(rng, CURVES, lag_s=LAG, duration=6, angle_ranges={s: (0.0, 0.0) for s in CURVES})
    pairs.append(("static_end", glove, table))
    cal = fit_glove(pairs, LAG, sensors=SENSORS, candidates=("loglinear",))
    first = pairs[0][1]
    referred = [(pairs[0][0], dataclasses.replace(first, raw=first.raw + 60), pairs[0][2]), *pairs[1:]]
    recorded = [(n, first if n == "static" else g, t) for n, g, t in referred]
    takes = {"static", "static_end"}
    for s in SENSORS:
        sc = cal.sensors[s]
        one = {n: static_reading(sc, referred, {n}) for n in takes}
        moved = abs(one["static"] - static_reading(sc, recorded, {"static"}))
        assert moved > 1.0, s                                          # the referral moved the first by degrees
        w = 1.0 / (1.0 + moved ** 2)                                   # the weight of DRIFT_SCALE_DEG = 1
        want = (w * one["static"] + one["static_end"]) / (w + 1.0)
        assert static_reading(sc, referred, takes, recorded) == pytest.approx(want, abs=1e-9), s
        assert static_reading(sc, referred, takes) == pytest.approx(0.5 * (one["static"] + one["static_end"])), s
