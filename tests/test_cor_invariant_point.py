"""The finger MCP as the invariant point of the extended finger, on synthetic data with a known centre."""
import numpy as np

from handcal.calibration.cor.invariant_point import InvariantPointFit
from cor_synthetic import MCP, finger, rot


def test_invariant_point_recovers_mcp():
    t = np.linspace(0, 1, 600)
    mcp = 40 * (1 - np.cos(2 * np.pi * 2 * t))
    mp, md, mt, _, _ = finger(mcp, np.full_like(t, 2.0), np.full_like(t, 1.0))
    prior = MCP + np.array([3.0, 1.5, 2.0])             # a rough guess (the static MCP marker, deep)
    for method in ("sphere", "score"):
        f = InvariantPointFit(method=method).fit(mp, md, mt, prior)
        err = f.centre_ - MCP
        assert abs(err[0]) < 0.5 and abs(err[2]) < 0.5, (method, err)
        assert abs(err[1] - 1.5) < 0.5                  # along the hinge axis: the prior's
        assert f.quality_.ok and f.quality_.rom_deg > 70
    g = InvariantPointFit.from_dict(f.to_dict())
    assert np.allclose(g.centre_, f.centre_)


def test_refine_along_finds_the_mcp_centre_on_the_hinge_axis():
    """Flexion alone leaves the centre's lateral position to the prior; an ab-ad movement of the extended
    finger (about the dorsal axis) shows it."""
    t = np.linspace(0, 1, 600)
    mp, md, mt, _, _ = finger(40 * (1 - np.cos(2 * np.pi * 2 * t)), np.full_like(t, 2.0), np.full_like(t, 1.0))
    prior = MCP + np.array([0.5, 2.0, 1.0])
    f = InvariantPointFit().fit(mp, md, mt, prior)
    assert abs(f.centre_[1] - MCP[1] - 2.0) < 0.3            # lateral: the prior's
    ab = np.deg2rad(8.0 * np.sin(2 * np.pi * 3 * t))
    ext = finger(np.zeros_like(t), np.full_like(t, 2.0), np.full_like(t, 1.0), seed=1)[:3]
    turn = lambda a: [MCP + np.einsum("nij,nj->ni", rot([0, 0, 1], a), p - MCP) for p in ext]
    assert f.refine_along(*turn(ab), axis=(0.0, 1.0, 0.0))
    assert abs(f.centre_[1] - MCP[1]) < 0.3
    small = turn(ab / 4)                                     # +-2 deg: too little to tell
    assert not InvariantPointFit().fit(mp, md, mt, prior).refine_along(*small, axis=(0.0, 1.0, 0.0))
