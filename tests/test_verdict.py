"""Review verdict: per sensor green / amber / red, extrapolation and hooks flagged, the redo proposal."""
import copy
import re
from dataclasses import replace

import numpy as np
import pytest

from handcal.calibration.checks.validation import DiffStats
from handcal.calibration.checks.verdict import (AMBER_RMS_DEG, GREEN_RMS_DEG, PAPER_TITLES, hook_deg, review_verdict)
from handcal.devices.glove_5dt import SENSORS_5DT14

INTERNAL = re.compile(r"\b\w+_(fe|abad|near|far)\b|\b(mcp|pip|dip) (f-e|ab-ad)\b")


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    from handcal.calibration.pipeline import process_session
    from handcal.devices.simulator import VirtualSubject, simulate_session

    folder = tmp_path_factory.mktemp("verdict") / "S"
    simulate_session(folder, seed=2, subject=VirtualSubject(2, nominal=True), duration_scale=0.5,
                     occlusion=0.02, validation_repeats=1, drift=0.0)     # the glove's drift: test_glove_drift
    return process_session(folder)


def _with(result, sensor, **changes):
    """A copy of the result with one sensor's calibration entry / plots changed."""
    cal = copy.deepcopy(result.calibration)
    plots = {k: dict(v) for k, v in result.sensor_plots.items()}
    by = dict(result.validation)
    for key, value in changes.items():
        if key in ("valid_raw", "curve_angle", "calib_raw"):
            plots[sensor][key] = value
        elif key == "validation":       # the file's (reference) and every validator's figures alike
            if value is None:
                cal["sensors"][sensor].pop("validation", None)
                by = {k: {s: st for s, st in v.items() if s != sensor} for k, v in by.items()}
            else:
                cal["sensors"][sensor]["validation"] = value
                by = {k: {**v, sensor: DiffStats(**value)} for k, v in by.items()}
        elif key == "raw_range":
            cal["sensors"][sensor]["raw_range"] = value
        elif key == "skip":
            cal["sensors"].pop(sensor)
            cal["skipped_sensors"] = {sensor: value}
    return replace(result, calibration=cal, sensor_plots=plots, validation=by)


def test_every_sensor_gets_a_verdict_in_plain_words(result):
    v = review_verdict(result)
    assert [s.sensor for s in v.sensors] == list(SENSORS_5DT14)
    assert v.validated_against == result.validated_against == "best"
    for s in v.sensors:
        val = result.validation[v.validated_against][s.sensor].to_dict()       # the verdict's validator
        assert s.rms_deg == pytest.approx(val["rms_deg"]) and s.mean_deg == pytest.approx(val["mean_deg"])
        assert s.colour in ("green", "amber", "red")
        assert s.calibrated_range == tuple(result.calibration["sensors"][s.sensor]["raw_range"])
        for text in (s.name, s.angle_name) + s.reasons:
            assert not INTERNAL.search(text), text
    assert v.counts()["green"] >= 10                     # the simulated glove calibrates to ~1-3 deg
    assert v.colour == max((s.colour for s in v.sensors), key=("green", "amber", "red").index)
    assert v.sensor("index_near").name == "Index knuckle sensor"
    if v.redo is not None:
        assert v.redo.kind != "static"


def test_tables_carry_the_papers_titles_and_plain_labels(result):
    tables = {t.key: t for t in review_verdict(result).tables}
    assert tables["table2"].title == PAPER_TITLES["table2"] and tables["table2"].tab == "Table 2: segment lengths"
    assert tables["table4"].title.startswith("Table 4. Accuracy of the instrumented glove")
    assert tables["table4"].title.endswith("calibrated with the reference method")
    assert tables["table3"].title.startswith("Table 3. Mean and standard deviation")
    labels = [r[0] for t in tables.values() if t.key != "gaps" for r in t.rows]
    assert "Index knuckle (MCP) flexion" in labels and "Index proximal phalanx" in labels
    assert not any(INTERNAL.search(lab) for lab in labels), labels
    assert tables["gaps"].tab == "Data quality" and tables["gaps"].rows[0][1] == "Static pose"


