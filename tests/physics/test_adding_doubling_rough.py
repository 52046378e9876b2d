"""The rough boundary of the adding-doubling solver (issue 15) against independent truth.

* its kernels (the azimuthally averaged Torrance-Sparrow BRDF and Walter BTDF) integrated over the hemisphere on a
  fine Gauss rule: the reflected fraction against the package's rho_dt (Eq. 3, an independent half-vector
  quadrature), the transmitted and inside fractions against the half-vector budget of :mod:`.energy` (a second
  parametrisation of the same integrals);
* the discretised operators: energy budget per column, reciprocity with the quadrature weights and mu
  (T_down[i, j] w_j mu_j = T_up[j, i] w_i mu_i, R_in[i, j] w_j mu_j symmetric), non-negativity, the inside
  transmittance that reciprocity implies against its direct integral, and the smooth Fresnel boundary as m -> 0.
"""

import math

import jax.numpy as jnp
import numpy as np
import pytest

from naraehon_fit.optics import rho_dt
from naraehon_fit.physics.adding_doubling.boundary import fresnel_interface
from naraehon_fit.physics.adding_doubling.energy import boundary_budget
from naraehon_fit.physics.adding_doubling.kernels import reflection_kernel, transmission_kernel
from naraehon_fit.physics.adding_doubling.quadrature import slab_quadrature
from naraehon_fit.physics.adding_doubling.rough import rough_boundary

X, W = np.polynomial.legendre.leggauss(400)
X, W = 0.5 * (X + 1.0), 0.5 * W
MUS = np.array([0.3, 0.7, 1.0])


def _hemisphere(values):
    """2 pi int_0^1 f(mu) mu dmu on the fine rule (the last axis of ``values`` runs over X)."""
    return 2.0 * math.pi * np.sum(np.asarray(values) * W * X, axis=-1)


@pytest.mark.parametrize("m", [0.1, 0.2, 0.5])
@pytest.mark.parametrize("eta", [1.33, 1.73])
def test_reflection_kernel_integrates_to_rho_dt(m, eta):
    """int f_r cos = 1 - rho_dt (Eq. 3) within 5e-5 (measured: 1.5e-5): the azimuthal rule and the BRDF."""
    mu = jnp.asarray(MUS)[:, None]
    got = _hemisphere(reflection_kernel(mu, jnp.asarray(X), jnp.asarray(m), jnp.asarray(eta), inside=False))
    expected = 1.0 - np.asarray(rho_dt(MUS, m, eta))
    np.testing.assert_allclose(got, expected, atol=5e-5)


@pytest.mark.parametrize("shadowing", ["vcavity", "smith"])
@pytest.mark.parametrize("m", [0.05, 0.2])
def test_budget_against_kernel_integrals(shadowing, m):
    """The half-vector budget (R, T from outside and inside) against the kernels integrated over the outgoing
    hemisphere: within 1e-3 (measured: 4e-4); R from outside (V-cavity) against rho_dt within 1e-4."""
    eta = 1.73
    mu = jnp.asarray(MUS)
    m_, e_ = jnp.asarray(m), jnp.asarray(eta)
    r_out, t_out = boundary_budget(mu, m_, e_, shadowing)
    r_in, t_in = boundary_budget(mu, m_, 1.0 / e_, shadowing)
    x = jnp.asarray(X)
    kw = {"shadowing": shadowing}
    k_r_out = _hemisphere(reflection_kernel(mu[:, None], x, m_, e_, inside=False, **kw))
    k_t_out = _hemisphere(transmission_kernel(x, mu[:, None], m_, e_, **kw))
    k_r_in = _hemisphere(reflection_kernel(mu[:, None], x, m_, e_, inside=True, **kw))
    # from inside, f_t(t -> o) = f_t(o -> t) / eta^2 (reciprocity), integrated over the outside cosine
    k_t_in = _hemisphere(transmission_kernel(mu[:, None], x, m_, e_, **kw)) / eta**2
    for budget, kernel in ((r_out, k_r_out), (t_out, k_t_out), (r_in, k_r_in), (t_in, k_t_in)):
        np.testing.assert_allclose(np.asarray(budget), kernel, atol=1e-3)
    if shadowing == "vcavity":
        np.testing.assert_allclose(np.asarray(r_out), 1.0 - np.asarray(rho_dt(MUS, m, eta)), atol=1e-4)
    # a lossy boundary: R + T <= 1 on both sides
    assert np.all(np.asarray(r_out + t_out) <= 1.0 + 1e-9)
    assert np.all(np.asarray(r_in + t_in) <= 1.0 + 1e-9)


