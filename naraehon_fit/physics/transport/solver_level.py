# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
r"""The adding--doubling level R_AD(alpha', eta, mu_i) from the solver: what replaces the dipole's R_d.

The subsurface term keeps the form of Eq. (2), :math:`\rho_{dt}(\omega_i)\,\rho_{dt}(\omega_o)\,R_{AD}` (Eq. 3's
rough transmittances of the boundary), with the dipole's :math:`R_d` replaced by the level that makes it exact
for a smooth boundary: with :math:`R(a, \mu_i)` the solver's total reflectance for collimated incidence at
cosine :math:`\mu_i` (first-surface reflection included), :math:`F(\mu_i) = R(0, \mu_i)` the first-surface part
and :math:`\bar t = 1 - R_{dif}(0)` the boundary's transmittance for diffuse light,

.. math:: R_{AD}(\alpha', \eta, \mu_i) = \frac{R(\alpha', \mu_i) - R(0, \mu_i)}{(1 - R(0, \mu_i))\,\bar t}.

For a smooth boundary :math:`\rho_{dt}(\mu_i)\,\bar t\,R_{AD}` is the solver's directional--hemispherical
subsurface reflectance exactly, and :math:`\rho_{dt}(\mu_i)\rho_{dt}(\mu_o)R_{AD}` its bidirectional one where
the light inside is diffuse (isotropic radiance leaves with :math:`\rho_{dt}(\mu_o)/\bar t` of the escaping flux
per unit projected solid angle over :math:`\pi`). Under a rough boundary the rough :math:`\rho_{dt}` carries the
boundary in and out, as in Eq. (2); the inside transport is the solver's.
"""

from __future__ import annotations

import functools
from typing import cast

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.adding_doubling import adding_doubling_reflectance

__all__ = ["N_QUAD", "adding_doubling_level", "exact_level"]

#: quadrature nodes per hemisphere of the solver (its default: within 4e-5 of iadpython)
N_QUAD = 16


def adding_doubling_level(albedo: ArrayLike, eta: ArrayLike, mu_i: float = 1.0) -> Float[Array, "..."]:
    r"""The level :math:`R_{AD}(\alpha', \eta, \mu_i)` that replaces the dipole's :math:`R_d` (module docstring).

    Arguments:
        albedo: reduced single-scattering albedo alpha', in [0, 1] (dimensionless).
        eta: relative refractive index, >= 1.
        mu_i: cosine of the incidence angle outside, in (0, 1].

    Returns:
        R_AD, dimensionless (1 / t̄ at alpha' = 1, where all the light that enters comes back), broadcast over
        ``albedo`` and ``eta``.
    """
    return cast(Array, exact_level(jnp.asarray(albedo), jnp.asarray(eta), float(mu_i)))


@functools.partial(jax.jit, static_argnames=("mu_i",))
def exact_level(albedo: Array, eta: Array, mu_i: float) -> Array:
    """:func:`adding_doubling_level` from the solver itself, jitted (one compilation per shape and incidence)."""
    full = adding_doubling_reflectance(albedo, jnp.inf, 0.0, eta, None, mu_i, n_quad=N_QUAD)
    bare = adding_doubling_reflectance(jnp.zeros_like(eta), jnp.inf, 0.0, eta, None, mu_i, n_quad=N_QUAD)
    entered = 1.0 - bare.r_total
    t_bar = 1.0 - bare.r_diffuse
    return (full.r_total - bare.r_total) / (entered * t_bar)
