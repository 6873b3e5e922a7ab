"""The spatially correlated wind error of a gridded field: its covariance against the
Gaussian it is drawn from, CasADi = NumPy, and the Monte Carlo's flight wind using it."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from gpmform.wind import CorrelatedWind


def test_covariance_is_the_gaussian_of_its_length():
    """Over seeded realisations the covariance of u at separation r is
    sigma^2 exp(-r^2 / (2 L^2)) (exact in expectation for any number of modes); with 4000
    realisations the sample correlation's standard error is below 0.016, so 0.05 is a
    3-sigma tolerance."""
    sigma, length = 0.8, 50.0
    r = np.array([0.0, 25.0, 50.0, 100.0])
    pts = np.stack([r * 0.6, r * 0.8, np.zeros_like(r)])  # along a diagonal
    u = np.array(
        [CorrelatedWind(sigma, length, seed=s).velocity_world(0.0, pts)[0] for s in range(4000)]
    )
    var = u.var(axis=0)
    np.testing.assert_allclose(var, sigma**2, rtol=0.1)
    rho = [np.corrcoef(u[:, 0], u[:, k])[0, 1] for k in range(1, r.size)]
    np.testing.assert_allclose(rho, np.exp(-(r[1:] ** 2) / (2 * length**2)), atol=0.05)


def test_same_seed_same_field_and_casadi_equals_numpy():
    a, b = CorrelatedWind(0.5, 80.0, seed=7), CorrelatedWind(0.5, 80.0, seed=7)
    pts = np.random.default_rng(1).uniform(-200, 200, (3, 6))
    np.testing.assert_array_equal(a.velocity_world(0.0, pts), b.velocity_world(0.0, pts))
    p = ca.SX.sym("p", 3)
    f = ca.Function("f", [p], [a.velocity_world(0.0, p)])
    np.testing.assert_allclose(np.asarray(f(pts)), a.velocity_world(0.0, pts), rtol=1e-12)
    assert not np.array_equal(
        CorrelatedWind(0.5, 80.0, seed=8).velocity_world(0.0, pts), a.velocity_world(0.0, pts)
    )


@pytest.mark.parametrize(
    ("kw", "needle"),
    [({"sigma_mps": -1.0}, "sigma_mps must be >= 0"), ({"length_m": 0.0}, "length_m must be > 0")],
)
def test_bad_parameters_name_the_field(kw, needle):
    args = {"sigma_mps": 0.5, "length_m": 10.0, **kw}
    with pytest.raises(ValueError, match=needle):
        CorrelatedWind(**args)
