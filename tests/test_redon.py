"""Re-donning (`handcal.calibration.redon.carry_over`, `handcal redon`): known donnings recovered, far-off ones refused, bad input.

The truth is the simulator's glove (`handcal.devices.simulator.donning`): offsets, gains and bend onsets it moved.
"""
from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from handcal.app.cli.main import main
from handcal.devices.glove_5dt import SENSORS_5DT14


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    """Subject 4's first donning with the held poses, processed: (session folder, calibration path, calibration)."""
    from handcal.calibration.output.calibration_file import load_calibration

    root = tmp_path_factory.mktemp("redon")
    session = root / "d1"
    # no warm-up drift: the known answers are the donning's changes alone (a drifted first donning refers to
    # the settled glove, tests/test_glove_drift.py)
    assert main(["simulate", str(session), "--seed", "4", "--held-poses", "--duration-scale", "0.6",
                 "--drift", "0"]) == 0
    assert main(["process", str(session), "-o", str(root / "d1.cal")]) == 0
    path = root / "d1.cal" / "calibration.json"
    return session, path, load_calibration(path)


def _glove(seed=4):
    from handcal.devices.simulator.glove_model import GloveModel
    return GloveModel(seed, seed)


def _redon_session(folder, glove, seed=4, plan=None):
    from handcal.devices.simulator.session import REDON_PLAN, REDON_VALIDATION, simulate_session
    from handcal.devices.simulator.subject import VirtualSubject

    glove.donning = 2
    return simulate_session(folder, seed=seed, subject=VirtualSubject(seed), glove=glove, glove_only=True,
                            plan=plan or (REDON_PLAN + REDON_VALIDATION))


def _fit(cal, folder, **kw):
    from handcal.calibration.redon.carry_over import RedonEstimator
    from handcal.devices.files.session_io import load_session, load_trial_glove

    ses = load_session(folder)
    takes = [(t.kind, load_trial_glove(ses, t)) for t in ses.trials if not t.validation]
    return RedonEstimator(**kw).fit(cal, takes), takes


# ---------------------------------------------------------------- the models carried over
@pytest.mark.parametrize("sensor", ["index_far", "thumb_index", "middle_near", "ring_little"])
def test_remapped_model_is_the_earlier_model_on_mapped_counts(first, sensor):
    """Every model type: the carried model on new counts R' == the earlier model on a + b R', plus c."""
    from handcal.calibration.glove.apply import CalibrationApplier
    from handcal.calibration.redon.remap import remap_entry

    cal = first[2]
    rng = np.random.default_rng(1)
    maps = {s: (float(rng.uniform(-150, 150)), float(rng.uniform(0.85, 1.15)), float(rng.uniform(-3, 3)))
            for s in cal["sensors"]}
    new = copy.deepcopy(dict(cal))
    new["sensors"] = {s: remap_entry(e, maps, s) for s, e in cal["sensors"].items()}
    lo, hi = cal["sensors"][sensor]["raw_range"]
    old_counts = rng.uniform(lo, hi, (200, len(SENSORS_5DT14)))
    for j, s in enumerate(SENSORS_5DT14):          # every column inside its own range
        old_counts[:, j] = rng.uniform(*cal["sensors"][s]["raw_range"], 200)
    new_counts = np.column_stack([(old_counts[:, j] - maps[s][0]) / maps[s][1] for j, s in enumerate(SENSORS_5DT14)])
    a_old = CalibrationApplier(cal, SENSORS_5DT14).sensor_angles(old_counts)[0]
    a_new = CalibrationApplier(new, SENSORS_5DT14).sensor_angles(new_counts)[0]
    j = list(CalibrationApplier(cal, SENSORS_5DT14).flag_sensors).index(sensor)
    np.testing.assert_allclose(a_new[:, j], a_old[:, j] + maps[sensor][2], atol=1e-6)
    assert cal["sensors"][sensor]["model"]["type"] == new["sensors"][sensor]["model"]["type"]


# ---------------------------------------------------------------- known answers
def test_known_offset_recovered_and_usable(first, tmp_path):
    """Every offset moved by a known number of counts (gain, onset unchanged): each recovered within a few counts
    and its stated uncertainty, gains ~1, the verdict usable."""
    g = _glove()
    shift = np.linspace(-150, 150, len(SENSORS_5DT14))
    g.offset = g.offset + shift
    _redon_session(tmp_path / "r", g)
    est, _ = _fit(first[2], tmp_path / "r")
    for j, s in enumerate(SENSORS_5DT14):
        c = est.changes_[s]
        assert abs(c.offset_counts - shift[j]) <= max(8.0, 3 * c.offset_sd_counts), (s, c)
        assert abs(c.gain - 1.0) <= max(0.06, 3 * c.gain_sd), (s, c)
    assert est.verdict()["usable"], est.verdict()


