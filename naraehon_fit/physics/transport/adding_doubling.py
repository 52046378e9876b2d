# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
r"""The adding--doubling transport: the radiative transfer of a semi-infinite layer, what a path tracer solves.

The layer is homogeneous and semi-infinite, with the reduced coefficients of the model (isotropic phase function,
single-scattering albedo :math:`\alpha' = \sigma_s'/(\sigma_a + \sigma_s')`), under illumination much wider than
the diffusion length (a finite spot is the dipole's only: :meth:`Transport.check_geometry`). Its transport is
solved by :func:`naraehon_fit.physics.adding_doubling.adding_doubling_reflectance`.

The subsurface term keeps the form of Eq. (2), :math:`\rho_{dt}(\omega_i)\,\rho_{dt}(\omega_o)\,R_{AD}`, with the
dipole's :math:`R_d` replaced by the solver's level :math:`R_{AD}(\alpha', \eta, \mu_i)` (:mod:`.solver_level`,
which says why that form is exact for a smooth boundary). The fit evaluates R_AD from a Chebyshev interpolant of
the solver (:mod:`.level_table`).
"""

from __future__ import annotations

import math
from typing import ClassVar

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.errors import InputError
from naraehon_fit.physics.domain import check_range
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.microfacet import Normalization
from naraehon_fit.physics.rho_dt import Method
from naraehon_fit.physics.transport.base import Transport, boundary_factor
from naraehon_fit.physics.transport.level_table import ETA_RANGE, tabulated_level
from naraehon_fit.physics.transport.registry import register
from naraehon_fit.physics.transport.solver_level import adding_doubling_level

__all__ = ["AddingDoublingTransport", "adding_doubling_level"]


def _albedo(sigma_a: ArrayLike, sigma_s_prime: ArrayLike) -> Float[Array, "..."]:
    """alpha' = sigma_s' / (sigma_a + sigma_s'), 0 where both are 0 (double-where: no NaN in the gradient)."""
    sa, ss = jnp.asarray(sigma_a), jnp.asarray(sigma_s_prime)
    total = sa + ss
    positive = total > 0
    return jnp.where(positive, ss / jnp.where(positive, total, 1.0), 0.0)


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
        return boundary_factor(geometry, roughness, eta, normalization, rho_dt_method) * level

    def level(
        self, sigma_a: ArrayLike, sigma_s_prime: ArrayLike, eta: ArrayLike, mu_i: float = 1.0
    ) -> Float[Array, "..."]:
        """R_AD(alpha', eta, mu_i), alpha' = sigma_s' / (sigma_a + sigma_s'), from the solver's Chebyshev
        interpolant (:func:`~naraehon_fit.physics.transport.level_table.tabulated_level`; within 1e-4 relative of
        :func:`~naraehon_fit.physics.transport.solver_level.adding_doubling_level`, 3e-5 for eta >= 1.05), eta in
        [1, 3]."""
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
