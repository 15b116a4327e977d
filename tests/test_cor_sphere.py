"""Sphere fits (thumb CMC): Chang & Pollard, Gamage & Lasenby, SphereFit, on synthetic data with a known centre."""
import numpy as np
import pytest

from handcal.calibration.cor.sphere import SphereFit, chang_pollard, gamage_lasenby
from cor_synthetic import C0, OFFS, cone_points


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