def test_known_gain_recovered(first, tmp_path):
    """Two sensors' gains moved by a known factor: recovered within 3 of their stated sd (and within 6 %)."""
    g = _glove()
    known = {"index_far": 1.12, "middle_near": 0.9}
    for s, k in known.items():
        g.gain[SENSORS_5DT14.index(s)] *= k
    _redon_session(tmp_path / "r", g)
    est, _ = _fit(first[2], tmp_path / "r")
    for s, k in known.items():
        c = est.changes_[s]
        assert abs(c.gain - k) <= min(0.06, max(3 * c.gain_sd, 0.02)), (s, c)
    for s in SENSORS_5DT14:          # the others unchanged, within their stated uncertainty
        if s not in known:
            c = est.changes_[s]
            assert abs(c.gain - 1.0) <= 3 * c.gain_sd + 0.02, (s, c)


def test_far_off_donning_refused(first, tmp_path):
    """A donning where sensors slid off their joints: 'recalibrate with markers', naming a slipped sensor."""
    from handcal.devices.simulator.donning import redon_glove

    # the first far-off donning where a flexion sensor slid (a spread sensor whose angle barely moves in the
    # sessions cannot be told from an ordinary donning: its error stays as small as its range, docs/redon.md)
    g = next(g for g in (redon_glove(_glove(), d, beyond=True) for d in range(2, 40))
             if any(s.endswith(("_near", "_far")) for s in g.changes["slipped"]))
    _redon_session(tmp_path / "r", g)
    est, _ = _fit(first[2], tmp_path / "r")
    v = est.verdict()
    assert not v["usable"] and v["text"].startswith("recalibrate with markers")
    flagged = {s for s, c in est.changes_.items() if c.status != "ok"}
    assert flagged & set(g.changes["slipped"]), (flagged, g.changes["slipped"])


def test_redon_beats_rezero_on_the_new_donning(first, tmp_path):
    """Against the truth on the new donning's validation takes: re-donned closer than the offsets-only re-zero and
    far closer than the earlier calibration unchanged (a typical donning, gains moved a few %)."""
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    from redon import _groups, _validation_errors
    from handcal.calibration.output.calibration_file import validate_calibration
    from handcal.devices.simulator.donning import redon_glove

    g = redon_glove(_glove(), 2, beyond=False)
    _redon_session(tmp_path / "r", g)
    cal = first[2]
    est, takes = _fit(cal, tmp_path / "r")
    new = validate_calibration(json.loads(json.dumps(est.calibration(cal, source_file="c", session="s", trials=[]))))
    rz, _ = _fit(cal, tmp_path / "r", free=("offset",))
    zero = rz.calibration(cal, source_file="c", session="s", trials=[])
    fr = _groups(_validation_errors(new, tmp_path / "r"))
    fz = _groups(_validation_errors(zero, tmp_path / "r"))
    fu = _groups(_validation_errors(cal, tmp_path / "r"))
    # 2.59 deg on this short (duration 0.6) session once merged with the drift model, the closing static take
    # and flagged samples left out of the fits (under 2.5 on the branch before); full sessions in the
    # benchmark: 1.11-2.37 (docs/benchmarks.md)
    assert fr[0] < fz[0] and fr[0] < 3.0 and fu[0] > 2 * fr[0], (fr, fz, fu)
    assert est.verdict()["usable"]


def test_rezero_restores_the_static_pose(first, tmp_path):
    """Offsets only (the stream's re-zero): after every offset moved, the new static reads what the earlier one read."""
    from handcal.calibration.glove.apply import apply_calibration

    g = _glove()
    g.offset = g.offset + 120.0
    _redon_session(tmp_path / "r", g)
    cal = first[2]
    rz, takes = _fit(cal, tmp_path / "r", free=("offset",))
    zero = rz.calibration(cal, source_file="c", session="s", trials=["static"])
    static = next(gl for k, gl in takes if k == "static")
    before = cal["redon_anchors"]["poses"]["static"]["angles_deg"]
    tab0, _ = apply_calibration(cal, static)
    tab, _ = apply_calibration(zero, static)
    for _s, e in cal["sensors"].items():
        a = e["angle"]
        assert abs(np.median(tab.column(a)) - before[a]) < 1.0, a
    assert max(abs(np.median(tab0.column(e["angle"])) - before[e["angle"]]) for e in cal["sensors"].values()) > 3
    assert all(c.gain == 1.0 and c.onset_deg == 0.0 for c in rz.changes_.values())
    assert zero["redon"]["method"].startswith("offsets only")


