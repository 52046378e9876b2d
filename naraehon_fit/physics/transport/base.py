# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
r"""The interface every light-transport model implements: the subsurface part of Eq. (2) for a geometry.

Eq. (2) of MODEL.md splits the reflectance factor of a pigment layer into the first-surface (specular,
Torrance--Sparrow) reflection of its rough boundary and the subsurface part, the light that entered the medium
and came back out. The specular part is the same for every transport
(:func:`naraehon_fit.physics.reflectance.reflectance_components` computes it); a transport computes the
subsurface part from sigma_a, sigma_s' (mm^-1), eta and the boundary's Beckmann m:

* ``dipole`` (:mod:`.dipole`, the paper's model): :math:`\rho_{dt}(\omega_i)\rho_{dt}(\omega_o) R_d`, with
  :math:`R_d` the dipole's total or its disk integral for a finite spot;
* ``adding_doubling`` (:mod:`.adding_doubling`): the radiative transfer of a semi-infinite layer solved by
  adding--doubling, what a volumetric path tracer solves; wide illumination only.

A transport is one subclass of :class:`Transport` in its own module of this package, registered with
:func:`naraehon_fit.physics.transport.register`; the fit, the posterior and the exports ask the transport object
and never compare its name.
"""

from __future__ import annotations

import abc
import math
from typing import ClassVar, cast

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.errors import InputError
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.microfacet import Normalization
from naraehon_fit.physics.rho_dt import Method, rho_dt, rho_dt_hemispherical_average

__all__ = ["Transport", "boundary_factor"]

# Bisection steps of the generic albedo inversion: the bracket [0, 1] shrinks to 2^-60 (below float64's spacing).
_BISECTION_STEPS = 60


def boundary_factor(
    geometry: Geometry,
    roughness: ArrayLike,
    eta: ArrayLike,
    normalization: Normalization = "unit",
    rho_dt_method: Method = "quadrature",
) -> Float[Array, "..."]:
    r"""The boundary's part of Eq. (2)'s subsurface term, which every transport shares: bidirectional
    :math:`\rho_{dt}(\omega_i)\,\rho_{dt}(\omega_o)`, directional--hemispherical
    :math:`\rho_{dt}(\omega_i)\cdot 2\int_0^1\rho_{dt}(\mu)\mu\,d\mu` (dimensionless). ``rho_dt_method`` applies
    to both factors (the average's table: :mod:`naraehon_fit.physics.rho_dt_average_table`)."""
    t_i = rho_dt(math.cos(math.radians(geometry.incidence_deg)), roughness, eta, normalization, method=rho_dt_method)
    if geometry.kind == "bidirectional":
        t_o = rho_dt(math.cos(math.radians(geometry.view_deg)), roughness, eta, normalization, method=rho_dt_method)
        return t_i * t_o
    return t_i * rho_dt_hemispherical_average(roughness, eta, normalization, method=rho_dt_method)


