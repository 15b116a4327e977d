"""The glove's zero pinned to its counts in the static pose (`fit.pinned_to_zero`), known answers."""
import numpy as np
import pytest

from handcal.calibration.glove.fit import ONE_TAKE_DEG, fit_glove, pin_weight, pinned_to_zero, static_reading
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


def test_pin_weight_known_answers():
    # two static readings 4 deg apart, a target zero known to 0.5 deg: sP^2 = (4 / 2)^2, the target's level wins
    assert pin_weight([0.0, 4.0], [0.0, 0.0], 0.5) == pytest.approx(0.25 / (0.25 + 4.0))
    # agreeing readings, the glove's noise 0.1 deg per take, a noisy target zero (2 deg): the pin wins
    assert pin_weight([1.0, 1.0], [0.1, 0.1], 2.0) == pytest.approx(4.0 / (4.0 + 0.01 / 2))
    # one take: its spread plus ONE_TAKE_DEG; the target's error not measured: the pin whole
    assert pin_weight([1.0], [0.5], 1.0) == pytest.approx(1.0 / (1.0 + 0.25 + ONE_TAKE_DEG ** 2))
    assert pin_weight([0.0, 4.0], [0.0, 0.0], float("nan")) == 1.0


def _with_static_end(pairs, seed, counts):
    """pairs and a closing static take (every angle 0, the targets carrying OFFSET) whose counts are ``counts``
    off the static pose's (a warm-up the drift model did not model: its reading disagrees with `static`'s)."""
    from handcal.devices.glove import GloveData

    rng = np.random.default_rng(seed)
    glove, table = make_trial(rng, CURVES, lag_s=LAG, duration=6, angle_ranges={s: (0.0, 0.0) for s in CURVES})
    glove = GloveData(time_s=glove.time_s, sensors=glove.sensors, raw=glove.raw + counts, source=glove.source)
    shift = np.array([OFFSET[c] for c in table.columns])
    return pairs + [("static_end", glove, make_table(table.time_s, table.columns, table.values + shift))]


def test_weighted_pin_leans_on_the_target_where_the_static_takes_disagree():
    pairs, truth = _session(22)
    cal = fit_glove(pairs, LAG, sensors=SENSORS, candidates=("loglinear",))
    both = _with_static_end(pairs, 5, counts=-300.0)
    se = {a: 0.3 for a in SENSORS.values()}
    weighted = pinned_to_zero(cal, both, ["static", "static_end"], keep=(), target_se=se)
    for s, angle in SENSORS.items():
        r = [static_reading(cal.sensors[s], both, {n}) for n in ("static", "static_end")]
        assert abs(r[0] - r[1]) > 3.0                                  # the takes disagree
        moved = static_reading(cal.sensors[s], both, {"static"}) - static_reading(weighted.sensors[s], both, {"static"})
        full = static_reading(cal.sensors[s], both, {"static", "static_end"})
        assert abs(moved) < 0.05 * abs(full)                          # a sliver of the pin's shift
        assert _mean_error(weighted, truth, s) == pytest.approx(OFFSET[angle], abs=0.5)   # the target's level


def test_weighted_pin_is_the_pin_where_the_static_takes_agree_and_the_target_zero_is_noisy():
    pairs, truth = _session(23)
    cal = fit_glove(pairs, LAG, sensors=SENSORS, candidates=("loglinear",))
    both = _with_static_end(pairs, 6, counts=0.0)
    weighted = pinned_to_zero(cal, both, ["static", "static_end"], keep=(),
                              target_se={a: 3.0 for a in SENSORS.values()})
    for s in SENSORS:
        assert _mean_error(weighted, truth, s) == pytest.approx(0.0, abs=0.4)       # the glove's own zero
        assert abs(static_reading(weighted.sensors[s], both, {"static", "static_end"})) < 0.1
        assert "of the pin" in weighted.sensors[s].model.notes_[-1]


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


def test_target_zero_se_is_the_reference_zero_s_in_degrees_for_the_groups_calibrated_against_it():
    from types import SimpleNamespace

    from handcal.calibration.pipeline import ProcessOptions, _target_zero_se

    pers = SimpleNamespace(reference_zero={"index_pip_fe": 0.1, "_zero_se": {"index_pip_fe": np.deg2rad(0.7),
                                                                            "thumb_ip_fe": np.deg2rad(1.2)}})
    assert _target_zero_se(pers, {"fingers": "reference", "thumb": "reference"}) == pytest.approx(
        {"index_pip_fe": 0.7, "thumb_ip_fe": 1.2})
    assert _target_zero_se(pers, {"fingers": "reference", "thumb": "ik"}) == pytest.approx({"index_pip_fe": 0.7})
    assert _target_zero_se(SimpleNamespace(reference_zero=None), {}) == {}      # joint centres: no reference zero
    assert ProcessOptions(glove_zero="weighted").glove_zero == "weighted"
