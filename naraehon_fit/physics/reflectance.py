# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""The measurement prediction: reflectance factor of a pigment layer for a Geometry (Eqs. 2--8)."""

from __future__ import annotations

import math

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.microfacet import Normalization, torrance_sparrow
from naraehon_fit.physics.rho_dt import Method, rho_dt
from naraehon_fit.physics.transport import Transport, get_transport

__all__ = ["reflectance_components", "reflectance_factor"]


def reflectance_components(
    geometry: Geometry,
    sigma_a: ArrayLike,
    sigma_s_prime: ArrayLike,
    eta: ArrayLike,
    roughness: ArrayLike,
    normalization: Normalization = "unit",
    *,
    rho_dt_method: Method = "quadrature",
    transport: str | Transport = "dipole",
) -> tuple[Float[Array, "..."], Float[Array, "..."]]:
    r"""Specular and subsurface parts of the reflectance factor (each relative to a perfect Lambertian reflector).

    Bidirectional (a goniophotometer with a white-standard reference):

    * specular: :math:`\pi f_r(\omega_i, \omega_o)`, Eq. (5);
    * subsurface: the ``transport``'s (:mod:`naraehon_fit.physics.transport`); the dipole's (default) is Eq. (2)
      over the illuminated disk of radius a centred on the viewed point,
      :math:`\rho_{dt}(\omega_i)\,\rho_{dt}(\omega_o)\int_0^a R_d(r)\,2\pi r\,dr` (the total for a wide spot).

    Hemispherical (directional--hemispherical, specular included): the specular part is the boundary's albedo
    :math:`1 - \rho_{dt}(\omega_i)` (Eq. 3), the dipole's subsurface part
    :math:`\rho_{dt}(\omega_i)\,R\,\cdot 2\int_0^1\rho_{dt}(\mu)\mu\,d\mu`. Terms that do not depend on
    wavelength (rho_dt for scalar eta and m) are evaluated once and broadcast.

    Args:
        geometry: the measurement geometry.
        sigma_a: absorption coefficient, mm^-1 (an array over wavelength).
        sigma_s_prime: reduced scattering coefficient, mm^-1 (an array over wavelength).
        eta: relative refractive index (scalar, or per wavelength).
        roughness: Beckmann m of the boundary.
        normalization: of the Beckmann distribution.
        rho_dt_method: how rho_dt of the incident and viewing directions is evaluated (:func:`~.optics.rho_dt`:
            ``quadrature``, ``table`` or ``auto``), and so is the hemispherical average (its own table).
        transport: a registered :class:`~naraehon_fit.physics.transport.Transport` or its name (``dipole``).

    Returns:
        (specular, subsurface), dimensionless reflectance factors broadcast to a common shape.

    Raises:
        InputError: an unknown transport, or one that cannot take the geometry (``adding_doubling``, a finite spot).
    """
    if not isinstance(geometry, Geometry):  # pyright: ignore[reportUnnecessaryIsInstance] (callers from untyped code)
        raise TypeError(f"geometry must be a naraehon_fit.Geometry, got {type(geometry).__name__}")
    model = get_transport(transport)
    model.check_geometry(geometry)
    wi, wo = geometry.directions()
    if geometry.kind == "bidirectional":
        dtype = jnp.result_type(jnp.asarray(roughness), jnp.asarray(eta), float)
        specular = math.pi * torrance_sparrow(
            jnp.asarray(wi, dtype), jnp.asarray(wo, dtype), roughness, eta, normalization
        )
    else:
        cos_i = math.cos(math.radians(geometry.incidence_deg))
        specular = 1.0 - rho_dt(cos_i, roughness, eta, normalization, method=rho_dt_method)
    subsurface = model.subsurface(
        geometry, sigma_a, sigma_s_prime, eta, roughness, normalization, rho_dt_method=rho_dt_method
    )
    specular, subsurface = jnp.broadcast_arrays(specular, subsurface)
    return specular, subsurface


def reflectance_factor(
    geometry: Geometry,
    sigma_a: ArrayLike,
    sigma_s_prime: ArrayLike,
    eta: ArrayLike,
    roughness: ArrayLike,
    normalization: Normalization = "unit",
    *,
    darkening: ArrayLike = 1.0,
    rho_dt_method: Method = "quadrature",
    transport: str | Transport = "dipole",
) -> Float[Array, "..."]:
    r"""Reflectance factor (pi x BRDF, or directional--hemispherical reflectance) of the pigment layer.

    The sum of :func:`reflectance_components`, the subsurface part multiplied by ``darkening``, the grain law's
    :math:`(d_{ref}/d)^k` (section 4-3; 1 for no grain law). Broadcasts over wavelength arrays of sigma_a and
    sigma_s'.

    Args:
        geometry: the measurement geometry.
        sigma_a: absorption coefficient, mm^-1 (an array over wavelength).
        sigma_s_prime: reduced scattering coefficient, mm^-1 (an array over wavelength).
        eta: relative refractive index (scalar, or per wavelength).
        roughness: Beckmann m of the boundary.
        normalization: of the Beckmann distribution (Eq. 8): ``"unit"`` or ``"paper"``.
        darkening: the grain law's factor of the subsurface part (dimensionless).
        rho_dt_method: as in :func:`reflectance_components`.
        transport: as in :func:`reflectance_components` (``dipole``, the default, or ``adding_doubling``).

    Returns:
        The reflectance factor, dimensionless, broadcast over the inputs.
    """
    specular, subsurface = reflectance_components(
        geometry,
        sigma_a,
        sigma_s_prime,
        eta,
        roughness,
        normalization,
        rho_dt_method=rho_dt_method,
        transport=transport,
    )
    return specular + darkening * subsurface
