"""handcal.devices.interp.pchip is scipy's PCHIP without scipy.interpolate."""
import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from handcal.devices.interp import pchip


@pytest.mark.parametrize("n", [2, 3, 5, 40])
def test_pchip_matches_scipy(n):
    rng = np.random.default_rng(n)
    x = np.unique(rng.uniform(0, 100, n))
    y = np.cumsum(rng.normal(size=x.size))
    q = np.linspace(x[0], x[-1], 777)
    np.testing.assert_allclose(pchip(x, y, q), PchipInterpolator(x, y)(q), atol=1e-10)


def test_pchip_is_monotone_on_monotone_data():
    x = np.array([0.0, 1.0, 2.0, 3.0, 10.0])
    y = np.array([0.0, 0.1, 5.0, 5.1, 5.2])
    v = pchip(x, y, np.linspace(0, 10, 1001))
    assert (np.diff(v) >= -1e-12).all()
