"""The measurement prediction (issue 2, section 3) against independent computations: mpmath Torrance--Sparrow
for the specular term, scipy quadrature of the dipole profile over the spot for the subsurface term, numerical
integration over the hemisphere for the directional--hemispherical kind."""

import importlib
import math
from unittest import mock

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate

import naraehon_fit as nf
from naraehon_fit import optics
from tests.physics import _mp_reference as ref

# The module, not the function: naraehon_fit.physics re-exports the function rho_dt under the module's name.
_rho_dt = importlib.import_module("naraehon_fit.physics.rho_dt")

SIGMA_A = np.array([0.0, 0.01, 0.3, 2.0])
SIGMA_S = np.array([1.0, 2.5, 0.7, 5.0])


def _dirs(theta_i, theta_o, phi):
    """Light in the xz-plane at azimuth 0, viewer at relative azimuth phi (degrees), both pointing away."""
    ti, to, p = map(math.radians, (theta_i, theta_o, phi))
    return (
        [math.sin(ti), 0.0, math.cos(ti)],
        [math.sin(to) * math.cos(p), math.sin(to) * math.sin(p), math.cos(to)],
    )


def _disk_by_quadrature(a, sa, ss, eta):
    profile = jax.jit(lambda r: optics.dipole_profile(r, sa, ss, eta))
    z = 1 / (sa + ss)
    if math.isinf(a):
        return float(ref.dipole_total(sa, ss, eta))
    pts = [p for p in (0.1 * z, z, 3 * z, 10 * z) if p < a]
    val, _ = integrate.quad(
        lambda r: 2 * math.pi * r * float(profile(r)), 0, a, points=pts or None, limit=400, epsabs=0, epsrel=1e-13
    )
    return val


@pytest.mark.parametrize(
    "geometry,m,eta",
    [
        (nf.Geometry(20.0, 35.0, 180.0, 0.5), 0.3, 1.5),
        (nf.Geometry(0.0, 45.0, 90.0, 2.0), 0.1, 1.7),
        (nf.Geometry(60.0, 10.0, 0.0, None), 0.8, 1.3),
        (nf.Geometry(45.0, 45.0, 180.0, 0.05), 0.05, 2.5),
    ],
)
def test_bidirectional_against_independent_computation(geometry, m, eta):
    wi, wo = _dirs(geometry.incidence_deg, geometry.view_deg, geometry.azimuth_deg)
    spec = math.pi * float(ref.torrance_sparrow(wi, wo, m, eta))
    t_i = float(optics.rho_dt(math.cos(math.radians(geometry.incidence_deg)), m, eta))
    t_o = float(optics.rho_dt(math.cos(math.radians(geometry.view_deg)), m, eta))
    radius = math.inf if geometry.spot_radius_mm is None else geometry.spot_radius_mm
    want = [spec + t_i * t_o * _disk_by_quadrature(radius, a, s, eta) for a, s in zip(SIGMA_A, SIGMA_S)]
    got = nf.reflectance_factor(geometry, SIGMA_A, SIGMA_S, eta, m)
    np.testing.assert_allclose(got, want, rtol=1e-10)


@pytest.mark.parametrize("theta,m,eta", [(0.0, 0.2, 1.5), (30.0, 0.05, 1.3), (60.0, 0.4, 2.0)])
def test_mirror_configuration_is_the_specular_peak(theta, m, eta):
    """At azimuth 180 (mirror) and equal angles, h = n: D = 1/(pi m^2), G = 1, so
    pi f_r = F(cos theta) / (4 m^2 cos^2 theta), Eq. (5)."""
    c = math.cos(math.radians(theta))
    spec, _ = nf.reflectance_components(nf.Geometry(theta, theta, 180.0), SIGMA_A, SIGMA_S, eta, m)
    want = float(ref.fresnel(c, eta)) / (4 * m * m * c * c)
    np.testing.assert_allclose(spec, want, rtol=1e-12)
    if theta > 0:  # away from the mirror direction the specular term is smaller
        off, _ = nf.reflectance_components(nf.Geometry(theta, theta, 0.0), SIGMA_A, SIGMA_S, eta, m)
        assert np.all(np.asarray(off) < want)


