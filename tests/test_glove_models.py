"""Per-sensor glove models: Eq. 10 recovery, robustness, monotone spline, cross-talk, serialisation."""
import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from handcal.calibration.glove.models import CrossTalk, LogLinear, MonotoneSpline, model_from_dict

K = (-300.0, 0.05, 40.0, 1200.0)


def eq10(R, k=K):
    return k[0] + k[1] * R + k[2] * np.log(R - k[3])


def test_loglinear_recovers_known_parameters():
    rng = np.random.default_rng(0)
    R = rng.uniform(1500, 3000, 3000)
    y = eq10(R) + rng.normal(0, 0.3, R.size)
    m = LogLinear().fit(R, y)
    assert m.fallback_ is None and m.sign_ == 1
    k1, k2, k3, k4 = m.k_
    assert k3 == pytest.approx(40.0, rel=0.08)
    assert k4 == pytest.approx(1200.0, abs=30.0)
    grid = np.linspace(1500, 3000, 50)
    assert np.max(np.abs(m.predict(grid)[0] - eq10(grid))) < 0.3


def test_loglinear_robust_to_outliers_and_mirrored_sensor():
    rng = np.random.default_rng(1)
    R = rng.uniform(1500, 3000, 2000)
    y = eq10(R) + rng.normal(0, 0.3, R.size)
    y[::40] += 60.0                                        # 2.5 % gross outliers
    m = LogLinear().fit(R, y)
    grid = np.linspace(1500, 3000, 50)
    assert np.max(np.abs(m.predict(grid)[0] - eq10(grid))) < 1.0
    # counts falling as the sensor bends: the mirrored form (k4 above the range)
    R2 = 4500 - R
    m2 = LogLinear().fit(R2, eq10(R))
    assert m2.sign_ == -1 and m2.k_[3] > R2.max()
    assert np.sqrt(np.mean((m2.predict(R2)[0] - eq10(R)) ** 2)) < 0.1


def test_loglinear_extrapolation_finite_and_flagged():
    rng = np.random.default_rng(2)
    R = rng.uniform(1500, 3000, 500)
    m = LogLinear().fit(R, eq10(R))
    probe = np.array([-1e6, 0.0, m.k_[3] - 1, m.k_[3], 1499.0, 2000.0, 3001.0, 1e7, np.nan])
    ang, flag = m.predict(probe)
    assert np.all(np.isfinite(ang[:-1])) and np.isnan(ang[-1])
    assert flag.tolist() == [True, True, True, True, True, False, True, True, False]



def test_loglinear_a_little_beyond_its_range_follows_the_sensor():
    """The simulator's thumb-index spread sensor (its softplus response, the truth) near full abduction:
    Eq. 10 fitted on 0-43 deg puts its singularity a few counts below the smallest count seen, so a take
    that abducts 3 deg further went up to 30 deg wrong (clamped at the singularity); continued as a
    straight line from the range's end it stays within 4 deg (the angle there is 3 deg further)."""
    from handcal.devices.glove_5dt import SENSORS_5DT14
    from handcal.devices.simulator.glove_model import GloveModel
    from handcal.hand_model.angles import ANGLE_COLUMNS

    s, col = SENSORS_5DT14.index("thumb_index"), ANGLE_COLUMNS.index("thumb_cmc_abad")
    t = np.linspace(0.0, 20.0, 1500)
    fit_deg, probe_deg = 21.5 + 21.5 * np.sin(2 * np.pi * t / 4), np.linspace(43.0, 46.0, 31)
    worst = []
    for seed in range(8):
        glove = GloveModel(seed, seed)
        A = np.zeros((t.size, len(ANGLE_COLUMNS)))
        A[:, col] = fit_deg
        m = LogLinear().fit(glove.raw(A, np.random.default_rng(seed))[0][:, s], fit_deg)
        P = np.zeros((probe_deg.size, len(ANGLE_COLUMNS)))
        P[:, col] = probe_deg
        counts = glove.counts_of_bend(glove.bend(P))[:, s]
        beyond = counts < m.raw_range_[0]
        ang, flag = m.predict(counts)
        assert beyond.sum() > 20 and flag[beyond].all()
        worst.append(float(np.max(np.abs(ang - probe_deg)[beyond])))
    assert max(worst) < 4.0, worst


nasty = st.sampled_from(["constant", "three", "nan", "outliers", "tiny", "huge_span", "negative"])


