"""The tabulated rho_dt (naraehon_fit/physics/rho_dt_table.py) against independent truth: the scipy reference integration of
Eqs. (5)-(8) (benchmarks/rho_dt_reference.py), the quadrature it tabulates (a second method, over random points
of the whole table domain, gradients included), closed-form limits (smooth boundary as m -> 0, eta = 1), and its
stability at the domain's edges in float32 and float64."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from benchmarks.rho_dt_reference import rho_dt_reference
from naraehon_fit import Geometry, ModelOptions
from naraehon_fit.errors import InputError
from naraehon_fit.optics import fresnel_dielectric, rho_dt, rho_dt_table, rho_dt_table_domain
from naraehon_fit.physics.pigment import resolve_rho_dt_method

THETA_MAX = 75.0


def _random_domain(n, seed):
    rng = np.random.default_rng(seed)
    c = np.cos(np.radians(rng.uniform(0.0, THETA_MAX, n)))
    m = np.exp(rng.uniform(math.log(2e-3), math.log(3.0), n))
    e = rng.uniform(1.0, 3.0, n)
    return c, m, e


def test_domain_is_what_the_docstring_states():
    d = rho_dt_table_domain()
    assert d["cos_theta"] == pytest.approx((math.cos(math.radians(THETA_MAX)), 1.0))
    assert d["eta"] == (1.0, 3.0)
    assert d["m"] == pytest.approx((1e-4, 1e3))


def test_within_3e_8_of_the_reference_integration():
    """The scipy route shares no code with the package: table error + quadrature error together."""
    theta = np.array([0.0, 20.0, 45.0, 45.0, 60.0, 70.0, 75.0, 75.0, 30.0, 52.0])
    m = np.array([0.01, 0.3, 0.05, 1.0, 0.2, 0.7, 0.02, 1.0, 2.5, 0.12])
    eta = np.array([1.5, 1.05, 2.9, 1.3, 1.6, 1.02, 2.2, 1.0, 1.7, 1.09])
    ref = rho_dt_reference(theta, m, eta)
    got = np.asarray(rho_dt_table(np.cos(np.radians(theta)), m, eta))
    assert np.max(np.abs(got - ref)) <= 3e-8


def test_matches_the_quadrature_over_the_domain():
    c, m, e = _random_domain(3000, seed=11)
    quad = np.asarray(jax.jit(rho_dt)(c, m, e))
    tab = np.asarray(jax.jit(rho_dt_table)(c, m, e))
    assert np.max(np.abs(tab - quad)) <= 2e-8


def test_gradients_match_the_quadrature():
    c, m, e = _random_domain(200, seed=12)

    def grads(f):
        return jax.jit(jax.vmap(jax.grad(f, argnums=(0, 1, 2))))(c, m, e)

    gq = grads(lambda c, m, e: rho_dt(c, m, e))
    gt = grads(rho_dt_table)
    for a, b, tol in zip(gt, gq, (2e-5, 5e-7, 5e-8)):
        a, b = np.asarray(a), np.asarray(b)
        assert np.all(np.isfinite(a))
        assert np.max(np.abs(a - b)) <= tol


@pytest.mark.parametrize("theta", [0.0, 45.0, 60.0, 75.0])
def test_fixed_direction_path_equals_the_general_one(theta):
    """A concrete cos theta is contracted outside the traced program: the same polynomial."""
    _, m, e = _random_domain(500, seed=13)
    c = math.cos(math.radians(theta))
    fixed = np.asarray(jax.jit(lambda m, e: rho_dt_table(c, m, e))(m, e))
    general = np.asarray(jax.jit(rho_dt_table)(np.full(m.shape, c), m, e))
    np.testing.assert_allclose(fixed, general, rtol=0, atol=1e-13)


def test_smooth_boundary_limit_and_index_matching():
    """m -> 0: 1 - F(cos theta, eta) (Eq. 7; the facets all face the normal). eta = 1: no reflection at all."""
    c = np.cos(np.radians(np.array([0.0, 30.0, 60.0, 75.0])))
    for eta in (1.2, 1.6, 2.8):
        smooth = 1.0 - np.asarray(fresnel_dielectric(c, eta))
        for m in (1e-6, 1e-4):
            np.testing.assert_allclose(np.asarray(rho_dt_table(c, m, eta)), smooth, atol=2e-8)
    np.testing.assert_allclose(np.asarray(rho_dt_table(c, 0.4, 1.0)), 1.0, atol=2e-8)


def test_rough_tail_matches_the_quadrature():
    """Beyond the tabulated m the 1/m^2 tail is used."""
    c = np.cos(np.radians(np.array([0.0, 40.0, 75.0])))
    for m in (1.5e3, 1e4):
        np.testing.assert_allclose(np.asarray(rho_dt_table(c, m, 1.6)), np.asarray(rho_dt(c, m, 1.6)), atol=1e-8)


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_finite_values_and_gradients_at_the_edges(dtype):
    c0 = math.cos(math.radians(THETA_MAX))
    cs = np.array([c0, c0, 1.0, 1.0, 0.5, 0.5, 1.0, c0])
    ms = np.array([1e-12, 1e8, 1e-12, 1e8, 1e-4, 1e3, 1.0, 0.3])
    es = np.array([1.0, 3.0, 3.0, 1.0, 1.0, 3.0, 1.0, 3.0])
    args = tuple(jnp.asarray(a, dtype) for a in (cs, ms, es))
    val = jax.jit(rho_dt_table)(*args)
    assert val.dtype == dtype
    assert np.all(np.isfinite(np.asarray(val)))
    assert np.all((np.asarray(val) >= -1e-6) & (np.asarray(val) <= 1 + 1e-6))
    g = jax.jit(jax.vmap(jax.grad(rho_dt_table, argnums=(0, 1, 2))))(*args)
    for gi in g:
        assert gi.dtype == dtype
        assert np.all(np.isfinite(np.asarray(gi)))


def test_float32_close_to_float64():
    c, m, e = _random_domain(500, seed=14)
    f64 = np.asarray(rho_dt_table(c, m, e))
    f32 = np.asarray(rho_dt_table(*(jnp.asarray(a, jnp.float32) for a in (c, m, e))))
    assert np.max(np.abs(f32 - f64)) <= 2e-5


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"cos_theta": 0.1, "roughness": 0.3, "eta": 1.5}, "cos_theta"),
        ({"cos_theta": 0.9, "roughness": 0.3, "eta": 3.5}, "eta"),
        ({"cos_theta": 0.9, "roughness": 0.0, "eta": 1.5}, "roughness"),
    ],
)
def test_outside_the_domain_raises(kwargs, name):
    with pytest.raises(ValueError, match=name):
        rho_dt_table(**kwargs)


def test_rho_dt_methods():
    """rho_dt(method=...) dispatches: table inside its domain, the quadrature for 'auto' outside it."""
    m, e = 0.3, 1.6
    c_in, c_out = math.cos(math.radians(40.0)), math.cos(math.radians(85.0))
    assert float(rho_dt(c_in, m, e, method="auto")) == float(rho_dt_table(c_in, m, e))
    assert float(rho_dt(c_out, m, e, method="auto")) == float(rho_dt(c_out, m, e))
    with pytest.warns(UserWarning, match="paper"):
        paper = float(rho_dt(c_in, m, e, "paper", method="table"))
    with pytest.warns(UserWarning, match="paper"):
        paper_quadrature = float(rho_dt(c_in, m, e, "paper"))
    assert paper == pytest.approx(paper_quadrature, abs=3e-8)
    with pytest.raises(ValueError, match="method"):
        rho_dt(c_in, m, e, method="spline")


def test_fit_resolution_of_the_method():
    g45 = Geometry(incidence_deg=45.0, view_deg=0.0)
    g80 = Geometry(incidence_deg=80.0, view_deg=0.0)
    assert resolve_rho_dt_method("auto", [g45], (1.0, 3.0)) == "table"
    assert resolve_rho_dt_method("auto", [g45, g80], (1.0, 3.0)) == "quadrature"
    assert resolve_rho_dt_method("auto", [g45], (1.0, 4.0)) == "quadrature"
    assert resolve_rho_dt_method("quadrature", [g45], (1.0, 3.0)) == "quadrature"
    with pytest.raises(InputError, match="80.0 deg"):
        resolve_rho_dt_method("table", [g80], (1.0, 3.0))
    assert ModelOptions().rho_dt == "auto"


# --- the builder (tools/build_rho_dt_table.py) -----------------------------------------------------------------


def test_builder_coefficients_invert_chebyshev_evaluation():
    """values_to_coefs recovers the coefficients of a known Chebyshev series from its values at the first-kind
    points (numpy's chebval is the independent evaluation)."""
    from tools.build_rho_dt_table import patch_nodes, values_to_coefs

    n = 16
    a = np.random.default_rng(3).normal(size=(2, n))
    x = patch_nodes(np.array([-1.0, 1.0]), n)[0]
    values = np.stack([np.polynomial.chebyshev.chebval(x, ak) for ak in a])
    np.testing.assert_allclose(values_to_coefs(values, n), a, atol=1e-13)
    nodes = patch_nodes(np.array([0.0, 1.0, 3.0]), 4)
    assert nodes.shape == (2, 4)
    assert np.all((nodes[0] > 0.0) & (nodes[0] < 1.0)) and np.all((nodes[1] > 1.0) & (nodes[1] < 3.0))


def test_shipped_table_has_the_builders_layout():
    """The shipped file was made by the builder: same patch edges and degree."""
    from naraehon_fit.physics.rho_dt_table import _table
    from tools.build_rho_dt_table import ETA_EDGES, LNM_EDGES, THETA_SPLITS_DEG, N

    t = _table()
    np.testing.assert_allclose(t["c_edges"], np.cos(np.radians(THETA_SPLITS_DEG)), rtol=0, atol=0)
    np.testing.assert_allclose(t["lnm_edges"], LNM_EDGES, rtol=0, atol=0)
    np.testing.assert_allclose(t["eta_edges"], ETA_EDGES, rtol=0, atol=0)
    assert t["coefs"].shape[-3:] == (N, N, N)
