"""The whole pipeline and the CLI on a small simulated session."""
from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest

from handcal.calibration.output.calibration_file import load_calibration
from handcal.app.cli.main import main
from handcal.calibration.pipeline import ProcessOptions, process_session, write_outputs
from handcal.core.progress import Cancelled
from handcal.hand_model.angles import ANGLE_COLUMNS


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pipe") / "s"
    assert main(["simulate", str(folder), "--seed", "7", "--duration-scale", "0.3"]) == 0
    return folder


@pytest.fixture(scope="module")
def processed(session):
    progress = []
    result = process_session(session, progress=lambda f, m: progress.append(f))
    return result, progress


def test_process_makes_a_valid_calibration_and_a_self_contained_report(processed, tmp_path):
    result, progress = processed
    assert progress[-1] == pytest.approx(1.0) and np.all(np.diff(progress) >= -1e-9)
    cal_path, report_path = write_outputs(result, tmp_path / "out")
    cal = load_calibration(cal_path)                      # schema-validated on read
    assert set(cal["sensors"]) == set(json.loads((tmp_path / "out" / "calibration.json").read_text())["sensors"])
    assert len(cal["sensors"]) == 14 and 0.0 < cal["lag_s"] < 0.1
    html = report_path.read_text()
    assert "<svg" in html and "Table 3" in html and "Table 4" in html and "gap-filled" in html
    assert not re.search(r"""(src|href)=["']https?:""", html)   # nothing loaded from elsewhere
    for table in ("Table 2", "Table 3", "Table 4"):
        assert table in result.summary_text


def test_validation_error_recorded_per_sensor(processed):
    result, _ = processed
    for sensor, entry in result.calibration["sensors"].items():
        assert entry["validation"] is not None and entry["validation"]["n"] > 0, sensor
        assert entry["validation"]["rms_deg"] < 10.0, (sensor, entry["validation"])


def test_cancel_stops_the_run(session):
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) > 3

    with pytest.raises(Cancelled):
        process_session(session, cancel=cancel)


def test_lacking_trial_kinds_still_process_and_say_why(session, tmp_path):
    import shutil

    s = tmp_path / "lack"
    shutil.copytree(session, s)
    meta = json.loads((s / "session.json").read_text())
    meta["trials"] = [t for t in meta["trials"] if t["kind"] not in ("mcp_fe", "thumb_circumduction")]
    (s / "session.json").write_text(json.dumps(meta))
    result = process_session(s)
    text = " ".join(result.skipped)
    assert "mcp_fe" in text and "thumb_circumduction" in text
    assert "skipped" in result.summary_text


def test_ik_angles_only_where_the_pipeline_uses_them(processed, session):
    result, _ = processed
    from handcal.devices.files.session_io import load_session

    meta = load_session(session)
    # calibrated against the reference: IK only for Table 3 (the validation trials)
    assert set(result.angles["ik"]) == {t.name for t in meta.trials if t.validation}
    assert set(result.angles["reference"]) == {t.name for t in meta.trials if t.markers}


def test_given_lag_and_ik_calibration(session):
    result = process_session(session, ProcessOptions(calibrate_against={"fingers": "ik", "thumb": "reference"},
                                                     lag=0.04, compare_methods=True))
    assert set(result.angles["ik"]) == set(result.angles["reference"])       # the fingers' targets too
    assert result.calibration["lag_s"] == pytest.approx(0.04)
    assert result.calibration["calibrated_against"] == {"fingers": "ik", "thumb": "reference"}
    # the paper's Table 4 compares both calibrations: the other one is reported beside the chosen one
    assert "calibrated against ik" in result.tables["table4"]["title"]
    assert "calibrated against reference" in result.tables["table4_other"]["title"]
    assert "calibrated against reference" in result.summary_text


def _read(path):
    rows = list(csv.reader(open(path)))
    return rows[0], np.array(rows[1:], float)


