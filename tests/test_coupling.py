"""The DIP-PIP coupling: the curve, its fit, the model choice, the fallbacks, and where DIP is inferred."""
import json

import numpy as np
import pytest

from handcal.calibration.personalised.coupling_fit import CouplingFit, fit_finger
from handcal.hand_model import DipCoupling, HandModel, finger_ik, finger_marker
from handcal.hand_model.digits import FINGERS

RNG = np.random.default_rng(15)


def _trials(curve, n_trials=3, frames=600, noise=1.5, rng=RNG, top=100.0):
    """Open-close flexion cycles with pauses: PIP (deg) and DIP = curve(PIP) + smooth noise (deg)."""
    pips, dips = [], []
    for _ in range(n_trials):
        t = np.linspace(0, 1, frames)
        pip = top * 0.5 * (1 - np.cos(2 * np.pi * 3 * t)) * rng.uniform(0.85, 1.0)
        wobble = np.convolve(rng.normal(0, noise, frames + 30), np.ones(30) / np.sqrt(30), "valid")[:frames]
        pips.append(pip + rng.normal(0, 0.3, frames))
        dips.append(curve(pip) + wobble)
    return pips, dips


def test_curve_evaluates_its_slope_and_round_trips():
    c = DipCoupling("monotone", np.deg2rad([0, 30, 60, 90]), [0.3, 0.9, 1.2, 0.5], 0.0)
    p = np.deg2rad(np.linspace(-20, 120, 701))
    d = c(p)
    assert np.all(np.diff(d) >= -1e-12)                                  # non-decreasing
    assert np.allclose(np.gradient(d, p), c.slope(p), atol=2e-3)         # C1, slope = derivative
    assert c(0.0) == 0.0 and np.isclose(c(np.deg2rad(120)), c(np.deg2rad(90)) + 0.5 * np.deg2rad(30))
    back = DipCoupling.from_dict(json.loads(json.dumps(c.to_dict())))
    assert np.allclose(back(p), d) and back.kind == "monotone"
    prop = DipCoupling.proportional(0.7)
    assert np.allclose(prop(p), 0.7 * p) and np.isclose(prop.ratio, 0.7)
    aff = DipCoupling.affine(np.deg2rad(5), 0.5)
    assert np.allclose(aff(p), np.deg2rad(5) + 0.5 * p)
    with pytest.raises(ValueError):
        DipCoupling("monotone", [0.0, 0.5], [0.5, -0.2], 0.0)       # a decreasing DIP is not a coupling


def test_fit_recovers_a_known_proportional_coupling():
    pips, dips = _trials(lambda p: 0.7 * p)
    fit = CouplingFit("index").fit(pips, dips, trials=("f1", "f2", "f3"))
    assert fit.model_ == "proportional"
    assert abs(fit.params_["c"] - 0.7) < 0.02 and 0 < fit.params_sd_["c"] < 0.02
    assert fit.cv_method_.startswith("leave-one-trial-out (3 trials)")
    assert 0.5 < fit.cv_rms_deg_ < 3.0 and fit.candidates_["paper"] > 10 * fit.cv_rms_deg_
    assert fit.provenance_ == "reference angles of the flexion takes f1, f2 and f3" and fit.notes_ == ()
    assert np.allclose(fit.predict([50.0, 100.0]), [35.0, 70.0], atol=1.5)
    back = CouplingFit.from_dict(json.loads(json.dumps(fit.to_dict())))
    assert back.model_ == fit.model_ and np.allclose(back.predict([10, 80]), fit.predict([10, 80]))


def test_the_coupling_table_names_each_candidate_in_full():
    """The candidates' cell of the coupling table (CLI and report): whole model names, not 'pape 6.10 prop 2.87'."""
    from handcal.calibration.checks.validation import coupling_table
    from handcal.calibration.personalised.coupling_fit import MODELS

    pips, dips = _trials(lambda p: 0.7 * p)
    fit = CouplingFit("index").fit(pips, dips, trials=("f1", "f2", "f3"))
    table = coupling_table({"index": fit})
    k = next(i for i, c in enumerate(table.columns) if c.startswith("CV RMS of each candidate"))
    cell = table.rows[0][k]
    want = [m for m in MODELS if m in fit.candidates_]
    assert cell == ", ".join(f"{m} {fit.candidates_[m]:.2f}" for m in want) and "paper" in want, cell


