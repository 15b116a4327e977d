"""The joint fit over time (calibration/angles/drift_fit.py, best_angles.py): known answers on a synthetic
planar chain with a known constant marker offset and a known slow drift, and the NaN contract on a
simulated session."""
from __future__ import annotations

import numpy as np
import pytest

from handcal.calibration.angles.drift_fit import DriftChainFit, OFFSET_INDEX
from handcal.calibration.cor.planar import chain_points, solve_angles

G = np.array([45.0, 26.0, 0.0, 9.0, 0.5, 0.0, 7.0, 0.5, 16.0, 6.0, 0.0, 0.0])     # a finger's planar chain
RATE, SECONDS = 100.0, 30.0


def _slow_drift(rng, t, rms_mm):
    """(N,6) mm the six marker offsets' slow drift: per offset three sines of 0.01-0.12 Hz with random phases,
    rms_mm RMS in all."""
    drift = np.zeros((t.size, 6))
    for j in range(6):
        for f in rng.uniform(0.01, 0.12, 3):
            drift[:, j] += rms_mm * np.sqrt(2 / 3) * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    return drift


def _drifting_markers(geometry, phi, drift, rng, noise_mm):
    """Markers (N,3,2) mm of the planar chain `geometry` at the angles phi (N,3) rad, the markers' offsets moved
    by drift (N,6) mm, with Gaussian noise of noise_mm drawn from rng."""
    g = np.tile(geometry, (phi.shape[0], 1))
    g[:, list(OFFSET_INDEX)] += drift
    _, _, m1, m2, m3 = chain_points(g, phi)
    return np.stack([m1, m2, m3], 1) + rng.normal(0.0, noise_mm, (phi.shape[0], 3, 2))


