"""The glove as it warms (handcal.calibration.glove.drift, handcal.devices.simulator.warmup): a known settling curve recovered,
nothing said for a steady glove, the drift found in a simulated session and kept in a valid calibration.json."""
from __future__ import annotations

import copy
import dataclasses
import json

import numpy as np
import pytest

from handcal.calibration.glove.drift import ABSORB_DEG, GloveDrift, fit_drift
from handcal.core.errors import InputError
from handcal.devices.glove import GloveData

SENSORS = ("index_near", "index_far", "middle_near", "middle_far", "ring_near")
TAKES = ("static", "mcp_fe", "pip_dip_fe", "thumb_mcp_ip_fe", "thumb_circumduction", "abad", "flexion", "static_end")
TIMES = np.array([5.0, 95.0, 215.0, 310.0, 400.0, 480.0, 545.0, 915.0])     # s: a 15-min session's takes


def _points(b, c, tau, rng, sd_open=4.0, sd_static=1.5, slope=0.2):
    """Same-pose points as same_pose_points gives them, of delta(t) = c - b exp(-t/tau) plus noise."""
    out = {}
    for s, bs, cs in zip(SENSORS, b, c):
        pts = []
        for name, t in zip(TAKES, TIMES):
            static = name.startswith("static")
            d = cs - bs * np.exp(-t / tau) + rng.normal(0.0, sd_static if static else sd_open)
            pts.append((name, float(t), float(d), 500, slope, static))
        out[s] = pts
    return out


def test_a_known_settling_curve_is_recovered():
    b, c, tau = np.array([40.0, 25.0, -30.0, 50.0, 35.0]), np.array([10.0, -5.0, 0.0, 20.0, 3.0]), 240.0
    fits = [fit_drift(_points(b, c, tau, np.random.default_rng(seed)), dict(zip(TAKES, TIMES)),
                      "2026-01-12T09:00:00+00:00") for seed in range(20)]
    # tau's 1-sigma interval holds the truth about two times in three (measured: 33 of 50 seeds)
    covered = sum(f.tau_range_s[0] <= tau <= f.tau_range_s[1] for f in fits)
    assert 9 <= covered <= 19, covered
    assert np.median([f.tau_s for f in fits]) == pytest.approx(tau, rel=0.25)
    for drift in fits:
        assert drift.measured and drift.found
        for s, bs in zip(SENSORS, b):
            d = drift.sensors[s]
            true_move = bs * (np.exp(-TIMES[0] / tau) - np.exp(-TIMES[-1] / tau))
            assert d.found and d.modelled
            assert abs(d.moved_counts - true_move) < max(4 * d.moved_sd_counts, 5.0)
    settled = [f for f in fits if f.refers_to == "settled"]
    assert len(settled) >= 10
    for drift in settled:
        for s, cs in zip(SENSORS, c):
            # the settled reading (counts) within three of its stated uncertainties
            assert abs(drift.reference_offset(s) - cs) < 3 * max(drift.sensors[s].unabsorbed_counts, 1.0)
        assert drift.lines() and "settled glove" in drift.lines()[0]
        assert "Let the glove warm on the hand for" in drift.lines()[-1]
        assert 1 <= drift.settle_minutes() <= 30


def test_a_steady_glove_reports_no_drift_and_says_nothing():
    for seed in range(20):
        rng = np.random.default_rng(seed)
        drift = fit_drift(_points(np.zeros(5), rng.normal(0, 10, 5), 300.0, rng), dict(zip(TAKES, TIMES)), None)
        assert drift.measured and not drift.found, seed
        assert drift.modelled == () and drift.lines() == () and drift.refers_to == "as recorded"
        assert all(d["action"] == "reported" for d in drift.to_dict()["sensors"].values())


def test_a_glove_still_settling_at_the_end_refers_to_the_end_and_says_so():
    rng = np.random.default_rng(1)
    b, c = np.array([60.0, 50.0, 55.0, 60.0, 45.0]), np.zeros(5)
    drift = fit_drift(_points(b, c, 1500.0, rng, slope=0.3), dict(zip(TAKES, TIMES)), None)
    assert drift.found and drift.refers_to == "end of session"
    assert any("still have been settling" in line and "the curve expects up to" in line for line in drift.lines())
    assert "Let the glove warm on the hand for" in drift.lines()[-1]
    # the reading it refers to, the glove at the session's end, is pinned by the closing static take
    assert all(d.unabsorbed_deg < ABSORB_DEG for d in drift.sensors.values())


