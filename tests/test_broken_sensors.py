"""A sensor accepted as broken at the glove check (`glove.broken_sensors`), end to end: the issue's scenario, the
ring PIP sensor (`ring_far`) flat at 1234 counts. Processing fits nothing to it and no other model reads it,
the verdict and the redo leave it out, calibration.json lists it (skipped_sensors, broken_sensors), and apply,
the stream's calibrator and Try it live give NaN for ring PIP and the DIP inferred from it. Older sessions
keep the acceptance under wizard.glove_check.accepted_broken: read too."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from handcal.calibration.glove.apply import CalibrationApplier, apply_calibration
from handcal.calibration.output.calibration_file import load_calibration, save_calibration, validate_calibration
from handcal.app.cli.main import main
from handcal.calibration.pipeline import process_session
from handcal.calibration.live.stream import BlockCalibrator
from handcal.calibration.checks.verdict import review_verdict
from handcal.calibration.vocabulary import plain_words, sensor_name, sensor_short
from handcal.core.errors import InputError
from handcal.devices.glove import GloveData
from handcal.devices.glove_5dt import SENSORS_5DT14
from handcal.devices.files.session_io import load_session, load_trial_glove
from handcal.devices.simulator import VirtualSubject, simulate_session

REASON = "flat at 1234 counts, accepted at the glove check"
WORDS = "left out: broken (accepted at the glove check)"


def _flatten_ring_far(folder: Path) -> None:
    for p in folder.glob("*.glove.csv"):
        lines = p.read_text().splitlines()
        j = lines[0].split(",").index("ring_far")
        rows = [lines[0]]
        for line in lines[1:]:
            v = line.split(",")
            v[j] = "1234"
            rows.append(",".join(v))
        p.write_text("\n".join(rows) + "\n")


def _edit(folder: Path, fn) -> None:
    meta = json.loads((folder / "session.json").read_text())
    fn(meta)
    (folder / "session.json").write_text(json.dumps(meta))


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    root = tmp_path_factory.mktemp("broken")
    base = root / "base"
    simulate_session(base, seed=4, subject=VirtualSubject(4, nominal=True), duration_scale=0.4)
    out = {}
    for name in ("undeclared", "broken", "legacy"):
        folder = root / name
        shutil.copytree(base, folder)
        _flatten_ring_far(folder)
        out[name] = folder
    _edit(out["broken"], lambda m: m["glove"].update(broken_sensors={"ring_far": REASON}))
    _edit(out["legacy"], lambda m: m.update(wizard={"glove_check": {"passed": True, "accepted_broken": [
        {"sensor": "ring_far", "finding": "flat at 1234 counts"}]}}))
    return out


@pytest.fixture(scope="module")
def results(sessions):
    return {name: process_session(folder) for name, folder in sessions.items()}


def test_the_issue_scenario_before_the_acceptance_is_known(results):
    """What the issue saw, with the sensor not declared broken: fitted, failing the verdict, its angle written."""
    r = results["undeclared"]
    assert "ring_far" in r.calibration["sensors"] and r.calibration["skipped_sensors"] == {}
    v = review_verdict(r)
    flat = v.sensor("ring_far")
    # red whatever its validation figures (its neighbours' terms and a right zero gave it 5.1 deg, under the paper's 5)
    assert flat.colour == "red" and v.left_out == ()
    assert any("never moved" in why and "broken at the glove check" in why for why in flat.reasons), flat.reasons
    assert any("ring_far" in n.message and "never moved" in n.message for n in r.warnings)


@pytest.mark.parametrize("name", ["broken", "legacy"])
def test_processing_leaves_the_broken_sensor_out(results, name):
    cal = results[name].calibration
    assert "ring_far" not in cal["sensors"]
    assert cal["skipped_sensors"]["ring_far"] == "broken (accepted at the glove check): flat at 1234 counts"
    assert cal["broken_sensors"] == {"ring_far": {"angle": "ring_pip_fe", "reason": REASON}}
    for s, e in cal["sensors"].items():                     # no cross-talk term reads it
        assert "ring_far" not in (e["model"]["params"].get("neighbours") or []), s
    assert "ring_far" not in results[name].sensor_plots
    assert not any("ring_far" in n.message and "never moved" in n.message for n in results[name].warnings)
    assert any("ring_far" in s and "broken" in s for s in results[name].skipped)
    # where the operator reads it (Review, the report) the sensor's plain name, "sensor" said once
    plain = [plain_words(s) for s in results[name].skipped]
    assert any(p.startswith(f"glove {sensor_short('ring_far')}: broken") for p in plain), plain
    assert not any(f"sensor {n}" in p for p in plain for x in SENSORS_5DT14 for n in (sensor_short(x), sensor_name(x))), plain
    # the other sensors are still calibrated, and as well as before
    assert len(cal["sensors"]) == 13
    und = results["undeclared"].calibration["sensors"]
    for s in ("index_far", "middle_far", "little_far", "ring_near"):
        assert cal["sensors"][s]["validation"]["rms_deg"] < 5.0, s
        assert cal["sensors"][s]["validation"]["rms_deg"] < und[s]["validation"]["rms_deg"] + 1.0, s


def test_the_verdict_judges_the_rest_and_never_proposes_the_broken_sensor(results):
    v = review_verdict(results["broken"])
    assert "ring_far" not in [s.sensor for s in v.sensors] and len(v.sensors) == 13
    assert [s.sensor for s in v.left_out] == ["ring_far"]
    assert v.left_out[0].angle == "ring_pip_fe"
    assert v.left_out[0].text == "left out: broken (accepted at the glove check): flat at 1234 counts"
    assert WORDS in v.summary and "13" in v.summary
    assert v.redo is None or v.redo.sensor != "ring_far"
    # the rest is still judged: a sensor made bad fails the verdict (the verdict falls when accuracy falls)
    r = results["broken"]
    cal = json.loads(json.dumps(r.calibration))
    cal["sensors"]["index_far"]["validation"]["rms_deg"] = 12.0
    from dataclasses import replace
    by = {k: {**v, "index_far": replace(v["index_far"], rms_deg=12.0)} for k, v in r.validation.items()}
    worse = review_verdict(replace(r, calibration=cal, validation=by))      # whichever validator it judges by
    assert worse.colour == "red" and worse.sensor("index_far").colour == "red"
    assert worse.redo is not None and worse.redo.sensor == "index_far"


def test_the_report_says_left_out(results, tmp_path):
    from handcal.calibration.output.report import render_report

    html = render_report(results["broken"])
    assert WORDS in html and "LEFT OUT" in html and "Ring middle-joint sensor" in html


def test_calibration_file_round_trips_and_rejects_what_cannot_hold(results, tmp_path):
    cal = results["broken"].calibration
    p = save_calibration(tmp_path / "calibration.json", cal)
    back = load_calibration(p)
    assert back["broken_sensors"] == cal["broken_sensors"]
    # a file of the current version without broken_sensors (made before it existed) still reads
    old = json.loads(json.dumps(results["undeclared"].calibration))
    old.pop("broken_sensors", None)
    validate_calibration(old)
    bad = json.loads(json.dumps(cal))
    bad["skipped_sensors"].pop("ring_far")
    with pytest.raises(InputError, match="broken_sensors.ring_far.*skipped_sensors"):
        validate_calibration(bad)
    bad = json.loads(json.dumps(old))
    bad["broken_sensors"] = {"ring_near": {"angle": "ring_mcp_fe", "reason": "dead"}}
    bad["skipped_sensors"] = {"ring_near": "broken"}
    with pytest.raises(InputError, match="ring_near"):         # it has a model, or a model reads it
        validate_calibration(bad)
    bad = json.loads(json.dumps(cal))
    bad["broken_sensors"]["ring_far"] = {"reason": "no angle"}
    with pytest.raises(InputError, match="angle"):
        validate_calibration(bad)


def _garbage(glove: GloveData, seed: int) -> GloveData:
    raw = glove.raw.copy()
    raw[:, glove.sensors.index("ring_far")] = np.random.default_rng(seed).integers(0, 4096, raw.shape[0])
    return GloveData(glove.time_s, glove.sensors, raw, glove.source)


def test_apply_gives_nan_for_what_only_the_broken_sensor_measures(results, sessions):
    cal = results["broken"].calibration
    glove = load_trial_glove(load_session(sessions["broken"]), "flexion_v1")
    a, _ = apply_calibration(cal, _garbage(glove, 1))
    b, _ = apply_calibration(cal, _garbage(glove, 2))
    assert np.isnan(a.column("ring_pip_fe")).all() and np.isnan(a.column("ring_dip_fe")).all()
    others = [c for c in a.columns if c not in ("ring_pip_fe", "ring_dip_fe")]
    assert len(others) == 16
    for c in others:
        assert np.isfinite(a.column(c)).mean() > 0.99, c
    # whatever the broken sensor reads changes nothing else
    np.testing.assert_array_equal(a.values[:, [a.columns.index(c) for c in others]],
                                  b.values[:, [b.columns.index(c) for c in others]])
    # the same columns, in the same order, as a calibration of the whole glove
    assert a.columns == CalibrationApplier(results["undeclared"].calibration, glove.sensors).columns
    assert set(CalibrationApplier(cal, glove.sensors).left_out) == {"ring_pip_fe", "ring_dip_fe"}


def test_apply_cli_writes_nan_and_says_why(results, sessions, tmp_path, capsys):
    cal = save_calibration(tmp_path / "cal.json", results["broken"].calibration)
    out = tmp_path / "angles.csv"
    assert main(["apply", str(cal), str(sessions["broken"] / "flexion_v1.glove.csv"), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "handcal: warning: ring_pip_fe, ring_dip_fe: NaN in every sample: sensor ring_far is broken" in err
    head = out.read_text().splitlines()
    cols = head[0].split(",")
    row = head[1].split(",")
    assert row[cols.index("ring_pip_fe")] == "nan" and row[cols.index("ring_dip_fe")] == "nan"


def test_the_stream_and_try_it_live_calibrate_alike(results, sessions):
    from handcal.app.services.try_live_compare import LiveCalibratedGlove
    from handcal.devices.live.ringbuffer import RingBuffer

    cal = results["broken"].calibration
    glove = _garbage(load_trial_glove(load_session(sessions["broken"]), "flexion_v1"), 3)
    whole, _ = apply_calibration(cal, glove)
    block = BlockCalibrator(cal, glove.sensors)
    assert block.columns == whole.columns
    parts = [block(glove.time_s[i:i + 7], glove.raw[i:i + 7])[1] for i in range(0, glove.n_samples, 7)]
    np.testing.assert_array_equal(np.vstack(parts), whole.values)

    class Source:                                  # a glove source as the wizard's: a ring buffer it fills
        names, description, rate_hz = glove.sensors, "replayed glove", 75.0

        def __init__(self):
            self.buffer = RingBuffer(4096, len(glove.sensors))
    src = Source()
    live = LiveCalibratedGlove(cal, src)
    src.buffer.append(glove.time_s, glove.raw)
    _, values = live.poll()
    assert live.columns == whole.columns
    np.testing.assert_array_equal(values, whole.values)


def test_an_older_session_keeps_its_acceptance_and_the_new_key_wins(sessions, tmp_path):
    s = load_session(sessions["legacy"])
    assert dict(s.glove.broken_sensors) == {"ring_far": REASON}
    folder = tmp_path / "both"
    shutil.copytree(sessions["legacy"], folder)
    _edit(folder, lambda m: m["glove"].update(broken_sensors={}))
    assert dict(load_session(folder).glove.broken_sensors) == {}
    _edit(folder, lambda m: (m["glove"].pop("broken_sensors"), m["wizard"]["glove_check"].update(
        accepted_broken=[{"sensor": "no_such", "finding": "x"}])))
    with pytest.raises(InputError, match="accepted_broken.no_such"):
        load_session(folder)


def test_the_quality_gate_does_not_judge_a_broken_sensor(sessions):
    from handcal.calibration.angles.session_angles import trial_angles
    from handcal.calibration.checks.trial_quality import check_trial
    from handcal.devices.files.session_io import load_trial_markers

    session = load_session(sessions["broken"])
    angles = trial_angles(session, "reference", trials=["pip_dip_fe"])["pip_dip_fe"]
    markers = load_trial_markers(session, "pip_dip_fe")
    glove = load_trial_glove(session, "pip_dip_fe")
    judged = check_trial("pip_dip_fe", markers, angles, glove)
    assert not judged.ok and any("Ring middle-joint sensor" in m for m in judged.messages)    # the flat sensor fails
    gate = check_trial("pip_dip_fe", markers, angles, glove, broken_sensors=session.glove.broken_sensors)
    assert gate.ok, gate.messages
    assert any("left out: broken (accepted at the glove check)" in m for m in gate.messages)
    assert "ring_far" not in gate.figures["glove_range_counts"]


def test_a_glove_with_every_sensor_broken_is_one_clear_line(sessions, tmp_path, capsys):
    folder = tmp_path / "all"
    shutil.copytree(sessions["broken"], folder)
    from handcal.devices.glove_5dt import SENSORS_5DT14

    _edit(folder, lambda m: m["glove"].update(broken_sensors={s: "dead" for s in SENSORS_5DT14}))
    assert main(["process", str(folder), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no glove sensor could be calibrated" in err[0] and "broken" in err[0]
    assert not (tmp_path / "out").exists()
