"""Finger IK: FK -> IK round trips, the twin-branch rule, clamping, NaN handling."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from handcal.hand_model import HandModel, finger_ik, finger_marker
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.ik_finger import finger_links
from handcal.hand_model.sampling import personalised_model, random_finger_q

N = 10_000
TOL_DEG = 1e-6


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def _regular(model, finger, q):
    """Mask of poses outside the two documented singular neighbourhoods (docs/hand_model.md):
    |PIP - delta| < 1e-4 deg (marker distance stationary: float64 rounding of the marker alone costs
    ~1e-6 deg there) and, with a lateral marker offset dy, the azimuth twin that the documented rule
    (smaller |abad|) prefers over the truth (marker within ~|dy| of the MCP's z axis)."""
    g = model.fingers[finger]
    L1, _, delta = finger_links(g)
    ox, dy, oz = g.dip_marker_offset
    X = L1 * np.cos(q[:, 1]) + ox * np.cos(q[:, 1] + q[:, 2]) + oz * np.sin(q[:, 1] + q[:, 2])
    alt = _wrap(q[:, 0] + np.arctan2(dy, X) - np.arctan2(dy, -X))
    return (np.abs(q[:, 2] - delta) > np.deg2rad(1e-4)) & (np.abs(alt) > np.abs(q[:, 0]) + 1e-9)


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), hl=st.floats(150, 230), hb=st.floats(70, 105),
       side=st.sampled_from(["right", "left"]), personalise=st.booleans())
def test_fk_ik_round_trip_known_branch(seed, hl, hb, side, personalise):
    rng = np.random.default_rng(seed)
    model = personalised_model(rng, hl, hb, side) if personalise else HandModel.anthropometric(hl, hb, side)
    for f in FINGERS:
        q = random_finger_q(model, f, rng, N)
        _, _, delta = finger_links(model.fingers[f])
        res = finger_ik(model, f, finger_marker(model, f, q), branch=q[:, 2] >= delta)
        ok = _regular(model, f, q)
        assert ok.mean() > 0.97
        err = np.rad2deg(np.abs(res.q - q))[ok]
        assert err.max() < TOL_DEG, (f, err.max(axis=0))
        assert not res.clamped[ok].any()
        assert res.residual_mm[ok].max() < 1e-6


def test_default_model_has_the_twin_and_branches_pick_it():
    m = HandModel.anthropometric(204, 90)
    _, _, delta = finger_links(m.fingers["index"])
    assert np.rad2deg(delta) > 5            # h = 7 mm above a ~29 mm middle phalanx
    q = np.array([[0.1, 0.3, 0.5 * delta, 0.32 * 0.5 * delta]])
    mk = finger_marker(m, "index", q)
    lo = finger_ik(m, "index", mk, branch="lower").q
    up = finger_ik(m, "index", mk, branch="upper").q
    np.testing.assert_allclose(lo, q, atol=1e-12)
    assert abs(up[0, 2] - 1.5 * delta) < 1e-12
    np.testing.assert_allclose(finger_marker(m, "index", up), mk, atol=1e-9)   # same marker, other pose


def _open_close(n_pause=50, n_ramp=100, peak_deg=90.0):
    s = 0.5 - 0.5 * np.cos(np.linspace(0, np.pi, n_ramp))
    prof = np.concatenate([np.zeros(n_pause), s, np.ones(n_pause), s[::-1], np.zeros(n_pause), s, np.ones(n_pause)])
    pip = np.deg2rad(peak_deg) * prof
    return pip


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("finger", FINGERS)
def test_auto_branch_recovers_open_close(side, finger):
    m = HandModel.anthropometric(196, 88, side)
    pip = _open_close()
    q = np.column_stack([np.full_like(pip, np.deg2rad(5)), 0.4 * pip, pip, m.fingers[finger].coupling * pip])
    res = finger_ik(m, finger, finger_marker(m, finger, q), branch="auto")
    assert np.rad2deg(np.abs(res.q - q)).max() < TOL_DEG
    assert not res.clamped.any()


def test_auto_branch_fails_without_the_rule():
    """The test above can fail: a fixed branch gets one half of the trajectory wrong by degrees."""
    m = HandModel.anthropometric(196, 88)
    pip = _open_close()
    q = np.column_stack([np.zeros_like(pip), 0.4 * pip, pip, m.fingers["index"].coupling * pip])
    mk = finger_marker(m, "index", q)
    for b in ("upper", "lower"):
        assert np.rad2deg(np.abs(finger_ik(m, "index", mk, branch=b).q - q)).max() > 1.0