@pytest.mark.parametrize("name, curve, expect", [
    ("paper's c", lambda p: 0.32 * p, "paper"),
    ("with an intercept", lambda p: 8.0 + 0.5 * p, "affine"),
    ("DIP lags, then catches up", lambda p: 90.0 * (np.clip(p, 0, None) / 100.0) ** 1.8, "monotone"),
])
def test_cross_validation_chooses_the_model_that_made_the_data(name, curve, expect):
    pips, dips = _trials(curve, noise=1.0)
    fit = CouplingFit("index").fit(pips, dips, trials=("a", "b", "c"))
    assert fit.model_ == expect, (name, fit.candidates_)
    grid = np.linspace(5, 95, 10)
    assert np.sqrt(np.mean((fit.predict(grid) - curve(grid)) ** 2)) < 2.0


def test_one_trial_is_cross_validated_by_blocks():
    pips, dips = _trials(lambda p: 0.6 * p, n_trials=1, frames=1200)
    fit = CouplingFit("ring").fit(pips, dips, trials=("flexion",))
    assert fit.cv_method_.startswith("4 contiguous blocks of one trial") and fit.model_ == "proportional"


def test_extended_trials_score_a_curve_at_the_static_pose():
    """A reference offset in the flexion trial alone looks like an intercept; the extended trials (PIP and
    DIP at their zero) held out as one more fold make the curve through the static pose win."""
    pips, dips = _trials(lambda p: 0.6 * p, n_trials=1, frames=1200)
    dips = [d - 3.0 * (p < 40) for p, d in zip(pips, dips)]          # biased near extension
    free = CouplingFit("middle").fit(pips, dips)
    anchor = (RNG.normal(0, 0.8, 2000), RNG.normal(0, 1.0, 2000))
    anchored = CouplingFit("middle").fit(pips, dips, anchor=anchor)
    assert free.model_ == "affine" and free.predict([0.0])[0] < -2.0
    assert "extended trials" in anchored.cv_method_
    assert anchored.model_ != "affine" and abs(anchored.predict([0.0])[0]) < 0.5


def test_fallbacks_say_where_the_coupling_came_from():
    pips, dips = _trials(lambda p: 0.8 * p, n_trials=2)
    held = fit_finger("little", {"pip_dip_fe": (pips, dips, ["pip_dip_fe"])})
    assert held.provenance_ == "reference angles of the pip_dip_fe take (MCP held; no free flexion)"
    assert any("pip_dip_fe" in n and "free flexion" in n for n in held.notes_)
    assert abs(held.predict([90.0])[0] - 72.0) < 3.0
    flat = ([np.full(300, 5.0)], [np.full(300, 2.0)], ["flexion"])     # PIP never moved
    both = fit_finger("little", {"flexion": flat, "pip_dip_fe": (pips, dips, ["pd"])})
    assert both.provenance_.startswith("reference angles of the pip_dip_fe take pd (MCP held") and "PIP spans only" in " ".join(both.notes_)
    none = fit_finger("ring", {})
    assert none.provenance_ == "paper" and none.model_ == "paper" and none.params_ == {"c": 0.16}
    assert "not measured" in none.notes_[0] and "0.16" in none.notes_[0]
    assert np.allclose(none.predict([50.0]), [8.0])