@settings(deadline=None, max_examples=40)
@given(kind=nasty, n=st.integers(min_value=1, max_value=300), seed=st.integers(0, 10_000))
def test_fits_never_raise_on_nasty_data(kind, n, seed):
    rng = np.random.default_rng(seed)
    R = rng.uniform(1500, 3000, n)
    y = eq10(R) + rng.normal(0, 1, n)
    if kind == "constant":
        R[:] = 2048.0
    elif kind == "three":
        R = rng.choice([1000.0, 1004.0, 1008.0], n)
    elif kind == "nan":
        R[rng.random(n) < 0.3] = np.nan
        y[rng.random(n) < 0.3] = np.nan
        R[0], y[0] = 2000.0, 10.0                          # at least one finite pair
    elif kind == "outliers":
        y[rng.random(n) < 0.2] = 1e4
    elif kind == "tiny":
        R = 2000.0 + rng.integers(0, 2, n)
    elif kind == "huge_span":
        R = rng.uniform(0, 1e9, n)
    elif kind == "negative":
        R = -R
    for model in (LogLinear(), MonotoneSpline()):
        model.fit(R, y)
        probe = np.array([-1e5, 0.0, 1000.0, 2048.0, 5000.0, 1e8])
        ang, flag = model.predict(probe)
        assert ang.shape == (6,) and flag.shape == (6,)
        assert np.all(np.isfinite(ang)), (kind, type(model).__name__, ang)
        json.dumps(model.to_dict(), allow_nan=False)
    X = np.column_stack([R, rng.uniform(0, 100, n)])
    ct = CrossTalk(neighbours=("other",)).fit(X, y)
    assert np.all(np.isfinite(ct.predict(np.array([[2000.0, 50.0], [0.0, 1e5]]))[0]))


def test_flat_sensor_says_so():
    m = LogLinear().fit(np.full(100, 2048.0), np.linspace(0, 50, 100))
    assert m.fallback_ == "constant" and m.notes_
    assert m.predict(np.array([2048.0]))[0][0] == pytest.approx(25.0, abs=1.0)
    m3 = LogLinear().fit(np.repeat([1000.0, 1004.0, 1008.0], 20), np.repeat([0.0, 10.0, 20.0], 20))
    assert m3.fallback_ == "linear"
    assert m3.predict(np.array([1004.0]))[0][0] == pytest.approx(10.0, abs=0.01)
    with pytest.raises(ValueError):
        LogLinear().fit(np.array([np.nan, 1.0]), np.array([1.0, np.nan]))


def test_spline_monotone_with_linear_extrapolation():
    rng = np.random.default_rng(3)
    R = rng.uniform(1000, 3000, 3000)
    truth = lambda r: 90 * np.tanh((r - 1500) / 700)            # noqa: E731, S-shaped: not Eq. 10
    y = truth(R) + rng.normal(0, 0.5, R.size)
    m = MonotoneSpline().fit(R, y)
    grid = np.linspace(1000, 3000, 400)
    ang, flag = m.predict(grid)
    assert np.all(np.diff(ang) >= -1e-9) and not flag[1:-1].any()
    assert np.sqrt(np.mean((ang - truth(grid)) ** 2)) < 1.5
    far, fl = m.predict(np.array([500.0, 400.0, 3500.0, 3600.0]))
    assert fl.all()
    assert far[0] - far[1] == pytest.approx(100 * m.slopes_[0])       # linear beyond the range
    assert far[3] - far[2] == pytest.approx(100 * m.slopes_[1])


def test_spline_goes_on_past_its_top_with_the_sensors_plateau():
    """A 5DT-like sensor (counts per degree rising to a plateau of 16, i.e. 1/16 deg/count at a high bend),
    fitted on noisy angles (SD 3 deg, as a reference angle) up to 85 deg: at 95-105 deg, past the fitted
    range, the spline reads the angle within its noise; going on with the chord of its last two knots it
    read it 2.6 deg RMS off (max 6), the top bin's median noise times the extrapolated counts."""
    def raw_of(phi, g=16.0, th=12.0, w=7.0):
        return 600 + g * w * np.logaddexp(0, (phi - th) / w)

    far = np.array([95.0, 100.0, 105.0])
    errs = []
    for seed in range(20):
        rng = np.random.default_rng(seed)
        phi = 85 * rng.beta(0.8, 1.3, 4000)                 # fewer samples at the top, as in a take
        m = MonotoneSpline().fit(raw_of(phi), phi + rng.normal(0, 3.0, phi.size))
        errs.append(m.predict(raw_of(far))[0] - far)
        assert m.slopes_[1] > 0
    errs = np.array(errs)
    assert np.sqrt(np.mean(errs[:, 1] ** 2)) < 1.8            # chord of the last two knots: 2.6
    assert np.abs(errs).max() < 4.0                            # chord: 7.5