def test_auto_branch_small_flexion_stays_lower_and_gaps_split_runs():
    m = HandModel.anthropometric(204, 90)
    _, _, delta = finger_links(m.fingers["middle"])
    t = np.linspace(0, 1, 200)
    pip = 0.8 * delta * np.sin(np.pi * t) ** 2          # never reaches the singular pose
    big = np.deg2rad(80) * np.sin(np.pi * t) ** 2       # a full flexion after an occlusion gap
    pip_all = np.concatenate([pip, big])
    q = np.column_stack([np.zeros_like(pip_all), np.zeros_like(pip_all), pip_all, 0.36 * pip_all])
    mk = finger_marker(m, "middle", q)
    mk[195:205] = np.nan
    res = finger_ik(m, "middle", mk)
    ok = np.all(np.isfinite(mk), axis=1)
    assert np.all(np.isnan(res.q[~ok])) and not res.clamped[~ok].any()
    assert np.rad2deg(np.abs(res.q[ok] - q[ok])).max() < TOL_DEG


def test_unreachable_and_out_of_limit_targets_are_clamped_and_flagged():
    m = HandModel.anthropometric(204, 90)
    g = m.fingers["ring"]
    far = g.mcp + np.array([[300.0, 0, 0], [0, 0, -200.0], [60, 5, 0]])
    near = g.mcp + np.array([[1.0, 0.5, 0.0]])
    q_out = np.deg2rad([[35.0, 20.0, 30.0, 4.8], [0.0, -40.0, 10.0, 1.6], [0.0, 110.0, 10.0, 1.6]])
    targets = np.vstack([far, near, finger_marker(m, "ring", q_out)])
    res = finger_ik(m, "ring", targets)
    assert res.clamped.all()
    assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.residual_mm))
    lim = m.limits.finger
    assert np.all(res.q >= lim[:, 0] - 1e-12) and np.all(res.q <= lim[:, 1] + 1e-12)
    assert res.residual_mm[0] > 100
    np.testing.assert_allclose(res.q[4, 0], np.deg2rad(20.0))        # abad 35 -> limit 20


def test_nan_in_nan_out():
    m = HandModel.anthropometric(204, 90)
    mk = finger_marker(m, "index", np.zeros((3, 4)))
    mk[1, 2] = np.nan
    res = finger_ik(m, "index", mk)
    assert np.all(np.isnan(res.q[1])) and not res.clamped[1]
    assert np.all(np.isfinite(res.q[[0, 2]]))


def test_left_hand_ik_reads_like_the_right():
    r, l = HandModel.anthropometric(204, 90), HandModel.anthropometric(204, 90, "left")
    q = random_finger_q(r, "index", np.random.default_rng(3), 500)
    mk_l = finger_marker(l, "index", q)
    np.testing.assert_allclose(mk_l * [1, -1, 1], finger_marker(r, "index", q), atol=1e-12)
    np.testing.assert_allclose(finger_ik(l, "index", mk_l, branch=q[:, 2] >= finger_links(l.fingers["index"])[2]).q, q,
                               atol=1e-9)


def test_bad_input_shape_and_branch():
    m = HandModel.anthropometric(204, 90)
    with pytest.raises(ValueError):
        finger_ik(m, "index", np.zeros((4, 2)))
    with pytest.raises(ValueError):
        finger_ik(m, "index", np.zeros((4, 3)), branch="sideways")


# ---- the skin-aware DIP marker (rolls with roll x DIP, slides with DIP) and the 1-D solver

def _regular_skin(model, finger, q, roll, slide):
    """As `_regular`, for the skin-aware marker: |PIP - PIP*| > 1e-4 deg (r stationary in PIP) and not the
    azimuth twin of the lateral offset."""
    from handcal.hand_model.ik_finger import reach_curve

    g = model.fingers[finger]
    cur = reach_curve(model, finger, roll, slide)
    A, Z = cur.local(q[:, 2])
    X = g.lengths[0] * np.cos(q[:, 1]) + A * np.cos(q[:, 1] + q[:, 2]) + Z * np.sin(q[:, 1] + q[:, 2])
    dy = g.dip_marker_offset[1]
    alt = _wrap(q[:, 0] + np.arctan2(dy, X) - np.arctan2(dy, -X))
    return (np.abs(q[:, 2] - cur.p_star) > np.deg2rad(1e-4)) & (np.abs(alt) > np.abs(q[:, 0]) + 1e-9), cur


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), hl=st.floats(150, 230), hb=st.floats(70, 105),
       side=st.sampled_from(["right", "left"]), roll=st.floats(0.0, 0.8), slide=st.floats(-2.0, 3.0))
