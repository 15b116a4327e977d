"""Realistic variants of lab recordings, made from simulated sessions (truth known): joint-centre exports,
prefixed labels, plain CSV without times, m/cm units, a left hand, a finger without its DIP marker, a 1-s
fingertip gap, a marker never seen. Each checks the NaN/warning contract and, where truth exists, accuracy."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from handcal.calibration.angles.angle_table import AngleTable
from handcal.calibration.angles.session_angles import trial_angles
from handcal.app.cli.main import main
from handcal.devices.files.c3d_io import read_c3d, write_c3d
from handcal.devices.markers import MarkerData
from handcal.core.notices import Warnings
from handcal.devices.files.session_io import load_session
from handcal.devices.simulator import VirtualSubject, simulate_session

SCALE = 0.3


def _sim(root: Path, name: str, **kw) -> Path:
    folder = root / name
    side = kw.pop("side", "right")
    simulate_session(folder, seed=4, subject=VirtualSubject(4, side=side, nominal=True), duration_scale=SCALE, **kw)
    return folder


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return tmp_path_factory.mktemp("variants")


@pytest.fixture(scope="module")
def skin(root):
    return _sim(root, "skin")


@pytest.fixture(scope="module")
def skin_ref(skin):
    w = Warnings()
    return trial_angles(load_session(skin), "reference", warnings=w), w


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    truth = Path(str(src) + ".truth")
    if truth.is_dir() and not Path(str(dst) + ".truth").exists():
        shutil.copytree(truth, Path(str(dst) + ".truth"))
    return dst


def _rewrite(folder: Path, fn) -> None:
    """fn(MarkerData, trial name) -> MarkerData, on every trial's C3D."""
    meta = json.loads((folder / "session.json").read_text())
    for t in meta["trials"]:
        p = folder / t["markers"]
        write_c3d(p, fn(read_c3d(p), t["name"]))


def _edit_json(folder: Path, fn) -> None:
    meta = json.loads((folder / "session.json").read_text())
    fn(meta)
    (folder / "session.json").write_text(json.dumps(meta))


def _truth(folder: Path, trial: str) -> AngleTable:
    return AngleTable.read_csv(Path(str(folder) + ".truth") / f"{trial}.angles.csv")


def _rms(tables: dict, folder: Path, column: str, mask=None) -> float:
    errs = []
    for name, tab in tables.items():
        if name == "static":
            continue
        e = tab.column(column) - _truth(folder, name).column(column)
        errs.append(e[np.isfinite(e)])
    e = np.concatenate(errs)
    return float(np.sqrt(np.mean(e ** 2)))


def _lines(w: Warnings, *words) -> list[str]:
    return [n.message for n in w if n.kind == "warning" and all(x in n.message for x in words)]


# ----------------------------------------------------------------------------- joint centres
def _segment_angle(a, b):
    c = (a * b).sum(1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(c, -1, 1)))