def test_refer_moves_the_counts_to_the_settled_glove():
    from handcal.calibration.glove.drift import SensorDrift

    sd = SensorDrift("index_near", (), c=12.0, b=30.0, moved_counts=25.0, moved_sd_counts=2.0,
                     remaining_counts=0.1, residual_rms_counts=1.0, slope_deg_per_count=0.2, found=True,
                     modelled=True)
    drift = GloveDrift(True, starts={"late": 600.0, "early": 10.0}, tau_s=200.0, span_s=(0.0, 900.0),
                       refers_to="settled", sensors={"index_near": sd})
    t = np.linspace(0.0, 10.0, 50)
    for name, start in (("early", 10.0), ("late", 600.0)):
        offset = 12.0 - 30.0 * np.exp(-(start + t) / 200.0)
        glove = GloveData(t, ("index_near", "index_far"), np.column_stack([800.0 + offset, np.full(50, 700.0)]))
        (_, out, _), = drift.refer([(name, glove, None)])
        assert np.allclose(out.raw[:, 0], 812.0) and np.allclose(out.raw[:, 1], 700.0)
    assert drift.refer([("other", glove, None)])[0][1] is glove            # no session time: as recorded


# ------------------------------------------------------------------------------------------ the simulator
def test_warmup_drift_is_drawn_over_the_range_gloves_span():
    from handcal.devices.simulator.warmup import WarmupDrift

    drifts = [WarmupDrift(s, s) for s in range(200)]
    amps = np.array([d.amplitude_counts for d in drifts])
    assert np.mean(amps == 0) > 0.1 and amps.max() <= 60.0 and amps.max() > 50.0
    assert all(120.0 <= d.tau_glove_s <= 600.0 for d in drifts)
    moving = [d for d in drifts if d.moves]
    assert all(np.max(np.abs(d.d)) == pytest.approx(d.amplitude_counts) for d in moving)
    d = WarmupDrift(3, 3, amplitude_counts=40.0, tau_s=300.0)
    off = d.offset([0.0, 300.0, 1e6])
    assert np.allclose(off[0], 0.0) and np.allclose(off[2], d.d)
    assert np.all(np.abs(off[1]) < np.abs(d.d))                             # part way at one tau
    assert not WarmupDrift(3, 3, amplitude_counts=0.0).moves


def test_simulated_takes_lie_on_a_15_to_20_minute_session_clock(tmp_path):
    import datetime as dt

    from handcal.devices.files.session_io import load_session
    from handcal.devices.simulator import simulate_session

    simulate_session(tmp_path / "s", seed=2, duration_scale=0.15, validation_repeats=1)
    session = load_session(tmp_path / "s")
    assert session.trials[-1].name == "static_end" and session.trials[-1].kind == "static"
    starts = [dt.datetime.fromisoformat(t.started) for t in session.trials]
    assert all(b > a for a, b in zip(starts, starts[1:]))
    geo = json.loads((tmp_path / "s.truth" / "geometry.json").read_text())
    assert "warmup" in geo and len(geo["warmup"]["d_counts"]) == 14


# ------------------------------------------------------------------------------------------ end to end
@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    """Two sessions of one subject, glove and movements: the glove drifting (50 counts, tau 4 min) and steady."""
    from handcal.calibration.pipeline import ProcessOptions, process_session
    from handcal.devices.simulator import simulate_session

    root = tmp_path_factory.mktemp("drift")
    out = {}
    for label, amp in (("drift", 50.0), ("steady", 0.0)):
        simulate_session(root / label, seed=3, duration_scale=0.5, drift=amp, drift_tau_s=240.0)
        out[label] = process_session(root / label)
    out["reported"] = process_session(root / "drift", ProcessOptions(model_drift=False))
    out["root"] = root
    return out


def _true_moves(root, label, gd):
    geo = json.loads((root / f"{label}.truth" / "geometry.json").read_text())
    w = geo["warmup"]
    first, last = gd["span_s"]
    t0 = min(t["session_clock_start_s"] for t in geo["trials"].values())
    e = lambda t: np.exp(-(t0 + t) / np.asarray(w["tau_s"]))
    return dict(zip(w["sensors"], np.asarray(w["d_counts"]) * (e(first) - e(last))))


def test_drift_is_found_measured_and_said_in_a_drifting_session(processed):
    r = processed["drift"]
    gd = r.calibration["glove_drift"]
    assert gd["measured"] and gd["found"] and gd["refers_to"] in ("settled", "end of session")
    true = _true_moves(processed["root"], "drift", gd)
    errs = [gd["sensors"][s]["moved_counts"] - true[s] for s in gd["sensors"]]
    # the zero-pose readings follow the simulated move: within a few counts for most sensors
    assert np.median(np.abs(errs)) < 6.0, errs
    assert sum(d["found"] for d in gd["sensors"].values()) >= 7
    assert all(d["action"] == "modelled" for d in gd["sensors"].values())
    lo, hi = gd["tau_range_s"]
    assert lo / 1.5 <= 240.0 <= hi * 1.5, (lo, gd["tau_s"], hi)      # one session pins tau to a factor of 2 or so
    assert any(w.topic == "glove drift" for w in r.warnings)
    from handcal.calibration.checks.verdict import review_verdict

    v = review_verdict(r)
    assert "moved as it warmed" in v.summary and "Let the glove warm" in v.summary