def test_crosstalk_learns_the_neighbour():
    rng = np.random.default_rng(4)
    R = rng.uniform(1500, 3000, 3000)
    nb = rng.uniform(500, 2500, R.size)
    y = eq10(R) + 0.01 * (nb - 1500) + rng.normal(0, 0.3, R.size)
    X = np.column_stack([R, nb])
    ct = CrossTalk(neighbours=("nb",)).fit(X, y)
    assert ct.coef_[0] / ct.scale_[0] == pytest.approx(0.01, rel=0.05)
    plain = LogLinear().fit(R, y)
    assert np.sqrt(np.mean((ct.predict(X)[0] - y) ** 2)) < 0.5 * np.sqrt(np.mean((plain.predict(R)[0] - y) ** 2))
    # by name from a full glove row
    full = np.column_stack([nb, np.zeros(R.size), R])
    a1 = ct.predict(full, sensors=("nb", "x", "own"), own="own")[0]
    assert np.allclose(a1, ct.predict(X)[0])


@pytest.mark.parametrize("make", [
    lambda R, y, nb: LogLinear().fit(R, y),
    lambda R, y, nb: MonotoneSpline().fit(R, y),
    lambda R, y, nb: CrossTalk(neighbours=("a",)).fit(np.column_stack([R, nb]), y),
])
def test_round_trip_through_json(make):
    rng = np.random.default_rng(5)
    R = rng.uniform(1500, 3000, 800)
    nb = rng.uniform(0, 100, R.size)
    y = eq10(R) + 0.05 * nb
    m = make(R, y, nb)
    d = json.loads(json.dumps(m.to_dict(), allow_nan=False))
    m2 = model_from_dict(d)
    X = np.column_stack([R, nb]) if m.type_name == "crosstalk" else R
    a, f = m.predict(X)
    a2, f2 = m2.predict(X)
    assert np.array_equal(a, a2) and np.array_equal(f, f2)
    assert m2.raw_range_ == m.raw_range_
    with pytest.raises(ValueError):
        model_from_dict({**d, "type": "polynomial"})


def test_vectorised_grid_matches_one_solve_per_grid_point():
    from handcal.calibration.glove.models import _S_GRID

    rng = np.random.default_rng(6)
    R = rng.uniform(1500, 3000, 900)
    y = eq10(R) + rng.normal(0, 0.5, R.size)
    w = rng.uniform(0.2, 3.0, R.size)
    m = LogLinear()
    for sign in (1, -1):
        lo, hi = R.min(), R.max()
        cost, x0, res = m._grid(R, y, w, sign, lo, hi)
        u = m._u(R, sign, lo, hi)
        costs = []
        for s in _S_GRID:                       # the plain way: one weighted lstsq per grid point
            A = np.column_stack([np.ones_like(u), u, np.log(u + np.exp(s))])
            coef = np.linalg.lstsq(A * np.sqrt(w)[:, None], y * np.sqrt(w), rcond=None)[0]
            costs.append((np.sum(w * (A @ coef - y) ** 2), coef, s))
        best = min(costs, key=lambda c: c[0])
        assert x0[3] == best[2]
        assert np.allclose(x0[:3], best[1], rtol=1e-6, atol=1e-6)
        assert cost == pytest.approx(best[0], rel=1e-8)
        assert np.allclose(res, np.column_stack([np.ones_like(u), u, np.log(u + np.exp(best[2]))]) @ best[1] - y,
                           atol=1e-6)


