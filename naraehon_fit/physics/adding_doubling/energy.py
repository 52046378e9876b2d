# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
r"""The energy budget of the rough boundary per incident direction: reflected, transmitted and lost fractions.

A single-scattering microfacet surface does not conserve energy: light shadowed or masked by the facets
(G < 1) is lost (a path tracer's rough dielectric, e.g. Mitsuba's ``roughdielectric``, behaves the same way).
Eq. (3) of the model counts that light as transmitted instead (rho_dt = 1 - reflected). For an incident
direction o (cosine mu, on either side), in the slope space of the half vector h (tan(alpha) = m sqrt(tau),
azimuth phi; D cos(alpha) d omega_h = e^-tau d tau d phi / 2 pi for the unit Beckmann distribution):

.. math:: R = \int \frac{(o\cdot h)}{\mu\cos\alpha}\,F\,G_r\,e^{-\tau}\frac{d\tau\,d\phi}{2\pi},\qquad
          T = \int \frac{(o\cdot h)}{\mu\cos\alpha}\,(1 - F)\,G_t\,e^{-\tau}\frac{d\tau\,d\phi}{2\pi},

over o.h > 0, the reflected direction r = 2(o.h)h - o above the surface, the refracted one t (Snell on the
facet, relative index e = eta from outside, 1/eta from inside; F = 1 beyond the facet's critical angle) below
it; G_r the V-cavity Eq. (6), G_t its form for refraction (:mod:`.kernels`), or Smith's G1 G1. The integrand is smooth but for
the kinks of the min() in G; tau = TAU_MAX u^2 and phi on [0, pi] (the integrand is even in phi) by
Gauss-Legendre with N_ENERGY nodes each, which gives R to about 1e-4 of
:func:`~naraehon_fit.physics.rho_dt.rho_dt` (tests). The lost fraction 1 - R - T is what the solver uses.
"""

from __future__ import annotations

import functools

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from naraehon_fit.physics.adding_doubling.kernels import Shadowing, smith_g1
from naraehon_fit.physics.fresnel import fresnel_unchecked

__all__ = ["N_ENERGY", "TAU_MAX", "boundary_budget"]

N_ENERGY = 48
TAU_MAX = 30.0


@functools.cache
def _rule(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    u, wu = 0.5 * (x + 1.0), 0.5 * w
    tau = TAU_MAX * u * u
    w_tau = 2.0 * TAU_MAX * u * wu * np.exp(-tau)
    phi = np.pi * u
    w_phi = wu  # (1/pi) int_0^pi d phi, the 2 of the even integrand and the 1/2 pi of the measure together
    return tau, w_tau, phi, w_phi


def _min3(a: Array, b: Array, c: Array) -> Array:
    return jnp.minimum(jnp.minimum(a, b), c)


def boundary_budget(
    mu: Float[Array, " k"],
    m: Float[Array, ""],
    e: Float[Array, ""],
    shadowing: Shadowing = "vcavity",
    n: int = N_ENERGY,
) -> tuple[Float[Array, " k"], Float[Array, " k"]]:
    """(R, T): the reflected and transmitted fractions for incidence at cosines ``mu`` (in (0, 1]) on the side
    where the relative index of the other side is ``e`` (eta from outside, 1/eta from inside); module
    docstring."""
    tau, w_tau, phi, w_phi = (jnp.asarray(v, mu.dtype) for v in _rule(n))
    t2 = m * m * tau[:, None]
    ca = 1.0 / jnp.sqrt(1.0 + t2)
    sa = jnp.sqrt(t2) * ca
    hx = sa * jnp.cos(phi)[None, :]
    hz = jnp.broadcast_to(ca, hx.shape)
    mu_e = mu[:, None, None]
    s = jnp.sqrt(jnp.maximum((1.0 - mu_e) * (1.0 + mu_e), 0.0))
    c = s * hx + mu_e * hz
    vis = c > 0
    cs = jnp.where(vis, c, 1.0)
    rz = 2.0 * cs * hz - mu_e
    g_r = jnp.clip(_min3(jnp.ones_like(cs), 2.0 * hz * rz / cs, 2.0 * hz * mu_e / cs), 0.0, 1.0)
    f = fresnel_unchecked(cs, e)
    cos_t2 = 1.0 - (1.0 - cs * cs) / (e * e)
    refr = cos_t2 > 0
    cos_t = jnp.sqrt(jnp.where(refr, cos_t2, 1.0))
    # t = -o / e + (c / e - cos_t) h: its z component, below the surface for a refracted ray
    tz = -mu_e / e + (cs / e - cos_t) * hz
    g_t = jnp.clip(_min3(jnp.ones_like(cs), 2.0 * hz * mu_e / cs, 2.0 * hz * (-tz) / cos_t), 0.0, 1.0)
    if shadowing == "smith":
        g_in = smith_g1(jnp.broadcast_to(mu_e, cs.shape), m)
        g_r = g_in * smith_g1(jnp.clip(rz, 1e-12, 1.0), m)
        g_t = g_in * smith_g1(jnp.clip(-tz, 1e-12, 1.0), m)
    weight = cs / (mu_e * hz) * (w_tau[:, None] * w_phi[None, :])
    r = jnp.where(vis & (rz > 0), weight * f * g_r, 0.0)
    t = jnp.where(vis & refr & (tz < 0), weight * (1.0 - f) * g_t, 0.0)
    return jnp.sum(r, axis=(1, 2)), jnp.sum(t, axis=(1, 2))
