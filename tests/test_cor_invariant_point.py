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


def _drifting_finger(seed=0):
    """20 s of MCP flexion (0-80 deg, a 4.5 s cycle) at 60 Hz whose markers slide slowly along the line from
    the MCP centre, about 1 mm each (the skin drifting over the bone), 0.1 mm noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, 20.0, 1 / 60)
    mp, md, mt, _, _ = finger(40 * (1 - np.cos(2 * np.pi * t / 4.5)), np.full_like(t, 2.0), np.full_like(t, 1.0))
    out = []
    for m in (mp, md, mt):
        f, ph = rng.uniform(0.01, 0.08), rng.uniform(0, 2 * np.pi)
        drift = 1.2 * np.sin(2 * np.pi * f * t + ph) + rng.uniform(-0.6, 0.6) * t / 20.0
        u = (m - MCP) / np.linalg.norm(m - MCP, axis=1, keepdims=True)
        out.append(m + drift[:, None] * u)
    return t, out


def test_mcp_centre_with_drifting_radii_is_recovered_when_the_radii_may_drift():
    """Known answer: markers whose distances from the MCP centre drift by about a millimetre over the take move
    the constant-radius sphere fit by over a millimetre; the fit whose radii may follow a slow drift
    (time_s given) recovers the centre within a few tenths."""
    prior = MCP + np.array([3.0, 1.5, 2.0])
    worst_old, worst_new = 0.0, 0.0
    for seed in range(4):
        t, (mp, md, mt) = _drifting_finger(seed)
        old = InvariantPointFit().fit(mp, md, mt, prior)
        new = InvariantPointFit().fit(mp, md, mt, prior, time_s=t)
        worst_old = max(worst_old, float(np.hypot(*(old.centre_ - MCP)[[0, 2]])))
        worst_new = max(worst_new, float(np.hypot(*(new.centre_ - MCP)[[0, 2]])))
        assert abs(new.centre_[1] - MCP[1] - 1.5) < 0.5        # along the hinge axis: still the prior's
    assert worst_old > 1.0, worst_old
    assert worst_new < 0.3, worst_new


def test_radius_drift_basis_degree_follows_the_take_duration():
    from handcal.calibration.cor.sphere import radius_drift_basis

    assert radius_drift_basis(np.linspace(0, 20, 1200)).shape == (1200, 6)    # 2 x 20 s / 8 s -> degree 5
    assert radius_drift_basis(np.linspace(0, 3, 180)).shape == (180, 1)       # shorter than half a period: constant
    b = radius_drift_basis(np.linspace(5, 25, 100))
    assert np.allclose(b[:, 0], 1.0) and np.isclose(b[0, 1], -1.0) and np.isclose(b[-1, 1], 1.0)


def test_constant_radii_fit_the_same_with_or_without_time():
    t = np.arange(0, 20.0, 1 / 60)
    mp, md, mt, _, _ = finger(40 * (1 - np.cos(2 * np.pi * t / 4.5)), np.full_like(t, 2.0), np.full_like(t, 1.0))
    prior = MCP + np.array([3.0, 1.5, 2.0])
    a = InvariantPointFit().fit(mp, md, mt, prior).centre_
    b = InvariantPointFit().fit(mp, md, mt, prior, time_s=t).centre_
    assert np.abs(a - MCP)[[0, 2]].max() < 0.2 and np.abs(b - MCP)[[0, 2]].max() < 0.2
