"""Inverse-frequency weights, balanced subsets and the fits' quality record."""
import numpy as np

from handcal.calibration.cor.fit_quality import FitQuality
from handcal.calibration.cor.sphere import SphereFit
from handcal.calibration.cor.weights import inverse_frequency_weights
from cor_synthetic import C0, OFFS, cone_points


def test_inverse_frequency_weights():
    ang = np.deg2rad(np.r_[np.zeros(90), np.linspace(0, 50, 10), np.nan])
    w = inverse_frequency_weights(ang)
    assert w[-1] == 0 and np.isclose(w[:-1].mean(), 1.0)
    # each 5-degree bin gets the same total weight
    assert w[:90].sum() < 2 * w[95]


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


def test_balanced_subset_caps_frames_and_balances_postures():
    from handcal.calibration.cor.weights import balanced_subset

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


def test_fit_quality_serialises():
    q = FitQuality(0.3, 0.2, 60.0, 100, False, "too little motion")
    assert FitQuality.from_dict(q.to_dict()) == q
