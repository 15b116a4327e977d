"""Thumb IK: FK -> IK round trips with automatic candidate selection, configurations, clamping."""
import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

from handcal.hand_model import HandModel, thumb_fk, thumb_ik, thumb_markers
from handcal.hand_model.sampling import personalised_model, random_thumb_q

N = 10_000
TOL_DEG = 1e-6
SINGULAR_MCP_DEG = 1e-3   # |m| below this: the two triangle candidates coincide (documented)


def _ik(model, q, **kw):
    mk = thumb_markers(model, q)
    return thumb_ik(model, mk["MCP1"], mk["IP1"], mk["TIP1"], **kw)


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), hl=st.floats(150, 230), hb=st.floats(70, 105),
       side=st.sampled_from(["right", "left"]), personalise=st.booleans())
def test_fk_ik_round_trip_automatic_selection(seed, hl, hb, side, personalise):
    rng = np.random.default_rng(seed)
    model = personalised_model(rng, hl, hb, side) if personalise else HandModel.anthropometric(hl, hb, side)
    q = random_thumb_q(model, rng, N)                      # configurations I, II, IV
    res = _ik(model, q)
    ok = np.abs(q[:, 3]) > np.deg2rad(SINGULAR_MCP_DEG)
    err = np.rad2deg(np.abs(res.q - q))[ok]
    assert err.max() < TOL_DEG, err.max(axis=0)
    assert not res.clamped[ok].any()
    assert res.residual_mm[ok].max() < 1e-6


def test_all_natural_configurations_occur_and_are_recovered():
    m = HandModel.anthropometric(204, 90)
    q = np.deg2rad([[10, 20, 5, 30, 40],     # I
                    [10, 20, 5, -8, -10],    # II
                    [10, 20, 5, 30, -10],    # IV
                    [0, 0, 0, 1, 0]])
    np.testing.assert_allclose(_ik(m, q).q, q, atol=1e-10)


def test_configuration_three_is_rejected_unless_asked():
    m = HandModel.anthropometric(204, 90)
    q = np.deg2rad([[10, 20, 5, -8, 30]])    # III: MCP hyperextended, IP flexed
    res = _ik(m, q)
    assert res.q[0, 3] > 0                   # the natural twin was chosen instead
    assert res.residual_mm[0] > 1.0          # ... and it does not fit MCP1
    np.testing.assert_allclose(_ik(m, q, reject_unnatural=False).q, q, atol=1e-10)


def test_zero_pose_and_markers_lie_in_the_hinge_plane():
    m = HandModel.anthropometric(204, 90)
    rng = np.random.default_rng(0)
    q = random_thumb_q(m, rng, 200)
    joints, R = thumb_fk(m, q)
    w = R[:, 0, :, 1]                        # hinge axis
    mk = thumb_markers(m, q)
    for k in ("MCP1", "IP1", "TIP1"):
        np.testing.assert_allclose(np.einsum("ni,ni->n", mk[k] - joints[:, 0], w), 0, atol=1e-9)
    np.testing.assert_allclose(np.einsum("nki,ni->nk", joints - joints[:, :1], w), 0, atol=1e-9)


def test_out_of_limit_and_unreachable_are_clamped_and_flagged():
    m = HandModel.anthropometric(204, 90)
    q_out = np.deg2rad([[10, -12, 5, 20, 20],     # abducted beyond the static pose (b < 0)
                        [60, 20, 5, 20, 20],      # CMC flexion beyond 50
                        [10, 20, 5, 20, 95]])     # IP beyond 80
    mk = thumb_markers(m, q_out)
    far = {k: v.copy() for k, v in mk.items()}
    far["IP1"][0] += [60, 0, 0]
    far["TIP1"][0] += [60, 0, 0]
    lim = m.limits.thumb
    for markers in (mk, far):
        res = thumb_ik(m, markers["MCP1"], markers["IP1"], markers["TIP1"])
        assert res.clamped.all()
        assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.residual_mm))
        assert np.all(res.q >= lim[:, 0] - 1e-12) and np.all(res.q <= lim[:, 1] + 1e-12)


def test_nan_in_nan_out_and_shapes():
    m = HandModel.anthropometric(204, 90)
    mk = thumb_markers(m, np.zeros((3, 5)))
    mk["TIP1"][1] = np.nan
    res = thumb_ik(m, mk["MCP1"], mk["IP1"], mk["TIP1"])
    assert np.all(np.isnan(res.q[1])) and not res.clamped[1]
    np.testing.assert_allclose(res.q[[0, 2]], 0, atol=1e-9)
    with pytest.raises(ValueError):
        thumb_ik(m, mk["MCP1"], mk["IP1"][:2], mk["TIP1"])


# ---- least-squares refinement and the skin-aware marker model (roll / slide)

def _offsets(model, rng):
    """The model with arbitrary (unequal) lateral offsets and marker heights, as personalisation measures them."""
    th = model.thumb
    jig = lambda o, s: np.asarray(o, float) + rng.normal(0.0, s, 3)
    return model.with_thumb(mcp1_offset=jig(th.mcp1_offset, 1.0), ip1_offset=jig(th.ip1_offset, 1.0),
                            tip1_offset=jig(th.tip1_offset, 2.0))


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), hl=st.floats(150, 230), hb=st.floats(70, 105),
       side=st.sampled_from(["right", "left"]), roll1=st.floats(0.3, 1.0), roll2=st.floats(0.3, 1.0),
       slide1=st.floats(-1.0, 2.5), slide2=st.floats(-1.0, 2.5))