def test_nothing_is_said_for_the_same_session_without_drift(processed):
    r = processed["steady"]
    gd = r.calibration["glove_drift"]
    assert gd["measured"] and not gd["found"] and gd["lines"] == [] and gd["refers_to"] == "as recorded"
    assert not any(w.topic == "glove drift" for w in r.warnings)
    from handcal.calibration.checks.verdict import review_verdict

    assert "warmed" not in review_verdict(r).summary


def test_drift_only_reported_leaves_sensors_amber(processed):
    """Not modelled, the move stays in the calibration: the sensors it costs more than ABSORB_DEG are amber."""
    from handcal.calibration.checks.verdict import review_verdict

    r = processed["reported"]
    gd = r.calibration["glove_drift"]
    assert gd["found"] and gd["refers_to"] == "as recorded"
    assert all(d["action"] == "reported" for d in gd["sensors"].values())
    bad = [s for s, d in gd["sensors"].items() if not d["absorbed"]]
    assert bad and all(gd["sensors"][s]["moved_deg"] > ABSORB_DEG for s in bad)
    v = review_verdict(r)
    for s in bad:
        assert v.sensor(s).colour != "green"
        assert any("more than the calibration can absorb" in x for x in v.sensor(s).reasons)
    assert "only reported" in v.summary


def test_glove_drift_in_calibration_json_validates(processed, tmp_path):
    from handcal.calibration.output.calibration_file import load_calibration, save_calibration, validate_calibration

    cal = processed["drift"].calibration
    path = save_calibration(tmp_path / "calibration.json", cal)
    assert load_calibration(path)["glove_drift"]["found"]
    old = copy.deepcopy(dict(cal))
    del old["glove_drift"]                                       # files written before glove_drift
    validate_calibration(old, "old")
    validate_calibration({**old, "glove_drift": {"measured": False, "why": "no start times"}}, "unmeasured")
    bad = copy.deepcopy(dict(cal))
    bad["glove_drift"]["sensors"]["no_such_sensor"] = bad["glove_drift"]["sensors"]["index_near"]
    with pytest.raises(InputError, match="no_such_sensor"):
        validate_calibration(bad, "bad")
    bad = copy.deepcopy(dict(cal))
    bad["glove_drift"]["sensors"]["index_near"]["action"] = "ignored"
    with pytest.raises(InputError, match="glove_drift"):
        validate_calibration(bad, "bad")


def test_takes_without_start_times_are_said_not_measured(processed, tmp_path):
    import shutil

    from handcal.calibration.pipeline import process_session

    src = processed["root"] / "steady"
    dst = tmp_path / "nostart"
    shutil.copytree(src, dst)
    doc = json.loads((dst / "session.json").read_text())
    for t in doc["trials"]:
        t.pop("started", None)
    (dst / "session.json").write_text(json.dumps(doc))
    gd = process_session(dst).calibration["glove_drift"]
    assert gd == {"measured": False, "why": gd["why"]} and "started" in gd["why"]


def test_unabsorbed_drift_makes_a_green_sensor_amber(processed):
    from handcal.calibration.checks.verdict import review_verdict

    r = processed["drift"]
    cal = copy.deepcopy(dict(r.calibration))
    green = [s.sensor for s in review_verdict(r).sensors if s.colour == "green"]
    assert green
    cal["glove_drift"]["sensors"][green[0]]["absorbed"] = False
    v = review_verdict(dataclasses.replace(r, calibration=cal))
    assert v.sensor(green[0]).colour == "amber"
    assert "let the glove warm" in v.sensor(green[0]).reasons[-1]


def test_simulate_takes_the_drift_and_refuses_a_bad_one(tmp_path, capsys):
    from handcal.app.cli.main import main

    assert main(["simulate", str(tmp_path / "bad"), "--drift", "lots"]) == 2
    assert "--drift" in capsys.readouterr().err and not (tmp_path / "bad" / "session.json").exists()
    assert main(["simulate", str(tmp_path / "bad2"), "--drift", "20", "--drift-tau", "0"]) == 2
    assert main(["simulate", str(tmp_path / "ok"), "--drift", "30", "--drift-tau", "200", "--duration-scale",
                 "0.1", "--seed", "7"]) == 0
    w = json.loads((tmp_path / "ok.truth" / "geometry.json").read_text())["warmup"]
    assert w["amplitude_counts"] == 30.0 and w["tau_glove_s"] == 200.0


def test_one_sensor_found_is_named_once():
    rng = np.random.default_rng(3)
    b = np.array([60.0, 0.0, 0.0, 0.0, 0.0])
    drift = fit_drift(_points(b, np.zeros(5), 240.0, rng, sd_open=1.0, sd_static=0.5), dict(zip(TAKES, TIMES)), None)
    assert drift.said == ("index_near",)
    first = drift.lines()[0]
    assert first.count("Index") == 1 and "the most" not in first, first
