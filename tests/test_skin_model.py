"""The simulator's skin and tracker levels: nominal is what the simulator always gave; noisy draws tracker
noise 0.1-0.3 mm, a slide across each joint that follows its angle, and slow independent drift 0.5-1.5 mm drawn in
each marker's own frame (it turns with the segment beneath; the dorsum's stays in the hand frame)."""
import numpy as np
import pytest

from handcal.devices.simulator.glove_model import GloveModel
from handcal.devices.simulator.kinematics import N_DOF, dof, joint_centres, marker_frames, markers_hand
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
    t = np.zeros(50)
    skin.drift = None                                 # the slide alone (the drift turns with q)
    moved = skin.apply(base, q, t, s) - skin.apply(base, np.zeros_like(q), t, s)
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


def test_with_the_hand_still_the_drift_is_as_large_as_drawn():
    s = VirtualSubject(4, nominal=True)
    skin = SkinMotion("noisy", 4)
    t = np.arange(0, 300, 0.5)
    q = np.zeros((t.size, N_DOF))
    d, local = skin.drift_hand(s, q, t), skin.drift(t)
    assert np.allclose(np.linalg.norm(d, axis=-1), np.linalg.norm(local, axis=-1), atol=1e-12)
    dorsum = np.isin(np.array(SPEC_LABELS), DORSUM_LABELS)
    assert np.array_equal(d[:, dorsum], local[:, dorsum])          # over the metacarpals: the hand frame
    still = skin.apply(markers_hand(s, q), q, t, s) - markers_hand(s, q)
    assert np.allclose(still, d, atol=1e-12)                        # q = 0: no slide, the drift alone
    assert SkinMotion("nominal", 4).drift_hand(s, q, t) is None


def test_the_drift_turns_with_the_flexed_segment():
    """A drift along the segment's long axis (local x) shows along the flexed segment in the hand frame."""
    s = VirtualSubject(5, nominal=True)
    skin = SkinMotion("noisy", 5)
    q = np.zeros((2, N_DOF))
    q[1, dof("index_pip")] = np.pi / 2                              # frame 1: index PIP flexed 90 deg
    skin.drift = lambda t: np.broadcast_to([1.0, 0.0, 0.0], (np.size(t), len(SPEC_LABELS), 3))
    d = skin.drift_hand(s, q, np.zeros(2))
    c = joint_centres(s, q)["index"]                                # MCP, PIP, DIP, TIP centres
    distal = (c[:, 3] - c[:, 2]) / np.linalg.norm(c[:, 3] - c[:, 2], axis=1, keepdims=True)
    middle = (c[:, 2] - c[:, 1]) / np.linalg.norm(c[:, 2] - c[:, 1], axis=1, keepdims=True)
    tip, dip = SPEC_LABELS.index("TIP2"), SPEC_LABELS.index("DIP2")
    assert np.allclose(d[:, tip], distal, atol=1e-12)               # the nail marker: along the distal phalanx
    assert distal[1, 0] < 0.2 and distal[1, 2] < -0.95              # ... which points palmar once flexed
    # the DIP marker (the skin over the DIP joint, rolled by its fraction of the small rest DIP angle)
    cos = (d[:, dip] * middle).sum(1)
    assert np.all(np.degrees(np.arccos(np.clip(cos, -1, 1))) < 3.0)
    assert d[1, dip, 0] < 0.2 and d[1, dip, 2] < -0.95              # not the hand's x any more
    # the PIP marker (the skin over the flexing joint) turns by its roll fraction of the PIP angle
    proximal = (c[1, 1] - c[1, 0]) / np.linalg.norm(c[1, 1] - c[1, 0])
    pip = SPEC_LABELS.index("PIP2")
    turned = np.degrees(np.arccos(np.clip(d[1, pip] @ proximal, -1, 1)))
    expected = s.markers["PIP2"].beta * (90.0 + np.degrees(s.fingers["index"]["pip0"]))
    assert abs(turned - expected) < 1e-6
    # the flexion moved the drift of the index's markers beyond the PIP only; the other fingers' and the dorsum's stay
    moved = np.abs(d[1] - d[0]).max(-1) > 1e-9
    assert set(np.array(SPEC_LABELS)[moved]) == {"PIP2", "DIP2", "TIP2"}
    assert np.allclose(marker_frames(s, q)[:, dorsum_index()], np.eye(3))


def dorsum_index():
    return [SPEC_LABELS.index(lab) for lab in DORSUM_LABELS]


def test_unknown_level_is_refused():
    with pytest.raises(ValueError):
        SkinMotion("extreme", 0)