def _take(seed=0, drift_mm=1.0, noise_mm=0.1, h1_offset_mm=0.0):
    """A flexing finger (MCP, PIP, DIP in motion at 0.4-0.55 Hz) whose markers drift slowly (0.01-0.12 Hz,
    `drift_mm` RMS per component, in each marker's segment frame) and whose PIP marker sits `h1_offset_mm`
    higher than the model says all take long (a constant offset). -> (t, x, true angles, true drift)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(RATE * SECONDS)) / RATE
    phi = np.stack([0.6 * np.sin(2 * np.pi * 0.4 * t) + 0.5, 0.7 * (1 - np.cos(2 * np.pi * 0.55 * t)),
                    0.5 * (1 - np.cos(2 * np.pi * 0.55 * t + 0.3))], 1)
    drift = _slow_drift(rng, t, drift_mm)
    drift[:, 1] += h1_offset_mm
    x = _drifting_markers(G, phi, drift, rng, noise_mm)
    return t, x, phi, drift


def _rms_deg(a, b):
    return np.rad2deg(np.sqrt(np.mean((a - b) ** 2, axis=0)))


def test_recovers_the_angles_better_than_the_per_frame_fit_and_the_drift():
    t, x, phi, drift = _take(h1_offset_mm=1.0)
    ref = solve_angles(G, x)
    fit = DriftChainFit().fit(G, x, t, ref)
    e_ref, e_fit = _rms_deg(ref, phi), _rms_deg(fit.phi_, phi)
    # measured: per-frame 1.54 / 4.98 / 7.10 deg (MCP / PIP / DIP); the joint fit 0.21 / 1.29 / 2.96
    # (seeds 5 and 9: PIP 2.37 -> 0.58, 4.86 -> 1.10)
    assert e_ref[0] > 1.0 and e_ref[1] > 3.0
    assert e_fit[0] < 0.4 * e_ref[0] and e_fit[1] < 0.5 * e_ref[1]
    assert e_fit[2] < 0.7 * e_ref[2]
    # the PIP marker's drift (with its constant 1 mm offset) and the DIP marker's along the bone, recovered
    # (measured RMS error 0.38, 0.10, 0.29 of the drift's RMS; the constant offset within 0.15 mm)
    err = np.sqrt(np.mean((fit.drift_ - drift) ** 2, axis=0))
    size = np.sqrt(np.mean(drift ** 2, axis=0))
    assert (err[:3] < 0.55 * size[:3]).all()
    assert abs(np.mean(fit.drift_[:, 1]) - np.mean(drift[:, 1])) < 0.3
    assert fit.frames_.all() and fit.iterations_ >= 1 and np.isfinite(fit.cost_)


def test_without_drift_the_joint_fit_reads_what_the_per_frame_fit_reads():
    t, x, phi, _ = _take(seed=1, drift_mm=0.0)
    ref = solve_angles(G, x)
    fit = DriftChainFit().fit(G, x, t, ref)
    # measured: both 0.10 / 0.33 / 0.63 deg, the largest drift read 0.07 mm
    assert _rms_deg(ref, phi).max() < 0.8
    assert (np.abs(_rms_deg(fit.phi_, phi) - _rms_deg(ref, phi)) < 0.1).all()
    assert np.abs(fit.drift_).max() < 0.2


def test_a_wrong_roll_in_the_model_is_refitted_per_take():
    t, x, phi, _ = _take(seed=2)
    g = G.copy()
    g[4] += 0.15                       # the PIP marker's roll off by 0.15 of the joint angle
    ref = solve_angles(g, x)
    fit = DriftChainFit().fit(g, x, t, ref)
    # measured: PIP 4.63 -> 0.56 deg, the roll refitted to 0.54 (truth 0.5, the model said 0.65)
    assert _rms_deg(fit.phi_, phi)[1] < 0.25 * _rms_deg(ref, phi)[1]
    assert abs(fit.params_[4] - G[4]) < 0.08


def test_frames_without_all_markers_keep_the_start_and_every_attribute_is_set():
    t, x, phi, _ = _take(seed=3)
    x[100:130, 1] = np.nan
    ref = solve_angles(G, x)
    ref[100:130] = 0.25                 # whatever the per-frame method carried across the gap
    fit = DriftChainFit().fit(G, x, t, ref)
    assert not fit.frames_[100:130].any()
    np.testing.assert_array_equal(fit.phi_[100:130], ref[100:130])
    few = DriftChainFit().fit(G, x[:5], t[:5], ref[:5])
    for name in ("phi_", "drift_", "coef_", "knots_", "frames_", "params_", "iterations_", "cost_"):
        assert hasattr(few, name)
    assert few.iterations_ == 0 and not np.any(few.drift_)
    assert not np.any(fit.predict(np.array([-5.0, SECONDS + 5])))


def test_bad_drift_frame_is_refused():
    with pytest.raises(ValueError):
        DriftChainFit(frames=("world",))


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    from handcal.calibration.personalised.personalise import personalise
    from handcal.devices.files.session_io import load_session
    from handcal.devices.simulator import simulate_session

    folder = tmp_path_factory.mktemp("bestsim") / "S"
    simulate_session(folder, seed=0, duration_scale=0.35, occlusion=0.02, validation_repeats=1)
    session = load_session(folder)
    return session, personalise(session)


def test_session_best_angles_keep_the_reference_nan_contract(sim):
    from handcal.calibration.angles.best_angles import session_best_angles
    from handcal.calibration.angles.session_angles import trial_angles

    session, pers = sim
    ref = trial_angles(session, "reference", personalised=pers)
    best = session_best_angles(session, pers, ref)
    assert set(best) == set(ref)
    for name, tab in best.items():
        np.testing.assert_array_equal(np.isfinite(tab.values), np.isfinite(ref[name].values))
        assert tab.columns == ref[name].columns
        if not name.startswith("static"):
            assert np.nanmax(np.abs(tab.values - ref[name].values)) > 0.0     # it did refit


def _coupled_take(seed: int, noise_seed: int):
    """A take of `_take` (drift 1.5 mm) whose DIP follows the coupling 0.7 x PIP (+ 1.5 deg of its own), its
    markers with 0.1 mm noise: (t (N,) s, true phi (N,3) rad, markers (N,3,2) mm, per-frame angles (N,3) rad)."""
    t, _, phi, drift = _take(seed=seed, drift_mm=1.5)
    rng = np.random.default_rng(noise_seed)
    phi[:, 2] = 0.7 * phi[:, 1] + np.deg2rad(1.5) * np.sin(2 * np.pi * 0.3 * t + rng.uniform(0, 6))
    x = _drifting_markers(G, phi, drift, rng, 0.1)
    return t, phi, x, solve_angles(G, x)


def test_the_coupling_prior_carries_dip_where_the_distal_markers_drift():
    from handcal.hand_model.coupling import DipCoupling

    t, phi, x, ref = _coupled_take(seed=4, noise_seed=40)
    free = DriftChainFit().fit(G, x, t, ref)
    coupled = DriftChainFit().fit(G, x, t, ref, coupling=(DipCoupling.proportional(0.7), 0.0, 0.0, np.deg2rad(2.0)))
    e_ref, e_free, e_c = (_rms_deg(p, phi)[2] for p in (ref, free.phi_, coupled.phi_))
    # measured: DIP per-frame 7.69, joint fit 5.70, with the coupling 1.86 deg; PIP 5.54, 1.64, 2.35
    assert e_c < 0.5 * min(e_ref, e_free)
    assert _rms_deg(coupled.phi_, phi)[1] < 0.6 * _rms_deg(ref, phi)[1]


def test_best_is_a_method_trial_angles_and_the_pipeline_know(sim):
    from handcal.calibration.angles.methods import CALIBRATION_METHODS
    from handcal.calibration.angles.session_angles import trial_angles
    from handcal.calibration.pipeline import ProcessOptions, _target_table

    session, pers = sim
    assert "best" in CALIBRATION_METHODS
    ProcessOptions(calibrate_against={"fingers": "best", "thumb": "reference"})      # accepted
    names = [t.name for t in session.trials if t.markers][:3]
    ref = trial_angles(session, "reference", trials=names, personalised=pers)
    best = trial_angles(session, "best", trials=names, personalised=pers)
    name = names[-1]
    target = _target_table(ref[name], None, {"fingers": "best", "thumb": "reference"}, best=best[name])
    for j, c in enumerate(target.columns):
        src = best[name] if not c.startswith("thumb") else ref[name]
        k = src.columns.index(c)
        v = np.where(src.flags[:, k], np.nan, src.values[:, k]) if src.flags is not None else src.values[:, k]
        np.testing.assert_array_equal(target.values[:, j], v)


def test_the_band_sums_are_the_dense_design_matrix_sums():
    from handcal.calibration.angles.drift_fit import _Band, _design, _knots

    rng = np.random.default_rng(7)
    for span, n in ((30.0, 500), (3.0, 40), (61.3, 900)):
        t = np.sort(rng.uniform(0.0, span, n))
        t[-1] = span                                  # the end knot (only the last basis function non-zero)
        B = _design(_knots(0.0, span, 4.0), t)
        X = rng.normal(size=(n, 5))
        dense = np.tensordot(B, B[:, :, None] * X[:, None, :], axes=(0, 0))
        np.testing.assert_allclose(_Band(B).gram(X), dense, rtol=1e-12, atol=1e-12)


def test_a_finger_without_a_measured_coupling_keeps_the_reference_angles(sim):
    """A finger whose DIP-PIP coupling is the paper's c (not measured, or not told from it by the
    cross-validation) has no prior; refitted without one the drift takes its DIP (the child's index: 12.6
    against the reference's 8.7 deg), so `best` gives it the reference method's PIP and DIP, and says so."""
    import copy

    from handcal.calibration.angles.best_angles import session_best_angles, unrefitted
    from handcal.calibration.angles.session_angles import trial_angles
    from handcal.calibration.personalised.coupling_fit import CouplingFit
    from handcal.core.notices import Warnings

    session, pers = sim
    names = [t.name for t in session.trials if t.markers and t.kind in ("flexion", "pip_dip_fe", "static")]
    ref = trial_angles(session, "reference", trials=names, personalised=pers)
    p = copy.copy(pers)
    p.coupling = {**pers.coupling, "index": CouplingFit("index").fallback("a test")}
    p.coupling_held = {k: v for k, v in pers.coupling_held.items() if k != "index"}
    assert set(unrefitted(p, p.reference_zero, ("flexion", "pip_dip_fe"))) == {"index"}
    w = Warnings()
    best = session_best_angles(session, p, ref, warnings=w)
    assert any(n.message.startswith("best: index DIP-PIP coupling") for n in w.warnings)
    for name, tab in best.items():
        if name.startswith("static"):
            continue
        for c in tab.columns:
            k = tab.columns.index(c)
            same = np.array_equal(tab.values[:, k], ref[name].values[:, k], equal_nan=True)
            if c in ("index_pip_fe", "index_dip_fe"):
                assert same, (name, c)          # the old code refitted these without a prior
            elif c in ("middle_dip_fe", "ring_dip_fe"):
                assert not same, (name, c)      # the others with their prior still refitted


def test_more_iterations_never_raise_the_objective(sim):
    """The Gauss-Newton step is halved until the objective goes down: more iterations never end higher
    (undamped, on this simulated session the pip_dip_fe middle fit went 136.18 -> 137.10 from 5 to 10
    iterations and the thumb_circumduction little fit 125.39 -> 130.16 from 20 to 40)."""
    from handcal.calibration.angles.best_angles import best_tracks
    from handcal.devices.files.session_io import load_trial_markers

    session, pers = sim
    for name, fingers in (("pip_dip_fe", ("middle", "little")), ("thumb_circumduction", ("little",))):
        trial = session.trial(name)
        markers = load_trial_markers(session, trial)
        costs = []
        for k in (5, 10, 20, 40):
            _, fits, _ = best_tracks(markers, pers, fingers, DriftChainFit(max_iter=k), (1, 2),
                                     pers.reference_zero, trial.kind, True)
            costs.append([fits[f].cost_ for f in fingers])
        costs = np.array(costs)
        assert np.isfinite(costs).all()
        assert (np.diff(costs, axis=0) <= 1e-6 * costs[0]).all(), (name, costs)


def test_a_coupling_curve_off_by_its_gain_is_refitted_from_the_dips_fast_changes():
    from handcal.hand_model.coupling import DipCoupling

    t, phi, x, ref = _coupled_take(seed=5, noise_seed=45)
    # the session's curve reads the DIP at 0.55 x PIP where it is 0.7 x PIP (a reference DIP whose changes read
    # 0.79 of the truth's): with its gain fixed the prior pulls DIP off; refitted, the fast changes set it
    low = (DipCoupling.proportional(0.55), 0.0, 0.0, np.deg2rad(2.0))
    fixed = DriftChainFit().fit(G, x, t, ref, coupling=low)
    refit = DriftChainFit(coupling_gain_sd=0.2).fit(G, x, t, ref, coupling=low)
    e_fixed, e_refit = _rms_deg(fixed.phi_, phi)[2], _rms_deg(refit.phi_, phi)[2]
    # measured: DIP 6.23 deg with the gain fixed, 1.82 refitted (the curve's gain 1.238: 0.681 x PIP)
    assert fixed.coupling_gain_ == 1.0
    assert abs(refit.coupling_gain_ * 0.55 - 0.7) < 0.04
    assert e_refit < 0.4 * e_fixed and e_refit < 2.5
    # with the right curve the gain stays near 1 and DIP reads as with it fixed (measured 1.49 / 1.81 deg: the
    # gain's prior is weak, the drift takes a little more of the DIP)
    right = (DipCoupling.proportional(0.7), 0.0, 0.0, np.deg2rad(2.0))
    a = DriftChainFit().fit(G, x, t, ref, coupling=right)
    b = DriftChainFit(coupling_gain_sd=0.2).fit(G, x, t, ref, coupling=right)
    assert abs(b.coupling_gain_ - 1.0) < 0.04
    assert _rms_deg(b.phi_, phi)[2] < 2.5 and _rms_deg(a.phi_, phi)[2] < 2.5
    # without a coupling there is no gain to fit
    assert DriftChainFit(coupling_gain_sd=0.2).fit(G, x, t, ref).coupling_gain_ == 1.0


def test_the_session_gain_combines_the_takes_by_what_each_saw():
    from handcal.calibration.angles.best_angles import _ScaledCurve, session_gains
    from handcal.hand_model.coupling import DipCoupling

    a, h = ("index", "free"), ("index", "held")
    # a take that saw the finger flex (posterior SD 0.05 against the prior's 0.2) sets the gain; one that did
    # not (its posterior the prior) adds nothing; two alike agree, a little nearer their data than either
    assert session_gains([(a, 1.2, 0.05), (a, 1.0, 0.2)], 0.2)[a] == pytest.approx(1.2)
    data = (400 * 1.2 - 25) / 375
    assert session_gains([(a, 1.2, 0.05), (a, 1.2, 0.05)], 0.2)[a] == pytest.approx((25 + 2 * 375 * data) / 775)
    # curves apart (free flexion, MCP held) apart; a take without a finite posterior is left out
    g = session_gains([(a, 1.1, 0.05), (h, 0.9, 0.05), (h, 2.0, float("inf"))], 0.2)
    assert g[a] == pytest.approx(1.1) and g[h] == pytest.approx(0.9)
    c = _ScaledCurve(DipCoupling.proportional(0.5), 1.2)
    assert c(np.array([1.0]))[0] == pytest.approx(0.6) and c.slope(np.array([0.3]))[0] == pytest.approx(0.6)


GT = np.array([46.0, 32.0, 0.0, 8.0, 0.5, 0.0, 7.0, 0.5, 18.0, 6.0, 0.0, 0.0])     # a thumb's planar chain


def _thumb_take(seed: int):
    """A thumb flexing its MCP and IP (0.3, 0.45 Hz) whose MCP1, IP1 and TIP1 drift slowly (0.01-0.12 Hz, 0.5 mm
    RMS per component, in each marker's segment frame), 0.2 mm noise: (t, true phi, markers, per-frame angles)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(RATE * SECONDS)) / RATE
    phi = np.stack([0.2 * np.sin(2 * np.pi * 0.2 * t) + 0.3, 0.5 * (1 - np.cos(2 * np.pi * 0.3 * t)),
                    0.6 * (1 - np.cos(2 * np.pi * 0.45 * t + 0.7))], 1)
    drift = _slow_drift(rng, t, 0.5)
    x = _drifting_markers(GT, phi, drift, rng, 0.2)
    return t, phi, x, solve_angles(GT, x)


def test_the_thumbs_ip_refitted_over_the_take_keeps_the_per_frame_level():
    """The thumb's IP refitted as `best` refits it (the drift's prior THUMB_DRIFT_SD_MM, the take's level the
    per-frame reading's): the drift's changes within the take are taken out of the IP, its mean over the take
    is the per-frame reading's, and the thumb's other angles are left as they were."""
    from handcal.calibration.angles.best_angles import THUMB_REFIT, thumb_fit_of, thumb_level

    for seed in range(4):
        t, phi, x, ref = _thumb_take(seed)
        f = thumb_fit_of(DriftChainFit()).fit(GT, x, t, ref)
        ip = thumb_level(f.phi_, ref, f.frames_, THUMB_REFIT)
        # measured: IP per-frame 3.40 / 2.47 / 3.12 / 3.14 deg, refitted 1.77 / 1.82 / 1.87 / 2.42
        assert _rms_deg(ip, phi)[2] < 0.8 * _rms_deg(ref, phi)[2], seed
        assert np.mean(ip[:, 2] - ref[:, 2]) == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_array_equal(ip[:, :2], f.phi_[:, :2])
    # no complete frame: nothing moved
    np.testing.assert_array_equal(thumb_level(f.phi_, ref, np.zeros(len(t), bool), THUMB_REFIT), f.phi_)


def test_best_refits_the_thumbs_ip_only_and_says_where_it_cannot(sim):
    """`best` gives the thumb's IP from the joint fit (before 2026-12-24 every thumb column was the reference
    method's); its CMC and MCP stay the reference method's, and a take without the thumb's three markers keeps
    the reference thumb, with a warning line."""
    from handcal.calibration.angles.best_angles import session_best_angles
    from handcal.calibration.angles.session_angles import trial_angles
    from handcal.core.notices import Warnings

    session, pers = sim
    names = [t.name for t in session.trials if t.markers and t.kind in ("static", "thumb_mcp_ip_fe", "flexion")]
    ref = trial_angles(session, "reference", trials=names, personalised=pers)
    w = Warnings()
    best = session_best_angles(session, pers, ref, warnings=w)
    for name, tab in best.items():
        k = {c: tab.columns.index(c) for c in ("thumb_cmc_fe", "thumb_cmc_abad", "thumb_mcp_fe", "thumb_ip_fe")}
        for c in ("thumb_cmc_fe", "thumb_cmc_abad", "thumb_mcp_fe"):
            np.testing.assert_allclose(tab.values[:, k[c]], ref[name].values[:, k[c]], atol=1e-9, err_msg=c)
        if not name.startswith("static"):
            assert np.nanmax(np.abs(tab.values[:, k["thumb_ip_fe"]] - ref[name].values[:, k["thumb_ip_fe"]])) > 0.1
    assert not any("thumb is not refitted" in n.message for n in w.warnings)
    import dataclasses

    from handcal.devices.files.session_io import load_trial_markers

    name = [n for n in names if not n.startswith("static")][0]
    m = load_trial_markers(session, session.trial(name))
    pts = m.points.copy()
    pts[:, m.index("TIP1")] = np.nan
    w2 = Warnings()
    session_best_angles(session, pers, {name: ref[name]}, markers={name: dataclasses.replace(m, points=pts)},
                        warnings=w2)
    assert any(n.message.startswith(f"best: the thumb is not refitted in {name}") for n in w2.warnings)


def test_best_refits_the_fingers_mcp_fe_and_reads_it_nearer_the_truth(sim):
    """`best` refits the fingers' MCP f-e too (DEFAULT_REFIT (0, 1, 2)): in the take that moves the MCP it
    reads nearer the simulator's truth than the reference method; refitting it moves no other column (the fits
    are the same; PIP, DIP and the thumb's IP are those of refit (1, 2)), and ab-ad and the thumb's CMC and MCP
    stay the reference's."""
    from handcal.calibration.angles.angle_table import AngleTable
    from handcal.calibration.angles.best_angles import session_best_angles
    from handcal.calibration.angles.session_angles import trial_angles
    from handcal.devices.simulator.session import truth_folder
    from handcal.hand_model.digits import FINGERS

    session, pers = sim
    names = ["static", "mcp_fe", "flexion"]
    ref = trial_angles(session, "reference", trials=names, personalised=pers)
    best = session_best_angles(session, pers, ref)
    pipdip = session_best_angles(session, pers, ref, refit=(1, 2))
    mcp = [f"{f}_mcp_fe" for f in FINGERS]
    for name in names[1:]:
        tab = best[name]
        for k, c in enumerate(tab.columns):
            same_ref = np.array_equal(tab.values[:, k], ref[name].values[:, k], equal_nan=True)
            same_pipdip = np.array_equal(tab.values[:, k], pipdip[name].values[:, k], equal_nan=True)
            if c in mcp:
                assert not same_ref and not same_pipdip, (name, c)     # the old default kept these
            elif c.endswith(("_pip_fe", "_dip_fe")) or c == "thumb_ip_fe":
                assert same_pipdip, (name, c)
            else:
                assert same_ref, (name, c)
    truth = AngleTable.read_csv(truth_folder(session.path) / "mcp_fe.angles.csv")
    err = lambda t: np.sqrt(np.nanmean(np.concatenate([t.column(c) - truth.column(c) for c in mcp]) ** 2))
    # measured: MCP f-e pooled over the fingers 0.55 deg reference, 0.46 refitted (the flexion take of this short
    # session 0.68 / 0.71; five full sessions per column 0.94-1.09 -> 0.91-1.04 nominal, docs/benchmarks.md)
    assert err(best["mcp_fe"]) < 0.9 * err(ref["mcp_fe"])


def test_best_says_which_markers_are_not_in_the_file_when_a_coupling_or_the_thumb_cannot_be_fitted(sim):
    """A finger whose coupling was not fitted because its DIP marker is not in the marker file, and a thumb
    whose IP1 is not in it, are said by the missing labels ("DIP2 is not in the marker file"), not as a
    coupling "not fitted" or "fewer than 10 frames" (the DFKI recording has no DIP or IP1 marker); with the
    markers in the file the old reasons stay."""
    import copy

    from handcal.calibration.angles.best_angles import session_best_angles
    from handcal.calibration.angles.session_angles import trial_angles
    from handcal.calibration.personalised.coupling_fit import CouplingFit
    from handcal.core.notices import Warnings
    from handcal.devices.files.session_io import load_trial_markers

    session, pers = sim
    names = [t.name for t in session.trials if t.markers and t.kind in ("flexion", "static")][:2]
    ref = trial_angles(session, "reference", trials=names, personalised=pers)
    p = copy.copy(pers)
    p.coupling = {**pers.coupling, "index": CouplingFit("index").fallback("a test")}
    p.coupling_held = {k: v for k, v in pers.coupling_held.items() if k != "index"}
    full = Warnings()
    session_best_angles(session, p, ref, warnings=full)
    said = [n.message for n in full.warnings]
    assert any(m.startswith("best: index DIP-PIP coupling (flexion) not fitted;") for m in said), said
    assert not any("not in the marker file" in m for m in said), said
    reduced = {}
    for t in session.trials:
        if t.markers:
            m = load_trial_markers(session, t)
            reduced[t.name] = m.subset([lab for lab in m.labels if lab not in ("DIP2", "IP1")])
    w = Warnings()
    session_best_angles(session, p, ref, markers=reduced, warnings=w)
    said = [n.message for n in w.warnings]
    assert any(m.startswith("best: index DIP-PIP coupling not fitted: DIP2 is not in the marker file;")
               for m in said), said
    assert any(m.startswith(f"best: the thumb is not refitted in {', '.join(ref)}: IP1 is not in the marker file;")
               for m in said), said
    assert not any("fewer than" in m for m in said), said


def test_the_coupling_prior_is_refitted_on_the_angles_it_is_given(sim):
    """`refitted_coupling` refits the coupling and the held coupling (`coupling_on_tables`) on the tables given:
    the coupling's takes' DIP set to exactly 0.5 x PIP (plus 0.3 deg of noise), the extended takes' DIP 0, the
    refitted curves read DIP 30 deg at PIP 60 and their cross-validated RMS (the prior's SD) falls to the noise's
    order; the session's fits (on the reference angles) are left as they were, and so are the model's own curves
    (the IK's and the live angles' DIP: not refitted, docs/benchmarks.md 2026-12-25)."""
    import dataclasses

    from handcal.calibration.angles.best_angles import refitted_coupling
    from handcal.calibration.angles.session_angles import trial_angles
    from handcal.core.trial_kinds import COUPLING_SOURCES, EXTENDED_KINDS
    from handcal.hand_model.digits import FINGERS

    session, pers = sim
    names = [t.name for t in session.trials if t.markers and not t.validation
             and t.kind in (*COUPLING_SOURCES, *EXTENDED_KINDS)]
    ref = trial_angles(session, "reference", trials=names, personalised=pers)
    rng = np.random.default_rng(3)
    tables = {}
    for n, t in ref.items():
        v = t.values.copy()
        for f in FINGERS:
            p, d = t.columns.index(f"{f}_pip_fe"), t.columns.index(f"{f}_dip_fe")
            if session.trial(n).kind in EXTENDED_KINDS:
                v[:, p], v[:, d] = 0.0, 0.0
            else:
                v[:, d] = 0.5 * v[:, p] + rng.normal(0.0, 0.3, len(v))
        tables[n] = dataclasses.replace(t, values=v)
    before = {f: (pers.coupling[f].predict([60.0])[0], pers.coupling[f].cv_rms_deg_) for f in FINGERS}
    p = refitted_coupling(session, pers, tables)
    assert pers.coupling_held, "the simulated session has a pip_dip_fe take"
    for f in FINGERS:
        for fit in (p.coupling[f], p.coupling_held.get(f)):
            if fit is None:
                continue
            assert fit.provenance_.startswith("the best angles"), fit.provenance_
            assert abs(fit.predict([60.0])[0] - 30.0) < 1.0, (f, fit.predict([60.0]))
            assert fit.cv_rms_deg_ < 1.0, (f, fit.cv_rms_deg_)
        assert (pers.coupling[f].predict([60.0])[0], pers.coupling[f].cv_rms_deg_) == before[f]
        assert pers.coupling[f].cv_rms_deg_ > 1.0       # the reference's: the refit's SD is not the session's
        model_dip = float(np.rad2deg(p.model.fingers[f].dip(np.deg2rad(60.0))))
        assert abs(model_dip - before[f][0]) < 1e-9, (f, model_dip, before[f][0])


def test_best_reads_its_trials_again_with_the_coupling_refitted_on_its_own_angles(sim):
    """The method (COUPLING_REFIT): the coupling's takes read with the session's coupling, the coupling
    refitted on those `best` angles (`refitted_coupling`), the trials read again with it; asked for the pip_dip_fe
    take alone, the flexion take (the coupling's) is read first all the same."""
    from handcal.calibration.angles.best_angles import COUPLING_REFIT, refitted_coupling, session_best_angles
    from handcal.calibration.angles.session_angles import trial_angles

    assert COUPLING_REFIT
    session, pers = sim
    ref = trial_angles(session, "reference", personalised=pers)
    names = [t.name for t in session.trials if t.markers and not t.validation]
    ref = {n: ref[n] for n in names}
    want = {"pip_dip_fe": ref["pip_dip_fe"]}
    own = [t.name for t in session.trials if t.markers and not t.validation and t.kind in ("flexion", "pip_dip_fe")]
    assert sorted(own) == ["flexion", "pip_dip_fe"]
    # the coupling's takes not asked for, and the anchors, on the reference tables the coupling was fitted on
    one = session_best_angles(session, pers, {"pip_dip_fe": ref["pip_dip_fe"],
                                              "flexion": pers.reference_tables["flexion"]}, coupling_refit=False)
    anchors = {t.name: pers.reference_tables[t.name] for t in session.trials
               if t.kind in ("mcp_fe", "abad") and not t.validation and t.markers}
    assert anchors
    p = refitted_coupling(session, pers, {**anchors, **one})
    two = session_best_angles(session, p, want, coupling_refit=False)
    got = session_best_angles(session, pers, want)
    old = session_best_angles(session, pers, want, coupling_refit=False)
    np.testing.assert_array_equal(got["pip_dip_fe"].values, two["pip_dip_fe"].values)
    assert not np.array_equal(got["pip_dip_fe"].values, old["pip_dip_fe"].values, equal_nan=True)
