# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
r"""Azimuthally averaged BSDF kernels of the rough Torrance--Sparrow/Beckmann boundary (Eqs. 5-8 of MODEL.md).

Directions point away from the surface on their own side; inside directions are reflected to z > 0 (their
cosine mu > 0 is measured from the inward normal). A relative azimuth psi separates the two directions of a
kernel; the specular lobes (the mirror direction for reflection, the refracted one for transmission) are at
psi = pi. A kernel is the m = 0 Fourier component of the BSDF,

.. math:: \bar f(\mu, \mu') = \frac{1}{\pi}\int_0^\pi f(\mu, \mu', \psi)\,d\psi,

integrated by Gauss--Legendre in xi = pi - psi on three pieces [0, 2m], [2m, 8m], [8m, pi] (clipped to pi), whose
first two resolve the lobe, which is about m wide in xi (wider near the normal).

* Reflection (Eq. 5), from outside (relative index eta) or from inside (1/eta: incidence from the dense side,
  total internal reflection on a facet gives F = 1): f_r = D(n.h) G F(o.h) / (4 mu mu'), h the half vector;
  D is :func:`~naraehon_fit.physics.microfacet.beckmann` (unit normalisation), G the V-cavity
  :func:`~naraehon_fit.physics.microfacet.vcavity_shadowing` (Eq. 6), F
  :func:`~naraehon_fit.physics.fresnel.fresnel_unchecked` (Eq. 7).
* Transmission from outside (direction o, cosine mu_o) into the slab (direction t, cosine mu_t), the microfacet
  BTDF of Walter et al. (2007, EGSR, eq. 21) with the same D and F:

  .. math:: f_t = \frac{(o\cdot h)\,|t\cdot h|}{\mu_o\,\mu_t}\,
            \frac{\eta^2\,(1 - F(o\cdot h))\,G\,D(n\cdot h)}{(o\cdot h + \eta\,t\cdot h)^2},
            \qquad h \propto -(o + \eta t),

  G the V-cavity form with each direction's own cosine to h, min(1, 2(n.h) mu_o/(o.h), 2(n.h) mu_t/|t.h|).
* Either kernel can take Smith's separable masking-shadowing instead, G = G1(mu) G1(mu') (:func:`smith_g1`),
  which is what Mitsuba's ``roughdielectric`` uses (to compare the solver with its renders).
  f_t is a radiance inside per irradiance outside (the eta^2 of radiance compression included); the reverse
  direction follows by reciprocity, f_t(t -> o) = f_t(o -> t) / eta^2.
"""

from __future__ import annotations

import functools
import itertools
import math
from typing import Literal

import jax.numpy as jnp
import jax.scipy.special as jsp
import numpy as np
from jaxtyping import Array, Float

from naraehon_fit.physics.fresnel import fresnel_unchecked
from naraehon_fit.physics.microfacet import beckmann, vcavity_shadowing

__all__ = ["N_PHI", "Shadowing", "azimuth_rule", "reflection_kernel", "smith_g1", "transmission_kernel"]

#: The masking-shadowing term: the V-cavity of Eq. (6) (the model's), or the separable Smith form of the Beckmann
#: distribution, G = G1(mu_a) G1(mu_b) (Walter et al. 2007; what Mitsuba's ``roughdielectric`` uses).
Shadowing = Literal["vcavity", "smith"]

# Gauss-Legendre nodes on each of the three azimuthal pieces.
N_PHI = 8


@functools.cache
def _gauss01(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def azimuth_rule(m: Float[Array, ""], n_phi: int = N_PHI) -> tuple[Float[Array, " p"], Float[Array, " p"]]:
    """Nodes xi = pi - psi in [0, pi] and weights (summing to 1, the factor 1/pi of the average included) of the
    azimuthal rule for roughness ``m`` (module docstring)."""
    x, w = _gauss01(n_phi)
    dtype = jnp.result_type(m, float)
    x = jnp.asarray(x, dtype)
    w = jnp.asarray(w, dtype)
    edges = [jnp.zeros_like(m), jnp.minimum(2.0 * m, jnp.pi), jnp.minimum(8.0 * m, jnp.pi), jnp.full_like(m, jnp.pi)]
    nodes: list[Array] = []
    weights: list[Array] = []
    for lo, hi in itertools.pairwise(edges):
        nodes.append(lo + (hi - lo) * x)
        weights.append((hi - lo) * w / jnp.pi)
    return jnp.concatenate(nodes), jnp.concatenate(weights)


def smith_g1(mu: Array, m: Array) -> Array:
    """Smith's masking G1 of the Beckmann distribution for a direction of cosine ``mu`` in (0, 1] (Walter et al.
    2007, eq. 27): 2 / (1 + erf(a) + exp(-a^2) / (a sqrt(pi))), a = mu / (m sqrt(1 - mu^2)); 1 for a > 6."""
    s = _sin(mu)
    big = mu > 6.0 * m * s
    a = jnp.where(big, 1.0, mu / jnp.where(big, 1.0, m * s))
    g1 = 2.0 / (1.0 + jsp.erf(a) + jnp.exp(-a * a) / (a * math.sqrt(math.pi)))
    return jnp.where(big, 1.0, g1)


def _sin(mu: Array) -> Array:
    """sqrt(1 - mu^2), gradient-safe at mu = 1."""
    s2 = (1.0 - mu) * (1.0 + mu)
    ok = s2 > 0
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, s2, 1.0)), 0.0)