def test_hand_model_carries_the_curve_and_older_files_load():
    m = HandModel.anthropometric(190, 85)
    curve = DipCoupling("monotone", np.deg2rad([0, 40, 80]), [0.4, 0.9, 0.7], 0.0)
    m2 = m.with_finger("index", provenance="reference angles (flexion: f)", coupling=curve.ratio, coupling_curve=curve)
    assert m2.fingers["index"].provenance["coupling"] == "reference angles (flexion: f)"
    d = json.loads(json.dumps(m2.to_dict()))
    back = HandModel.from_dict(d)
    p = np.deg2rad([10.0, 50.0, 90.0])
    assert np.allclose(back.fingers["index"].dip(p), curve(p))
    del d["fingers"]["index"]["coupling_curve"]                         # a file written before the curve
    old = HandModel.from_dict(d)
    assert old.fingers["index"].coupling_curve is None
    assert np.allclose(old.fingers["index"].dip(p), curve.ratio * p)


def test_ik_round_trip_with_a_non_linear_coupling():
    """The 1-D solve of the skin-aware marker is exact for any monotone DIP(PIP)."""
    from handcal.hand_model.ik_finger import reach_curve

    m = HandModel.anthropometric(190, 85)
    curve = DipCoupling("monotone", np.deg2rad([0, 35, 70, 105]), [0.4, 1.1, 0.9, 0.6], 0.0)
    m = m.with_finger("middle", coupling=curve.ratio, coupling_curve=curve)
    pip = np.deg2rad(np.linspace(0, 100, 400))
    q = np.column_stack([np.full_like(pip, 0.05), 0.5 * pip, pip, np.clip(curve(pip), None, m.limits.finger[3, 1])])
    mk = finger_marker(m, "middle", q, roll=0.5, slide=1.0)
    cur = reach_curve(m, "middle", 0.5, 1.0)
    ok = np.abs(pip - cur.p_star) > np.deg2rad(0.05)
    res = finger_ik(m, "middle", mk, branch=pip >= cur.p_star, roll=0.5, slide=1.0)
    assert np.rad2deg(np.abs(res.q[ok] - q[ok])).max() < 1e-4


def test_live_angles_infer_dip_through_the_given_coupling():
    from handcal.calibration.live.live_angles import LiveAngleEstimator, fitted_coupling
    from handcal.devices.glove import GloveData  # noqa: F401  (devices importable without Qt)

    est = LiveAngleEstimator(190, 85, "right", marker_set="ik", coupling={"index": 0.8})
    assert np.isclose(est.geometry.model.fingers["index"].coupling, 0.8)
    assert np.isclose(est.geometry.model.fingers["middle"].coupling, 0.36)   # the paper's where none is given

    class P:
        model = est.geometry.model
    assert np.isclose(fitted_coupling(P())["index"](1.0), 0.8)


@pytest.fixture(scope="module")
def fixed_coupling_session(tmp_path_factory):
    from handcal.devices.files.session_io import load_session
    from handcal.devices.simulator import simulate_session

    folder = tmp_path_factory.mktemp("cpl") / "S"
    simulate_session(folder, seed=4, duration_scale=0.6, validation_repeats=1, coupling=0.8)
    return load_session(folder)


def test_session_coupling_is_measured_from_the_flexion_trial(fixed_coupling_session):
    """A subject whose free-flexion coupling is 0.8 (the simulator's override) is measured so, not read as the
    paper's; the personalised model, its JSON and the IK's model carry it."""
    from handcal.calibration.angles.ik_angles import model_for_kind
    from handcal.calibration.personalised.personalise import personalise
    from handcal.calibration.personalised.personalised_model import PersonalisedModel

    pers = personalise(fixed_coupling_session)
    for f in FINGERS:
        fit = pers.coupling[f]
        assert fit.provenance_ == "reference angles of the flexion take", f
        ratio = fit.predict([80.0])[0] / 80.0
        assert 0.65 < ratio < 0.95, (f, fit.model_, fit.params_)           # the reference DIP's own error ~10 %
        assert pers.provenance[f"{f}.coupling"] == fit.provenance_
        assert np.isclose(np.rad2deg(pers.model.fingers[f].dip(np.deg2rad(80.0))), fit.predict([80.0])[0])
        # the pip_dip_fe trial (MCP held) has its own coupling, and the IK of such a trial uses it
        held = pers.coupling_held[f]
        assert held.provenance_.startswith("reference angles of the pip_dip_fe take")
        m = model_for_kind(pers, "pip_dip_fe")
        assert np.isclose(np.rad2deg(m.fingers[f].dip(np.deg2rad(80.0))), held.predict([80.0])[0])
    back = PersonalisedModel.from_dict(json.loads(json.dumps(pers.to_dict())))
    assert back.coupling["index"].model_ == pers.coupling["index"].model_


