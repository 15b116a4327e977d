"""The simple solid hand mesh for the 3-D view."""
import numpy as np
import pytest

from handcal.hand_model import HandModel
from handcal.hand_model.mesh import hand_mesh, hand_mesh_arrays, hand_mesh_normals, mesh_solids
from handcal.hand_model.sampling import random_finger_q, random_thumb_q

FINGERS = ("index", "middle", "ring", "little")


def test_mesh_finite_and_moves_with_the_pose():
    m = HandModel.anthropometric(204, 90)
    V0, F0 = hand_mesh_arrays(m)
    V1, F1 = hand_mesh_arrays(m, {"index": np.deg2rad([0, 60, 80, 25])}, np.deg2rad([20, 20, 10, 30, 30]))
    assert np.all(np.isfinite(V0)) and np.all(np.isfinite(V1))
    assert F0.shape == F1.shape and np.array_equal(F0, F1) and F0.max() < len(V0) and F0.min() >= 0
    moved = np.linalg.norm(V1 - V0, axis=1) > 1e-6
    assert 0.05 < moved.mean() < 0.6           # index + thumb moved, the rest did not
    assert V1[moved, 2].min() < V0[:, 2].min() - 10     # the flexed finger went palmar
    # the fingertip region reaches the model's length
    assert V0[:, 0].max() > m.fingers["middle"].mcp[0] + m.fingers["middle"].lengths.sum()


def _poses(model):
    """Flat, a fist, thumb opposed, and a few random in-limit poses: (finger_q, thumb_q) rad."""
    fist = {f: np.deg2rad([0, 85, 100, 60]) for f in FINGERS}
    poses = [({}, None), (fist, np.deg2rad([30, 30, 20, 40, 30])),
             ({"index": np.deg2rad([0, 30, 40, 20])}, np.deg2rad([45, 45, 40, 30, 30]))]
    rng = np.random.default_rng(3)
    fq = {f: random_finger_q(model, f, rng, 3) for f in FINGERS}
    tq = random_thumb_q(model, rng, 3, natural=False)
    return poses + [({f: fq[f][i] for f in FINGERS}, tq[i]) for i in range(3)]


@pytest.mark.parametrize("side", ["right", "left"])
def test_every_solid_is_wound_outward(side):
    """Outward winding: each closed solid has a positive signed volume, and, the solids being
    convex, every face normal (right-hand rule) points away from its solid's centroid."""
    m = HandModel.anthropometric(190, 85, side)
    solids = mesh_solids(m)
    assert len(solids) == 5 * 3 + 5 * 4 + 1 and solids[-1][0] == "palm"
    for fq, tq in _poses(m):
        V, F = hand_mesh_arrays(m, fq, tq)
        for name, f0, f1, v0, v1 in solids:
            f = F[f0:f1]
            assert f.min() >= v0 and f.max() < v1, name
            a, b, c = V[f[:, 0]], V[f[:, 1]], V[f[:, 2]]
            signed_volume = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0
            assert signed_volume > 0, (side, name, signed_volume)
            normal = np.cross(b - a, c - a)
            away = np.einsum("ij,ij->i", normal, (a + b + c) / 3 - V[v0:v1].mean(axis=0))
            assert np.all(away > 0), (side, name, int((away <= 0).sum()))


@pytest.mark.parametrize("side", ["right", "left"])
def test_vertex_normals_are_unit_and_outward(side):
    m = HandModel.anthropometric(204, 90, side)
    for fq, tq in _poses(m)[:3]:
        V, F, N = hand_mesh_normals(m, fq, tq)
        np.testing.assert_allclose(np.linalg.norm(N, axis=1), 1.0, atol=1e-9)
        face_n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
        face_n /= np.linalg.norm(face_n, axis=1, keepdims=True)
        # each corner's shading normal within ~25 deg of its (flat) face normal
        assert np.einsum("fk,fck->fc", face_n, N[F]).min() > 0.9


def test_trimesh_watertight_solids_and_left_hand():
    m = HandModel.anthropometric(190, 85)
    tm = hand_mesh(m)
    assert tm.is_winding_consistent and tm.is_watertight and tm.volume > 0
    parts = tm.split(only_watertight=False)
    assert len(parts) == len(mesh_solids(m))
    assert all(p.is_watertight and p.is_winding_consistent and p.volume > 0 for p in parts)
    lm = hand_mesh(HandModel.anthropometric(190, 85, "left"))
    assert lm.is_winding_consistent and lm.is_watertight

    def rows(v):    # the same points as a set (the unit solids are symmetric, their order is not)
        v = np.round(np.asarray(v), 6)
        return v[np.lexsort(v.T[::-1])]

    np.testing.assert_allclose(rows(lm.vertices), rows(tm.vertices * [1, -1, 1]), atol=1e-5)
    assert abs(lm.volume - tm.volume) < 1e-6 * tm.volume
