"""rho_dt, Eq. (3): accuracy against independent reference integrations, the "paper" normalisation, stability.

The truth is ``benchmarks/rho_dt_reference.py``: numpy/scipy integrations of Eqs. (5)-(8) that share no code
with the library's quadrature, by two routes (over incident directions and over half vectors) that are first
checked against each other.
"""

import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate

from benchmarks import bench_rho_dt
from benchmarks.rho_dt_reference import brdf, reflected_half_vector, reflected_incident, rho_dt_reference
from naraehon_fit import optics
from naraehon_fit.optics import rho_dt, rho_dt_hemispherical_average


def _mu(theta_deg):
    return np.cos(np.radians(np.asarray(theta_deg, float)))


# Grazing angles with m >= 0.5 (where adaptive half-vector quadrature was seen to fail silently), tiny m at
# grazing (a lobe a few 1e-4 rad wide in azimuth), and the edges of the accuracy domain.
ROUTE_POINTS = [(89.5, 0.7, 1.5), (60.0, 1.0, 2.5), (88.8, 0.1, 1.5), (89.5, 0.012, 3.0)]


@pytest.mark.slow
@pytest.mark.parametrize("theta,m,eta", ROUTE_POINTS)
def test_reference_routes_agree(theta, m, eta):
    a = reflected_incident(math.radians(theta), m, eta)
    b = reflected_half_vector(math.radians(theta), m, eta)
    assert abs(a - b) <= 1e-10


def test_reference_brdf_is_the_public_torrance_sparrow():
    """Route (a) integrates the same f_r as the library's public Eq. (5)."""
    rng = np.random.default_rng(0)
    n = 200
    ti, to = rng.uniform(0, 0.5 * np.pi, (2, n))
    phi = rng.uniform(0, 2 * np.pi, n)
    wi = np.stack([np.sin(ti) * np.cos(phi), np.sin(ti) * np.sin(phi), np.cos(ti)], -1)
    wo = np.stack([np.sin(to), np.zeros(n), np.cos(to)], -1)
    m = rng.uniform(0.05, 1.0, n)
    eta = rng.uniform(1.05, 3.0, n)
    np.testing.assert_allclose(np.asarray(optics.torrance_sparrow(wi, wo, m, eta)), brdf(wi, wo, m, eta), rtol=1e-11)


def _accuracy_points():
    edges = [(t, m, e) for t in (0.0, 45.0, 80.0, 89.5) for m in (0.01, 1.0) for e in (1.05, 3.0)]
    theta, m, eta = bench_rho_dt.sample(12, seed=7)
    g_theta, g_m, g_eta = bench_rho_dt.grazing_points(8, seed=8)
    pts = np.array(edges + [(89.5, 0.5, 1.5), (88.8, 0.1, 1.5), (30.0, 0.1, 1.5)])
    return (
        np.concatenate([pts[:, 0], theta, g_theta]),
        np.concatenate([pts[:, 1], m, g_m]),
        np.concatenate([pts[:, 2], eta, g_eta]),
    )


@pytest.fixture(scope="module")
def accuracy_reference():
    theta, m, eta = _accuracy_points()
    return theta, m, eta, rho_dt_reference(theta, m, eta)


def test_unit_within_1e_8_of_reference(accuracy_reference):
    theta, m, eta, ref = accuracy_reference
    got = np.asarray(rho_dt(_mu(theta), m, eta))
    assert np.max(np.abs(got - ref)) <= 1e-8
    assert np.all((got >= 0) & (got <= 1))


def test_known_value_from_model_md():
    """MODEL.md: eta = 1.5, m = 0.1, 88.8 deg gives about +0.35 (unit)."""
    assert float(rho_dt(_mu(88.8), 0.1, 1.5)) == pytest.approx(0.35, abs=0.005)


def test_paper_normalization_warns_and_goes_negative_near_grazing():
    ref_unit = rho_dt_reference(88.8, 0.1, 1.5)
    with pytest.warns(UserWarning, match="paper"):
        paper = float(rho_dt(_mu(88.8), 0.1, 1.5, normalization="paper"))
    # Without the 1/pi of Eq. (8) the reflected fraction is pi times the unit one (MODEL.md: about -1.05).
    assert paper == pytest.approx(1.0 - math.pi * (1.0 - ref_unit), abs=1e-7)
    assert paper < 0
    assert paper == pytest.approx(-1.05, abs=0.01)


