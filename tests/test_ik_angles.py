"""IK angles from the personalised model on a simulated session (the paper's reduced marker set)."""
import numpy as np
import pytest

from handcal.calibration.angles.angle_table import AngleTable
from handcal.calibration.angles.session_angles import trial_angles
from handcal.calibration.personalised.personalise import personalise
from handcal.hand_model.angles import ANGLE_COLUMNS
from handcal.hand_model.digits import FINGERS


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    from handcal.devices.simulator import simulate_session
    from handcal.devices.files.session_io import load_session

    folder = tmp_path_factory.mktemp("h3ik") / "S"
    res = simulate_session(folder, seed=1, duration_scale=0.5, occlusion=0.02, validation_repeats=1)
    session = load_session(folder)
    return session, res.truth_folder, personalise(session)


def test_ik_angles_against_truth(sim):
    session, truth, pm = sim
    tabs = trial_angles(session, "ik", trials=["flexion_v1", "abad_v1"], personalised=pm)
    assert set(tabs) == {"flexion_v1", "abad_v1"}
    rms = {}
    for name, tab in tabs.items():
        assert tab.columns == ANGLE_COLUMNS
        t = AngleTable.read_csv(truth / f"{name}.angles.csv")
        for c in tab.columns:
            rms[(name, c)] = float(np.sqrt(np.nanmean((tab.column(c) - t.column(c)) ** 2)))
    print("IK RMS (deg):", {f"{n}:{c}": round(v, 1) for (n, c), v in rms.items()})
    # the spread of the extended fingers is what the IK gets best; f-e from one marker above the DIP is
    # ill-conditioned near full extension (the marker's reach is stationary there), so it is far worse
    assert max(rms[("abad_v1", f"{f}_mcp_abad")] for f in FINGERS) < 3.0
    assert np.median([rms[("flexion_v1", f"{f}_mcp_fe")] for f in FINGERS]) < 8.0
    assert np.median([rms[("flexion_v1", f"{f}_pip_fe")] for f in FINGERS]) < 20.0


def test_ik_digit_without_marker_is_nan(sim):
    session, _, pm = sim
    from handcal.calibration.angles.ik_angles import ik_static, ik_trial
    from handcal.devices.files.session_io import load_trial_markers

    st = load_trial_markers(session, session.trial("static"))
    m = load_trial_markers(session, session.trial("abad_v1"))
    tab = ik_trial(m.subset([lab for lab in m.labels if lab not in ("DIP3", "TIP1")]), pm, ik_static(st, pm))
    assert np.isnan(tab.column("middle_pip_fe")).all() and np.isnan(tab.column("index_middle_abad")).all()
    assert np.isnan(tab.column("thumb_ip_fe")).all()
    assert np.isfinite(tab.column("ring_mcp_abad")).mean() > 0.9
    assert tab.filled_fraction.shape == (len(ANGLE_COLUMNS),)


def _finger_rms(session, truth, pm, finger_method):
    from handcal.calibration.angles.ik_angles import ik_static, ik_trial
    from handcal.devices.gapfill import fill_gaps
    from handcal.devices.files.session_io import load_trial_markers

    zero = ik_static(fill_gaps(load_trial_markers(session, session.trial("static"))), pm)
    d = []
    for tr in session.trials:
        if tr.kind == "static" or not tr.markers:
            continue
        tab = ik_trial(fill_gaps(load_trial_markers(session, tr)), pm, zero, finger_method=finger_method)
        t = AngleTable.read_csv(truth / f"{tr.name}.angles.csv")
        for c in tab.columns:
            if c.split("_")[0] in FINGERS:
                e = tab.column(c) - np.interp(tab.time_s, t.time_s, t.column(c))
                d.append(e[np.isfinite(e)])
    return float(np.sqrt(np.mean(np.concatenate(d) ** 2)))


def test_robust_finger_ik_rms_over_the_session(sim):
    """Every finger column of every non-static trial (seed 1, half-length trials): the drift-robust
    estimator measured 3.8 deg RMS here (the closed-form IK with the residual branch rule: 6.6 deg)."""
    session, truth, pm = sim
    robust = _finger_rms(session, truth, pm, "robust")
    closed = _finger_rms(session, truth, pm, "closed")
    print(f"IK finger RMS: robust {robust:.2f} deg, closed {closed:.2f} deg")
    assert robust < 4.3
    assert robust < 0.7 * closed


def test_unknown_finger_method_is_rejected(sim):
    session, _, pm = sim
    from handcal.calibration.angles.ik_angles import ik_trial
    from handcal.devices.files.session_io import load_trial_markers

    with pytest.raises(ValueError):
        ik_trial(load_trial_markers(session, session.trial("abad_v1")), pm, {"finger": {}, "thumb": np.zeros(5)},
                 finger_method="magic")
