"""The glove validated against the best angles as well as the reference (issue 24, point 2).

Known answers: on a synthetic glove whose error against the truth is known by construction, a validator closer
to the truth gives a validation RMS nearer that error; end to end, the verdict judges by the best angles, the
calibration file keeps the reference's figures (the contract), and a sensor that broke after its calibration
still fails the verdict against the best angles."""
from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pytest

from test_glove_synthetic import K_TRUE, eq10, make_table, make_trial


def _smooth_noise(rng, n, sd, width=15):
    """Tracker-like error: white noise low-passed over `width` frames, scaled to RMS `sd` (deg)."""
    x = np.convolve(rng.normal(size=n + width), np.ones(width) / width, mode="valid")[:n]
    return sd * x / np.sqrt(np.mean(x * x))


def test_a_validator_nearer_the_truth_reports_nearer_the_gloves_known_error():
    from handcal.calibration.checks.validation import glove_validation
    from handcal.calibration.glove.fit import fit_glove
    from handcal.calibration.output.calibration_file import build_calibration
    from handcal.core.records import GloveInfo, Subject

    rng = np.random.default_rng(5)
    curves = {"index_far": lambda R: eq10(R, K_TRUE)}
    pairs = [(f"c{i}",) + make_trial(rng, curves, lag_s=0.03, duration=15, noise_counts=1.0) for i in range(2)]
    gc = fit_glove(pairs, 0.03, sensors={"index_far": "index_pip_fe"})
    cal = build_calibration(
        subject=Subject("S", "right", 190.0, 85.0), glove=GloveInfo("5DT Data Glove 14 Ultra", None, ("index_far",)),
        glove_calibration=gc, hand_model={}, hand_model_provenance={},
        calibrated_against={"fingers": "reference", "thumb": "reference"}, calibration_trials=["c0", "c1"],
        validation_trials=["v"], lag={"method": "given"})
    glove, read = make_trial(rng, curves, lag_s=0.03, duration=30, noise_counts=1.0)
    t = read.time_s
    # the joint truly moved 2 deg (RMS) off what the glove reads: the glove's error is known by construction
    truth = read.values[:, 0] + 2.0 * np.sqrt(2) * np.sin(2 * np.pi * t / 7.0)
    col = ("index_pip_fe",)
    known = glove_validation(cal, [("v", glove, make_table(t, col, truth[:, None]))])["index_far"].rms_deg
    assert known == pytest.approx(2.0, abs=0.2)
    got = {}
    for name, sd in (("reference", 3.4), ("best", 0.8)):       # the noisy level's finger errors, about
        validator = make_table(t, col, (truth + _smooth_noise(rng, t.size, sd))[:, None])
        got[name] = glove_validation(cal, [("v", glove, validator)])["index_far"].rms_deg
    assert abs(got["best"] - known) < abs(got["reference"] - known)
    assert got["best"] == pytest.approx(np.hypot(known, 0.8), abs=0.25)
    assert got["reference"] == pytest.approx(np.hypot(known, 3.4), abs=0.4)
    assert got["reference"] - known > 1.5                       # the reference's own error dominates its figure


def _flatten(folder, sensor, trials, at=1234):
    """A sensor that broke after the calibration: flat at `at` counts in the given takes' glove files."""
    for name in trials:
        p = folder / f"{name}.glove.csv"
        lines = p.read_text().splitlines()
        j = lines[0].split(",").index(sensor)
        rows = [lines[0]] + [",".join(v[:j] + [str(at)] + v[j + 1:]) for v in (ln.split(",") for ln in lines[1:])]
        p.write_text("\n".join(rows) + "\n")


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    from handcal.devices.files.session_io import load_session
    from handcal.devices.simulator import VirtualSubject, simulate_session

    root = tmp_path_factory.mktemp("validators")
    good = root / "good"
    simulate_session(good, seed=4, subject=VirtualSubject(4, nominal=True), duration_scale=0.4, skin="noisy")
    broken = root / "broken"
    shutil.copytree(good, broken)
    _flatten(broken, "ring_far", [t.name for t in load_session(broken).trials if t.validation])
    return {"good": good, "broken": broken}