def test_wide_geometry_is_the_total_case():
    eta, m = 1.5, 0.3
    total = np.asarray(optics.dipole_total(SIGMA_A, SIGMA_S, eta))
    t = float(optics.rho_dt(math.cos(math.radians(30.0)), m, eta)) * float(optics.rho_dt(1.0, m, eta))
    for spot in (None, math.inf):
        _, sub = nf.reflectance_components(nf.Geometry(30.0, 0.0, 180.0, spot), SIGMA_A, SIGMA_S, eta, m)
        np.testing.assert_allclose(sub, t * total, rtol=1e-14)
    _, sub_big = nf.reflectance_components(nf.Geometry(30.0, 0.0, 180.0, 1e6), SIGMA_A, SIGMA_S, eta, m)
    np.testing.assert_allclose(sub_big[1:], t * total[1:], rtol=1e-12)
    # Without absorption the tail decays only as 1/a: total - disk -> (alpha'/2)(z_r + z_v)/a.
    _, _, z_r, z_v = (float(x) for x in ref.dipole_parts(0.0, SIGMA_S[0], eta))
    np.testing.assert_allclose(t * total[0] - sub_big[0], t * 0.5 * (z_r + z_v) / 1e6, rtol=1e-5)
    _, sub_small = nf.reflectance_components(nf.Geometry(30.0, 0.0, 180.0, 0.1), SIGMA_A, SIGMA_S, eta, m)
    assert np.all(np.asarray(sub_small) < t * total)


def _hemisphere_rule(n_mu=400, n_phi=256):
    x, w = np.polynomial.legendre.leggauss(n_mu)
    mu, wmu = 0.5 * (x + 1), 0.5 * w
    y, v = np.polynomial.legendre.leggauss(n_phi)
    phi, wphi = math.pi * (y + 1), math.pi * v
    mu, phi = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1 - mu**2)
    dirs = np.stack([s * np.cos(phi), s * np.sin(phi), mu], axis=-1).reshape(-1, 3)
    return dirs, (wmu[:, None] * wphi[None, :]).ravel()


@pytest.mark.parametrize("theta", [0.0, 40.0, 70.0])
def test_hemispherical_specular_is_the_integrated_brdf(theta):
    """Directional--hemispherical specular part = int f_r cos(theta_o) domega_o (= pi f_r cos / pi averaged over
    the hemisphere), which Eq. (3) writes as 1 - rho_dt(theta_i)."""
    m, eta = 0.5, 1.5
    dirs, w = _hemisphere_rule()
    wi = np.array(_dirs(theta, 0.0, 0.0)[0])
    fr = np.asarray(optics.torrance_sparrow(wi[None, :], dirs, m, eta))
    integral = float(np.sum(fr * dirs[:, 2] * w))
    spec, _ = nf.reflectance_components(nf.Geometry(theta, kind="hemispherical"), SIGMA_A, SIGMA_S, eta, m)
    # The product rule converges to ~1e-7 here (checked at twice the nodes); rho_dt's target is 1e-8.
    np.testing.assert_allclose(spec, integral, rtol=0, atol=1e-6)


def test_hemispherical_subsurface_uses_the_cosine_weighted_transmittance():
    m, eta, theta = 0.3, 1.6, 25.0
    rho = jax.jit(lambda mu: optics.rho_dt(mu, m, eta))
    avg, _ = integrate.quad(lambda mu: 2 * mu * float(rho(mu)), 0, 1, epsabs=1e-12, limit=200)
    t_i = float(optics.rho_dt(math.cos(math.radians(theta)), m, eta))
    for spot in (None, 0.3):
        g = nf.Geometry(theta, kind="hemispherical", spot_radius_mm=spot)
        _, sub = nf.reflectance_components(g, SIGMA_A, SIGMA_S, eta, m)
        radius = math.inf if spot is None else spot
        want = [t_i * avg * _disk_by_quadrature(radius, a, s, eta) for a, s in zip(SIGMA_A, SIGMA_S)]
        np.testing.assert_allclose(sub, want, rtol=1e-6)


