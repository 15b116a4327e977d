"""Takes whose marker files were imported (not synchronised with the glove) get their own offsets."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from handcal.calibration.pipeline import IMPORTED_METHOD, ProcessOptions, process_session
from handcal.devices.glove import GloveData
from handcal.devices.files.glove_csv import read_glove_csv, write_glove_csv
from handcal.devices.simulator.session import simulate_session


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    folder = tmp_path_factory.mktemp("align") / "s"
    simulate_session(folder, seed=3, duration_scale=0.5, validation_repeats=1)
    lag = json.loads((folder.parent / "s.truth" / "geometry.json").read_text())["glove"]["lag_s"]
    return folder, lag


# measured (seeds 0, 1, 3, wizard runs): flexing takes within 5 ms, ab-ad within 25, thumb within 45
BOUND_MS = {"mcp_fe": 12.0, "pip_dip_fe": 12.0, "flexion": 12.0, "abad": 30.0,
            "thumb_mcp_ip_fe": 50.0, "thumb_circumduction": 50.0}


def _unsynchronised(src, dst, starts, imported):
    """A copy of the session (-> its folder) whose glove clocks run `starts[trial]` s ahead of their
    marker files, so each take's true offset is the glove's lag + its start, and whose `imported`
    takes say their markers came from a lab's tracker."""
    shutil.copytree(src, dst)
    doc = json.loads((dst / "session.json").read_text())
    for t in doc["trials"]:
        g = read_glove_csv(dst / t["glove"])
        write_glove_csv(dst / t["glove"], GloveData(g.time_s + starts[t["name"]], g.sensors, g.raw))
        if t["name"] in imported:
            t["markers_imported_from"] = f"/lab/exports/{t['markers']}"
    (dst / "session.json").write_text(json.dumps(doc))
    return dst


def _starts(folder, seed):
    names = [t["name"] for t in json.loads((folder / "session.json").read_text())["trials"]]
    rng = np.random.default_rng(seed)
    return {n: float(rng.uniform(-0.3, 0.3)) for n in names}


def test_every_imported_take_gets_its_own_offset(simulated, tmp_path):
    src, lag = simulated
    starts = _starts(src, 1)
    folder = _unsynchronised(src, tmp_path / "imp", starts, imported=set(starts))
    result = process_session(folder)
    lag_info = result.calibration["lag"]
    assert lag_info["method"] == IMPORTED_METHOD and result.calibration["lag_s"] == 0.0
    # static takes (the opening and the closing one) hold still: nothing to find an offset from
    err_ms = {n: 1000 * (o - (lag + starts[n])) for n, o in lag_info["take_offsets_s"].items()
              if not n.startswith("static")}
    assert set(err_ms) == {n for n in starts if not n.startswith("static")}
    assert all(abs(e) < BOUND_MS[n.split("_v")[0]] for n, e in err_ms.items()), {n: round(e, 1) for n, e in err_ms.items()}
    # the same session taken as synchronised (one lag for all) calibrates worse: on the validation take, and
    # far worse on the calibration takes themselves (their cross-validated error; one short validation take
    # is a noisy judge of a single sensor)
    one = process_session(folder, ProcessOptions(lag=float(np.median(list(lag_info["take_offsets_s"].values())))))
    per_take, one_lag = (np.mean([[s["validation"]["rms_deg"], s["cv_rms_deg"]] for s in r.calibration["sensors"].values()],
                                 axis=0) for r in (result, one))
    assert per_take[0] < 2.0 and one_lag[0] > 1.1 * per_take[0], (per_take, one_lag)
    assert one_lag[1] > 2.0 * per_take[1], (per_take, one_lag)


def test_synchronised_takes_set_the_lag_and_imported_ones_follow(simulated, tmp_path):
    src, lag = simulated
    starts = {n: 0.0 for n in _starts(src, 0)}
    imported = {"pip_dip_fe", "flexion_v1"}
    starts.update({"pip_dip_fe": 0.2, "flexion_v1": -0.15})
    folder = _unsynchronised(src, tmp_path / "mixed", starts, imported)
    result = process_session(folder)
    lag_info = result.calibration["lag"]
    assert abs(result.lag_s - lag) < 0.005                         # from the synchronised takes
    assert set(lag_info["take_offsets_s"]) == imported and "synchronised takes" in lag_info["note"]
    for n in imported:
        assert abs(lag_info["take_offsets_s"][n] - (lag + starts[n])) < 0.012


def test_a_take_with_another_takes_marker_file_is_left_out(simulated, tmp_path):
    src, _ = simulated
    starts = _starts(src, 2)
    folder = _unsynchronised(src, tmp_path / "wrong", starts, imported=set(starts))
    doc = json.loads((folder / "session.json").read_text())
    for t in doc["trials"]:
        if t["name"] == "flexion_v1":
            t["markers"] = "flexion.c3d"          # the lab exported the wrong take for this one
        if t["name"] == "abad":
            t["markers"] = "static.c3d"           # and the still hand for a moving one
    (folder / "session.json").write_text(json.dumps(doc))
    result = process_session(folder)
    notes = [s for s in result.skipped if "left out" in s]
    assert [n.split(":")[0] for n in notes] == ["take abad", "take flexion_v1"], notes   # the right files stay
    assert all("do not follow" in n and "this take's?" in n for n in notes)
    cal = result.calibration
    assert "flexion_v1" not in cal["trials"]["validation"] and "abad" not in cal["trials"]["calibration"]
    assert not {"flexion_v1", "abad"} & set(cal["lag"]["take_offsets_s"])
    assert "flexion" in cal["trials"]["calibration"] and "abad_v1" in cal["trials"]["validation"]
