"""Directional transmittance of the rough dielectric boundary, Eq. (3), by quadrature in Beckmann slope space."""

from __future__ import annotations

import functools
import math

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._validate import check_range
from ._fresnel import _fresnel_unchecked
from ._microfacet import Normalization, check_normalization

__all__ = ["rho_dt", "rho_dt_hemispherical_average"]


@functools.lru_cache(maxsize=None)
def _nodes(n_tau: int, n_phi: int):
    """Gauss--Laguerre nodes in tau = (tan(theta_h)/m)^2 and Gauss--Legendre nodes in phi on [0, pi]."""
    t, wt = np.polynomial.laguerre.laggauss(n_tau)
    x, wx = np.polynomial.legendre.leggauss(n_phi)
    phi = 0.5 * math.pi * (x + 1.0)
    wphi = 0.5 * math.pi * wx
    return t, wt, phi, wphi


def _reflected_fraction(cos_o, m, eta, n_tau: int, n_phi: int):
    r"""\int f_r(\omega_o, \omega_i) cos(theta_i) d\omega_i for the unit-normalised Beckmann distribution.

    With s = tan(theta_h)/m (cos phi, sin phi) and tau = |s|^2 the Beckmann measure is
    D cos(theta_h) d\omega_h = e^{-tau} d tau d phi / (2 pi), and d\omega_i = 4 (o.h) d\omega_h, so the integral is
    (1/2pi) \int e^{-tau} \int F(o.h) G (o.h) / (cos_o cos(theta_h)) d phi d tau.
    """
    t, wt, phi, wphi = _nodes(n_tau, n_phi)
    dtype = jnp.result_type(cos_o, m, eta, float)
    t = jnp.asarray(t, dtype)
    wt = jnp.asarray(wt, dtype)
    phi = jnp.asarray(phi, dtype)
    wphi = jnp.asarray(wphi, dtype)
    c = jnp.asarray(cos_o, dtype)[..., None, None]
    m = jnp.asarray(m, dtype)[..., None, None]
    eta = jnp.asarray(eta, dtype)[..., None, None]
    s = jnp.sqrt(jnp.maximum((1.0 - c) * (1.0 + c), 0.0))
    tau = t[:, None]
    cos_h = 1.0 / jnp.sqrt(1.0 + m * m * tau)
    sin_h = m * jnp.sqrt(tau) * cos_h
    o_dot_h = s * sin_h * jnp.cos(phi)[None, :] + c * cos_h
    cos_i = 2.0 * o_dot_h * cos_h - c
    pos = c > 0
    cs = jnp.where(pos, c, 1.0)
    # G (o.h) / (cos_o cos_h) = min(o.h / (cos_o cos_h), 2, 2 cos_i / cos_o), clamped at 0 (Eq. 6).
    t1 = jnp.where(pos, o_dot_h / (cs * cos_h), 2.0)
    t3 = jnp.where(pos, 2.0 * cos_i / cs, 2.0)
    g_term = jnp.maximum(jnp.minimum(jnp.minimum(t1, 2.0), t3), 0.0)
    g_term = jnp.where(o_dot_h > 0, g_term, 0.0)
    f = _fresnel_unchecked(jnp.clip(o_dot_h, 0.0, 1.0), eta)
    integrand = f * g_term
    inner = jnp.sum(integrand * wphi[None, :], axis=-1)
    return jnp.sum(inner * wt, axis=-1) / math.pi


def rho_dt(
    cos_theta: ArrayLike,
    roughness: ArrayLike,
    eta: ArrayLike,
    normalization: Normalization = "unit",
    *,
    n_tau: int = 48,
    n_phi: int = 48,
) -> Float[Array, "..."]:
    r"""Directional transmittance of the rough boundary, Eq. (3):
    :math:`\rho_{dt}(\omega) = 1 - \int f_r(\omega, \omega_i)\,(n\cdot\omega_i)\,d\omega_i`.

    Args:
        cos_theta: cosine of the direction's polar angle, in [0, 1].
        roughness: Beckmann m (> 0).
        eta: relative refractive index (>= 1).
        normalization: ``"unit"`` (default) or ``"paper"`` (Eq. 8 as printed; warns, and can give rho_dt < 0).
        n_tau, n_phi: quadrature orders in the slope magnitude and azimuth.

    Returns:
        rho_dt, dimensionless, broadcast over the inputs.
    """
    factor = check_normalization(normalization)
    check_range("cos_theta", cos_theta, 0.0, 1.0)
    check_range("roughness", roughness, 0.0, float("inf"), lo_open=True, hi_open=True)
    check_range("eta", eta, 1.0, float("inf"), hi_open=True)
    c, m, e = jnp.broadcast_arrays(jnp.asarray(cos_theta), jnp.asarray(roughness), jnp.asarray(eta))
    return 1.0 - (factor * math.pi) * _reflected_fraction(c, m, e, n_tau, n_phi)


@functools.lru_cache(maxsize=None)
def _mu_nodes(n: int):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def rho_dt_hemispherical_average(
    roughness: ArrayLike, eta: ArrayLike, normalization: Normalization = "unit", *, n_mu: int = 32
) -> Float[Array, "..."]:
    r"""Cosine-weighted hemispherical average :math:`2\int_0^1 \rho_{dt}(\mu)\,\mu\,d\mu` (dimensionless).

    It is the factor that a directional--hemispherical (integrating-sphere) measurement applies to the light
    leaving the subsurface term."""
    mu, w = _mu_nodes(n_mu)
    m = jnp.asarray(roughness)[..., None]
    e = jnp.asarray(eta)[..., None]
    dtype = jnp.result_type(m, e, float)
    mu = jnp.asarray(mu, dtype)
    r = rho_dt(mu, m, e, normalization)
    return 2.0 * jnp.sum(r * mu * jnp.asarray(w, dtype), axis=-1)
