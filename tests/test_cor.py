"""Centre-of-rotation estimators on synthetic data with known centres (0.1 mm noise)."""
import numpy as np
import pytest

from calibration.cor import (FitQuality, InvariantPointFit, PlanarJointFit, SphereFit, chang_pollard,
                             gamage_lasenby, inverse_frequency_weights)


def rot(axis, ang):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    a = np.asarray(ang, float)[..., None, None]
    return np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * (k @ k)


def cone_points(centre, offsets, n=800, noise=0.1, seed=0, pause=None):
    """Markers fixed on a body turning about `centre` (circumduction: two angles)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, n)
    a, b = 0.5 * np.sin(t), 0.4 * np.cos(t)
    if pause is not None:
        a = np.concatenate([a, np.full(pause, a[0])])
        b = np.concatenate([b, np.full(pause, b[0])])
    r = rot([0, 0, 1], a) @ rot([0, 1, 0], b)
    pts = centre + np.einsum("nij,pj->npi", r, np.asarray(offsets, float))
    return pts + rng.normal(0, noise, pts.shape)


OFFS = np.array([[30.0, 5.0, 10.0], [45.0, -3.0, 8.0], [60.0, 2.0, 7.0], [12.0, 0.0, 12.0]])
C0 = np.array([15.0, 40.0, -8.0])


def test_inverse_frequency_weights():
    ang = np.deg2rad(np.r_[np.zeros(90), np.linspace(0, 50, 10), np.nan])
    w = inverse_frequency_weights(ang)
    assert w[-1] == 0 and np.isclose(w[:-1].mean(), 1.0)
    # each 5-degree bin gets the same total weight
    assert w[:90].sum() < 2 * w[95]


@pytest.mark.parametrize("solver", [chang_pollard, gamage_lasenby])
def test_sphere_solvers_recover_centre(solver):
    pts = cone_points(C0, OFFS)
    c = solver(pts)[0] if solver is chang_pollard else solver(pts)
    assert np.linalg.norm(c - C0) < 0.5


def test_chang_pollard_radii_and_missing_samples():
    pts = cone_points(C0, OFFS)
    pts[::7, 1] = np.nan
    c, r = chang_pollard(pts)
    assert np.linalg.norm(c - C0) < 0.5
    assert np.allclose(r, np.linalg.norm(OFFS, axis=1), atol=0.6)


def test_spherefit_quality_and_roundtrip():
    f = SphereFit().fit(cone_points(C0, OFFS))
    assert np.linalg.norm(f.centre_ - C0) < 0.5
    q = f.quality_
    assert q.ok and q.rms_mm < 0.3 and q.spread_mm < 0.5 and q.rom_deg > 40 and q.n_frames == 800
    g = SphereFit.from_dict(f.to_dict())
    assert np.allclose(g.centre_, f.centre_) and g.quality_ == f.quality_


def test_spherefit_flags_too_little_motion():
    rng = np.random.default_rng(1)
    pts = C0 + OFFS[None] + rng.normal(0, 0.1, (200, 4, 3))      # the thumb never moved
    q = SphereFit().fit(pts).quality_
    assert not q.ok and "too little motion" in q.reason


def test_weighting_removes_pause_bias():
    """A posture-dependent skin artefact plus a long pause at one posture biases an unweighted fit toward
    that posture; the inverse-frequency weights keep the fit where a balanced recording puts it."""
    def artefact(pts):
        # markers slide outward with their height above the centre (a posture-dependent error)
        d = pts - C0
        return pts + 0.06 * d * (d[..., 2:3] / 20.0)
    balanced = SphereFit(weighted=False).fit(artefact(cone_points(C0, OFFS, seed=2))).centre_
    paused = artefact(cone_points(C0, OFFS, seed=2, pause=3000))
    unweighted = SphereFit(weighted=False).fit(paused).centre_
    weighted = SphereFit(weighted=True).fit(paused).centre_
    bias_u = np.linalg.norm(unweighted - balanced)
    bias_w = np.linalg.norm(weighted - balanced)
    assert bias_u > 0.5                      # the pause really does bias the plain fit
    assert bias_w < 0.35 * bias_u


# ---------------------------------------------------------------- finger chain (known centres)
def roty(t):
    c, s = np.cos(t), np.sin(t)
    z, o = np.zeros_like(t), np.ones_like(t)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


MCP = np.array([90.0, 20.0, 0.0])
L = (45.0, 26.0, 22.0)


def finger(mcp_deg, pip_deg, dip_deg, noise=0.1, seed=0, roll=0.5, h=(9.0, 7.0, 6.0)):
    """Markers PIP, DIP (over the joints, turning with `roll` x the joint angle), TIP (on the nail) and the
    true PIP, DIP centres, hand frame (y lateral, z dorsal)."""
    rng = np.random.default_rng(seed)
    m, p, d = (np.deg2rad(np.asarray(v, float)) for v in (mcp_deg, pip_deg, dip_deg))
    r0, r1, r2 = roty(m), roty(m + p), roty(m + p + d)
    ex = np.array([1.0, 0, 0])
    pip = MCP + r0 @ (L[0] * ex)
    dip = pip + r1 @ (L[1] * ex)
    mp = pip + roty(m + roll * p) @ np.array([0, 0, h[0]])
    md = dip + roty(m + p + roll * d) @ np.array([0, 0, h[1]])
    mt = dip + r2 @ np.array([L[2] - 6.0, 0, h[2]])
    nz = lambda x: x + rng.normal(0, noise, x.shape)
    return nz(mp), nz(md), nz(mt), pip, dip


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


def _pip_dip_data(n=700, seed=0, pause=0):
    t = np.linspace(0, 1, n)
    pip = 50 * (1 - np.cos(2 * np.pi * 2 * t))
    dip = 0.6 * pip + 8 * np.sin(2 * np.pi * 5 * t)
    mcp = 25 + 2 * np.sin(2 * np.pi * 0.7 * t)
    if pause:
        pip, dip, mcp = (np.r_[v, np.full(pause, v[n // 4])] for v in (pip, dip, mcp))
    return finger(mcp, pip, dip, seed=seed)


def test_planar_fit_recovers_pip_dip_centres_and_lengths():
    mp, md, mt, pip, dip = _pip_dip_data()
    st = finger(np.zeros(1), np.zeros(1), np.zeros(1), noise=0.0)[:3]
    f = PlanarJointFit(l_init=(46.0, 27.0, 18.0)).fit(MCP, mp, md, mt, axis_hint=(0, 1, 0),
                                                        static=np.concatenate(st))
    assert abs(f.params_[0] - L[0]) < 0.5 and abs(f.params_[1] - L[1]) < 0.5
    assert abs(f.params_[3] - 9.0) < 0.7 and abs(f.params_[6] - 7.0) < 0.7     # depths D_1, D_2
    j1, j2, phi = f.predict(MCP, mp, md, mt)
    assert np.sqrt(np.mean(np.sum((j1 - pip) ** 2, 1))) < 0.5
    assert np.sqrt(np.mean(np.sum((j2 - dip) ** 2, 1))) < 0.7
    assert f.quality_.ok and f.quality_.rom_deg > 100
    g = PlanarJointFit.from_dict(f.to_dict())
    assert np.allclose(g.predict(MCP, mp, md, mt)[0], j1, equal_nan=True)


def test_planar_fit_respects_bounds_and_handles_gaps():
    mp, md, mt, pip, _ = _pip_dip_data(n=400, seed=3)
    mp[50:80] = np.nan                                 # an occluded stretch
    f = PlanarJointFit(l_init=(30.0, 20.0, 18.0), depth_bounds=(2.0, 20.0)).fit(MCP, mp, md, mt, axis_hint=(0, 1, 0))
    assert 15.0 - 1e-6 <= f.params_[0] <= 45.0 + 1e-6    # L_prox within 50-150 % of its start (30)
    assert all(2.0 - 1e-6 <= f.params_[k] <= 20.0 + 1e-6 for k in (3, 6))
    j1, _, phi = f.predict(MCP, mp, md, mt)
    assert np.isfinite(phi[60]).all()                   # two markers still give the frame's angles


def test_fit_quality_serialises():
    q = FitQuality(0.3, 0.2, 60.0, 100, False, "too little motion")
    assert FitQuality.from_dict(q.to_dict()) == q


# ---------------------------------------------------------------- planar chain internals (speed work)
def test_chain_jacobian_matches_finite_differences():
    from calibration.cor import chain_jacobian

    rng = np.random.default_rng(5)
    g = np.array([45.0, 26.0, 0.7, 9.0, 0.45, -0.4, 7.0, 0.55, 12.0, 6.0, 1.2, 0.8])
    phi = rng.normal(0, 0.8, (6, 3))
    m, jp, jg, _, _ = chain_jacobian(g, phi)
    eps = 1e-6
    for k in range(3):
        d = np.zeros(3)
        d[k] = eps
        num = (chain_jacobian(g, phi + d)[0] - chain_jacobian(g, phi - d)[0]).reshape(6, 6) / (2 * eps)
        assert np.abs(num - jp[:, :, k]).max() < 1e-5
    for k in range(12):
        d = np.zeros(12)
        d[k] = eps
        num = (chain_jacobian(g + d, phi)[0] - chain_jacobian(g - d, phi)[0]).reshape(6, 6) / (2 * eps)
        assert np.abs(num - jg[:, :, k]).max() < 1e-5


def test_solve_angles_prior_keeps_the_branch_of_a_curled_finger():
    """A curled finger whose PIP marker is lost: two markers leave the chain two solutions; the prior (the
    angles of the frames around the gap) keeps the right one."""
    from calibration.cor import chain_points, solve_angles

    g = np.array([45.0, 26.0, 0.0, 9.0, 0.5, 0.0, 7.0, 0.5, 16.0, 6.0, 1.0, 1.0])
    n = 60
    truth = np.column_stack([np.deg2rad(np.linspace(70, 88, n)), np.deg2rad(np.linspace(85, 100, n)),
                             np.deg2rad(np.linspace(25, 35, n))])
    _, _, m1, m2, m3 = chain_points(g, truth)
    x = np.stack([m1, m2, m3], 1) + np.random.default_rng(2).normal(0, 0.1, (n, 3, 2))
    full = solve_angles(g, x)
    assert np.abs(np.rad2deg(full - truth)).max() < 2.5               # 0.1 mm noise, DIP of a curled finger
    x[:, 0] = np.nan                                          # the PIP marker is gone
    prior = truth + np.deg2rad(4.0) * np.sin(np.arange(n) / 7.0)[:, None]   # interpolation, a few deg off
    got = solve_angles(g, x, prior=prior, prior_w=np.full(n, 10.0))
    assert np.abs(np.rad2deg(got - truth)).max() < 4.0
    assert np.nanmax(np.abs(np.rad2deg(solve_angles(g, x) - truth))) > 20.0   # without it: the other branch
    one = np.full((n, 3, 2), np.nan)
    one[:, 2] = x[:, 2]
    assert np.isnan(solve_angles(g, one)).all()              # one marker and no prior: not measurable


def test_balanced_subset_caps_frames_and_balances_postures():
    from calibration.cor import balanced_subset

    ang = np.deg2rad(np.r_[np.linspace(0, 90, 400), np.full(4000, 45.0)])    # a long pause at 45 deg
    w = inverse_frequency_weights(ang)
    idx, cnt = balanced_subset(w, 150)
    assert idx.size <= 150 and cnt.sum() == 150
    assert np.array_equal(idx, np.unique(idx))
    paused = np.isin(idx, np.arange(400, 4400))
    assert cnt[paused].sum() < 10                           # the pause is one posture of 18, not 90 % of it
    assert np.array_equal(balanced_subset(w, 150)[0], idx)   # deterministic
    small, c = balanced_subset(np.ones(40), 150)
    assert small.size == 40 and np.allclose(c, 1.0)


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