@pytest.mark.parametrize("side", ["right", "left"])
def test_joint_centre_export_gives_the_chain_geometry(root, side):
    folder = _sim(root, f"jc_{side}", side=side, joint_centres=True)
    session = load_session(folder)
    assert session.tracker.markers_are == "joint_centres"
    w = Warnings()
    ref = trial_angles(session, "reference", warnings=w)
    from handcal.devices.files.session_io import load_trial_markers

    static = load_trial_markers(session, "static")
    chains = {"index": ("MCP2", "PIP2", "DIP2", "TIP2"), "ring": ("MCP4", "PIP4", "DIP4", "TIP4"),
              "thumb": ("CMC1", "MCP1", "IP1", "TIP1")}
    names = {"index": ("index_pip_fe", "index_dip_fe"), "ring": ("ring_pip_fe", "ring_dip_fe"),
             "thumb": ("thumb_mcp_fe", "thumb_ip_fe")}
    checked = 0
    for trial, digits in (("pip_dip_fe", ("index", "ring")), ("flexion", tuple(chains)),
                          ("thumb_mcp_ip_fe", ("thumb",))):
        m = load_trial_markers(session, trial)
        for d in digits:
            labs = chains[d]
            p = [m.get(lab) for lab in labs]
            s = [static.get(lab) for lab in labs]
            for k, col in enumerate(names[d]):
                # the angle between successive segment vectors (frame-free), relative to the static pose
                own = _segment_angle(p[k + 1] - p[k], p[k + 2] - p[k + 1])
                own -= np.nanmedian(_segment_angle(s[k + 1] - s[k], s[k + 2] - s[k + 1]))
                est = ref[trial].column(col)
                bent = np.isfinite(own) & np.isfinite(est) & (own > 10)      # away from the straight joint
                diff = est[bent] - own[bent]
                if bent.sum() < 50:
                    continue
                checked += 1
                # equal up to the zero: an unsigned angle near straight (the static pose) is biased by the
                # points' noise (about 0.5 deg at 0.1 mm), the reference's in-plane zero is not
                assert diff.std() < 0.15 and np.abs(diff - diff.mean()).max() < 0.6, (side, trial, col)
                assert abs(diff.mean()) < 0.7, (side, trial, col)
    assert checked >= 8
    # against the simulator's truth: well under a degree in every column of the chain
    for col in ("index_mcp_fe", "index_pip_fe", "index_dip_fe", "little_pip_fe", "thumb_cmc_fe", "thumb_mcp_fe",
                "thumb_ip_fe", "middle_mcp_abad"):
        assert _rms(ref, folder, col) < 0.9, (side, col)
    assert not _lines(w, "range") and not _lines(w, "faster than a hand")
    ik = trial_angles(session, "ik")
    assert np.isfinite(ik["flexion"].values).mean() > 0.95


def test_joint_centres_are_detected_and_a_wrong_statement_is_said(root):
    folder = _copy(_sim(root, "jc_detect", joint_centres=True), root / "jc_unstated")
    _edit_json(folder, lambda m: m["tracker"].pop("markers_are"))
    w = Warnings()
    ref = trial_angles(load_session(folder), "reference", warnings=w)
    said = _lines(w, "look like joint centres", "treated as joint centres")
    assert len(said) == 1 and "mm" in said[0]
    assert _rms(ref, folder, "index_pip_fe") < 0.9
    _edit_json(folder, lambda m: m["tracker"].update(markers_are="skin"))
    w = Warnings()
    trial_angles(load_session(folder), "reference", warnings=w)
    assert _lines(w, "says tracker.markers_are skin", "joint centres")


def test_skin_markers_stated_as_joint_centres_are_said(root, skin):
    folder = _copy(skin, root / "skin_as_jc")
    _edit_json(folder, lambda m: m["tracker"].update(markers_are="joint_centres"))
    w = Warnings()
    trial_angles(load_session(folder), "reference", warnings=w)
    assert _lines(w, "says tracker.markers_are joint_centres", "skin markers")


# ----------------------------------------------------------------------------- labels, CSV, units
def test_prefixed_labels_give_the_same_angles_and_the_mapping_is_reported(root, skin, capsys):
    folder = _copy(skin, root / "prefixed")
    _rewrite(folder, lambda m, _: MarkerData(tuple(f"Sub01:{lab}" for lab in m.labels), m.points, m.rate_hz))
    assert main(["angles", str(folder), "--method", "reference", "--trial", "flexion"]) == 0
    err = capsys.readouterr().err
    assert "handcal: note:" in err and "CAP <- Sub01:CAP" in err
    assert main(["angles", str(skin), "--method", "reference", "--trial", "flexion",
                 "-o", str(root / "skin.ref")]) == 0
    a = AngleTable.read_csv(Path(str(folder) + ".angles-reference") / "flexion.csv")
    b = AngleTable.read_csv(root / "skin.ref" / "flexion.csv")
    np.testing.assert_allclose(a.values, b.values, equal_nan=True)