def test_the_coupling_table_is_headed_in_plain_words_and_says_a_common_source_once(result):
    """The CLI's coupling headers ("CV RMS of each candidate (°; of DIP's changes where fitted on them)") read
    plainly on the Review page and in the report; the source every finger shares is said once, in the caption."""
    cli = result.tables["coupling"]
    t = {t.key: t for t in review_verdict(result).tables}["coupling"]
    assert not any("CV RMS" in c or "jackknife" in c for c in t.columns), t.columns
    assert "each model's held-out error (°)" in t.columns and "uncertainty (°)" in t.columns
    sources = {r[-1] for r in cli["rows"]}
    assert len(sources) == 1 and "fitted on" not in t.columns and t.title.endswith(f"fitted on {sources.pop()}")
    assert [r[1:] for r in t.rows] == [tuple(r[1:-1]) for r in cli["rows"]]     # the same figures


@pytest.mark.parametrize("rms,colour", [(GREEN_RMS_DEG - 0.1, "green"), (GREEN_RMS_DEG + 0.1, "amber"),
                                        (AMBER_RMS_DEG + 0.1, "red")])
def test_thresholds(result, rms, colour):
    r = _with(result, "middle_far", validation={"mean_deg": 0.0, "sd_deg": rms, "rms_deg": rms, "n": 500},
              valid_raw=np.array([]), curve_angle=np.linspace(0, 90, 50))
    assert review_verdict(r).sensor("middle_far").colour == colour


def test_a_bias_is_amber(result):
    r = _with(result, "ring_near", validation={"mean_deg": 3.2, "sd_deg": 1.0, "rms_deg": 3.4, "n": 500},
              valid_raw=np.array([]), curve_angle=np.linspace(0, 90, 50))
    s = review_verdict(r).sensor("ring_near")
    assert s.colour == "amber" and s.reasons == ("reads 3.2° low on average",)


def test_the_worst_sensor_decides_the_redo_and_it_is_not_the_static_pose(result):
    r = _with(result, "middle_far", validation={"mean_deg": -1.0, "sd_deg": 11.0, "rms_deg": 11.0, "n": 500})
    v = review_verdict(r)
    assert v.colour == "red" and v.sensor("middle_far").colour == "red"
    assert v.redo.sensor == "middle_far" and v.redo.kind == "pip_dip_fe" and v.redo.trial == "pip_dip_fe"
    assert v.redo.movement == "Middle and end finger joints (PIP, DIP)"
    assert v.summary.endswith("1 failed.")
    r = _with(result, "thumb_index", validation={"mean_deg": 0.0, "sd_deg": 12.0, "rms_deg": 12.0, "n": 500})
    assert review_verdict(r).redo.kind == "thumb_circumduction"


def test_extrapolation_is_flagged_with_its_size(result):
    # the case: the fit covers up to 1140 counts, validation went to 1240
    valid = np.concatenate([np.linspace(700, 1140, 900), np.linspace(1140, 1240, 100), [np.nan]])
    r = _with(result, "index_far", raw_range=[700.0, 1140.0], valid_raw=valid,
              validation={"mean_deg": 0.0, "sd_deg": 2.0, "rms_deg": 2.0, "n": 1000})
    s = review_verdict(r).sensor("index_far")
    assert s.extrapolated and s.colour == "amber"
    assert s.extrapolated_by_counts == pytest.approx(100.0) and s.validation_range == (700.0, 1240.0)
    assert "used beyond its calibrated range" in s.reasons[0] and "100 counts past it" in s.reasons[0]


def test_one_count_past_the_range_is_said_in_the_singular(result):
    valid = np.concatenate([np.linspace(700, 1140, 990), np.linspace(1140, 1141, 10)])
    r = _with(result, "index_far", raw_range=[700.0, 1140.0], valid_raw=valid,
              validation={"mean_deg": 0.0, "sd_deg": 2.0, "rms_deg": 2.0, "n": 1000})
    s = review_verdict(r).sensor("index_far")
    assert any("validation went 1 count past the calibrated range" in why for why in s.reasons), s.reasons


