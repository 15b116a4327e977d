"""IK angles from the personalised model on a simulated session (the paper's reduced marker set)."""
import numpy as np
import pytest

from calibration.angle_table import AngleTable
from calibration.angles import trial_angles
from calibration.personalise import personalise
from hand_model.angles import ANGLE_COLUMNS, FINGERS


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    from devices.simulator import simulate_session
    from devices.session_io import load_session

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
    from calibration.ik_angles import ik_static, ik_trial
    from devices.session_io import load_trial_markers

    st = load_trial_markers(session, session.trial("static"))
    m = load_trial_markers(session, session.trial("abad_v1"))
    tab = ik_trial(m.subset([lab for lab in m.labels if lab not in ("DIP3", "TIP1")]), pm, ik_static(st, pm))
    assert np.isnan(tab.column("middle_pip_fe")).all() and np.isnan(tab.column("index_middle_abad")).all()
    assert np.isnan(tab.column("thumb_ip_fe")).all()
    assert np.isfinite(tab.column("ring_mcp_abad")).mean() > 0.9
    assert tab.filled_fraction.shape == (len(ANGLE_COLUMNS),)
