"""The oracle of benchmarks/reference_floor.py: exact without drift, so its floor is the drift's alone."""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from reference_floor import oracle_angles  # noqa: E402

from handcal.devices.simulator import kinematics as kin  # noqa: E402
from handcal.devices.simulator.movements import Movement  # noqa: E402
from handcal.devices.simulator.subject import VirtualSubject  # noqa: E402
from handcal.devices.simulator.tracker_model import frame_times  # noqa: E402


def _trial(drift: bool):
    subject = VirtualSubject(4, nominal=True)
    t = frame_times(6.0)
    q = Movement("pip_dip_fe", 6.0, 11, subject).angles(t)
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