def test_fk_ik_round_trip_skin_marker(seed, hl, hb, side, roll, slide):
    rng = np.random.default_rng(seed)
    model = personalised_model(rng, hl, hb, side)
    for f in FINGERS:
        q = random_finger_q(model, f, rng, N)
        ok, cur = _regular_skin(model, f, q, roll, slide)
        mk = finger_marker(model, f, q, roll=roll, slide=slide)
        res = finger_ik(model, f, mk, branch=q[:, 2] >= cur.p_star, roll=roll, slide=slide)
        assert ok.mean() > 0.97
        err = np.rad2deg(np.abs(res.q - q))[ok]
        assert err.max() < TOL_DEG, (f, err.max(axis=0))
        assert not res.clamped[ok].any()
        assert res.residual_mm[ok].max() < 1e-6


def test_skin_marker_reduces_to_the_rigid_one_and_moves_with_dip():
    m = HandModel.anthropometric(204, 90)
    q = random_finger_q(m, "middle", np.random.default_rng(5), 2000)
    np.testing.assert_allclose(finger_marker(m, "middle", q, roll=0.0, slide=0.0), finger_marker(m, "middle", q))
    q0 = q.copy()
    q0[:, 3] = 0.0                                   # at DIP = 0 the skin-aware marker sits at the offset too
    np.testing.assert_allclose(finger_marker(m, "middle", q0, roll=0.5, slide=1.5), finger_marker(m, "middle", q0),
                               atol=1e-12)
    moved = np.linalg.norm(finger_marker(m, "middle", q, 0.5, 1.5) - finger_marker(m, "middle", q), axis=1)
    assert moved.max() > 1.0                         # about h * roll * DIP + slide * DIP: millimetres


def test_newton_solver_matches_the_closed_form_for_the_rigid_marker():
    m = personalised_model(np.random.default_rng(11), 190, 85)
    for f in FINGERS:
        q = random_finger_q(m, f, np.random.default_rng(12), 5000)
        mk = finger_marker(m, f, q)
        for br in ("upper", "lower"):
            a = finger_ik(m, f, mk, branch=br, solver="closed")
            b = finger_ik(m, f, mk, branch=br, solver="newton")
            np.testing.assert_array_equal(a.clamped, b.clamped)     # same unreachable frames, same clamped pose
            ok = np.abs(q[:, 2] - finger_links(m.fingers[f])[2]) > np.deg2rad(1e-4)
            assert np.rad2deg(np.abs(a.q - b.q))[ok].max() < 1e-6


@pytest.mark.parametrize("finger", FINGERS)
def test_auto_branch_with_the_skin_marker(finger):
    m = HandModel.anthropometric(196, 88)
    pip = _open_close()
    q = np.column_stack([np.full_like(pip, np.deg2rad(5)), 0.4 * pip, pip, m.fingers[finger].coupling * pip])
    mk = finger_marker(m, finger, q, roll=0.5, slide=1.0)
    res = finger_ik(m, finger, mk, roll=0.5, slide=1.0)
    assert np.rad2deg(np.abs(res.q - q)).max() < TOL_DEG
    # the rigid model on the same markers is degrees off: the marker model matters
    assert np.rad2deg(np.abs(finger_ik(m, finger, mk).q - q)).max() > 1.0


def test_skin_solver_clamps_nan_and_bad_options():
    m = HandModel.anthropometric(204, 90)
    g = m.fingers["index"]
    mk = np.vstack([g.mcp + [[300.0, 0, 0], [1.0, 0.5, 0.0]], [[np.nan, 0, 0]]])
    res = finger_ik(m, "index", mk, roll=0.5, slide=1.0)
    assert res.clamped[:2].all() and not res.clamped[2]
    assert np.all(np.isfinite(res.q[:2])) and np.all(np.isnan(res.q[2]))
    lim = m.limits.finger
    assert np.all(res.q[:2] >= lim[:, 0] - 1e-12) and np.all(res.q[:2] <= lim[:, 1] + 1e-12)
    with pytest.raises(ValueError):
        finger_ik(m, "index", mk, roll=0.5, solver="closed")
    with pytest.raises(ValueError):
        finger_ik(m, "index", mk, solver="bisect")
