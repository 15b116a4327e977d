"""The simulator's skin and tracker levels: nominal is what the simulator always gave; noisy draws tracker
noise 0.1-0.3 mm, a slide across each joint that follows its angle, and slow independent drift 0.5-1.5 mm."""
import numpy as np
import pytest

from handcal.devices.simulator.glove_model import GloveModel
from handcal.devices.simulator.kinematics import N_DOF, dof, markers_hand
from handcal.devices.simulator.session import simulate_trial
from handcal.devices.simulator.skin_model import SkinMotion
from handcal.devices.simulator.subject import VirtualSubject
from handcal.hand_model.marker_labels import DORSUM_LABELS, SPEC_LABELS


def test_nominal_is_the_simulator_as_it_was():
    s, g = VirtualSubject(3, nominal=True), GloveModel(3, 3)
    a = simulate_trial(s, g, "flexion", 4.0, 1, np.random.default_rng(1), 0.02)
    b = simulate_trial(s, g, "flexion", 4.0, 1, np.random.default_rng(1), 0.02, skin=SkinMotion("nominal", 3))
    assert np.array_equal(a.markers.points, b.markers.points, equal_nan=True)


def test_noisy_level_draws_over_the_stated_ranges():
    skins = [SkinMotion("noisy", seed) for seed in range(40)]
    noise = np.array([k.noise_mm for k in skins])
    assert 0.1 <= noise.min() and noise.max() <= 0.3 and noise.max() - noise.min() > 0.1
    slide = np.concatenate([k.slide_mm for k in skins])
    assert 0.5 <= slide.min() and slide.max() <= 1.5
    digit = ~np.isin(np.array(SPEC_LABELS), DORSUM_LABELS)
    drift = np.concatenate([k.drift_rms_mm[digit] for k in skins])
    assert 0.5 <= drift.min() and drift.max() <= 1.5


def test_the_slide_follows_the_joint_angle_along_the_next_segment():
    s = VirtualSubject(1, nominal=True)
    skin = SkinMotion("noisy", 1)
    q = np.zeros((50, N_DOF))
    q[:, dof("index_pip")] = np.linspace(0, np.pi / 2, 50)
    base = markers_hand(s, q)
    t = np.zeros(50)                                  # one instant: the drift is the same in every row
    moved = skin.apply(base, q, t) - skin.apply(base, np.zeros_like(q), t)
    k = SPEC_LABELS.index("PIP2")
    amp = dict(zip([j[0] for j in skin.joints], skin.slide_mm))[k]
    along = base[:, SPEC_LABELS.index("DIP2")] - base[:, k]
    along /= np.linalg.norm(along, axis=1, keepdims=True)
    assert np.allclose((moved[:, k] * along).sum(1), amp * q[:, dof("index_pip")] / (np.pi / 2), atol=1e-9)
    others = [i for i in range(len(SPEC_LABELS)) if i != k]
    assert np.abs(moved[:, others]).max() < 1e-9      # only the marker over the bending joint


def test_the_drift_is_slow_and_independent():
    skin = SkinMotion("noisy", 2)
    t = np.arange(0, 600, 0.5)
    d = skin.drift(t)                                 # (N, 21, 3)
    rms = np.sqrt((d ** 2).sum(-1).mean(0))
    assert np.allclose(rms, skin.drift_rms_mm, rtol=0.35)
    c = np.corrcoef(d[:, :, 0].T)
    assert np.abs(c[np.triu_indices(len(SPEC_LABELS), 1)]).mean() < 0.3
    assert np.abs(np.diff(d, axis=0)).max() < 1.0     # under 2 mm/s: slow beside any finger movement


def test_unknown_level_is_refused():
    with pytest.raises(ValueError):
        SkinMotion("extreme", 0)