def test_values_in_unit_interval_on_a_grid():
    t, m, e = np.meshgrid(np.linspace(0, 90, 19), np.geomspace(1e-3, 3, 9), [1.0, 1.05, 1.5, 3.0, 4.0])
    got = np.asarray(rho_dt(_mu(t), m, e))
    assert np.all(np.isfinite(got))
    assert np.all((got >= -1e-12) & (got <= 1 + 1e-12))
    # eta = 1: no index step, no reflection.
    np.testing.assert_allclose(got[..., 0], 1.0, atol=1e-15)


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_stable_values_and_gradients_at_domain_edges(dtype):
    t, m, e = np.meshgrid([0.0, 45.0, 89.9, 90.0], [1e-4, 0.01, 1.0, 10.0], [1.0, 1.05, 4.0], indexing="ij")
    mu = np.cos(np.radians(t))
    mu[t == 90.0] = 0.0
    mu[t == 0.0] = 1.0
    args = [jnp.asarray(x.ravel(), dtype) for x in (mu, m, e)]
    val = jax.jit(rho_dt)(*args)
    assert val.dtype == dtype
    assert bool(jnp.all(jnp.isfinite(val)))
    assert bool(jnp.all((val >= -1e-6) & (val <= 1 + 1e-6)))
    grads = jax.jit(jax.grad(lambda c, mm, ee: jnp.sum(rho_dt(c, mm, ee)), argnums=(0, 1, 2)))(*args)
    for g in grads:
        assert g.dtype == dtype
        assert bool(jnp.all(jnp.isfinite(g)))


def test_gradients_match_finite_differences():
    c, m, e = 0.3, 0.4, 1.6  # an interior point (about 72.5 deg)
    jf = jax.jit(rho_dt)
    f = lambda x: float(jf(*(jnp.asarray(v) for v in x)))
    g = jax.jit(jax.grad(rho_dt, argnums=(0, 1, 2)))(c, m, e)
    h = 1e-5
    for k in range(3):
        xp = [c, m, e]
        xm = [c, m, e]
        xp[k] += h
        xm[k] -= h
        fd = (f(xp) - f(xm)) / (2 * h)
        assert float(g[k]) == pytest.approx(fd, rel=1e-5, abs=1e-8)


def test_float32_within_1e_4_of_float64():
    theta, m, eta = bench_rho_dt.sample(300, seed=3)
    mu = _mu(theta)
    jf = jax.jit(rho_dt)
    r64 = np.asarray(jf(mu, m, eta))
    r32 = jf(*(jnp.asarray(x, jnp.float32) for x in (mu, m, eta)))
    assert r32.dtype == jnp.float32
    assert np.max(np.abs(np.asarray(r32, np.float64) - r64) / r64) <= 1e-4


def test_broadcasting_jit_and_vmap():
    mu = jnp.linspace(0.05, 1.0, 3)[:, None]
    m = jnp.array([0.05, 0.2, 0.5, 1.0])[None, :]
    eager = rho_dt(mu, m, 1.5)
    assert eager.shape == (3, 4)
    # Compiled and op-by-op evaluation may round differently, and a near-tie in the placement of a split point
    # may then fall the other way: the two quadratures agree to well within their 1e-8 error.
    np.testing.assert_allclose(jax.jit(rho_dt)(mu, m, 1.5), eager, rtol=0, atol=1e-9)
    per_m = jax.vmap(lambda mm: rho_dt(mu[:, 0], mm, 1.5), out_axes=1)(m[0])
    np.testing.assert_allclose(per_m, eager, rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    "kwargs,name",
    [
        ({"cos_theta": 1.5}, "cos_theta"),
        ({"cos_theta": -0.1}, "cos_theta"),
        ({"roughness": 0.0}, "roughness"),
        ({"eta": 0.9}, "eta"),
        ({"eta": float("nan")}, "eta"),
    ],
)
def test_out_of_domain_raises(kwargs, name):
    args = {"cos_theta": 0.5, "roughness": 0.3, "eta": 1.5, **kwargs}
    with pytest.raises(ValueError, match=name):
        rho_dt(**args)


def test_hemispherical_average_matches_adaptive_quadrature():
    m, eta = 0.3, 1.5
    got = float(rho_dt_hemispherical_average(m, eta))

    def f(mu):
        return 2.0 * float(rho_dt(mu, m, eta)) * mu

    ref = integrate.quad(f, 0.0, 1.0, epsabs=1e-11, limit=200, points=[math.cos(math.radians(a)) for a in (45, 60)])[0]
    assert got == pytest.approx(ref, abs=1e-6)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert float(rho_dt_hemispherical_average(m, 1.0)) == pytest.approx(1.0, abs=1e-12)


def test_benchmark_smoke(capsys):
    rows, _best = bench_rho_dt.main(["--smoke"])
    out = capsys.readouterr().out
    assert "| n_tau |" in out
    assert rows and all(np.isfinite(r["f64"][0]) for r in rows)