@pytest.mark.parametrize("m", [1e-3, 0.1, 1.0, 5.0])
@pytest.mark.parametrize("eta", [1.0, 1.5, 4.0])
def test_hemispherical_energy_at_most_one(m, eta):
    sa = np.array([0.0, 1e-9, 1e-3, 1.0])
    ss = np.ones(4)
    for theta in (0.0, 60.0, 89.9):
        r = np.asarray(nf.reflectance_factor(nf.Geometry(theta, kind="hemispherical"), sa, ss, eta, m))
        assert np.all((r >= 0) & (r <= 1 + 1e-12)), (theta, r)


def test_darkening_scales_only_the_subsurface_term():
    g = nf.Geometry(20.0, 35.0, 180.0, 0.5)
    spec, sub = nf.reflectance_components(g, SIGMA_A, SIGMA_S, 1.5, 0.3)
    got = nf.reflectance_factor(g, SIGMA_A, SIGMA_S, 1.5, 0.3, darkening=0.37)
    np.testing.assert_allclose(got, np.asarray(spec) + 0.37 * np.asarray(sub), rtol=1e-15)


def test_per_wavelength_eta_broadcasts_like_a_loop():
    g = nf.Geometry(10.0, 30.0, 150.0, 1.0)
    eta = np.array([1.3, 1.5, 1.7, 2.2])
    got = nf.reflectance_factor(g, SIGMA_A, SIGMA_S, eta, 0.2)
    loop = [float(nf.reflectance_factor(g, a, s, e, 0.2)) for a, s, e in zip(SIGMA_A, SIGMA_S, eta)]
    np.testing.assert_allclose(got, loop, rtol=1e-13)


# ---------------------------------------------------------------------------- wavelength-independent terms hoisted
@pytest.mark.parametrize("kind", ["bidirectional", "hemispherical"])
def test_rho_dt_is_evaluated_once_per_direction_not_per_wavelength(kind):
    calls = []
    real = _rho_dt.rho_dt

    def counting(cos_theta, roughness, eta, *args, **kwargs):
        calls.append(np.broadcast_shapes(np.shape(cos_theta), np.shape(roughness), np.shape(eta)))
        return real(cos_theta, roughness, eta, *args, **kwargs)

    g = nf.Geometry(20.0, 35.0, 180.0, 0.5, kind=kind)
    n_wl = 301
    sa = np.linspace(0.0, 2.0, n_wl)
    ss = np.full(n_wl, 1.5)
    with (
        mock.patch("naraehon_fit.physics.reflectance.rho_dt", counting),
        mock.patch("naraehon_fit.physics.transport.base.rho_dt", counting),
        mock.patch.object(_rho_dt, "rho_dt", counting),
    ):
        out = nf.reflectance_factor(g, sa, ss, 1.5, 0.3)
    assert out.shape == (n_wl,)
    # bidirectional: rho_dt(i), rho_dt(o); hemispherical: rho_dt(i) for the specular part and again in the
    # transport's subsurface part (eagerly twice; under jit XLA merges the identical computations), and the
    # hemispherical average's nodes, once
    assert 1 <= len(calls) <= 3, calls
    for shape in calls:
        assert n_wl not in shape, f"rho_dt evaluated per wavelength: argument shape {shape}"


def test_jaxpr_does_not_grow_with_wavelength_count():
    """Under jit, the largest intermediate must not be (wavelengths x quadrature nodes)."""
    g = nf.Geometry(20.0, 35.0, 180.0, 0.5)

    def biggest(n):
        jaxpr = jax.make_jaxpr(lambda sa, ss: nf.reflectance_factor(g, sa, ss, 1.5, 0.3))(jnp.ones(n), jnp.ones(n))
        sizes = [int(np.prod(v.aval.shape)) for e in jaxpr.jaxpr.eqns for v in e.outvars]
        return max(sizes), len(jaxpr.jaxpr.eqns)

    (big1, n_eq1), (big2, n_eq2) = biggest(1), biggest(1000)
    assert n_eq1 == n_eq2
    assert big2 <= max(big1, 1000), (big1, big2)
