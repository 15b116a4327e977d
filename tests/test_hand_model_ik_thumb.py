"""Thumb IK: FK -> IK round trips with automatic candidate selection, configurations, clamping."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from hand_model import HandModel, thumb_fk, thumb_ik, thumb_markers
from hand_model.sampling import personalised_model, random_thumb_q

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
