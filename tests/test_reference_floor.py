"""The oracle of benchmarks/reference_floor.py: exact without drift, so its floor is the drift's alone."""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from reference_floor import _thumb_zero, oracle_angles  # noqa: E402

from handcal.devices.simulator import kinematics as kin  # noqa: E402
from handcal.devices.simulator.movements import Movement  # noqa: E402
from handcal.devices.simulator.subject import VirtualSubject  # noqa: E402
from handcal.devices.simulator.tracker_model import frame_times  # noqa: E402
from handcal.hand_model.angles import ANGLE_COLUMNS  # noqa: E402


def _trial(drift: bool, kind: str = "pip_dip_fe"):
    subject = VirtualSubject(4, nominal=True)
    t = frame_times(6.0)
    q = Movement(kind, 6.0, 11, subject).angles(t)
    hand = kin.markers_hand(subject, q, 30.0 + t if drift else None)
    start = q + np.random.default_rng(0).normal(0.0, 0.05, q.shape)  # the oracle must converge, not echo q
    return subject, q, start, hand


def test_oracle_recovers_the_angles_without_drift():
    subject, q, start, hand = _trial(drift=False)
    est = _solve(subject, start, hand)
    err = np.degrees(np.abs(est[:, :16] - q[:, :16]))
    assert err.max() < 0.01


def test_drift_leaves_an_error_the_oracle_cannot_remove():
    subject, q, start, hand = _trial(drift=True)
    est = _solve(subject, start, hand)
    dip = [4 * i + 3 for i in range(4)]
    rms = np.degrees(np.sqrt(np.mean((est[:, dip] - q[:, dip]) ** 2)))
    assert 0.5 < rms < 8.0


def _solve(subject, start, hand):
    return oracle_angles(subject, start, hand, iterations=8)


def test_oracle_recovers_the_thumb_without_drift():
    subject, q, start, hand = _trial(drift=False, kind="thumb_circumduction")
    est = _solve(subject, start, hand)
    thumb = [kin.THUMB0 + j for j in range(5)]
    assert np.degrees(np.abs(q[:, thumb]).max(axis=0)).min() > 1.0     # the CMC moves: not a trivial answer
    assert np.degrees(np.abs(est[:, thumb] - q[:, thumb])).max() < 0.01


def test_thumb_zero_averages_the_resting_epochs_only():
    """Known answer: static MCP/IP at 2/1 deg, an abad take resting at 4/3 deg (zero 3/2), an mcp_fe take whose
    thumb flexes 30 deg (left out); the metacarpal 1 deg further along the CMC's azimuth in the abad take
    (zero 0.5 deg, b 0), and circling in the mcp_fe take (left out)."""
    subject = VirtualSubject(4, nominal=True)
    n = 60
    q_static = np.zeros((n, kin.N_DOF))
    q_rest = np.zeros((n, kin.N_DOF))
    q_rest[:, kin.THUMB0] = np.radians(1.0)
    q_move = np.zeros((n, kin.N_DOF))
    q_move[:, kin.THUMB0] = np.radians(10.0 * np.sin(np.linspace(0, 6, n)))
    est = [np.zeros((n, len(ANGLE_COLUMNS))) for _ in range(3)]
    i_m, i_i = ANGLE_COLUMNS.index("thumb_mcp_fe"), ANGLE_COLUMNS.index("thumb_ip_fe")
    est[0][:, [i_m, i_i]] = [2.0, 1.0]
    est[1][:, [i_m, i_i]] = [4.0, 3.0]
    est[2][:, i_m] = 30.0 * np.sin(np.linspace(0, 6, n))
    z = _thumb_zero(subject, est, [q_static, q_rest, q_move], [("static", False), ("abad", False), ("mcp_fe", False)])
    assert abs(z["thumb_mcp_fe"] - 3.0) < 1e-9 and abs(z["thumb_ip_fe"] - 2.0) < 1e-9
    assert abs(z["thumb_cmc_fe"] - 0.5) < 1e-3 and abs(z["thumb_cmc_abad"]) < 1e-3