def test_short_take_makes_verdict_fall(first, tmp_path):
    from handcal.devices.simulator.session import REDON_VALIDATION
    g = _glove()
    plan = (("static", "static", False, 5.0), ("flexion", "flexion", False, 4.0), ("abad", "abad", False, 10.0),
            ("thumb_circumduction", "thumb_circumduction", False, 12.0), ("fist", "fist", False, 4.0),
            ("grasp_cylinder", "grasp_cylinder", False, 4.0)) + REDON_VALIDATION
    _redon_session(tmp_path / "r", g, plan=plan)
    assert main(["redon", str(first[1]), str(tmp_path / "r"), "-o", str(tmp_path / "out")]) == 0
    out = json.loads((tmp_path / "out" / "calibration.json").read_text())
    assert not out["redon"]["verdict"]["usable"]
    assert any("flexion" in r and "too short" in r for r in out["redon"]["verdict"]["reasons"])


# ---------------------------------------------------------------- the command
@pytest.fixture()
def redon_folder(first, tmp_path):
    session = tmp_path / "d2"
    assert main(["simulate", str(session), "--seed", "4", "--donning", "2", "--glove-only"]) == 0
    return session


def test_cli_redon_writes_a_calibration_apply_reads(first, redon_folder, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["redon", str(first[1]), str(redon_folder), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "verdict:" in text
    cal = json.loads((out / "calibration.json").read_text())
    r = cal["redon"]
    assert set(r["sensors"]) == set(first[2]["sensors"]) and r["held_poses"] == ["fist", "grasp_cylinder"]
    assert r["from"]["file"] == str(first[1])
    report = (out / "report.html").read_text()
    assert "Verdict" in report and "<svg" in report
    assert main(["apply", str(out / "calibration.json"), str(redon_folder / "flexion_v1.glove.csv"),
                 "-o", str(tmp_path / "a.csv")]) == 0
    assert (tmp_path / "a.csv").stat().st_size > 1000


def test_cli_redon_carries_the_new_donnings_sensor_order(first, redon_folder, tmp_path):
    """The re-donning session's glove check found another order: the new calibration reads the glove in it."""
    a, b = list(first[2]["sensors"])[:2]
    _edit(redon_folder, lambda m: m["glove"].update(sensor_map={a: b, b: a}))
    out = tmp_path / "out"
    assert main(["redon", str(first[1]), str(redon_folder), "-o", str(out)]) == 0
    assert json.loads((out / "calibration.json").read_text())["glove"]["sensor_map"] == {a: b, b: a}
    _edit(redon_folder, lambda m: m["glove"].pop("sensor_map"))
    assert main(["redon", str(first[1]), str(redon_folder), "-o", str(tmp_path / "out2")]) == 0
    assert "sensor_map" not in json.loads((tmp_path / "out2" / "calibration.json").read_text())["glove"]


def _edit(folder: Path, fn):
    meta = json.loads((folder / "session.json").read_text())
    fn(meta)
    (folder / "session.json").write_text(json.dumps(meta))


@pytest.mark.parametrize("mutate, words", [
    (lambda m: m["subject"].update(id="OTHER"), "subject.id"),
    (lambda m: m["subject"].update(side="left"), "subject.side"),
    (lambda m: m["glove"].update(serial="SN-2"), "glove.serial"),
    (lambda m: m["glove"].update(sensors=m["glove"]["sensors"][:-1]), "glove.sensors"),
    (lambda m: m.update(trials=[t for t in m["trials"] if t["kind"] != "fist"]), "fist"),
    (lambda m: m.update(trials=[t for t in m["trials"] if t["kind"] != "static"]), "static"),
    (lambda m: m["trials"][1].update(glove="nope.glove.csv"), "nope.glove.csv"),
])
def test_cli_redon_bad_input(first, redon_folder, tmp_path, capsys, mutate, words):
    """Another subject, hand, glove serial or sensor set, a missing take or glove file: one line, exit 2, no output."""
    _edit(redon_folder, mutate)
    out = tmp_path / "out"
    assert main(["redon", str(first[1]), str(redon_folder), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and "Traceback" not in err[0], err
    assert not out.exists()


# ---------------------------------------------------------------- records and the simulator
def test_session_calibration_and_object_mm_round_trip(tmp_path):
    from handcal.core.errors import InputError
    from handcal.devices.files.session_io import load_session, save_session

    sim = _redon_session(tmp_path / "r", _glove())
    ses = load_session(sim.session_folder)
    assert ses.trial("grasp_cylinder").object_mm == 50.0
    import dataclasses
    save_session(tmp_path / "r", dataclasses.replace(ses, calibration="../d1.cal/calibration.json"))
    again = load_session(tmp_path / "r")
    assert again.calibration == "../d1.cal/calibration.json" and again.trial("grasp_cylinder").object_mm == 50.0
    for key, bad in (("calibration", 3), ("calibration", "")):
        _edit(tmp_path / "r", lambda m: m.update({key: bad}))  # noqa: B023  (called at once, in this iteration)
        with pytest.raises(InputError, match="calibration"):
            load_session(tmp_path / "r")
    _edit(tmp_path / "r", lambda m: (m.pop("calibration"), m["trials"][5].update(object_mm=-4)))
    with pytest.raises(InputError, match="object_mm"):
        load_session(tmp_path / "r")


def test_held_poses_repeat_within_a_few_degrees():
    from handcal.devices.simulator.held_poses import REPEAT_SD_DEG, held_pose_deg
    from handcal.devices.simulator.subject import VirtualSubject

    subj = VirtualSubject(3)
    reps = np.array([held_pose_deg(subj, "fist", np.random.default_rng(k)) for k in range(40)])
    sd = reps.std(axis=0)
    assert np.all(sd > 0.5 * REPEAT_SD_DEG) and np.all(sd < 1.5 * REPEAT_SD_DEG)
    assert np.all(np.abs(reps - reps.mean(axis=0)) <= 2.5 * REPEAT_SD_DEG + 1.0)     # clipped at 2.5 sd
    other = held_pose_deg(VirtualSubject(4), "fist", np.random.default_rng(0))
    assert np.abs(other - reps.mean(axis=0)).max() > 3.0          # each subject its own fist
    wide = held_pose_deg(subj, "grasp_cylinder", np.random.default_rng(0), object_mm=80.0)
    narrow = held_pose_deg(subj, "grasp_cylinder", np.random.default_rng(0), object_mm=30.0)
    assert wide[1] < narrow[1]                                     # a larger cylinder: the MCP closes less


def test_redon_glove_moves_within_its_ranges():
    from handcal.devices.simulator.donning import redon_glove

    g0 = _glove(7)
    moved = [redon_glove(g0, d, beyond=False) for d in range(2, 12)]
    ratios = np.array([g.changes["gain_ratio"] for g in moved])
    assert np.all((ratios > 0.85) & (ratios < 1.17)) and ratios.std() > 0.02
    assert all(not g.changes["slipped"] for g in moved)
    assert all(np.array_equal(g.theta0, g0.theta0) and g.lag_s == g0.lag_s for g in moved)
    far = redon_glove(g0, 2, beyond=True)
    assert 1 <= len(far.changes["slipped"]) <= 3


def test_calibration_without_anchors_is_re_zeroed_but_not_vouched_for(first, redon_folder, tmp_path):
    """A calibration made before `redon_anchors` existed: the static is taken as the zero, gains rest on the priors
    alone, so the angles are not determined well enough: the verdict says recalibrate, and why."""
    cal = json.loads(first[1].read_text())
    del cal["redon_anchors"]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(cal))
    assert main(["redon", str(old), str(redon_folder), "-o", str(tmp_path / "out")]) == 0
    out = json.loads((tmp_path / "out" / "calibration.json").read_text())
    v = out["redon"]["verdict"]
    assert not v["usable"] and any("known to" in r for r in v["reasons"]), v
    assert out["redon"]["held_poses"] == []


def test_cli_redon_empty_sensor_column(first, redon_folder, tmp_path, capsys):
    path = redon_folder / "fist.glove.csv"
    lines = path.read_text().splitlines()
    head = lines[0].split(",")
    j = head.index("index_far")
    rows = [",".join("" if k == j else v for k, v in enumerate(r.split(","))) for r in lines[1:]]
    path.write_text("\n".join([lines[0]] + rows) + "\n")
    code = main(["redon", str(first[1]), str(redon_folder), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "index_far" in err[0], err
    assert not (tmp_path / "out").exists()


def test_movement_not_made_fully_makes_the_verdict_fall(first, redon_folder, tmp_path):
    """The open/close take made at a third of its range: 'range not reached', the verdict falls."""
    path = redon_folder / "flexion.glove.csv"
    lines = path.read_text().splitlines()
    data = np.array([[float(v) for v in r.split(",")] for r in lines[1:]])
    rest = data[:20, 1:].mean(axis=0)
    data[:, 1:] = np.round(rest + 0.3 * (data[:, 1:] - rest))
    path.write_text("\n".join([lines[0]] + [",".join(f"{v:.4f}" if j == 0 else f"{v:.0f}" for j, v in enumerate(r))
                                            for r in data]) + "\n")
    assert main(["redon", str(first[1]), str(redon_folder), "-o", str(tmp_path / "out")]) == 0
    out = json.loads((tmp_path / "out" / "calibration.json").read_text())
    st = {s: c["status"] for s, c in out["redon"]["sensors"].items()}
    assert "range not reached" in st.values(), st
    assert not out["redon"]["verdict"]["usable"]
    assert any("flexion take reached" in r for r in out["redon"]["verdict"]["reasons"])