def test_no_flexion_trial_falls_back_to_pip_dip_fe_then_to_the_paper(fixed_coupling_session):
    from handcal.calibration.personalised.personalise import personalise
    from handcal.devices.files.session_io import load_trial_markers

    s = fixed_coupling_session
    data = {t.kind: load_trial_markers(s, t) for t in s.trials if not t.validation and t.kind != "flexion"}
    pers = personalise(data, s.subject.hand_length_mm, s.subject.palm_width_mm)
    assert all(pers.coupling[f].provenance_.startswith("reference angles of the pip_dip_fe take") for f in FINGERS)
    assert any("no free flexion" in n or "free flexion may" in n for n in pers.notes)
    del data["pip_dip_fe"]
    pers = personalise(data, s.subject.hand_length_mm, s.subject.palm_width_mm)
    assert all(pers.coupling[f].provenance_ == "paper" for f in FINGERS)
    assert np.isclose(pers.model.fingers["index"].coupling, 0.32)
    assert any("not measured" in n for n in pers.notes)


def test_simulate_coupling_override_on_the_command_line(tmp_path, capsys):
    from handcal.app.cli.main import main

    assert main(["simulate", str(tmp_path / "a"), "--seed", "2", "--duration-scale", "0.1", "--coupling", "0.8"]) == 0
    geo = json.loads((tmp_path / "a.truth" / "geometry.json").read_text())
    assert all(v == 0.8 for v in geo["dip_pip_coupling"].values())
    free = geo["subject"]["fingers"]["index"]
    assert free["dip_pip_coupling_free"]["shape"] == 0.0 and free["dip_pip_coupling_pip_dip_fe"]["ratio"] != 0.8
    assert main(["simulate", str(tmp_path / "b"), "--duration-scale", "0.1", "--coupling", "0.3,0.4,0.5,0.6"]) == 0
    geo = json.loads((tmp_path / "b.truth" / "geometry.json").read_text())
    assert [geo["dip_pip_coupling"][f] for f in FINGERS] == [0.3, 0.4, 0.5, 0.6]
    capsys.readouterr()
    assert main(["simulate", str(tmp_path / "c"), "--coupling", "2.5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--coupling" in err[0] and not (tmp_path / "c").exists()


def test_numpy_solvers_match_scipy():
    """The monotone fit's non-negative least squares and the IK smoother's pentadiagonal solve are numpy-only
    (no scipy import on `process`'s path); they agree with scipy's."""
    from scipy.linalg import solveh_banded
    from scipy.optimize import nnls

    from handcal.calibration.personalised.coupling_fit import _nnls
    from handcal.calibration.angles.ik_robust import solve_pentadiagonal

    rng = np.random.default_rng(7)
    for _ in range(50):
        B, y = rng.normal(size=(40, 4)), rng.normal(size=40)
        assert np.allclose(_nnls(B, y), nnls(B, y)[0], atol=1e-8)
    for m in (3, 4, 5, 8, 9, 33, 1000, 4801):
        d1, d2 = rng.normal(size=m - 1), rng.normal(size=m - 2)
        d0 = 0.1 + 2 * (np.r_[0, abs(d1)] + np.r_[abs(d1), 0] + np.r_[0, 0, abs(d2)] + np.r_[abs(d2), 0, 0])
        b = rng.normal(size=m)
        ab = np.zeros((3, m))
        ab[2], ab[1, 1:], ab[0, 2:] = d0, d1, d2
        assert np.allclose(solve_pentadiagonal(d0, d1, d2, b), solveh_banded(ab, b), rtol=1e-9, atol=1e-9), m


def _drifting_takes(curve, n_trials=3, rate=60.0, seconds=20.0, drift_deg=8.0, rng=RNG):
    """Flexion cycles of 4.5 s growing over each take, PIP (deg) and DIP = curve(PIP) + a slow drift that grows
    with it (a marker sliding off over the take: -drift_deg ... +drift_deg) + tracker noise, as the reference
    angles read them at the noisy skin level."""
    pips, dips = [], []
    for _ in range(n_trials):
        t = np.arange(0.0, seconds, 1.0 / rate)
        pip = 95.0 * (0.4 + 0.6 * t / seconds) * 0.5 * (1 - np.cos(2 * np.pi * t / 4.5))
        drift = drift_deg * (2 * t / seconds - 1) * rng.uniform(0.8, 1.2)
        pips.append(pip + rng.normal(0, 0.5, t.size))
        dips.append(curve(pip) + drift + rng.normal(0, 0.8, t.size))
    return pips, dips


def test_fit_on_changes_is_not_biased_by_a_slow_drift():
    """Known answer: DIP = 0.6 PIP plus a drift over the take that grows as the flexion does. The levels
    read the drift as coupling (DIP at PIP 90 about 0.68 x 90 here); the changes over 0.5 s give 0.6."""
    pips, dips = _drifting_takes(lambda p: 0.6 * p)
    levels = CouplingFit("ring").fit(pips, dips, trials=("a", "b", "c"))
    changes = CouplingFit("ring").fit(pips, dips, trials=("a", "b", "c"), rate_hz=60.0)
    assert levels.predict([90.0])[0] / 90.0 > 0.64          # what the fit on the levels did
    assert changes.model_ == "proportional", changes.candidates_
    assert abs(changes.params_["c"] - 0.6) < 0.015
    assert "changes over 0.5 s" in changes.cv_method_ and set(changes.candidates_) == {"paper", "proportional",
                                                                                       "monotone"}
    assert changes.cv_rms_deg_ > changes.candidates_["proportional"]   # the levels' RMS keeps the drift
    back = CouplingFit.from_dict(json.loads(json.dumps(changes.to_dict())))
    assert np.allclose(back.predict([10, 80]), changes.predict([10, 80]))


def test_fit_on_changes_finds_a_curve_in_one_take():
    curve = lambda p: 90.0 * (np.clip(p, 0, None) / 100.0) ** 1.8
    pips, dips = _drifting_takes(curve, n_trials=1, rate=120.0, seconds=30.0)
    fit = fit_finger("little", {"flexion": (pips, dips, ["flexion"])}, rate_hz=120.0)
    assert fit.model_ == "monotone" and fit.cv_method_.startswith("4 contiguous blocks"), fit.candidates_
    grid = np.linspace(5, 85, 9)
    assert np.sqrt(np.mean((fit.predict(grid) - curve(grid)) ** 2)) < 1.5


def test_a_take_too_short_for_its_changes_is_fitted_on_its_levels():
    """One 1.5-s flexion take at 60 Hz: its four blocks are shorter than the 0.5-s lag of the changes, so no
    change can be held out; the curve is fitted and scored on the levels, and says so."""
    pips, dips = _drifting_takes(lambda p: 0.6 * p, n_trials=1, rate=60.0, seconds=1.5, drift_deg=0.5)
    fit = fit_finger("index", {"flexion": (pips, dips, ["flexion"])}, rate_hz=60.0)
    assert fit.model_ != "paper" and "too few frame pairs" in fit.cv_method_, fit.cv_method_
    assert abs(fit.predict([60.0])[0] / 60.0 - 0.6) < 0.1


def test_coupling_on_tables_refits_every_measured_finger_on_the_tables_given():
    """Known answer: `coupling_on_tables` fits each measured finger's curve on the tables it is given, as the
    session's fit does (the flexion takes' changes, the extended take its anchor): the reference reading DIP = 0.45
    PIP and `best` 0.75 PIP, their per-sample mean gives c = 0.6; a finger whose coupling is the paper's keeps
    it. Flagged samples are left out (a DIP of 150 deg is outside its range)."""
    from types import SimpleNamespace

    from handcal.calibration.angles.angle_table import AngleTable
    from handcal.calibration.personalised.personalise import coupling_on_tables
    from handcal.hand_model.angles import ANGLE_COLUMNS

    rng = np.random.default_rng(4)
    rate = 60.0
    cols = ANGLE_COLUMNS

    def table(pip, dip_of):
        v = np.zeros((pip.size, len(cols)))
        for f in FINGERS:
            v[:, cols.index(f"{f}_pip_fe")] = pip
            v[:, cols.index(f"{f}_dip_fe")] = dip_of(pip)
        return AngleTable(np.arange(pip.size) / rate, cols, v)

    t = np.arange(0.0, 20.0, 1.0 / rate)
    pip = 90.0 * 0.5 * (1 - np.cos(2 * np.pi * t / 4.5)) + rng.normal(0, 0.3, t.size)
    ref = table(pip, lambda p: 0.45 * p + rng.normal(0, 0.5, p.size))
    best = table(pip, lambda p: 0.75 * p + rng.normal(0, 0.5, p.size))
    mean = AngleTable(ref.time_s, cols, 0.5 * (ref.values + best.values))
    bad = mean.values.copy()
    bad[100:400:3, cols.index("index_dip_fe")] = 150.0
    mean = AngleTable(ref.time_s, cols, bad)
    ext = table(np.abs(rng.normal(0, 1.0, 600)), lambda p: rng.normal(0, 1.0, p.size))
    measured = fit_finger("index", {"flexion": ([pip], [0.45 * pip], ["flex"])}, None, rate)
    paper = CouplingFit("little")
    pers = SimpleNamespace(coupling={f: paper if f == "little" else measured for f in FINGERS})
    trials = [("flex", "flexion"), ("knuckles", "mcp_fe"), ("fist", "fist")]
    fits = coupling_on_tables(trials, {"flex": mean, "knuckles": ext, "fist": ref}, pers)
    for f in ("index", "middle", "ring"):
        assert fits[f].model_ == "proportional", (f, fits[f].candidates_)
        assert abs(fits[f].params_["c"] - 0.6) < 0.004, (f, fits[f].params_)
        assert fits[f].trials_ == ("flex",)
    assert fits["little"] is paper
    plain = coupling_on_tables(trials, {"flex": ref, "knuckles": ext}, pers)
    assert abs(plain["index"].params_["c"] - 0.45) < 0.01          # the tables, not the session's fit, decide


def test_fitted_on_reads_the_kind_a_coupling_was_fitted_on_from_its_provenance():
    """`personalise` tells a held (pip_dip_fe) fit from a free-flexion one by `fitted_on`: this module's
    wording, the one before it ("reference angles (flexion: ...)", older files) and the pipeline's glove prefix."""
    from handcal.calibration.personalised.coupling_fit import fitted_on

    pips, dips = _trials(lambda p: 0.7 * p)
    free = CouplingFit("index").fit(pips, dips, trials=("f1", "f2", "f3"))
    held = fit_finger("index", {"pip_dip_fe": (pips, dips, ["pd"])})
    assert (fitted_on(free.provenance_), fitted_on(held.provenance_)) == ("flexion", "pip_dip_fe")
    assert fitted_on("the mean of the reference and best angles of the flexion take") == "flexion"
    assert fitted_on("reference angles (flexion: flexion)") == "flexion"
    assert fitted_on("reference angles (pip_dip_fe: pip_dip_fe; no free flexion)") == "pip_dip_fe"
    assert fitted_on("paper") is None and fitted_on(CouplingFit("ring").fallback("x").provenance_) is None