@pytest.mark.parametrize("units", ["mm", "cm", "m"])
def test_plain_csv_without_times_in_any_unit(root, skin, skin_ref, units):
    from handcal.devices.files.marker_csv import write_marker_csv
    from handcal.core.units import UNIT_TO_MM

    folder = _copy(skin, root / f"csv_{units}")
    meta = json.loads((folder / "session.json").read_text())
    for t in meta["trials"]:
        m = read_c3d(folder / t["markers"])
        (folder / t["markers"]).unlink()
        t["markers"] = t["markers"].replace(".c3d", ".csv")
        write_marker_csv(folder / t["markers"], m, time_column=False, decimals=7, unit_scale=UNIT_TO_MM[units])
    if units != "mm":
        (folder / "session.json").write_text(json.dumps(meta))
        # units not stated: the markers are 10 or 1000 times too small for the hand, an error naming the fix
        assert main(["angles", str(folder), "--method", "reference"]) == 2
    meta["tracker"]["units"] = units
    (folder / "session.json").write_text(json.dumps(meta))
    w = Warnings()
    got = trial_angles(load_session(folder), "reference", warnings=w, trials=["static", "flexion"])
    want = skin_ref[0]["flexion"]
    np.testing.assert_allclose(got["flexion"].values, want.values, atol=0.02, equal_nan=True)


