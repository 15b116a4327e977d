"""Anthropometric scaling, the zero pose, FK against the geometric definitions of angles.md."""
import numpy as np
import pytest

from handcal.hand_model import HandModel, finger_fk, finger_marker, finger_point, thumb_fk, thumb_markers, to_spec_columns
from handcal.hand_model.angles import ANGLE_COLUMNS
from handcal.hand_model.anthropometry import CENTRE_COEF, LENGTH_COEF, THUMB_U0_ANGLE_DEG
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.sampling import random_finger_q, random_thumb_q


def test_scaled_lengths_and_centres():
    hl, hb = 187.0, 83.0
    m = HandModel.anthropometric(hl, hb)
    for f in FINGERS:
        np.testing.assert_allclose(m.fingers[f].lengths, np.array(LENGTH_COEF[f]) * hl)
        np.testing.assert_allclose(m.fingers[f].mcp, [CENTRE_COEF[f][0] * hl, CENTRE_COEF[f][1] * hb, 0])
        assert m.fingers[f].provenance["lengths"] == "anthropometric"
    np.testing.assert_allclose(m.thumb.lengths, np.array(LENGTH_COEF["thumb"]) * hl)
    np.testing.assert_allclose(m.thumb.cmc, [0.073 * hl, 0.196 * hb, 0])
    assert m.fingers["index"].mcp[1] > 0 > m.fingers["little"].mcp[1]      # radial positive
    np.testing.assert_allclose(m.fingers["index"].lengths[0], 0.245 * hl)
    np.testing.assert_allclose(m.fingers["middle"].dip_marker_offset, [0.170 * hl, 0, 7.0])


def test_zero_pose_is_the_static_pose():
    m = HandModel.anthropometric(204, 90)
    for f in FINGERS:
        joints, R = finger_fk(m, f, np.zeros((1, 4)))
        L = np.cumsum(np.r_[0, m.fingers[f].lengths])
        np.testing.assert_allclose(joints[0], m.fingers[f].mcp + np.outer(L, [1, 0, 0]), atol=1e-12)
        np.testing.assert_allclose(R[0], np.broadcast_to(np.eye(3), (3, 3, 3)), atol=1e-12)
    joints, R = thumb_fk(m, np.zeros((1, 5)))
    u0 = [np.cos(np.deg2rad(THUMB_U0_ANGLE_DEG)), np.sin(np.deg2rad(THUMB_U0_ANGLE_DEG)), 0]
    np.testing.assert_allclose(m.thumb.u0, u0)
    np.testing.assert_allclose(joints[0], m.thumb.cmc + np.outer(np.cumsum(np.r_[0, m.thumb.lengths]), u0), atol=1e-12)
    np.testing.assert_allclose(R[0, :, :, 2], np.tile([0, 0, 1.0], (3, 1)), atol=1e-12)   # z dorsal


def test_thumb_axes_follow_angles_md():
    m = HandModel.anthropometric(204, 90)
    e_fe, e_ab = m.thumb_axes
    P = m.fingers["ring"].mcp - [0, 0, 20.0]
    np.testing.assert_allclose(e_fe, (m.thumb.cmc - P) / np.linalg.norm(m.thumb.cmc - P))
    n = np.cross(e_fe, m.thumb.u0)
    np.testing.assert_allclose(e_ab, n / np.linalg.norm(n))
    np.testing.assert_allclose(m.thumb.w0, np.cross([0, 0, 1.0], m.thumb.u0))


def _rot(axis, t):
    axis = np.asarray(axis, float)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K


@pytest.mark.parametrize("side", ["right", "left"])
def test_finger_fk_matches_geometric_definitions(side):
    m = HandModel.anthropometric(204, 90, side)
    rng = np.random.default_rng(7)
    for f in FINGERS:
        q = random_finger_q(m, f, rng, 2000)
        J, _ = finger_fk(m, f, q)
        J = J * [1, m.mirror, 1]                        # back to the right-hand frame
        prox, mid, dist = J[:, 1] - J[:, 0], J[:, 2] - J[:, 1], J[:, 3] - J[:, 2]
        np.testing.assert_allclose(np.linalg.norm(prox, axis=1), m.fingers[f].lengths[0])
        az = np.arctan2(prox[:, 1], prox[:, 0])          # azimuth in the palm plane (z = n), radial +
        el = np.arctan2(-prox[:, 2], np.hypot(prox[:, 0], prox[:, 1]))   # toward the palm +
        lat = np.column_stack([-np.sin(az), np.cos(az), np.zeros_like(az)])  # flexion axis

        def between(a, b):
            return np.arctan2(np.einsum("ni,ni->n", np.cross(a, b), lat), np.einsum("ni,ni->n", a, b))  # noqa: B023  (called at once, in this iteration)

        np.testing.assert_allclose(az, q[:, 0], atol=1e-12)
        np.testing.assert_allclose(el, q[:, 1], atol=1e-12)
        np.testing.assert_allclose(between(prox, mid), q[:, 2], atol=1e-12)
        np.testing.assert_allclose(between(mid, dist), q[:, 3], atol=1e-12)
        assert np.all(J[q[:, 1] > 0.2, 1, 2] < m.fingers[f].mcp[2])      # flexion goes palmar (-z)