@pytest.mark.parametrize("seed", [7, 8, 9])
def test_robust_refinement_reaches_scipy_least_squares_optimum(seed):
    from scipy.optimize import least_squares

    from handcal.calibration.glove.models import _S_BOUNDS, _robust_lm, _soft_l1_cost

    rng = np.random.default_rng(seed)
    u = rng.uniform(0, 1, 1500)
    y = 10 + 40 * u + 15 * np.log(u + 0.05) + rng.normal(0, 0.5, u.size)
    y[rng.random(u.size) < 0.05] += rng.normal(0, 30, 1)           # gross outliers
    w = rng.uniform(0.3, 3.0, u.size)
    f, x0 = 0.7, np.array([0.0, 30.0, 5.0, np.log(0.5)])
    x = _robust_lm(u, y, w, x0, f)
    sw = np.sqrt(w)
    ref = least_squares(lambda p: sw * (p[0] + p[1] * u + p[2] * np.log(u + np.exp(p[3])) - y), x0,
                        loss="soft_l1", f_scale=f, method="trf", x_scale="jac", max_nfev=2000,
                        ftol=1e-12, xtol=1e-12, gtol=1e-12,
                        bounds=([-np.inf] * 3 + [_S_BOUNDS[0]], [np.inf] * 3 + [_S_BOUNDS[1]]))
    ours, theirs = _soft_l1_cost(u, y, w, x, f), _soft_l1_cost(u, y, w, ref.x, f)
    assert ours <= theirs * (1 + 1e-5)
    grid = np.linspace(0, 1, 50)
    phi = lambda p: p[0] + p[1] * grid + p[2] * np.log(grid + np.exp(p[3]))      # noqa: E731
    assert np.max(np.abs(phi(x) - phi(ref.x))) < 0.05


def test_refit_from_previous_solution_matches_a_fresh_fit():
    rng = np.random.default_rng(10)
    R = rng.uniform(1500, 3000, 2000)
    y = eq10(R) + rng.normal(0, 0.3, R.size)
    m = LogLinear().fit(R, y)
    y2 = y + 0.5 * np.sin(R / 300.0)                  # what CrossTalk's next round hands the base model
    warm, fresh = m.refit(R, y2), LogLinear().fit(R, y2)
    grid = np.linspace(1500, 3000, 60)
    assert np.max(np.abs(warm.predict(grid)[0] - fresh.predict(grid)[0])) < 0.05
    assert warm.sign_ == fresh.sign_ and warm.fallback_ is None
    lin = LogLinear().fit(np.repeat([1000.0, 1004.0, 1008.0], 20), np.repeat([0.0, 10.0, 20.0], 20))
    assert lin.refit(np.repeat([1000.0, 1004.0, 1008.0], 20), np.repeat([0.0, 10.0, 21.0], 20)).fallback_ == "linear"


def test_fit_from_a_fit_on_more_samples_matches_a_fresh_fit():
    """The CV folds start from the fit on all CV samples (glove_fit.fit_sensor): from there the refinement
    must reach the fold's own optimum, not stay at the start."""
    from handcal.calibration.glove.models import _soft_l1_cost

    rng = np.random.default_rng(11)
    R = rng.uniform(1500, 3000, 2400)
    y = eq10(R) + 3.0 * np.sin(R / 200.0) * (R > 2200) + rng.normal(0, 0.4, R.size)
    full = LogLinear().fit(R, y)
    fold = R < 2700                                  # a fold that leaves out one end of the range
    warm, fresh = LogLinear().fit_from(full, R[fold], y[fold]), LogLinear().fit(R[fold], y[fold])
    assert warm.sign_ == fresh.sign_ and warm.fallback_ is None and warm.raw_range_ == fresh.raw_range_
    grid = np.linspace(R[fold].min(), R[fold].max(), 60)
    assert np.max(np.abs(warm.predict(grid)[0] - fresh.predict(grid)[0])) < 0.05
    assert np.max(np.abs(warm.predict(grid)[0] - full.predict(grid)[0])) > 0.1     # it did move off the start
    # the fold's robust optimum at the start's soft-L1 scale: a fresh fit with that scale does no better
    same_f = LogLinear(f_scale_deg=full.f_).fit(R[fold], y[fold])
    u = (R[fold] - warm.raw_range_[0]) / (warm.raw_range_[1] - warm.raw_range_[0])
    cost = lambda m: _soft_l1_cost(u, y[fold], np.ones(fold.sum()), m._to_x(m.k_, 1, *m.raw_range_), full.f_)  # noqa: E731
    assert warm.sign_ == same_f.sign_ == 1 and warm.f_ == full.f_ and cost(warm) <= cost(same_f) * (1 + 1e-6)
    # a start that cannot seed it (a fallback) just fits
    lin = LogLinear().fit(np.repeat([1000.0, 1004.0], 20), np.repeat([0.0, 10.0], 20))
    assert LogLinear().fit_from(lin, R, y).k_ == LogLinear().fit(R, y).k_
