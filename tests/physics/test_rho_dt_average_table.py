"""The tabulated hemispherical average of rho_dt (naraehon_fit/physics/rho_dt_average_table.py) against
independent truth: an adaptive scipy integration in mu of the scipy reference rho_dt (benchmarks/rho_dt_reference.py,
which shares no code with the package), the quadrature it tabulates (a second method, values and gradients over
the whole domain), the smooth-boundary limit in closed form (Stern 1964), and its stability at the edges."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate

from benchmarks.rho_dt_reference import rho_dt_reference
from naraehon_fit import Geometry
from naraehon_fit.optics import rho_dt_hemispherical_average
from naraehon_fit.physics.reflectance import reflectance_factor
from naraehon_fit.physics.rho_dt_average_table import average_table_domain, rho_dt_average_table


def _random_domain(n, seed):
    rng = np.random.default_rng(seed)
    return np.exp(rng.uniform(math.log(1e-4), math.log(1e3), n)), rng.uniform(1.0, 3.0, n)


def _stern_external_average(n):
    """2 int_0^1 F(mu, n) mu dmu of the smooth dielectric's Fresnel reflectance (Stern 1964), written out here."""
    n2 = n * n
    a = (n2 - 1.0) * (n2 + 1.0)
    return (
        0.5
        + (n - 1.0) * (3.0 * n + 1.0) / (6.0 * (n + 1.0) ** 2)
        + n2 * (n2 - 1.0) ** 2 / (n2 + 1.0) ** 3 * math.log((n - 1.0) / (n + 1.0))
        - 2.0 * n**3 * (n2 + 2.0 * n - 1.0) / ((n2 + 1.0) * a)
        + 8.0 * n2 * n2 * (n2 * n2 + 1.0) / ((n2 + 1.0) * a * a) * math.log(n)
    )


def test_domain_is_what_the_docstring_states():
    d = average_table_domain()
    assert d["eta"] == (1.0, 3.0)
    assert d["m"] == pytest.approx((1e-4, 1e3))


@pytest.mark.parametrize("m, eta", [(0.05, 1.5), (0.3, 1.3), (0.01, 1.1)])
def test_within_1e_7_of_an_adaptive_reference_integration(m, eta):
    """Adaptive quad in mu over the scipy reference rho_dt: the table's error and the 32-node rule's together
    (measured 2e-11 to 6e-9 at these points)."""

    def integrand(mu):
        theta = np.array([math.degrees(math.acos(mu))])
        return 1.0 - rho_dt_reference(theta, np.array([m]), np.array([eta]))[0]

    reflected, _ = integrate.quad(lambda mu: integrand(mu) * mu, 0.0, 1.0, limit=50, epsabs=1e-11)
    assert float(rho_dt_average_table(m, eta)) == pytest.approx(1.0 - 2.0 * reflected, abs=1e-7)


def test_matches_the_quadrature_over_the_domain():
    """Measured: at most 2.4e-10 over 2000 random points."""
    m, e = _random_domain(600, seed=21)
    quad = np.asarray(jax.jit(rho_dt_hemispherical_average)(m, e))
    tab = np.asarray(jax.jit(rho_dt_average_table)(m, e))
    assert np.max(np.abs(tab - quad)) <= 2e-9


def test_gradients_match_the_quadrature():
    """d/d ln m within 2e-7 and d/d eta within 1e-6 absolute (measured 9e-8 and 2.4e-8)."""
    m, e = _random_domain(120, seed=22)

    def grads(f):
        return jax.jit(jax.vmap(jax.grad(f, argnums=(0, 1))))(m, e)

    (qm, qe), (tm, te) = grads(lambda a, b: rho_dt_hemispherical_average(a, b)), grads(rho_dt_average_table)
    assert np.max(np.abs(m * (np.asarray(tm) - np.asarray(qm)))) <= 2e-7
    assert np.max(np.abs(np.asarray(te) - np.asarray(qe))) <= 1e-6


@pytest.mark.parametrize("eta", [1.2, 1.5, 2.0, 2.9])
def test_smooth_boundary_limit_is_the_fresnel_closed_form(eta):
    expected = 1.0 - _stern_external_average(eta)
    for m in (1e-6, 1e-4):
        assert float(rho_dt_average_table(m, eta)) == pytest.approx(expected, abs=2e-7)


def test_index_matched_boundary_transmits_everything_and_the_tail_is_the_quadrature():
    # measured 4e-8 at m = 1e-3: eta = 1 is the end of the patches, next to the branch point
    np.testing.assert_allclose(np.asarray(rho_dt_average_table(np.array([1e-3, 0.3, 5.0]), 1.0)), 1.0, atol=1e-7)
    for m in (1.5e3, 1e4):  # beyond m = 1000, 1 - rho_bar ~ 1/m^2: measured 2e-8 off (5%) at 1500
        assert float(rho_dt_average_table(m, 1.6)) == pytest.approx(
            float(rho_dt_hemispherical_average(m, 1.6)), abs=5e-8
        )


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_finite_values_and_gradients_at_the_edges(dtype):
    ms = jnp.asarray([1e-12, 1e8, 1e-4, 1e3, 1.0, 0.3], dtype)
    es = jnp.asarray([1.0, 3.0, 3.0, 1.0, 1.0, 3.0], dtype)
    val = jax.jit(rho_dt_average_table)(ms, es)
    assert val.dtype == dtype
    assert np.all(np.isfinite(np.asarray(val)))
    assert np.all((np.asarray(val) >= -1e-6) & (np.asarray(val) <= 1 + 1e-6))
    for g in jax.jit(jax.vmap(jax.grad(rho_dt_average_table, argnums=(0, 1))))(ms, es):
        assert g.dtype == dtype
        assert np.all(np.isfinite(np.asarray(g)))


def test_methods_and_the_hemispherical_reflectance():
    """method='auto' takes the table inside its domain; a hemispherical reflectance factor with the table agrees
    with the quadrature's."""
    assert float(rho_dt_hemispherical_average(0.3, 1.6, method="auto")) == float(rho_dt_average_table(0.3, 1.6))
    with pytest.warns(UserWarning, match="paper"):
        paper_quad = float(rho_dt_hemispherical_average(0.3, 1.6, "paper"))
    with pytest.warns(UserWarning, match="paper"):
        paper_tab = float(rho_dt_hemispherical_average(0.3, 1.6, "paper", method="table"))
    assert paper_tab == pytest.approx(paper_quad, abs=1e-9)  # Eq. 8 as printed: the same rescaling of both
    with pytest.raises(ValueError, match="default orders"):
        rho_dt_hemispherical_average(0.3, 1.6, n_mu=16, method="table")
    with pytest.raises(ValueError, match="eta"):
        rho_dt_average_table(0.3, 3.5)
    g = Geometry(8.0, 0.0, 180.0, None, kind="hemispherical")
    sa, ss = np.array([0.5, 5.0, 50.0]), np.array([200.0, 100.0, 50.0])
    quad = np.asarray(reflectance_factor(g, sa, ss, 1.7, 0.4, rho_dt_method="quadrature"))
    tab = np.asarray(reflectance_factor(g, sa, ss, 1.7, 0.4, rho_dt_method="table"))
    np.testing.assert_allclose(tab, quad, rtol=0, atol=1e-8)
