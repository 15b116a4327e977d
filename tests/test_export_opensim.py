"""`handcal export --opensim`: the personalised model loads in OpenSim, moves as handcal's kinematic model
does, names its coordinates and markers as the spec does, and OpenSim's IK on the exported markers of a
simulated session agrees with the simulator's truth and with handcal's own angles. Bad input: exit 2,
nothing written."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from handcal.calibration.angles.angle_table import AngleTable
from handcal.app.cli.main import main
from handcal.hand_model.angles import ANGLE_COLUMNS, RELATIVE_ABAD
from handcal.hand_model.marker_labels import SPEC_LABELS
from helpers_opensim import angle_rms, opensim_ik, require_opensim

FINGER_COLUMNS = [c for c in ANGLE_COLUMNS if not c.startswith("thumb") and c not in RELATIVE_ABAD]
THUMB_COLUMNS = [c for c in ANGLE_COLUMNS if c.startswith("thumb")]
IK_WINDOW_S = (0.0, 4.0)          # the first 4 s of the validation flexion: the fingers from open to ~100 deg PIP


def _export(root: Path, side: str) -> dict:
    session, cal, ik = root / "session", root / "cal", root / "ik"
    assert main(["simulate", str(session), "--seed", "3", "--nominal", "--side", side]) == 0
    assert main(["process", str(session), "-o", str(cal)]) == 0
    assert main(["angles", str(session), "--method", "ik", "-o", str(ik), "--trial", "flexion_v1"]) == 0
    out = root / "osim"
    assert main(["export", str(cal / "calibration.json"), "--opensim", str(out), "--session", str(session),
                 "--angles", str(ik / "flexion_v1.csv")]) == 0
    return {"root": root, "session": session, "cal": cal / "calibration.json", "ik": ik / "flexion_v1.csv",
            "out": out, "truth": Path(str(session) + ".truth")}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """A simulated session (the benchmarks' nominal subject), its calibration, handcal's IK angles of the
    validation flexion, and the export of all three."""
    return _export(tmp_path_factory.mktemp("opensim"), "right")


@pytest.fixture(scope="module")
def exported_left(tmp_path_factory):
    """The same subject's left hand (the lab's markers of a left hand; the model mirrored)."""
    return _export(tmp_path_factory.mktemp("opensim_left"), "left")


def test_files_and_names(exported):
    out = exported["out"]
    meta = json.loads((exported["session"] / "session.json").read_text())
    trials = {t["name"] for t in meta["trials"] if t.get("markers")}
    assert {p.name for p in out.iterdir()} == {"SIM003.osim", "flexion_v1.mot"} | {f"{t}.trc" for t in trials}
    from handcal.devices.files.session_io import load_session, load_trial_markers
    from handcal.devices.files.trc import read_trc

    s = load_session(exported["session"])
    trc = read_trc(out / "flexion_v1.trc")
    src = load_trial_markers(s, s.trial("flexion_v1"))
    assert trc.labels == SPEC_LABELS
    np.testing.assert_allclose(trc.points, src.subset(SPEC_LABELS).points, atol=1e-4, equal_nan=True)
    mot = (out / "flexion_v1.mot").read_text().splitlines()
    end = mot.index("endheader")
    assert "inDegrees=yes" in mot[:end]
    cols = mot[end + 1].split("\t")
    assert cols[0] == "time" and cols[1:] == [c for c in ANGLE_COLUMNS if c not in RELATIVE_ABAD]
    ik = AngleTable.read_csv(exported["ik"])
    first = np.array([float(v) for v in mot[end + 2].split("\t")])
    np.testing.assert_allclose(first[1:], ik.values[0, [ik.columns.index(c) for c in cols[1:]]], atol=1e-4)


def test_model_loads_names_and_zero_pose(exported):
    osim = require_opensim()
    model = osim.Model(str(exported["out"] / "SIM003.osim"))
    state = model.initSystem()
    coords = {model.getCoordinateSet().get(i).getName() for i in range(model.getCoordinateSet().getSize())}
    for c in ANGLE_COLUMNS:
        assert (c in coords) == (c not in RELATIVE_ABAD), c
    rot = model.getCoordinateSet().get("index_pip_fe")
    assert rot.getMotionType() == 1                             # rotational: radians
    assert abs(rot.getRangeMax() - np.deg2rad(110.0)) < 1e-6
    markers = model.getMarkerSet()
    assert sorted(markers.get(i).getName() for i in range(markers.getSize())) == sorted(SPEC_LABELS)
    # the default pose is the static pose where the session's static trial had the hand: the model's markers
    # sit on the static trial's markers (within the skin's drift over the take)
    from handcal.devices.files.trc import read_trc

    static = read_trc(exported["out"] / "static.trc")
    model.realizePosition(state)
    gap = [np.linalg.norm(markers.get(lab).getLocationInGround(state).to_numpy() * 1000
                          - np.nanmedian(static.get(lab), axis=0)) for lab in SPEC_LABELS]
    assert max(gap) < 4.0, dict(zip(SPEC_LABELS, np.round(gap, 2)))
    bodies = {model.getBodySet().get(i).getName() for i in range(model.getBodySet().getSize())}
    assert {"hand", "index_proximal", "index_middle", "index_distal", "thumb_metacarpal", "thumb_distal"} <= bodies


@pytest.mark.parametrize("side", ["right", "left"])
def test_osim_joints_move_as_handcal_model(exported, tmp_path, side):
    """With the straight-chain centres and rigid markers the .osim's joint centres follow handcal.hand_model.fk exactly
    at any coordinates (axes, their order and the left-hand mirror)."""
    osim = require_opensim()
    from handcal.calibration.output.calibration_file import load_calibration
    from handcal.calibration.output.opensim_model import SEGMENTS, osim_spec, osim_xml
    from handcal.hand_model import HandModel
    from handcal.hand_model.fk import finger_fk, thumb_fk

    cal = load_calibration(exported["cal"])
    hm = HandModel.from_dict(cal["hand_model"]).with_side(side)
    spec = osim_spec(hm, cal["static_markers"]["positions"], "fk", dip_coupled=False)
    path = tmp_path / "fk.osim"
    path.write_text(osim_xml(spec))
    model = osim.Model(str(path))
    state = model.initSystem()
    cs = model.getCoordinateSet()
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(4):
        qf = {f: rng.uniform([-0.3, -0.2, 0.0, 0.0], [0.3, 1.4, 1.7, 1.3]) for f in SEGMENTS if f != "thumb"}
        qt = rng.uniform(-0.4, 0.8, 5)
        for f, q in qf.items():
            for name, v in zip(("mcp_abad", "mcp_fe", "pip_fe", "dip_fe"), q):
                cs.get(f"{f}_{name}").setValue(state, float(v), False)
        for name, v in zip(("thumb_cmc_fe", "thumb_cmc_abad", "thumb_cmc_opposition", "thumb_mcp_fe",
                            "thumb_ip_fe"), qt):
            cs.get(name).setValue(state, float(v), False)
        model.realizePosition(state)
        expected = {**{f: finger_fk(hm, f, q[None])[0][0] for f, q in qf.items()}, "thumb": thumb_fk(hm, qt[None])[0][0]}
        for digit, joints in expected.items():
            for k, body in enumerate(SEGMENTS[digit]):
                p = model.getBodySet().get(body).getPositionInGround(state).to_numpy() * 1000
                worst = max(worst, float(np.abs(p - joints[k]).max()))
    assert worst < 1e-6


@pytest.mark.parametrize("side", ["right", "left"])
def test_opensim_ik_agrees_with_truth_and_handcal(request, tmp_path, side):
    require_opensim()
    exported = request.getfixturevalue("exported" if side == "right" else "exported_left")
    t, ang = opensim_ik(exported["out"] / "SIM003.osim", exported["out"] / "flexion_v1.trc", tmp_path, *IK_WINDOW_S)
    assert t.size > 200
    truth = AngleTable.read_csv(exported["truth"] / "flexion_v1.angles.csv")
    handcal = AngleTable.read_csv(exported["ik"])
    fingers = angle_rms(ang, t, truth, FINGER_COLUMNS)
    thumb = angle_rms(ang, t, truth, THUMB_COLUMNS)
    vs_handcal = angle_rms(ang, t, handcal, FINGER_COLUMNS + THUMB_COLUMNS)
    print(f"OpenSim IK - truth: fingers {fingers:.2f} deg, thumb {thumb:.2f} deg; - handcal IK {vs_handcal:.2f} deg")
    assert fingers <= 2.0
    assert thumb <= 2.5
    assert vs_handcal <= 3.5
    # the figures fall when the model is wrong: the same IK with the nail markers placed 6 mm distal and 6 mm
    # dorsal of where the subject's sat gives clearly worse fingers
    broken = _shift_markers(exported["out"] / "SIM003.osim", tmp_path / "broken.osim", ("TIP2", "TIP3", "TIP4", "TIP5"),
                            (0.006, 0.0, 0.006))
    t2, ang2 = opensim_ik(broken, exported["out"] / "flexion_v1.trc", tmp_path / "b", *IK_WINDOW_S)
    worse = angle_rms(ang2, t2, truth, FINGER_COLUMNS)
    print(f"  with the nail markers off: fingers {worse:.2f} deg")
    assert worse > fingers + 0.5


def _shift_markers(src: Path, dst: Path, labels, delta) -> Path:
    import xml.etree.ElementTree as ET

    tree = ET.parse(src)
    for m in tree.getroot().iter("Marker"):
        if m.get("name") in labels:
            loc = m.find("location")
            loc.text = " ".join(str(float(a) + d) for a, d in zip(loc.text.split(), delta))
    tree.write(dst)
    return dst


def test_export_without_session(exported, tmp_path, capsys):
    """The model alone (default pose at the origin) and the simulator's truth angles as a motion file."""
    out = tmp_path / "out"
    assert main(["export", str(exported["cal"]), "--opensim", str(out), "--angles",
                 str(exported["truth"] / "flexion_v1.angles.csv")]) == 0
    assert {p.name for p in out.iterdir()} == {"SIM003.osim", "flexion_v1.angles.mot"}
    import xml.etree.ElementTree as ET

    coords = {c.get("name"): c for c in ET.parse(out / "SIM003.osim").getroot().iter("Coordinate")}
    assert all(float(coords[n].find("default_value").text) == 0.0 for n in ("hand_rx", "hand_tx", "index_pip_fe"))
    assert "note:" in capsys.readouterr().err                  # the relative ab-ad columns left out, said


@pytest.mark.parametrize("case", ["old_file", "other_subject", "not_angles"])
def test_bad_input_exit_2_nothing_written(exported, tmp_path, capsys, case):
    cal = json.loads(exported["cal"].read_text())
    args = ["export", str(exported["cal"]), "--opensim", str(tmp_path / "out")]
    if case == "old_file":
        cal.pop("static_markers")
        old = tmp_path / "old.json"
        old.write_text(json.dumps(cal))
        args[1], words = str(old), "static_markers"
    elif case == "other_subject":
        import shutil

        other = tmp_path / "other"
        shutil.copytree(exported["session"], other)
        meta = json.loads((other / "session.json").read_text())
        meta["subject"]["id"] = "S99"
        (other / "session.json").write_text(json.dumps(meta))
        args += ["--session", str(other)]
        words = "S99"
    else:
        bad = tmp_path / "x.csv"
        bad.write_text("time_s,foo\n0,1\n")
        args += ["--angles", str(bad)]
        words = "x.csv"
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