def test_cli_angles_and_apply(session, tmp_path, capsys):
    out = tmp_path / "angles"
    assert main(["angles", str(session), "--method", "ik", "-o", str(out), "--trial", "flexion_v1"]) == 0
    header, data = _read(out / "flexion_v1.csv")
    assert header[0] == "time_s" and set(header[1:]) == set(ANGLE_COLUMNS)
    assert [p.name for p in out.iterdir()] == ["flexion_v1.csv"]
    assert main(["angles", str(session), "--method", "ik", "-o", str(tmp_path / "x"), "--trial", "nope"]) == 2
    assert "nope" in capsys.readouterr().err
    assert main(["process", str(session), "-o", str(tmp_path / "cal")]) == 0
    cal = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    assert main(["apply", str(tmp_path / "cal" / "calibration.json"), str(session / "flexion_v1.glove.csv"),
                 "-o", str(tmp_path / "applied.csv")]) == 0
    header, data = _read(tmp_path / "applied.csv")
    g_header, glove = _read(session / "flexion_v1.glove.csv")
    assert data.shape[0] == glove.shape[0]                      # one row per glove sample
    np.testing.assert_allclose(data[:, 0], glove[:, 0] - cal["lag_s"], atol=1e-6)   # tracker clock
    assert "index_pip_fe" in header and "index_dip_fe" in header


def test_reference_plus_best_calibrates_each_column_against_the_mean_of_the_two():
    """Known answer: the fingers' target is the per-sample mean of the reference and the best angles, NaN where
    either is flagged (and counted as left out); the thumb, against the reference, is the reference's."""
    from handcal.calibration.angles.angle_table import AngleTable
    from handcal.calibration.pipeline import _target_table

    cols = ("index_mcp_fe", "index_pip_fe", "thumb_ip_fe")
    t = np.arange(5) / 100.0
    ref_v = np.column_stack([np.full(5, 3.0), np.linspace(10, 50, 5), np.full(5, 5.0)])
    best_v = np.column_stack([np.full(5, 3.0), np.linspace(20, 40, 5), np.full(5, 7.0)])
    flags = np.zeros((5, 3), bool)
    best_flags = flags.copy()
    best_flags[2, 1] = True                               # one implausible best PIP sample
    ref = AngleTable(t, cols, ref_v, flags=flags)
    best = AngleTable(t, cols, best_v, flags=best_flags)
    against = {"fingers": "reference+best", "thumb": "reference"}
    ProcessOptions(calibrate_against=against)             # accepted
    left_out: dict = {}
    target = _target_table(ref, None, against, left_out, best=best)
    pip = 0.5 * (np.linspace(10, 50, 5) + np.linspace(20, 40, 5))
    pip[2] = np.nan
    np.testing.assert_allclose(target.values[:, 1], pip)
    np.testing.assert_allclose(target.values[:, 0], 3.0)
    np.testing.assert_allclose(target.values[:, 2], 5.0)
    assert left_out == {"index_mcp_fe": 0, "index_pip_fe": 1, "thumb_ip_fe": 0}
    with pytest.raises(Exception, match="reference\\+best"):
        ProcessOptions(calibrate_against={"fingers": "mean", "thumb": "reference"})


def test_a_new_finger_target_changes_only_the_sensors_fitted_to_it(session, processed):
    """The lag and the glove's drift are read on the reference angles whatever the fingers are calibrated
    against: calibrated against reference+best, only the fingers' MCP and PIP sensors' fits (whose targets `best`
    refits) differ from the reference's; the spread and thumb sensors' models are the same to the bit."""
    reference = processed[0].calibration
    mixed = process_session(session, ProcessOptions(calibrate_against={"fingers": "reference+best",
                                                                       "thumb": "reference"},
                                                    validate_against="reference")).calibration
    assert mixed["calibrated_against"]["fingers"] == "reference+best"
    assert mixed["lag_s"] == reference["lag_s"]
    assert mixed["glove_drift"] == reference["glove_drift"]
    changed = set()
    for sensor, fit in reference["sensors"].items():
        if fit["angle"].endswith(("_pip_fe", "_mcp_fe")) and not fit["angle"].startswith("thumb"):
            changed.add(mixed["sensors"][sensor]["model"] != fit["model"])
        else:
            assert mixed["sensors"][sensor]["model"] == fit["model"], sensor
    assert True in changed                                 # the MCP/PIP sensors' targets did change


