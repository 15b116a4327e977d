"""The drift-robust finger estimator (handcal.calibration.angles.ik_robust): chain MAP by scans, tables, synthetic series."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from handcal.calibration.angles.ik_robust import FingerPrior, PipTables, estimate_finger, two_state_map
from handcal.hand_model import HandModel, finger_ik, finger_marker
from handcal.hand_model.ik_finger import reach_curve


def _viterbi(u, pr):
    n = len(u)
    V, bp = u[0].copy(), np.zeros((n, 2), int)
    for k in range(1, n):
        c = V[:, None] + pr[k - 1]
        bp[k] = np.argmin(c, 0)
        V = c.min(0) + u[k]
    s = np.zeros(n, int)
    s[-1] = np.argmin(V)
    for k in range(n - 1, 0, -1):
        s[k - 1] = bp[k, s[k]]
    return s


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 300))
def test_two_state_map_equals_viterbi(seed, n):
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(n, 2)) * rng.uniform(0.1, 5)
    pr = rng.uniform(0, 5, size=(max(n - 1, 0), 2, 2))
    np.testing.assert_array_equal(two_state_map(u, pr), _viterbi(u, pr))


def test_tables_respect_the_branches():
    m = HandModel.anthropometric(190, 85)
    cur = reach_curve(m, "index", 0.5, 1.0)
    tab = PipTables(cur, 0.6, np.deg2rad(3))
    r = np.linspace(cur.r_ext - 5, cur.r_max + 1, 200)
    out, resp = tab.lookup(r, 0.5)
    assert np.all(out["lower"][0] <= cur.p_star + 1e-9) and np.all(out["upper"][0] >= cur.p_star - 1e-9)
    assert np.all((resp >= 0) & (resp <= 1))
    assert resp[np.argmin(np.abs(r - cur.r_ext + 4))] < 0.01        # far below the extended reach: flexed


def _series(m, finger, rng, noise_mm, drift_mm):
    """Open-close with holds (extended, 25 deg, 90 deg), 60 Hz, the skin-aware marker plus noise and a
    slow offset along the finger."""
    seg = lambda a, b, n: a + (b - a) * (0.5 - 0.5 * np.cos(np.linspace(0, np.pi, n)))
    pip = np.deg2rad(np.concatenate([np.zeros(120), seg(0, 90, 40), np.full(60, 90), seg(90, 25, 40),
                                     np.full(90, 25), seg(25, 0, 30), np.zeros(120), seg(0, 60, 30), seg(60, 0, 30),
                                     np.zeros(60)]))
    n = pip.size
    q = np.column_stack([np.full(n, 0.05), 0.5 * pip, pip, m.fingers[finger].coupling * pip])
    mk = finger_marker(m, finger, q, roll=0.5, slide=1.0)
    mk = mk + rng.normal(0, noise_mm, mk.shape)
    mk[:, 0] += drift_mm * np.sin(np.linspace(0, 2 * np.pi, n))
    return q, mk


@pytest.mark.parametrize("finger", ["index", "little"])
def test_estimator_beats_least_squares_under_drift(finger):
    m = HandModel.anthropometric(190, 85)
    q, mk = _series(m, finger, np.random.default_rng(4), 0.1, 0.5)
    est, info = estimate_finger(m, finger, mk, 0.5, 1.0)
    err = np.rad2deg(est - q)
    ls = np.rad2deg(finger_ik(m, finger, mk, roll=0.5, slide=1.0).q - q)
    rms = lambda e: float(np.sqrt(np.mean(e ** 2)))
    ext = q[:, 2] == 0
    flexed = q[:, 2] > np.deg2rad(80)
    assert rms(err[ext, 2]) < 4.0 and rms(err[ext, 1]) < 2.0, (rms(err[ext, 2]), rms(err[ext, 1]))
    assert rms(err[flexed, 2]) < 1.5 and rms(err[:, 0]) < 1.0
    # least squares of the same marker model is sqrt-amplified near extension: 30-45 deg RMS there
    assert rms(err[:, 2]) < 0.4 * rms(ls[:, 2]) and rms(err[ext, 2]) < 0.15 * rms(ls[ext, 2])
    assert 0.05 < info["spike_weight"] < 0.999
    # known limit (docstring of handcal.calibration.angles.ik_robust): a posture HELD inside the twin zone on the flexed
    # side (here 25 deg) is read as its extended twin; it is not asserted either way


def test_estimator_nan_frames_and_no_prior_shrinkage_when_flexed():
    m = HandModel.anthropometric(190, 85)
    q, mk = _series(m, "middle", np.random.default_rng(1), 0.0, 0.0)
    mk[50:60] = np.nan
    est, _ = estimate_finger(m, "middle", mk, 0.5, 1.0)
    assert np.isnan(est[50:60]).all() and np.isfinite(est[np.isfinite(mk[:, 0])]).all()
    flexed = q[:, 2] > np.deg2rad(50)                    # well conditioned: the prior does not pull
    assert np.rad2deg(np.abs(est[flexed, 2] - q[flexed, 2])).max() < 1.0


def _hand_flexion(m, finger, rng, mcp_ratio):
    """Open-close cycles with holds extended, at PIP 30 deg (inside the twin zone, flexed side) and at 95 deg;
    MCP = mcp_ratio x PIP (a whole-hand flexion), skin-aware marker, 0.1 mm noise, 0.5 mm slow drift."""
    seg = lambda a, b, n: a + (b - a) * (0.5 - 0.5 * np.cos(np.linspace(0, np.pi, n)))
    cyc = [np.zeros(90), seg(0, 30, 40), np.full(60, 30), seg(30, 95, 40), np.full(40, 95), seg(95, 0, 60)]
    pip = np.deg2rad(np.concatenate(cyc * 4))
    n = pip.size
    q = np.column_stack([np.full(n, 0.05), mcp_ratio * pip, pip, m.fingers[finger].coupling * pip])
    mk = finger_marker(m, finger, q, roll=0.5, slide=1.0) + rng.normal(0, 0.1, (n, 3))
    mk[:, 0] += 0.5 * np.sin(np.linspace(0, 3 * np.pi, n))
    return q, mk


@pytest.mark.parametrize("finger", ["index", "little"])
def test_mcp_priors_read_a_held_flexed_pip_in_the_twin_zone(finger):
    """The trial's own MCP/PIP coordination and the MCP of its extended frames tell a PIP held at 30 deg from its
    extended twin (which needs a larger MCP); without them (the former estimator) it is read as the twin."""
    m = HandModel.anthropometric(190, 85)
    q, mk = _hand_flexion(m, finger, np.random.default_rng(3), 0.8)
    new, _ = estimate_finger(m, finger, mk, 0.5, 1.0)
    old, _ = estimate_finger(m, finger, mk, 0.5, 1.0, prior=FingerPrior(mcp_prior=False, coord_prior=False))
    rms = lambda e: float(np.sqrt(np.mean(np.rad2deg(e) ** 2)))
    zone = np.abs(q[:, 2] - np.deg2rad(30)) < np.deg2rad(1)
    ext = q[:, 2] == 0
    assert rms(new[zone, 2] - q[zone, 2]) < 5.0 < 15.0 < rms(old[zone, 2] - q[zone, 2])
    assert rms(new[ext, 2] - q[ext, 2]) < 4.0 and rms(new[:, 2] - q[:, 2]) < 4.0
    assert rms(new[:, 1] - q[:, 1]) < 2.0


def test_mcp_priors_leave_an_mcp_only_flexion_alone():
    """MCP flexed with PIP held extended (no coordination to learn, the peak's MCP spread is wide): PIP stays
    at the extended reading."""
    m = HandModel.anthropometric(190, 85)
    q, mk = _hand_flexion(m, "middle", np.random.default_rng(5), 0.8)
    q[:, 1], q[:, 2:] = 0.85 * q[:, 2], 0.0             # MCP up to 81 deg, PIP/DIP held extended
    mk = finger_marker(m, "middle", q, roll=0.5, slide=1.0) + np.random.default_rng(6).normal(0, 0.1, q[:, :3].shape)
    new, _ = estimate_finger(m, "middle", mk, 0.5, 1.0)
    old, _ = estimate_finger(m, "middle", mk, 0.5, 1.0, prior=FingerPrior(mcp_prior=False, coord_prior=False))
    rms = lambda e: float(np.sqrt(np.mean(np.rad2deg(e) ** 2)))
    assert rms(new[:, 2] - q[:, 2]) < 3.0 and rms(new[:, 2] - q[:, 2]) < rms(old[:, 2] - q[:, 2]) + 0.5
