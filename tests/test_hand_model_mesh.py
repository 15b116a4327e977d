"""The simple solid hand mesh for the 3-D view."""
import numpy as np

from hand_model import HandModel
from hand_model.mesh import hand_mesh, hand_mesh_arrays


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


def test_trimesh_and_left_hand():
    m = HandModel.anthropometric(190, 85)
    tm = hand_mesh(m)
    assert len(tm.vertices) == len(hand_mesh_arrays(m)[0]) and tm.volume > 0
    lm = hand_mesh(HandModel.anthropometric(190, 85, "left"))
    def rows(v):    # the same points as a set (the unit solids are symmetric, their order is not)
        v = np.round(np.asarray(v), 6)
        return v[np.lexsort(v.T[::-1])]

    np.testing.assert_allclose(rows(lm.vertices), rows(tm.vertices * [1, -1, 1]), atol=1e-5)
    assert abs(lm.volume - tm.volume) < 1e-6 * tm.volume
