"""Inverse kinematics on a joint-centre export (`tracker.markers_are: joint_centres`) whose static pose holds the
fingers bent, as a commercial hand model's calibration pose may: the straight finger then lies more than the IK's
15-deg extension limit below the static pose, r(PIP) of the DIP point had one branch only and `PipTables` failed
("zero-size array to reduction operation maximum"). Truth from the simulator's own geometry."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from handcal.calibration.angles.angle_table import AngleTable
from handcal.calibration.angles.session_angles import trial_angles
from handcal.app.cli.main import main
from handcal.devices.files.c3d_io import write_c3d
from handcal.devices.markers import MarkerData
from handcal.devices.files.session_io import load_session
from handcal.devices.simulator import VirtualSubject, simulate_session
from handcal.devices.simulator import kinematics as kin
from handcal.devices.simulator.movements import Movement
from handcal.devices.simulator.session import joint_centre_points
from handcal.devices.simulator.tracker_model import RATE_HZ, frame_times, sample_markers
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.marker_labels import SPEC_LABELS

SEED = 4
BENT_PIP_DEG = {"index": 24.0, "middle": 27.0, "ring": 30.0, "little": 26.0}     # a relaxed hand's PIP
BENT_DIP_DEG = {f: 0.5 * v for f, v in BENT_PIP_DEG.items()}


def _bent_static(folder: Path) -> dict:
    """Replace the session's static take by one with the fingers bent (PIP, DIP above); -> the static's true
    angles {column: deg} (its median over the take), every angle is measured from."""
    subject = VirtualSubject(SEED, nominal=True)
    move = Movement("static", 4.0, 991, subject)
    t = frame_times(4.0)
    q = move.angles(t)
    for i, f in enumerate(FINGERS):
        q[:, 4 * i + 2] += np.deg2rad(BENT_PIP_DEG[f])
        q[:, 4 * i + 3] += np.deg2rad(BENT_DIP_DEG[f])
    R, p = move.pose(t)
    lab = kin.to_lab(joint_centre_points(subject, q), R, p)
    pts, _ = sample_markers(lab, np.random.default_rng(17), 0.0, labels=SPEC_LABELS)
    write_c3d(folder / "static.c3d", MarkerData(SPEC_LABELS, pts, RATE_HZ, source="static.c3d"))
    from handcal.hand_model.angles import ANGLE_COLUMNS

    return dict(zip(ANGLE_COLUMNS, np.median(kin.spec_angles(q), axis=0)))


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    root = tmp_path_factory.mktemp("ik_jc")
    out = {}
    for name, bent in (("straight", False), ("bent", True)):
        folder = root / name
        simulate_session(folder, seed=SEED, subject=VirtualSubject(SEED, nominal=True), duration_scale=0.3,
                         joint_centres=True)
        out[name] = (folder, _bent_static(folder) if bent else None)
    return out


def _truth(folder: Path, trial: str) -> AngleTable:
    return AngleTable.read_csv(Path(str(folder) + ".truth") / f"{trial}.angles.csv")


def _errors(tables, folder, zero, column, trials=("flexion", "pip_dip_fe", "mcp_fe")):
    """IK - truth relative to the static (deg), pooled, and the truth relative to the static."""
    err, rel = [], []
    for trial in trials:
        truth = _truth(folder, trial).column(column) - ((zero or {}).get(column, 0.0))
        err.append(tables[trial].column(column) - truth)
        rel.append(truth)
    return np.concatenate(err), np.concatenate(rel)


def _rms(e):
    e = e[np.isfinite(e)]
    return float(np.sqrt(np.mean(e ** 2)))


def test_ik_on_a_bent_joint_centre_static_does_not_fail_and_gives_the_geometry(sessions, tmp_path, capsys):
    folder, zero = sessions["bent"]
    assert main(["angles", str(folder), "--method", "ik", "-o", str(tmp_path / "ik")]) == 0
    assert "internal error" not in capsys.readouterr().err
    session = load_session(folder)
    ik = trial_angles(session, "ik")
    straight_folder, _ = sessions["straight"]
    ik_straight = trial_angles(load_session(straight_folder), "ik")
    for f in FINGERS:
        for joint in ("pip", "mcp"):
            col = f"{f}_{joint}_fe"
            e, rel = _errors(ik, folder, zero, col)
            assert np.isfinite(e).mean() > 0.95, col
            # measured (2-core VM): PIP 3.3-4.0, MCP 1.4-1.6 deg RMS; with a straight static 1.5-2.8 and 0.7-1.1;
            # before the fix (limits and peak at the static pose, MCP centre anthropometric) PIP 8-19 deg
            e0, _ = _errors(ik_straight, straight_folder, None, col)
            limit = {"pip": 5.0, "mcp": 2.0}[joint]
            assert _rms(e) < limit and _rms(e0) < limit, (col, _rms(e), _rms(e0))
        # the open hand is more extended than the bent static by about its bend: those frames are not clipped
        e, rel = _errors(ik, folder, zero, f"{f}_pip_fe")
        open_hand = rel < -0.6 * BENT_PIP_DEG[f]
        assert open_hand.sum() > 50, f
        assert _rms(e[open_hand]) < 5.5, (f, _rms(e[open_hand]))


def test_the_bent_static_is_said_and_the_reference_stays_exact(sessions):
    from handcal.calibration.personalised.personalise import personalise

    folder, zero = sessions["bent"]
    session = load_session(folder)
    pers = personalise(session, markers_are="joint_centres")
    assert any("static pose: the fingers are bent" in n for n in pers.notes)
    lim = np.rad2deg(pers.model.limits.finger)
    assert lim[2, 0] < -15.0 - max(BENT_PIP_DEG.values()) + 3.0          # PIP extension limit moved down
    ref = trial_angles(session, "reference")
    for f in FINGERS:
        e, _ = _errors(ref, folder, zero, f"{f}_pip_fe")
        assert _rms(e) < 1.0, f


def test_a_branch_that_does_not_exist_has_no_evidence():
    """PipTables on a curve whose largest distance sits at the lower PIP limit: the lower branch is empty."""
    from handcal.calibration.angles.ik_robust import PipTables

    class Curve:                        # r(PIP) falling over the whole range: its maximum at the limit
        lo, hi, p_star = 0.0, 1.5, 0.0

        @staticmethod
        def f(p):
            return (70.0 - 10.0 * np.asarray(p)) ** 2
    tab = PipTables(Curve(), 0.5, 0.05)
    assert np.all(tab.log_ev[("lower", "slab")] == -np.inf) and np.all(tab.log_ev[("lower", "spike")] == -np.inf)
    assert np.isfinite(tab.log_ev[("upper", "slab")]).any()
    parts, resp = tab.lookup(np.array([65.0, 60.0]), 0.5)
    # a distance of 60 mm is PIP 1.0 rad on the only branch
    assert abs(parts["upper"][0][1] - 1.0) < 0.05