def test_a_hook_in_the_fit_is_flagged(result):
    curve = np.concatenate([np.linspace(0, 60, 150), np.linspace(60, 52, 50)])   # turns back by 8 deg
    assert hook_deg(curve) == pytest.approx(8.0) and hook_deg(np.linspace(50, 0, 30)) == 0.0
    # Eq. 10 with k2 > 0 > k3 turns at R - k4 = -k3 / k2 = 1000 counts (R = 1300): inside a range of 700-1500
    hooked = {"type": "loglinear", "params": {"k1": 150.0, "k2": 0.2, "k3": -200.0, "k4": 300.0, "sign": 1,
                                              "fallback": None}, "raw_range": [700.0, 1500.0], "notes": []}
    r = _with(result, "little_far", valid_raw=np.array([]), raw_range=[700.0, 1500.0],
              validation={"mean_deg": 0.0, "sd_deg": 2.0, "rms_deg": 2.0, "n": 1000})
    r.calibration["sensors"]["little_far"]["model"] = hooked
    s = review_verdict(r).sensor("little_far")
    assert not s.monotonic and s.colour == "amber"
    assert re.match(r"the fitted curve turns back by \d+\.\d° within the range used", s.reasons[0])
    assert s.hook_deg == pytest.approx(3.6, abs=0.1)
    # the same curve used only before its turn is monotonic
    r.calibration["sensors"]["little_far"]["raw_range"] = [700.0, 1250.0]
    r.calibration["sensors"]["little_far"]["model"]["raw_range"] = [700.0, 1250.0]
    assert review_verdict(r).sensor("little_far").monotonic


def test_unvalidated_and_skipped_sensors(result):
    r = _with(result, "ring_far", validation=None)
    assert review_verdict(r).sensor("ring_far").colour == "amber"
    assert "no validation take" in review_verdict(r).sensor("ring_far").reasons[0]
    r = _with(result, "ring_little", skip="no sample where its angle moved")
    s = review_verdict(r).sensor("ring_little")
    assert s.colour == "red" and s.reasons == ("not calibrated: no sample where its angle moved",)
    assert review_verdict(r).redo.sensor == "ring_little" and review_verdict(r).redo.kind == "abad"


def test_a_flat_sensor_with_one_spike_never_moved_and_an_honest_one_still_did(result):
    # 2000 counts +- one quantisation step over the calibration takes, one sample of a glitch at 2300: the fit's
    # min-max raw range is 300 counts wide, the counts' 1-99 % span (`plausibility.moved_span`) under 8
    good = {"mean_deg": 0.0, "sd_deg": 2.0, "rms_deg": 2.0, "n": 1000}
    flat = 2000.0 + np.tile([0.0, 1.0, -1.0, 0.0], 500)
    flat[700] = 2300.0
    r = _with(result, "ring_far", calib_raw=flat, raw_range=[1999.0, 2300.0], valid_raw=np.array([]),
              curve_angle=np.linspace(0, 90, 50), validation=good)
    s = review_verdict(r).sensor("ring_far")
    assert s.colour == "red" and any("never moved" in why for why in s.reasons), s.reasons
    # the span in words that read right for any number ("(1 counts)" before)
    assert any("(a span of 2 counts)" in why for why in s.reasons), s.reasons
    assert s.calibrated_range == (1999.0, 2300.0)         # the curve's range is still the fit's
    # a sensor that moved, with the same spike: judged by its figures, as without it
    moving = np.concatenate([np.linspace(1500.0, 2100.0, 1999), [2300.0]])
    r = _with(result, "ring_far", calib_raw=moving, raw_range=[1500.0, 2300.0], valid_raw=np.array([]),
              curve_angle=np.linspace(0, 90, 50), validation=good)
    s = review_verdict(r).sensor("ring_far")
    assert s.colour == "green" and s.reasons == (), s.reasons
