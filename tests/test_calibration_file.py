"""Calibration file: build, schema validation with clear messages, atomic save, load, apply."""
import json

import numpy as np
import pytest

from handcal.calibration.output.calibration_file import (SCHEMA_PATH, build_calibration, load_calibration, save_calibration,
                                          validate_calibration)
from handcal.calibration.glove.fit import fit_glove
from handcal.calibration.glove.lag import estimate_lag
from handcal.core.errors import InputError
from handcal.devices.glove import GloveData
from handcal.core.records import GloveInfo, Subject
from test_glove_synthetic import K_TRUE, eq10, make_trial

SENSORS = {"index_near": "index_mcp_fe", "index_far": "index_pip_fe", "middle_near": "middle_mcp_fe"}
CURVES = {"index_near": lambda R: eq10(R, K_TRUE), "index_far": lambda R: 95 * np.tanh((R - 1500) / 1400),
          "middle_near": lambda R: eq10(R, (-250, 0.04, 35, 1000))}
HAND_MODEL = {"format": "handcal-hand-model", "version": 1, "side": "right", "fingers": {"index": {}}}


@pytest.fixture(scope="module")
def fitted():
    rng = np.random.default_rng(20)
    pairs = [(f"t{i}",) + make_trial(rng, CURVES, lag_s=0.03, duration=10) for i in range(2)]
    lag, est = estimate_lag(pairs, SENSORS)
    cal = fit_glove(pairs, lag, sensors=SENSORS)
    # make sure every model type is exercised in the file
    from handcal.calibration.glove.fit import fit_sensor
    sc = {s: fit_sensor(pairs, s, a, lag, candidates=(kind,))
          for (s, a), kind in zip(SENSORS.items(), ("loglinear", "spline", "crosstalk"))}
    sc["middle_near"] = fit_sensor(pairs, "middle_near", "middle_mcp_fe", lag, candidates=("crosstalk",),
                                   neighbours=("index_near",))
    cal = type(cal)(sensors=sc, lag_s=cal.lag_s, trials=cal.trials, skipped={})
    data = build_calibration(
        subject=Subject("S01", "right", 204.0, 90.0),
        glove=GloveInfo("5DT Data Glove 14 Ultra", None, tuple(SENSORS)),
        glove_calibration=cal, hand_model=HAND_MODEL,
        hand_model_provenance={"index.proximal": "centres of rotation", "index.mcp_centre": {"method": "sphere fit"}},
        calibrated_against={"fingers": "reference", "thumb": "reference"},
        calibration_trials=["t0", "t1"], validation_trials=[], lag=est,
        gap_filled_fraction={"t0": 0.0, "t1": {"index_mcp_fe": 0.02}})
    return pairs, cal, data


def test_schema_file_ships_with_the_package():
    from jsonschema import Draft202012Validator
    Draft202012Validator.check_schema(json.loads(SCHEMA_PATH.read_text()))


def test_round_trip(tmp_path, fitted):
    _, cal, data = fitted
    assert {e["model"]["type"] for e in data["sensors"].values()} == {"loglinear", "spline", "crosstalk"}
    p = save_calibration(tmp_path / "out" / "calibration.json", data)
    loaded = load_calibration(p)
    assert loaded == json.loads(json.dumps(data))
    assert loaded.source == str(p)
    assert [f.name for f in p.parent.iterdir()] == ["calibration.json"]      # no temp file left
    assert loaded["lag"]["method"] and loaded["lag_s"] == pytest.approx(0.03, abs=0.005)
    assert loaded["sensors"]["index_near"]["validation"] is None


def _broken(data, path, value, delete=False):
    d = json.loads(json.dumps(data))
    node = d
    for k in path[:-1]:
        node = node[k]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


@pytest.mark.parametrize("path,value,delete,expect", [
    (("version",), 2, False, "$.version: unsupported calibration version 2"),
    (("format",), "other", False, "$.format"),
    (("sensors", "index_near", "model", "params", "k1"), None, True, "$.sensors.index_near.model.params"),
    (("sensors", "index_near", "angle"), "index_knuckle", False, "$.sensors.index_near.angle"),
    (("sensors", "index_far", "raw_range"), [3000, 1000], False, "$.sensors.index_far.raw_range"),
    (("sensors", "index_far", "model", "params", "knots_raw"), [3.0, 2.0, 1.0], False, "$.sensors.index_far.model"),
    (("subject", "side"), "middle", False, "$.subject.side"),
    (("lag_s",), "fast", False, "$.lag_s"),
    (("hand_model",), None, True, "hand_model"),
    (("glove", "sensors"), ["index_near"], False, "not among glove.sensors"),
])
def test_schema_rejects_bad_files_with_a_one_line_message(tmp_path, fitted, path, value, delete, expect):
    bad = _broken(fitted[2], path, value, delete)
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(bad))
    with pytest.raises(InputError) as exc:
        load_calibration(f)
    msg = str(exc.value)
    assert msg.startswith(str(f)) and expect in msg and "\n" not in msg, msg


