"""Every estimator's learned attributes (names ending in `_`) are set on EVERY path of `fit`: also on too
few frames, all-NaN and constant input, and when `fit` raises the error it documents; and `to_dict` /
`from_dict` round-trip them. The attributes are read from the class's source (every `self.x_ = ...`,
`obj.x_ = ...` and dataclass field `x_`), so an attribute a later change sets on one path only, or an early
return that skips one, fails here."""
from __future__ import annotations

import ast
import inspect
import json
import textwrap

import numpy as np
import pytest

from handcal.calibration.cor.invariant_point import InvariantPointFit
from handcal.calibration.cor.planar import PlanarJointFit
from handcal.calibration.cor.sphere import SphereFit
from handcal.calibration.glove.models import CrossTalk, LogLinear, MonotoneSpline, model_from_dict
from handcal.calibration.personalised.coupling_fit import CouplingFit
from handcal.calibration.redon.carry_over import RedonEstimator
from handcal.devices.glove import GloveData


def learned(cls) -> set[str]:
    """The public learned attributes the class (and its bases of ours) assign anywhere."""
    names: set[str] = set()
    for k in cls.__mro__:
        if not k.__module__.startswith("handcal."):
            continue
        tree = ast.parse(textwrap.dedent(inspect.getsource(k)))
        for node in ast.walk(tree):
            targets = []
            if isinstance(node, ast.Assign):
                targets = node.targets
            elif isinstance(node, (ast.AnnAssign, ast.AugAssign)):
                targets = [node.target]
            flat = []
            for t in targets:
                flat += t.elts if isinstance(t, ast.Tuple) else [t]
            for t in flat:
                if isinstance(t, ast.Attribute) and isinstance(t.value, ast.Name) and t.value.id in ("self", "obj", "m", "f"):
                    names.add(t.attr)
                elif isinstance(t, ast.Name) and isinstance(node, ast.AnnAssign):      # a dataclass field
                    names.add(t.id)
    return {n for n in names if n.endswith("_") and not n.startswith("_")}


def assert_all_set(est):
    missing = sorted(n for n in learned(type(est)) if not hasattr(est, n))
    assert not missing, f"{type(est).__name__} lacks {missing}"


def roundtrip(est, rebuild):
    d = est.to_dict()
    back = rebuild(json.loads(json.dumps(d)))
    assert_all_set(back)
    assert json.dumps(back.to_dict(), sort_keys=True) == json.dumps(d, sort_keys=True)
    return back


def test_learned_finds_the_attributes():
    assert {"params_", "params_sd_", "axis_", "ref_", "lengths_", "quality_"} <= learned(PlanarJointFit)
    assert {"k_", "sign_", "fallback_", "f_", "raw_range_", "notes_"} <= learned(LogLinear)
    assert {"model_", "curve_", "params_sd_", "notes_"} <= learned(CouplingFit)


N = 60
nan3 = np.full((N, 3), np.nan)
const3 = np.tile([[10.0, 20.0, 30.0]], (N, 1))
few3 = np.random.default_rng(0).normal(0.0, 20.0, (3, 3))
DEGENERATE = {"few": few3, "nan": nan3, "constant": const3}


@pytest.mark.parametrize("case", DEGENERATE)
def test_sphere_fit(case):
    x = DEGENERATE[case]
    fit = SphereFit().fit(np.stack([x, x + 5.0, x - 5.0], axis=1))
    assert_all_set(fit)
    roundtrip(fit, SphereFit.from_dict)


@pytest.mark.parametrize("case", DEGENERATE)
def test_invariant_point_fit(case):
    x = DEGENERATE[case]
    fit = InvariantPointFit().fit(x, x + [20.0, 0.0, 0.0], x + [40.0, 0.0, 0.0], np.zeros(3))
    assert_all_set(fit)
    fit.fit(x[:2], x[:2] + [20.0, 0.0, 0.0], x[:2] + [40.0, 0.0, 0.0], np.zeros(3))    # too few: returns early
    assert_all_set(fit)
    back = roundtrip(fit, InvariantPointFit.from_dict)
    assert back.refined_ is False


@pytest.mark.parametrize("case", DEGENERATE)
def test_planar_joint_fit(case):
    x = DEGENERATE[case]
    fit = PlanarJointFit().fit(np.zeros(3), x, x + [25.0, 0.0, 0.0], x + [45.0, 0.0, 0.0])
    assert_all_set(fit)
    assert fit.params_sd_.shape == (12,)
    roundtrip(fit, PlanarJointFit.from_dict)


def test_planar_from_a_dict_without_sds():
    """A dict written before params_sd_ was saved: not known (NaN), still set."""
    d = PlanarJointFit().fit(np.zeros(3), nan3, nan3, nan3).to_dict()
    del d["params_sd_mm"]
    back = PlanarJointFit.from_dict(d)
    assert_all_set(back)
    assert np.isnan(back.params_sd_).all() and back.params_sd_.shape == (12,)


GLOVE = {"few": (np.array([500.0, 510.0]), np.array([0.0, 5.0])),
         "nan": (np.full(N, np.nan), np.full(N, np.nan)),
         "constant": (np.full(N, 500.0), np.linspace(0.0, 60.0, N)),
         "constant angle": (np.linspace(400.0, 900.0, N), np.full(N, 10.0))}


@pytest.mark.parametrize("case", GLOVE)
@pytest.mark.parametrize("cls", [LogLinear, MonotoneSpline, CrossTalk])
def test_glove_models(cls, case):
    raw, angle = GLOVE[case]
    m = cls(neighbours=("index_far",)) if cls is CrossTalk else cls()
    if cls is CrossTalk:
        raw = np.column_stack([raw, raw[::-1]])
    if case == "nan":
        with pytest.raises(ValueError, match="no finite"):      # documented: nothing to fit
            m.fit(raw, angle)
        assert_all_set(m)
        return
    m.fit(raw, angle)
    assert_all_set(m)
    roundtrip(m, model_from_dict)


@pytest.mark.parametrize("case", ["few", "nan", "constant"])
def test_coupling_fit(case):
    pip = {"few": np.array([10.0, 20.0]), "nan": np.full(N, np.nan), "constant": np.full(N, 30.0)}[case]
    fit = CouplingFit("index")
    with pytest.raises(ValueError, match="index coupling"):     # documented: fit_finger falls back
        fit.fit([pip], [0.7 * pip])
    assert_all_set(fit)
    fit.fallback("too little")
    assert_all_set(fit)
    roundtrip(fit, CouplingFit.from_dict)


def test_redon_estimator():
    calibration = {"glove": {"sensors": []}, "sensors": {}}
    est = RedonEstimator()
    with pytest.raises(ValueError, match="no static take"):
        est.fit(calibration, [])
    assert_all_set(est)
    static = GloveData(np.arange(5) / 75.0, (), np.zeros((5, 0)), "static")
    est.fit(calibration, [("static", static)])
    assert_all_set(est)
    assert est.usable_ is True and est.maps_ == {}


def test_a_finger_that_only_translates_has_no_invariant_point():
    """Singular normal equations (the finger moved without rotating) are a fit with no centre, not an error."""
    t = np.linspace(0.0, 30.0, 50)[:, None] * np.array([1.0, 0.5, 0.0])
    pip = t + [0.0, 0.0, 0.0]
    fit = InvariantPointFit().fit(pip, pip + [20.0, 0.0, 0.0], pip + [40.0, 0.0, 0.0], np.zeros(3))
    assert np.isnan(fit.centre_).all() and not fit.quality_.ok
    assert "no fit" in fit.quality_.reason and fit.quality_.n_frames == 50