def test_the_glove_dip_coupling_is_refitted_on_the_mean_of_the_reference_and_best(session, processed):
    """By default the glove's DIP coupling (`dip_coupling`, what `apply` infers the DIP with) is the session's
    refitted on the mean of the reference and best angles of its takes, and says so; `glove_coupling='reference'`
    writes the session's coupling as `personalise` fitted it. The sensors' fits do not depend on it."""
    from handcal.core.errors import InputError
    from handcal.hand_model.digits import FINGERS

    result = processed[0]
    pers, cal = result.personalised, result.calibration
    measured = [f for f in FINGERS if pers.coupling[f].trials_]
    assert measured
    for f in measured:
        assert cal["dip_coupling"][f]["provenance"].startswith("the mean of the reference and best angles of the "), f
    plain = process_session(session, ProcessOptions(glove_coupling="reference")).calibration
    for f in FINGERS:
        want = pers.coupling[f].to_dict()
        assert (plain["dip_coupling"][f]["model"], plain["dip_coupling"][f]["params"]) == \
            (want["model"], want["params"]), f
    assert any(plain["dip_coupling"][f]["params"] != cal["dip_coupling"][f]["params"] for f in measured)
    assert plain["sensors"] == cal["sensors"]
    with pytest.raises(InputError, match="glove_coupling"):
        ProcessOptions(glove_coupling="best")


def test_the_glove_zero_is_the_glove_s_reading_in_the_static_takes(session):
    """With `glove_zero='static'` every sensor's curve but the finger spread sensors' reads 0 on the
    glove's counts in the static takes, as `apply` reads them (the drift not modelled: `apply` reads a file as
    recorded, the fit the counts referred to the settled glove); `glove_zero='target'` leaves the level its target
    gave it, and the two curves differ by a constant only."""
    from handcal.calibration.glove.apply import apply_calibration
    from handcal.calibration.glove.fit import ZERO_KEEPS_TARGET
    from handcal.core.errors import InputError
    from handcal.devices.files.session_io import load_session, load_trial_glove

    pinned = process_session(session, ProcessOptions(model_drift=False, glove_zero="static")).calibration
    plain = process_session(session, ProcessOptions(model_drift=False, glove_zero="target")).calibration
    assert (pinned["glove_zero"], plain["glove_zero"]) == ("static", "target")     # the file says which
    s = load_session(session)
    static = [t for t in s.trials if t.kind == "static" and t.glove]
    assert len(static) == 2                                   # `static` and the closing `static_end`
    read = {}
    for name, cal in (("pinned", pinned), ("plain", plain)):
        tabs = [apply_calibration(cal, load_trial_glove(s, t))[0] for t in static]
        read[name] = {c: [t.column(c) for t in tabs] for c in tabs[0].columns}
    moved = 0
    for sensor, entry in pinned["sensors"].items():
        angle = entry["angle"]
        if sensor in ZERO_KEEPS_TARGET:
            assert entry == plain["sensors"][sensor], sensor
            continue
        assert entry["model"]["notes"][-1].startswith("zero pinned to the static pose"), sensor
        assert np.mean([np.nanmean(a) for a in read["pinned"][angle]]) == pytest.approx(0.0, abs=0.05), sensor
        d = np.concatenate(read["pinned"][angle]) - np.concatenate(read["plain"][angle])
        assert np.nanstd(d) < 1e-6, sensor                 # the same curve, moved
        moved += abs(np.nanmean(d)) > 0.05
    assert moved >= 5                                      # the target's zero was off on most sensors
    with pytest.raises(InputError, match="glove_zero"):
        ProcessOptions(glove_zero="best")