class Transport(abc.ABC):
    """One model of the light transport below the boundary: its name and its subsurface term.

    Class attributes:
        name: the registry key (the config's ``model.transport``, fit.json's ``model.transport``).
        summary: one line for tables, ``--help`` and the docs.
        finite_spot: whether it models a finite illuminated spot (``Geometry.spot_radius_mm``); a transport
            that does not accepts wide illumination only.
        path_traced: whether a volumetric path tracer solves the same transport (so that exported volumetric
            parameters render what was fitted).
    """

    name: ClassVar[str]
    summary: ClassVar[str]
    finite_spot: ClassVar[bool]
    path_traced: ClassVar[bool]

    def check_geometry(self, geometry: Geometry, *, key: str = "geometry.spot_radius_mm", file: str | None = None):
        """Raise :class:`~naraehon_fit.InputError` (naming ``key`` and ``file``) for a geometry this transport
        cannot evaluate: a finite spot where :attr:`finite_spot` is False."""
        if not self.finite_spot and not geometry.wide:
            raise InputError(
                f"model.transport {self.name!r} models wide illumination only; this measurement has a finite spot "
                f"(spot_radius_mm = {geometry.spot_radius_mm:g} mm): valid values are none (wide) or inf, or use "
                f"model.transport: dipole, whose disk integral models a finite spot",
                key=key,
                file=file,
            )

    def check_eta_interval(self, lo: float, hi: float, *, key: str = "model.eta_bounds") -> None:
        """Raise :class:`~naraehon_fit.InputError` (naming ``key``) if the fit's eta can leave the transport's
        domain [lo, hi] (no limit by default)."""

    @abc.abstractmethod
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
        """The subsurface part of the reflectance factor (Eq. 2, before the grain law's darkening).

        Arguments:
            geometry: the measurement geometry (checked by :meth:`check_geometry`).
            sigma_a: absorption coefficient, mm^-1 (an array over wavelength).
            sigma_s_prime: reduced scattering coefficient, mm^-1 (an array over wavelength).
            eta: relative refractive index (scalar, or per wavelength), >= 1.
            roughness: Beckmann m of the boundary (> 0).
            normalization: of the Beckmann distribution (Eq. 8): ``unit`` or ``paper``.
            rho_dt_method: how the boundary transmittance rho_dt is evaluated (:func:`~.optics.rho_dt`).

        Returns:
            Dimensionless, relative to a perfect Lambertian reflector (pi x BRDF for a bidirectional geometry,
            the directional--hemispherical fraction for a hemispherical one), broadcast over the inputs.
        """

    @abc.abstractmethod
    def level(
        self, sigma_a: ArrayLike, sigma_s_prime: ArrayLike, eta: ArrayLike, mu_i: float = 1.0
    ) -> Float[Array, "..."]:
        """The medium's diffuse level R under wide illumination at incidence cosine ``mu_i``: the factor of
        rho_dt(i) rho_dt(o) in its subsurface term (the dipole's total diffuse reflectance R_d for the dipole).

        Arguments:
            sigma_a: absorption coefficient, mm^-1; sigma_s_prime: reduced scattering coefficient, mm^-1 (under
                wide illumination R depends on their ratio only).
            eta: relative refractive index, >= 1.
            mu_i: cosine of the incidence angle outside, in (0, 1].

        Returns:
            R, dimensionless, broadcast over the inputs.
        """

    def albedo_from_level(self, level: ArrayLike, eta: ArrayLike, mu_i: float = 1.0) -> Float[Array, "..."]:
        """The reduced albedo alpha' whose :meth:`level` is ``level`` (its inverse in alpha', which it increases).

        The default is bisection on [0, 1], 60 steps (the bracket shrinks below float64's spacing); a transport
        with a closed-form inverse overrides it. A level at or above that of alpha' = 1 gives 1, one at or
        below 0 gives 0. For renderer exports: not meant to be differentiated.
        """
        target = jnp.asarray(level)
        target = target.astype(jnp.result_type(target, float))
        eta = jnp.asarray(eta, target.dtype)

        def step(_: int, bracket: tuple[Array, Array]) -> tuple[Array, Array]:
            a, b = bracket
            mid = 0.5 * (a + b)
            below = self.level(1.0 - mid, mid, eta, mu_i) < target
            return jnp.where(below, mid, a), jnp.where(below, b, mid)

        shape = jnp.broadcast_shapes(target.shape, eta.shape)
        lo, hi = jnp.zeros(shape, target.dtype), jnp.ones(shape, target.dtype)
        bracket = cast("tuple[Array, Array]", jax.lax.fori_loop(0, _BISECTION_STEPS, step, (lo, hi)))
        return 0.5 * (bracket[0] + bracket[1])

    def max_level(self, eta: ArrayLike, mu_i: float = 1.0) -> Float[Array, "..."]:
        """:meth:`level` at alpha' = 1 (no absorption): the largest level the medium reaches."""
        eta = jnp.asarray(eta)
        return self.level(jnp.zeros_like(eta, dtype=jnp.result_type(eta, float)), 1.0, eta, mu_i)

    def __repr__(self) -> str:
        return f"Transport({self.name!r})"