def reflection_kernel(
    mu_a: Float[Array, "..."],
    mu_b: Float[Array, "..."],
    m: Float[Array, ""],
    eta: Float[Array, ""],
    *,
    inside: bool,
    shadowing: Shadowing = "vcavity",
) -> Float[Array, "..."]:
    """The azimuthal average of f_r (sr^-1) for cosines ``mu_a``, ``mu_b`` in (0, 1] (broadcast), light on the
    outside (``inside=False``, relative index eta) or inside the slab (``inside=True``)."""
    xi, wxi = azimuth_rule(m)
    a, b = jnp.broadcast_arrays(mu_a, mu_b)
    a = a[..., None]
    b = b[..., None]
    sa, sb = _sin(a), _sin(b)
    cos_psi = -jnp.cos(xi)
    sin_psi = jnp.sin(xi)
    # s = a + b with a = (sa, 0, a), b = (sb cos psi, sb sin psi, b): |s| > 0 as a, b > 0.
    sx = sa + sb * cos_psi
    sy = sb * sin_psi
    sz = a + b
    norm = jnp.sqrt(sx * sx + sy * sy + sz * sz)
    hz = sz / norm
    b_dot_h = (sb * cos_psi * sx + sb * sin_psi * sy + b * sz) / norm
    b_dot_h = jnp.clip(b_dot_h, 0.0, 1.0)
    d = beckmann(jnp.clip(hz, 0.0, 1.0), m)
    if shadowing == "smith":
        g = smith_g1(a, m) * smith_g1(b, m)
    else:
        g = vcavity_shadowing(hz, b, a, b_dot_h)
    f = fresnel_unchecked(-b_dot_h if inside else b_dot_h, eta)
    fr = d * g * f / (4.0 * a * b)
    return jnp.sum(fr * wxi, axis=-1)


def transmission_kernel(
    mu_t: Float[Array, "..."],
    mu_o: Float[Array, "..."],
    m: Float[Array, ""],
    eta: Float[Array, ""],
    *,
    shadowing: Shadowing = "vcavity",
) -> Float[Array, "..."]:
    """The azimuthal average of f_t(o -> t) (sr^-1, radiance inside per irradiance outside) for the inside
    cosine ``mu_t`` and the outside cosine ``mu_o``, both in (0, 1] (broadcast); 0 where no facet refracts one
    into the other (in particular for eta = 1, where the boundary is a plain window: a delta, not a kernel)."""
    xi, wxi = azimuth_rule(m)
    t, o = jnp.broadcast_arrays(mu_t, mu_o)
    t = t[..., None]
    o = o[..., None]
    st, so = _sin(t), _sin(o)
    cos_psi = -jnp.cos(xi)
    sin_psi = jnp.sin(xi)
    # o = (so, 0, o); the inside direction, pointing into the slab: tv = (st cos psi, st sin psi, -t).
    tx = st * cos_psi
    ty = st * sin_psi
    sx = so + eta * tx
    sy = eta * ty
    sz = o - eta * t
    n2 = sx * sx + sy * sy + sz * sz
    live0 = n2 > 1e-30
    norm = jnp.sqrt(jnp.where(live0, n2, 1.0))
    sign = jnp.where(sz < 0, -1.0, 1.0)
    hx, hy, hz = sign * sx / norm, sign * sy / norm, sign * sz / norm
    o_dot_h = so * hx + o * hz
    t_dot_h = tx * hx + ty * hy - t * hz
    live = live0 & (o_dot_h > 0) & (t_dot_h < 0) & (hz > 0)
    ohs = jnp.where(live, o_dot_h, 1.0)
    ths = jnp.where(live, -t_dot_h, 1.0)
    hzs = jnp.where(live, hz, 1.0)
    n2s = jnp.where(live, n2, 1.0)
    d = beckmann(hzs, m)
    if shadowing == "smith":
        g = smith_g1(o, m) * smith_g1(t, m)
    else:
        g = jnp.minimum(jnp.minimum(1.0, 2.0 * hzs * o / ohs), 2.0 * hzs * t / ths)
    f = fresnel_unchecked(ohs, eta)
    ft = ohs * ths * eta * eta * (1.0 - f) * g * d / (o * t * n2s)
    return jnp.sum(jnp.where(live, ft, 0.0) * wxi, axis=-1)
