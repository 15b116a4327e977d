"""Marker-chain angles for the quality gate: close enough to the truth to judge a take."""
import csv

import numpy as np
import pytest

from handcal.calibration.angles.marker_angles import marker_chain_angles
from handcal.calibration.checks.trial_quality import check_trial
from handcal.devices.files.session_io import load_session, load_trial_markers
from handcal.devices.simulator import simulate_session


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    folder = tmp_path_factory.mktemp("chain") / "s"
    simulate_session(folder, seed=2, duration_scale=0.4, validation_repeats=0)
    return load_session(folder), folder.with_name("s.truth")


def _truth(truth_dir, name, column, t):
    rows = list(csv.reader(open(truth_dir / f"{name}.angles.csv")))
    data = np.array(rows[1:], float)
    return np.interp(t, data[:, 0], data[:, rows[0].index(column)])


@pytest.mark.parametrize("trial,column,tol", [("mcp_fe", "index_mcp_fe", 4.0), ("flexion", "middle_mcp_fe", 4.0),
                                              ("abad", "index_mcp_abad", 3.0), ("pip_dip_fe", "ring_pip_fe", 12.0)])
def test_chain_angles_track_the_truth(sim, trial, column, tol):
    session, truth = sim
    static = load_trial_markers(session, "static")
    m = load_trial_markers(session, trial)
    tab = marker_chain_angles(static, m, session.subject.hand_length_mm)
    err = tab.column(column) - _truth(truth, trial, column, tab.time_s)
    assert np.sqrt(np.nanmean(err ** 2)) < tol


def test_gate_passes_kept_protocol_and_refuses_a_wrong_movement(sim):
    session, _ = sim
    static = load_trial_markers(session, "static")
    for t in session.trials:
        m = load_trial_markers(session, t)
        report = check_trial(t.kind, m, marker_chain_angles(static, m))
        assert report.ok, (t.name, report.messages)
    flexion = load_trial_markers(session, "flexion")      # PIP bends: not an mcp_fe take
    report = check_trial("mcp_fe", flexion, marker_chain_angles(static, flexion))
    assert not report.ok and any("PIP" in msg for msg in report.messages)