# found by hypothesis: one frame in 5000 still 0.014 mm off after 10 steps (converged by 20)
@example(seed=50671, hl=179.0, hb=70.0, side="right", roll1=0.9375, roll2=0.375, slide1=0.0, slide2=1.0)
def test_refined_ik_recovers_the_skin_aware_marker_model(seed, hl, hb, side, roll1, roll2, slide1, slide2):
    rng = np.random.default_rng(seed)
    model = _offsets(personalised_model(rng, hl, hb, side), rng)
    q = random_thumb_q(model, rng, 5000)
    roll, slide = (roll1, roll2), (slide1, slide2)
    mk = thumb_markers(model, q, roll, slide)
    res = thumb_ik(model, mk["MCP1"], mk["IP1"], mk["TIP1"], roll=roll, slide=slide, iterations=30)
    err = np.rad2deg(np.abs(res.q - q))
    assert err.max() < TOL_DEG, err.max(axis=0)
    assert res.residual_mm.max() < 1e-6
    assert not res.clamped.any()


def test_closed_form_is_not_exact_for_unequal_lateral_offsets_but_the_refinement_is():
    rng = np.random.default_rng(3)
    model = _offsets(HandModel.anthropometric(190, 85), rng)
    q = random_thumb_q(model, rng, 3000)
    mk = thumb_markers(model, q)
    closed = thumb_ik(model, mk["MCP1"], mk["IP1"], mk["TIP1"])                 # default: closed form
    refined = thumb_ik(model, mk["MCP1"], mk["IP1"], mk["TIP1"], iterations=10)
    assert np.rad2deg(np.abs(closed.q - q)).max() > 1.0
    assert np.rad2deg(np.abs(refined.q - q)).max() < TOL_DEG


def test_roll_model_defaults_and_zero_pose():
    rng = np.random.default_rng(4)
    model = _offsets(HandModel.anthropometric(204, 90, side="left"), rng)
    q = random_thumb_q(model, rng, 100)
    rigid, explicit = thumb_markers(model, q), thumb_markers(model, q, roll=(1.0, 1.0), slide=(0.0, 0.0))
    skin = thumb_markers(model, q, roll=(0.5, 0.5), slide=(1.0, 1.0))
    for k in ("MCP1", "IP1", "TIP1"):
        np.testing.assert_array_equal(rigid[k], explicit[k])
    np.testing.assert_allclose(skin["TIP1"], rigid["TIP1"], atol=1e-12)          # the nail marker is rigid
    assert np.linalg.norm(skin["IP1"] - rigid["IP1"], axis=1).max() > 1.0
    z0, z1 = thumb_markers(model, np.zeros((1, 5))), thumb_markers(model, np.zeros((1, 5)), (0.4, 0.6), (2.0, 1.0))
    for k in ("MCP1", "IP1", "TIP1"):
        np.testing.assert_allclose(z0[k], z1[k], atol=1e-12)


def test_analytic_jacobian_matches_finite_differences():
    from handcal.hand_model.fk import thumb_markers_right
    from handcal.hand_model.ik_thumb import _jacobian

    rng = np.random.default_rng(5)
    model = _offsets(HandModel.anthropometric(190, 85), rng)
    q = random_thumb_q(model, rng, 50)
    roll, slide = (0.45, 0.55), (1.7, 0.6)
    P, parts = thumb_markers_right(model, q, roll, slide, parts=True)
    J = _jacobian(model, P, parts, q, roll, slide)
    h = 1e-6
    for j in range(5):
        dq = np.zeros(5)
        dq[j] = h
        hi, lo = thumb_markers_right(model, q + dq, roll, slide), thumb_markers_right(model, q - dq, roll, slide)
        num = np.stack([(hi[k] - lo[k]) / (2 * h) for k in ("MCP1", "IP1", "TIP1")], axis=1)
        np.testing.assert_allclose(J[..., j], num, atol=1e-6)


def test_refined_ik_limits_nan_and_noise():
    m = HandModel.anthropometric(204, 90)
    roll, slide = (0.5, 0.5), (1.0, 0.5)
    q = np.deg2rad([[10, 20, 5, 30, 40], [60, 20, 5, 20, 20], [10, 20, 5, 30, 40]])   # row 1: CMC f-e > 50
    mk = thumb_markers(m, q, roll, slide)
    mk["IP1"][2] = np.nan
    res = thumb_ik(m, mk["MCP1"], mk["IP1"], mk["TIP1"], roll=roll, slide=slide)      # iterations: default 10
    np.testing.assert_allclose(res.q[0], q[0], atol=1e-9)
    assert not res.clamped[0] and res.clamped[1] and not res.clamped[2]
    lim = m.limits.thumb
    assert np.all(res.q[1] >= lim[:, 0]) and np.all(res.q[1] <= lim[:, 1]) and res.residual_mm[1] > 0.1
    assert np.isnan(res.q[2]).all() and np.isnan(res.residual_mm[2])
    # 0.1 mm marker noise moves the refined angles by about a degree at most, never a twin jump
    rng = np.random.default_rng(6)
    qs = random_thumb_q(m, rng, 2000)
    mk = thumb_markers(m, qs, roll, slide)
    noisy = {k: v + rng.normal(0, 0.1, v.shape) for k, v in mk.items()}
    res = thumb_ik(m, noisy["MCP1"], noisy["IP1"], noisy["TIP1"], roll=roll, slide=slide)
    err = np.rad2deg(np.abs(res.q - qs))[:, [0, 1, 3, 4]]
    assert np.percentile(err, 99) < 2.0
