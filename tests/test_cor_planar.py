"""The planar PIP/DIP chain fit and its angle solver, on synthetic data with known centres."""
import numpy as np

from handcal.calibration.cor.planar import PlanarJointFit
from cor_synthetic import L, MCP, finger, pip_dip_data


def test_planar_fit_recovers_pip_dip_centres_and_lengths():
    mp, md, mt, pip, dip = pip_dip_data()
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


def _drifted(mp, md, mt, pip, dip, mm):
    """The DIP marker moved `mm` along the middle phalanx (a skin drift's state over one take)."""
    return mp, md + mm * (dip - pip) / np.linalg.norm(dip - pip, axis=1, keepdims=True), mt


def test_planar_fit_on_two_takes_reads_less_of_one_take_s_drift_as_length():
    """One take's DIP marker 1.5 mm distal, another's 1.5 mm proximal (the drift at two times): fitted on the
    first alone the middle phalanx reads the drift as length; on both joined (what `personalise` fits the chain on,
    CHAIN_KINDS) the drifts partly cancel."""
    t = np.linspace(0, 1, 600)
    mcp = 35 * (1 - np.cos(2 * np.pi * 2 * t))
    pip = 0.9 * mcp + 5 * np.sin(2 * np.pi * 3 * t)
    a = _drifted(*pip_dip_data(n=600, seed=1), 1.5)
    b = _drifted(*finger(mcp, pip, 0.6 * pip, seed=2), -1.5)
    st = np.concatenate(finger(np.zeros(1), np.zeros(1), np.zeros(1), noise=0.0)[:3])
    fit = lambda m: PlanarJointFit(l_init=(46.0, 27.0, 18.0)).fit(MCP, *m, axis_hint=(0, 1, 0), static=st)
    alone = fit(a).params_[1] - L[1]
    joined = fit([np.concatenate([x, y]) for x, y in zip(a, b)]).params_[1] - L[1]
    assert alone > 0.6                                 # the drift read as a longer middle phalanx
    assert abs(joined) < 0.6 * abs(alone)


def test_planar_fit_respects_bounds_and_handles_gaps():
    mp, md, mt, pip, _ = pip_dip_data(n=400, seed=3)
    mp[50:80] = np.nan                                 # an occluded stretch
    f = PlanarJointFit(l_init=(30.0, 20.0, 18.0), depth_bounds=(2.0, 20.0)).fit(MCP, mp, md, mt, axis_hint=(0, 1, 0))
    assert 15.0 - 1e-6 <= f.params_[0] <= 45.0 + 1e-6    # L_prox within 50-150 % of its start (30)
    assert all(2.0 - 1e-6 <= f.params_[k] <= 20.0 + 1e-6 for k in (3, 6))
    j1, _, phi = f.predict(MCP, mp, md, mt)
    assert np.isfinite(phi[60]).all()                   # two markers still give the frame's angles


def test_chain_jacobian_matches_finite_differences():
    from handcal.calibration.cor.planar import chain_jacobian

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
    from handcal.calibration.cor.planar import chain_points, solve_angles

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
