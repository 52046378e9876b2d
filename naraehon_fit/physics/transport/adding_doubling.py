# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
r"""The adding--doubling transport: the radiative transfer of a semi-infinite layer, what a path tracer solves.

The layer is homogeneous and semi-infinite, with the reduced coefficients of the model (isotropic phase function,
single-scattering albedo :math:`\alpha' = \sigma_s'/(\sigma_a + \sigma_s')`), under illumination much wider than
the diffusion length (a finite spot is the dipole's only: :meth:`Transport.check_geometry`). Its transport is
solved by :func:`naraehon_fit.physics.adding_doubling.adding_doubling_reflectance`.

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
import math
from typing import ClassVar, cast

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.errors import InputError
from naraehon_fit.physics.adding_doubling import adding_doubling_reflectance
from naraehon_fit.physics.domain import check_range
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.microfacet import Normalization
from naraehon_fit.physics.rho_dt import Method, rho_dt, rho_dt_hemispherical_average
from naraehon_fit.physics.transport.base import Transport
from naraehon_fit.physics.transport.level_table import ETA_RANGE, tabulated_level
from naraehon_fit.physics.transport.registry import register

__all__ = ["AddingDoublingTransport", "adding_doubling_level"]

#: quadrature nodes per hemisphere of the solver (its default: within 4e-5 of iadpython)
N_QUAD = 16


def _albedo(sigma_a: ArrayLike, sigma_s_prime: ArrayLike) -> Float[Array, "..."]:
    """alpha' = sigma_s' / (sigma_a + sigma_s'), 0 where both are 0 (double-where: no NaN in the gradient)."""
    sa, ss = jnp.asarray(sigma_a), jnp.asarray(sigma_s_prime)
    total = sa + ss
    positive = total > 0
    return jnp.where(positive, ss / jnp.where(positive, total, 1.0), 0.0)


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


@register
class AddingDoublingTransport(Transport):
    """Adding--doubling radiative transfer of a semi-infinite layer under the rough boundary (module docstring)."""

    name: ClassVar[str] = "adding_doubling"
    summary: ClassVar[str] = "adding-doubling radiative transfer, semi-infinite layer (wide illumination only)"
    finite_spot: ClassVar[bool] = False
    path_traced: ClassVar[bool] = True

    def subsurface(
        self,
        geometry: Geometry,
        sigma_a: ArrayLike,
        sigma_s_prime: ArrayLike,
        eta: ArrayLike,
        roughness: ArrayLike,
        normalization: Normalization = "unit",
        *,
        rho_dt_method: Method = "quadrature",
    ) -> Float[Array, "..."]:
        """Eq. (2)'s subsurface part with adding--doubling (module docstring); arguments as
        :meth:`Transport.subsurface`.

        Raises:
            InputError: ``geometry`` has a finite spot (:meth:`Transport.check_geometry`).
        """
        self.check_geometry(geometry)
        cos_i = math.cos(math.radians(geometry.incidence_deg))
        level = self.level(sigma_a, sigma_s_prime, eta, cos_i)
        t_i = rho_dt(cos_i, roughness, eta, normalization, method=rho_dt_method)
        if geometry.kind == "bidirectional":
            cos_o = math.cos(math.radians(geometry.view_deg))
            t_o = rho_dt(cos_o, roughness, eta, normalization, method=rho_dt_method)
            return t_i * t_o * level
        return t_i * rho_dt_hemispherical_average(roughness, eta, normalization) * level

    def level(
        self, sigma_a: ArrayLike, sigma_s_prime: ArrayLike, eta: ArrayLike, mu_i: float = 1.0
    ) -> Float[Array, "..."]:
        """R_AD(alpha', eta, mu_i), alpha' = sigma_s' / (sigma_a + sigma_s'), from the solver's Chebyshev
        interpolant (:func:`~naraehon_fit.physics.transport.level_table.tabulated_level`; within 1e-4 relative of
        :func:`adding_doubling_level`, 3e-5 for eta >= 1.05), eta in [1, 3]."""
        check_range("eta", eta, *ETA_RANGE)
        return tabulated_level(_albedo(sigma_a, sigma_s_prime), eta, mu_i)

    def check_eta_interval(self, lo: float, hi: float, *, key: str = "model.eta_bounds") -> None:
        """Raise :class:`~naraehon_fit.InputError` unless [lo, hi] lies in the interpolant's eta range [1, 3]."""
        if lo < ETA_RANGE[0] or hi > ETA_RANGE[1]:
            raise InputError(
                f"model.transport {self.name!r} covers eta in [{ETA_RANGE[0]:g}, {ETA_RANGE[1]:g}]; the fit's eta "
                f"can take [{lo:g}, {hi:g}]",
                key=key,
            )
