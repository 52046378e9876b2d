# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
r"""The dipole transport (Jensen et al. 2001, the paper's model and the default): Eq. (2) with Eq. (4).

Bidirectional: :math:`\rho_{dt}(\omega_i)\,\rho_{dt}(\omega_o)\int_0^a R_d(r)\,2\pi r\,dr`, the disk integral of
the dipole over the illuminated spot of radius a centred on the viewed point (closed form, MODEL.md), the
dipole's total diffuse reflectance under wide illumination. Hemispherical:
:math:`\rho_{dt}(\omega_i)\,R\cdot 2\int_0^1\rho_{dt}(\mu)\mu\,d\mu`.
"""

from __future__ import annotations

from typing import ClassVar

from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.dipole import albedo_from_total, dipole_disk, dipole_total
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.microfacet import Normalization
from naraehon_fit.physics.rho_dt import Method
from naraehon_fit.physics.transport.base import Transport, boundary_factor
from naraehon_fit.physics.transport.registry import register

__all__ = ["DipoleTransport"]


@register
class DipoleTransport(Transport):
    """The dipole diffusion approximation under the rough boundary (module docstring)."""

    name: ClassVar[str] = "dipole"
    summary: ClassVar[str] = "Jensen 2001 dipole x rho_dt(i) rho_dt(o) (the paper's Eq. 2; finite spot or wide)"
    finite_spot: ClassVar[bool] = True
    path_traced: ClassVar[bool] = False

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
        """Eq. (2)'s subsurface part with the dipole (module docstring); arguments as
        :meth:`Transport.subsurface`."""
        if geometry.spot_radius_mm is None or geometry.wide:
            diffuse = dipole_total(sigma_a, sigma_s_prime, eta)
        else:
            diffuse = dipole_disk(geometry.spot_radius_mm, sigma_a, sigma_s_prime, eta)
        return boundary_factor(geometry, roughness, eta, normalization, rho_dt_method) * diffuse

    def level(
        self, sigma_a: ArrayLike, sigma_s_prime: ArrayLike, eta: ArrayLike, mu_i: float = 1.0
    ) -> Float[Array, "..."]:
        """The dipole's total diffuse reflectance R_d (MODEL.md; it does not depend on ``mu_i``)."""
        return dipole_total(sigma_a, sigma_s_prime, eta)

    def albedo_from_level(self, level: ArrayLike, eta: ArrayLike, mu_i: float = 1.0) -> Float[Array, "..."]:
        """The closed-form inverse :func:`~naraehon_fit.physics.dipole.albedo_from_total` (``level`` in [0, 1))."""
        return albedo_from_total(level, eta)