@pytest.mark.parametrize("side", ["right", "left"])
def test_thumb_fk_matches_geometric_definitions(side):
    m = HandModel.anthropometric(204, 90, side)
    q = random_thumb_q(m, np.random.default_rng(8), 300, natural=False)
    J, R = thumb_fk(m, q)
    J = J * [1, m.mirror, 1]
    e_fe, e_ab = m.thumb_axes
    u0 = m.thumb.u0
    u = (J[:, 1] - J[:, 0]) / m.thumb.lengths[0]
    gamma = np.arccos(e_fe @ u0)
    np.testing.assert_allclose(np.arccos(u @ e_fe) - gamma, q[:, 1], atol=1e-9)     # e_fe.u = cos(b + gamma)
    for k in range(len(q)):
        np.testing.assert_allclose(_rot(e_fe, q[k, 0]) @ _rot(e_ab, q[k, 1]) @ u0, u[k], atol=1e-12)
    v = (J[:, 2] - J[:, 1]) / m.thumb.lengths[1]
    d = (J[:, 3] - J[:, 2]) / m.thumb.lengths[2]
    np.testing.assert_allclose(np.arccos(np.clip(np.einsum("ni,ni->n", u, v), -1, 1)), np.abs(q[:, 3]), atol=1e-7)
    np.testing.assert_allclose(np.arccos(np.clip(np.einsum("ni,ni->n", v, d), -1, 1)), np.abs(q[:, 4]), atol=1e-7)
    z_met = R[:, 0, :, 2] * [1, m.mirror, 1]            # dorsal axis of the metacarpal
    sel = np.abs(q[:, 3]) > 0.05
    assert np.all(np.sign(-np.einsum("ni,ni->n", v, z_met))[sel] == np.sign(q[sel, 3]))   # + = palmar
    # positive a flexes toward the palm, positive b adducts toward the index finger
    Ja, _ = thumb_fk(m, np.deg2rad([[20, 0, 0, 0, 0]]))
    Jb, _ = thumb_fk(m, np.deg2rad([[0, 30, 0, 0, 0]]))
    J0, _ = thumb_fk(m, np.zeros((1, 5)))
    assert Ja[0, 1, 2] < J0[0, 1, 2]
    idx = m.fingers["index"].mcp * [1, m.mirror, 1]
    assert np.linalg.norm(Jb[0, 3] - idx) < np.linalg.norm(J0[0, 3] - idx)


def test_points_and_markers_consistent():
    m = HandModel.anthropometric(204, 90)
    q = random_finger_q(m, "ring", np.random.default_rng(1), 100)
    np.testing.assert_allclose(finger_marker(m, "ring", q),
                               finger_point(m, "ring", q, 1, m.fingers["ring"].dip_marker_offset), atol=1e-12)
    J, _ = finger_fk(m, "ring", q)
    np.testing.assert_allclose(finger_point(m, "ring", q, 2, [m.fingers["ring"].lengths[2], 0, 0]), J[:, 3], atol=1e-12)
    qt = random_thumb_q(m, np.random.default_rng(2), 100)
    Jt, Rt = thumb_fk(m, qt)
    mk = thumb_markers(m, qt)
    np.testing.assert_allclose(mk["TIP1"], Jt[:, 2] + np.einsum("nij,j->ni", Rt[:, 2], m.thumb.tip1_offset), atol=1e-12)
    np.testing.assert_allclose(mk["MCP1"], Jt[:, 1] + np.einsum("nij,j->ni", Rt[:, 1], m.thumb.mcp1_offset), atol=1e-12)


def test_left_fk_is_the_mirrored_right():
    r, l = HandModel.anthropometric(204, 90), HandModel.anthropometric(204, 90, "left")
    q = random_thumb_q(r, np.random.default_rng(3), 50)
    Jr, Rr = thumb_fk(r, q)
    Jl, Rl = thumb_fk(l, q)
    np.testing.assert_allclose(Jl, Jr * [1, -1, 1], atol=1e-12)
    M = np.diag([1.0, -1, 1])
    np.testing.assert_allclose(Rl, M @ Rr @ M, atol=1e-12)
    assert np.allclose(np.linalg.det(Rl), 1)


def test_to_spec_columns():
    m = HandModel.anthropometric(204, 90)
    rng = np.random.default_rng(4)
    fq = {f: random_finger_q(m, f, rng, 10) for f in FINGERS}
    tq = random_thumb_q(m, rng, 10)
    cols = to_spec_columns(fq, tq)
    assert set(cols) == set(ANGLE_COLUMNS)
    np.testing.assert_allclose(cols["index_pip_fe"], np.rad2deg(fq["index"][:, 2]))
    np.testing.assert_allclose(cols["thumb_mcp_fe"], np.rad2deg(tq[:, 3]))
    np.testing.assert_allclose(cols["thumb_cmc_abad"], np.rad2deg(tq[:, 1]))
    np.testing.assert_allclose(cols["middle_ring_abad"], np.rad2deg(fq["middle"][:, 0] - fq["ring"][:, 0]))
    part = to_spec_columns({"index": fq["index"], "ring": fq["ring"]})
    assert "index_middle_abad" not in part and "thumb_cmc_fe" not in part and "index_mcp_fe" in part