def test_units_error_names_the_setting(root, skin, capsys):
    from handcal.devices.files.marker_csv import write_marker_csv

    folder = _copy(skin, root / "csv_m_unstated")
    meta = json.loads((folder / "session.json").read_text())
    for t in meta["trials"]:
        m = read_c3d(folder / t["markers"])
        (folder / t["markers"]).unlink()
        t["markers"] = t["markers"].replace(".c3d", ".csv")
        write_marker_csv(folder / t["markers"], m, time_column=False, decimals=7, unit_scale=1000.0)
    (folder / "session.json").write_text(json.dumps(meta))
    capsys.readouterr()
    assert main(["angles", str(folder), "--method", "reference"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "static.csv" in err[0] and "tracker.units: m" in err[0]


# ----------------------------------------------------------------------------- side
def test_a_left_hand_declared_left_is_as_accurate_and_declared_right_is_refused(root, skin_ref, skin, capsys):
    folder = _sim(root, "left", side="left")
    ref = trial_angles(load_session(folder), "reference")
    for col in ("index_pip_fe", "ring_mcp_fe", "thumb_ip_fe"):
        est, true = ref["flexion"].column(col), _truth(folder, "flexion").column(col)
        ok = np.isfinite(est)
        assert np.corrcoef(est[ok], true[ok])[0, 1] > 0.98, col
        assert _rms(ref, folder, col) < 1.5 * _rms(skin_ref[0], skin, col) + 0.5, col
    _edit_json(folder, lambda m: m["subject"].update(side="right"))
    capsys.readouterr()
    assert main(["angles", str(folder), "--method", "reference"]) == 2
    err = capsys.readouterr().err
    assert "subject.side" in err and "left hand" in err


# ----------------------------------------------------------------------------- missing markers
def test_a_finger_without_dip_marker_keeps_its_mcp_angles_only(root, skin, skin_ref):
    folder = _copy(skin, root / "no_dip2")
    _rewrite(folder, lambda m, _: m.subset([lab for lab in m.labels if lab != "DIP2"]))
    session = load_session(folder)
    for method in ("reference", "ik"):
        w = Warnings()
        tabs = trial_angles(session, method, warnings=w)
        gone = ("index_pip_fe", "index_dip_fe") if method == "reference" else \
            ("index_mcp_abad", "index_mcp_fe", "index_pip_fe", "index_dip_fe")
        for t in tabs.values():
            for col in gone:
                assert np.isnan(t.column(col)).all(), (method, col)
        said = _lines(w, "DIP2 not in the file", "NaN in every trial")
        assert len(said) >= 1 and all(c in " ".join(said) for c in gone), (method, said)
        if method == "reference":
            # MCP angles from the PIP marker: finite, close to the truth; the other fingers untouched
            for col in ("index_mcp_fe", "index_mcp_abad"):
                assert np.isfinite(tabs["flexion"].column(col)).mean() > 0.95
                assert _rms(tabs, folder, col) < 4.0, col
            for col in ("middle_pip_fe", "ring_dip_fe", "thumb_ip_fe"):
                a, b = tabs["flexion"].column(col), skin_ref[0]["flexion"].column(col)
                assert (np.isnan(a) == np.isnan(b)).all()
                assert np.nanmax(np.abs(a - b)) < 0.05, col     # solved together with the others: tolerance only


def test_a_one_second_fingertip_gap_is_nan_in_the_gap_and_said(root, skin, skin_ref):
    folder = _copy(skin, root / "tip_gap")
    rate = 60.0
    k0, k1 = 150, 210                                   # 1.0 s in the flexion trial, while the hand moves

    def gap(m, name):
        if name != "flexion":
            return m
        pts = m.points.copy()
        pts[k0:k1, m.index("TIP2")] = np.nan
        return m.with_points(pts)
    _rewrite(folder, gap)
    w = Warnings()
    tabs = trial_angles(load_session(folder), "reference", warnings=w)
    t = tabs["flexion"]
    dip = t.column("index_dip_fe")
    assert np.isnan(dip[k0:k1]).all()
    truth = _truth(folder, "flexion")
    pip_err = t.column("index_pip_fe")[k0:k1] - truth.column("index_pip_fe")[k0:k1]
    assert np.isfinite(pip_err).mean() > 0.9 and np.sqrt(np.nanmean(pip_err ** 2)) < 6.0
    said = _lines(w, "flexion", "index_dip_fe", "TIP2", "fill limit")
    assert len(said) == 1 and ("1.0 s" in said[0] or "1.1 s" in said[0]), said
    assert t.filled is not None and not t.filled[k0:k1, t.columns.index("index_dip_fe")].any()
    # outside the gap the DIP error is what it was without it
    out = np.r_[0:k0 - 20, k1 + 20:t.n_frames]
    e_new = dip[out] - truth.column("index_dip_fe")[out]
    e_old = skin_ref[0]["flexion"].column("index_dip_fe")[out] - truth.column("index_dip_fe")[out]
    assert np.sqrt(np.nanmean(e_new ** 2)) < np.sqrt(np.nanmean(e_old ** 2)) + 0.5
    assert rate == load_session(folder).tracker.rate_hz


def test_a_marker_never_seen_leaves_its_angles_nan_and_says_so(root, skin):
    folder = _copy(skin, root / "never_dip3")

    def hide(m, _):
        pts = m.points.copy()
        pts[:, m.index("DIP3")] = np.nan
        return m.with_points(pts)
    _rewrite(folder, hide)
    w = Warnings()
    tabs = trial_angles(load_session(folder), "reference", warnings=w)
    for t in tabs.values():
        assert np.isnan(t.column("middle_pip_fe")).all() and np.isnan(t.column("middle_dip_fe")).all()
        assert np.isfinite(t.column("middle_mcp_fe")).mean() > 0.9
    said = _lines(w, "middle_pip_fe", "DIP3 never seen")
    assert len(said) == 1 and "every trial" in said[0]


def test_window_cuts_a_static_pose_out_of_a_longer_take(root, skin, skin_ref):
    """The static pose as a window of a longer take: a file holding a movement, then the static pose."""
    folder = _copy(skin, root / "window")
    st, fl = read_c3d(folder / "static.c3d"), read_c3d(folder / "flexion.c3d")
    both = MarkerData(fl.labels, np.concatenate([fl.points, st.points]), fl.rate_hz)
    write_c3d(folder / "long.c3d", both)
    start = fl.n_frames / fl.rate_hz
    _edit_json(folder, lambda m: m["trials"][0].update(markers="long.c3d",
                                                       window_s=[start, start + st.n_frames / st.rate_hz]))
    got = trial_angles(load_session(folder), "reference", trials=["static", "flexion"])
    np.testing.assert_allclose(got["flexion"].values, skin_ref[0]["flexion"].values, atol=1e-6, equal_nan=True)
    assert got["static"].n_frames == st.n_frames