def test_not_json_nan_and_missing_file(tmp_path, fitted):
    f = tmp_path / "c.json"
    f.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_calibration(f)
    f.write_text(json.dumps(fitted[2]).replace('"lag_s": 0', '"lag_s": NaN, "x": 0', 1))
    with pytest.raises(InputError):
        load_calibration(f)
    with pytest.raises(InputError, match="no such file"):
        load_calibration(tmp_path / "missing.json")


def test_failed_save_leaves_the_old_file(tmp_path, fitted):
    p = save_calibration(tmp_path / "calibration.json", fitted[2])
    before = p.read_text()
    with pytest.raises(InputError):
        save_calibration(p, _broken(fitted[2], ("version",), 3))
    with pytest.raises(ValueError):
        save_calibration(p, _broken(fitted[2], ("lag_s",), float("nan")))
    assert p.read_text() == before and len(list(tmp_path.iterdir())) == 1
    validate_calibration(json.loads(before))


def test_apply_reproduces_the_fit_and_checks_sensors(tmp_path, fitted):
    from handcal.calibration.glove.apply import apply_calibration, calibrated_sensors

    pairs, cal, data = fitted
    loaded = load_calibration(save_calibration(tmp_path / "c.json", data))
    _, glove, _ = pairs[0]
    table, oor = apply_calibration(loaded, glove, source="t0.glove.csv")
    assert np.allclose(table.time_s, glove.time_s - data["lag_s"])
    sensors = calibrated_sensors(loaded)
    assert oor.shape == (glove.n_samples, len(sensors))
    for j, s in enumerate(sensors):
        expect, flag = cal.sensors[s].predict_glove(glove)
        col = list(table.columns).index(SENSORS[s])
        assert np.allclose(table.values[:, col], expect, equal_nan=True)
        assert np.array_equal(oor[:, j], flag)
    dip = list(table.columns).index("index_dip_fe")
    assert np.allclose(table.values[:, dip], 0.32 * table.values[:, list(table.columns).index("index_pip_fe")])
    # counts beyond the calibrated range are converted and flagged
    raw = glove.raw.copy()
    raw[:5, 0] = 4095.0
    t2, o2 = apply_calibration(loaded, GloveData(glove.time_s, glove.sensors, raw), source="x.csv")
    assert o2[:5, sensors.index("index_near")].all() and np.all(np.isfinite(t2.values[:5]))
    # a glove file with a sensor the calibration lacks, or lacking a calibrated one
    extra = GloveData(glove.time_s, glove.sensors + ("ring_near",), np.column_stack([glove.raw, glove.raw[:, 0]]))
    with pytest.raises(InputError, match=r"x\.csv.*'ring_near'.*c\.json"):
        apply_calibration(loaded, extra, source="x.csv")
    fewer = GloveData(glove.time_s, glove.sensors[:2], glove.raw[:, :2])
    with pytest.raises(InputError, match=r"x\.csv.*'middle_near'.*c\.json"):
        apply_calibration(loaded, fewer, source="x.csv")


def test_apply_infers_dip_through_the_fitted_coupling(tmp_path, fitted):
    """A file with the session's fitted coupling: DIP from it (clipped to the model's limits); the same file
    without `dip_coupling` (an older file) still loads and falls back to its hand model's, then the paper's."""
    from handcal.calibration.glove.apply import apply_calibration
    from handcal.calibration.personalised.coupling_fit import CouplingFit
    from handcal.hand_model import DipCoupling

    pairs, cal, data = fitted
    fit = CouplingFit("index").fallback("test")
    fit.model_, fit.curve_, fit.params_, fit.provenance_ = "proportional", DipCoupling.proportional(0.8), {"c": 0.8}, "x"
    new = {**data, "dip_coupling": {"index": {**fit.to_dict(), "validation": None}},
           "hand_model": {**data["hand_model"], "limits": {"units": "deg", "finger": {"dip": [-15, 60]}}}}
    loaded = load_calibration(save_calibration(tmp_path / "c.json", new))
    _, glove, _ = pairs[0]
    table, _ = apply_calibration(loaded, glove, source="t0.glove.csv")
    cols = list(table.columns)
    pip, dip = table.values[:, cols.index("index_pip_fe")], table.values[:, cols.index("index_dip_fe")]
    assert np.allclose(dip, np.clip(0.8 * pip, -15, 60)) and (0.8 * pip > 60).any()
    hm = {**data["hand_model"], "fingers": {"index": {"coupling": 0.5}}}
    table, _ = apply_calibration(load_calibration(save_calibration(tmp_path / "d.json", {**data, "hand_model": hm})),
                                 glove, source="t0.glove.csv")
    assert np.allclose(table.values[:, cols.index("index_dip_fe")], 0.5 * table.values[:, cols.index("index_pip_fe")])
    bad = {**new, "dip_coupling": {"index": {**new["dip_coupling"]["index"], "model": "cubic"}}}
    with pytest.raises(InputError, match=r"dip_coupling"):
        save_calibration(tmp_path / "e.json", bad)