@pytest.fixture(scope="module")
def results(sessions):
    from handcal.calibration.pipeline import process_session

    return {k: process_session(f) for k, f in sessions.items()}


def test_the_verdict_judges_by_best_and_the_file_keeps_the_reference(results):
    from handcal.calibration.checks.verdict import review_verdict

    r = results["good"]
    assert r.validated_against == "best" and set(r.validation) == {"reference", "best"}
    # best on the held-out takes, and on the calibration takes the fingers are calibrated against
    assert set(r.angles["best"]) == set(r.calibration["trials"]["validation"]) | set(r.calibration["trials"]["calibration"])
    v = review_verdict(r)
    assert v.validated_against == "best" and "best angles" in v.validated_words
    for s in v.sensors:
        ref, best = r.validation["reference"][s.sensor], r.validation["best"][s.sensor]
        assert r.calibration["sensors"][s.sensor]["validation"] == pytest.approx(ref.to_dict())   # the contract
        assert (s.rms_deg, s.mean_deg, s.n) == (best.rms_deg, best.mean_deg, best.n)
    # the fingers' PIPs and MCPs (refitted by best) differ between the validators; the thumb's CMC and the
    # spreads (best = reference) do not
    for sensor in ("index_far", "index_near"):
        assert r.validation["best"][sensor].rms_deg != r.validation["reference"][sensor].rms_deg, sensor
    for sensor in ("thumb_near", "index_middle"):
        assert r.validation["best"][sensor].rms_deg == r.validation["reference"][sensor].rms_deg, sensor
    assert "validators" in r.tables and "the verdict judges the glove against the best angles" in r.summary_text
    assert "valid_best_error" in r.sensor_plots["index_far"]


def test_validated_against_reference_computes_no_best(sessions, results):
    from handcal.calibration.checks.verdict import review_verdict
    from handcal.calibration.pipeline import ProcessOptions, process_session

    r = process_session(sessions["good"], ProcessOptions(validate_against="reference"))
    assert not set(r.angles["best"]) & set(r.calibration["trials"]["validation"])   # none on the held-out takes
    assert set(r.validation) == {"reference"} and r.validated_against == "reference"
    v = review_verdict(r)
    assert v.validated_against == "reference"
    assert v.sensor("index_far").rms_deg == r.calibration["sensors"]["index_far"]["validation"]["rms_deg"]
    assert r.calibration["sensors"] == results["good"].calibration["sensors"]      # the file does not change


def test_a_sensor_broken_after_calibration_fails_against_best(results):
    from handcal.calibration.checks.verdict import AMBER_RMS_DEG, review_verdict

    good, bad = review_verdict(results["good"]), review_verdict(results["broken"])
    assert bad.validated_against == "best"
    assert good.sensor("ring_far").colour != "red"
    s = bad.sensor("ring_far")
    assert s.colour == "red" and s.rms_deg > AMBER_RMS_DEG and bad.colour == "red"
    assert bad.redo is not None and bad.redo.sensor == "ring_far"
    # the same glove judged by the reference fails too: best does not hide a broken sensor
    ref = review_verdict(dataclasses.replace(results["broken"], validated_against="reference"))
    assert ref.sensor("ring_far").colour == "red"


def test_the_validators_table_puts_the_verdicts_first_and_the_reference_beside_it():
    from handcal.calibration.checks.validation import diff_stats, validators_table

    by = {"reference": {"index_pip_fe": diff_stats(np.array([3.0, -3.0, 4.0]))},
          "best": {"index_pip_fe": diff_stats(np.array([1.0, -1.0, 1.0])), "index_dip_fe": diff_stats(np.ones(2))}}
    t = validators_table(by, "best")
    assert t.columns[1:5] == ("best: Δ mean ± SD (°)", "best: RMS (°)", "reference: Δ mean ± SD (°)",
                              "reference: RMS (°)")
    assert t.rows[0][0] == "index PIP f-e" and t.rows[0][2] == "1.0" and t.rows[0][4] == f"{np.sqrt(34 / 3):.1f}"
    assert t.rows[1][0] == "index DIP f-e" and t.rows[1][3:5] == ("", "")      # no reference figure: blank
    assert "best angles (the verdict's)" in t.title