def test_transmission_kernel_smooth_limit():
    """m -> 0: the transmitted fraction tends to 1 - F (smooth Fresnel), within 2e-4 at m = 0.01."""
    from naraehon_fit.optics import fresnel_dielectric

    _, t = boundary_budget(jnp.asarray(MUS), jnp.asarray(0.01), jnp.asarray(1.5))
    np.testing.assert_allclose(np.asarray(t), 1.0 - np.asarray(fresnel_dielectric(MUS, 1.5)), atol=2e-4)


def _boundary(n_quad, eta, m, model="eq3", mu_i=0.7):
    quad = slab_quadrature(n_quad, jnp.asarray(eta), jnp.asarray(mu_i))
    return quad, rough_boundary(quad, jnp.asarray(eta), jnp.asarray(m), jnp.asarray(0.9), model=model)


@pytest.mark.parametrize("model", ["eq3", "smith"])
def test_operators_energy_reciprocity_positivity(model):
    """Column budgets exact (1e-10); reciprocity to 1e-12; no entry below -1e-12."""
    eta, m = 1.73, 0.2
    quad, b = _boundary(16, eta, m, model)
    top = b.top
    mu_o = np.sqrt(np.maximum(1.0 - eta**2 * (1.0 - np.asarray(quad.mu) ** 2), 1e-12))
    cone = np.asarray(quad.cone)
    if model == "eq3":
        t_expected = np.where(cone, np.asarray(rho_dt(mu_o, m, eta)), 0.0)
    else:
        t_expected = np.where(
            cone, np.asarray(boundary_budget(jnp.asarray(mu_o), jnp.asarray(m), jnp.asarray(eta), "smith")[1]), 0.0
        )
    np.testing.assert_allclose(np.asarray(top.t_down).sum(axis=0), t_expected, atol=1e-10)
    col_in = np.asarray(top.r_up).sum(axis=0) + np.asarray(top.t_up).sum(axis=0)
    if model == "eq3":
        np.testing.assert_allclose(col_in, 1.0, atol=1e-10)
    else:
        # each inside direction loses what the BSDF loses (1 - R - T of its direct integral)
        r_b, t_b = (np.asarray(x) for x in boundary_budget(quad.mu, jnp.asarray(m), jnp.asarray(1.0 / eta), "smith"))
        np.testing.assert_allclose(col_in, r_b + t_b, atol=1e-10)
    n = quad.mu.shape[0] - 1
    wmu = np.asarray(quad.w * quad.mu)[:n]
    t_down = np.asarray(top.t_down)[:n, :n]
    t_up = np.asarray(top.t_up)[:n, :n]
    np.testing.assert_allclose(t_down * wmu[None, :], (t_up * wmu[None, :]).T, atol=1e-12)
    r_in = np.asarray(top.r_up)[:n, :n] * wmu[None, :]
    np.testing.assert_allclose(r_in, r_in.T, atol=1e-12)
    for op in top:
        assert np.asarray(op).min() >= -1e-12


def test_inside_transmittance_by_reciprocity():
    """The inside transmittance that reciprocity gives the discretised T_up (its column sums) against its direct
    integral (:func:`boundary_budget` from inside): within 0.02 at 16 nodes (measured 0.015, 0.011 at 32)."""
    eta, m = 1.73, 0.2
    quad, b = _boundary(16, eta, m, "vcavity")
    t_in = np.asarray(b.top.t_up).sum(axis=0)
    direct = np.asarray(boundary_budget(quad.mu, jnp.asarray(m), jnp.asarray(1.0 / eta), "vcavity")[1])
    np.testing.assert_allclose(t_in, direct, atol=0.02)


def test_smooth_limit_of_the_operators():
    """m -> 0: the operators tend to the smooth Fresnel interface's diag(F), diag(1 - F): within 0.02 (measured
    0.017) at m = 0.003 for the nodes farther than 0.02 in mu from the critical cosine and above mu = 0.1; within 0.1 for the others
    (next to the critical angle facets of that slope already reflect totally; near grazing a lobe of width ~2m in
    mu spreads over the neighbouring node)."""
    eta = 1.5
    quad, b = _boundary(16, eta, 0.003)
    smooth = fresnel_interface(quad, jnp.asarray(eta), slab_below=True)
    mu = np.asarray(quad.mu)
    far = (np.abs(mu - float(quad.mu_c)) > 0.02) & (mu > 0.1)
    for rough_op, smooth_op in zip(b.top, smooth, strict=True):
        diff = np.abs(np.asarray(rough_op) - np.asarray(smooth_op))
        assert diff.max() <= 0.1
        assert diff[np.ix_(far, far)].max() <= 0.02