def test_the_report_draws_the_glove_s_coupling_beside_the_session_s(processed):
    """report.html's coupling cards: the glove's curve (its own legend entry, the provenance in the card's note)
    where the calibration's `dip_coupling` is not the session's coupling; none where it is."""
    import dataclasses

    from handcal.calibration.output.report import render_report

    result = processed[0]
    page = render_report(result)
    assert page.count("the glove&#x27;s (") + page.count("the glove's (") >= 1
    assert "The glove&#x27;s: the mean of the reference and best angles" in page or \
        "The glove's: the mean of the reference and best angles" in page
    same = {f: c.to_dict() for f, c in result.personalised.coupling.items()}
    plain = render_report(dataclasses.replace(result, calibration={**result.calibration, "dip_coupling": same}))
    assert "The glove&#x27;s:" not in plain and "The glove's:" not in plain


def test_the_geometry_targets_are_built_once_per_take_when_calibrating_against_best(session, monkeypatch):
    """Calibrated against `best`, the lag's and the drift's targets (the reference angles) are built once per
    calibration take: not once for the lag and again for the drift. Counted at `_target_table`: one table per
    take for the fit, one per take for the lag and drift."""
    from handcal.calibration import pipeline

    calls = []
    real = pipeline._target_table

    def counting(ref, ik, against, *args, **kw):
        calls.append(dict(against)["fingers"])
        return real(ref, ik, against, *args, **kw)

    monkeypatch.setattr(pipeline, "_target_table", counting)
    result = process_session(session, ProcessOptions(calibrate_against={"fingers": "best", "thumb": "reference"},
                                                     validate_against="reference", glove_coupling="reference"))
    takes = len(result.calibration["trials"]["calibration"])
    assert calls.count("best") == takes
    assert calls.count("reference") == takes


def test_best_is_computed_no_more_than_needed(session, monkeypatch):
    """By default (the fingers calibrated against `best`, the glove validated against it, its coupling prior
    refitted, the glove's coupling on the mean of the reference and `best`): the refit's first pass reads the
    coupling's takes alone and `glove_coupling` is handed those tables; then every calibration and validation take
    is read once with the refitted prior. Counted at `session_best_angles`, the passes that compute
    (`coupling_refit=False`), per take."""
    from collections import Counter

    from handcal.calibration.angles import best_angles
    from handcal.core.trial_kinds import COUPLING_SOURCES

    computed, coupling_takes = Counter(), set()
    real = best_angles.session_best_angles

    def counting(sess, pers, reference, *args, **kw):
        if not kw.get("coupling_refit", best_angles.COUPLING_REFIT):
            computed.update(list(reference))
        coupling_takes.update(t.name for t in sess.trials if t.kind in COUPLING_SOURCES and not t.validation)
        return real(sess, pers, reference, *args, **kw)

    monkeypatch.setattr(best_angles, "session_best_angles", counting)
    result = process_session(session)
    assert coupling_takes and coupling_takes <= set(computed)
    # the coupling's takes twice: the refit's first pass (the session's coupling: the prior's refit and the glove's
    # coupling) and, as the fingers' targets, with the refitted prior; every other take once
    assert {n: computed[n] for n in coupling_takes} == {n: 2 for n in coupling_takes}
    others = set(result.calibration["trials"]["calibration"]) - coupling_takes
    assert others and {n: computed[n] for n in others} == {n: 1 for n in others}
    assert {n: computed[n] for n in result.calibration["trials"]["validation"]} == \
        {n: 1 for n in result.calibration["trials"]["validation"]}    # read with the refitted prior alone
    assert all(result.calibration["dip_coupling"][f]["provenance"].startswith("the mean of the reference and best")
               for f in result.personalised.coupling if result.personalised.coupling[f].trials_)
