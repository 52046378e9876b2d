# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""The smooth Fresnel boundary of the slab and a Lambertian substrate, as flux operators on the quadrature.

A smooth interface between the outside (index 1) and the slab (index eta >= 1) maps the inside direction mu,
for mu > mu_c, to one outside direction mu_o, by Snell's law (1 - mu_o^2 = eta^2 (1 - mu^2)); directions with
mu < mu_c are totally internally reflected. On fluxes (which, unlike radiance, need no n^2 factor across the
interface; Prahl 1995, section 2.5) the boundary is diagonal: a fraction F(mu) is reflected, 1 - F(mu) is
transmitted, F the unpolarised Fresnel reflectance (:func:`naraehon_fit.physics.fresnel.fresnel_unchecked`),
the same from both sides for conjugate directions, and F = 1 under total internal reflection. Outside fluxes
are carried by the node of the conjugate inside direction (the cone nodes).

Uniform diffuse light outside has the flux distribution f_i = 2 eta^2 w_i mu_i on the cone nodes (as
eta^2 mu dmu = mu_o dmu_o), which sums to 1; a Lambertian substrate of reflectance r_s returns any flux in
that distribution, times r_s.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, Float

from naraehon_fit.physics.adding_doubling.quadrature import SlabQuadrature
from naraehon_fit.physics.fresnel import fresnel_unchecked

__all__ = ["Interface", "diffuse_distribution", "fresnel_interface", "lambertian_substrate"]


class Interface(NamedTuple):
    """Flux operators of a two-sided element: reflection and transmission for light from above (r_down,
    t_down) and from below (r_up, t_up), each (k, k)."""

    r_down: Float[Array, "k k"]
    t_down: Float[Array, "k k"]
    r_up: Float[Array, "k k"]
    t_up: Float[Array, "k k"]


def fresnel_interface(quad: SlabQuadrature, eta: Float[Array, ""], *, slab_below: bool) -> Interface:
    """The smooth interface at relative index ``eta`` (>= 1) on the quadrature.

    Arguments:
        quad: the slab's quadrature.
        eta: relative refractive index (slab over outside).
        slab_below: True for the top surface of the slab (outside above it), False for its bottom surface
            (slab above, outside below).

    Returns:
        The :class:`Interface`: diag(F) for reflection on the slab's side (1 for total internal reflection),
        diag(F) restricted to the cone on the outside, diag(1 - F) on the cone for transmission both ways.
    """
    f_inside = fresnel_unchecked(-quad.mu, eta)
    cone = quad.cone
    f_outside = jnp.where(cone, f_inside, 0.0)
    trans = jnp.diag(jnp.where(cone, 1.0 - f_inside, 0.0))
    r_in = jnp.diag(f_inside)
    r_out = jnp.diag(f_outside)
    if slab_below:
        return Interface(r_down=r_out, t_down=trans, r_up=r_in, t_up=trans)
    return Interface(r_down=r_in, t_down=trans, r_up=r_out, t_up=trans)


def diffuse_distribution(quad: SlabQuadrature, eta: Float[Array, ""]) -> Float[Array, " k"]:
    """The flux per node of uniform diffuse light outside: 2 eta^2 w_i mu_i on the cone, normalised to sum 1."""
    f = jnp.where(quad.cone, 2.0 * eta * eta * quad.w * quad.mu, 0.0)
    return f / jnp.sum(f)


def lambertian_substrate(
    quad: SlabQuadrature, eta: Float[Array, ""], reflectance: Float[Array, ""]
) -> tuple[Float[Array, "k k"], Float[Array, "k k"]]:
    """(R, A) of a Lambertian substrate of ``reflectance`` r_s in [0, 1] below the slab's bottom surface:
    R = r_s f u^T (f the diffuse distribution, u the ones), and A = (1 - r_s) I, the flux it absorbs, which the
    solver counts as transmitted (with r_s = 0 it is the flux that leaves the slab below)."""
    f = diffuse_distribution(quad, eta)
    k = f.shape[0]
    r = reflectance * f[:, None] * jnp.ones((1, k), dtype=f.dtype)
    a = (1.0 - reflectance) * jnp.eye(k, dtype=f.dtype)
    return r, a
