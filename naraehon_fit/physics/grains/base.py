# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""The interface every grain law implements (section 4-3 of the paper, MODEL.md note 4).

A grain law says how a swatch of grain size d (µm) differs from the reference size d_ref: through a multiplier
of the reduced scattering coefficient sigma_s', through a darkening factor of the subsurface term, or both.
The surface roughness follows m = m_ref (d/d_ref)^beta under every law (:func:`roughness_from_grain`).

A law is one subclass of :class:`GrainLaw` in its own module of this package, registered with
:func:`naraehon_fit.physics.grains.register`; the fit, the posterior, the library export and the command line ask
the law object for what they need and never compare its name.
"""

from __future__ import annotations

import abc
from typing import ClassVar, Literal

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.domain import check_range

__all__ = ["GrainLaw", "darkening_factor", "roughness_from_grain"]


def darkening_factor(d_um: ArrayLike, d_ref_um: ArrayLike, k: ArrayLike = 1.0) -> Float[Array, "..."]:
    r"""Grain-size factor :math:`(d_{ref}/d)^k` (MODEL.md, note 4); sizes in µm (> 0).

    k = 1 is the paper's R_d / sigma_p (section 4-3), the constant absorbed by the reference size d_ref.

    Example: ``darkening_factor(20.0, 10.0, 1.0)`` is 0.5 (a grain twice the reference size, half the level).

    Args:
        d_um: grain size d, µm (> 0).
        d_ref_um: reference grain size, µm (> 0).
        k: the exponent (dimensionless).

    Returns:
        (d_ref/d)^k, dimensionless, broadcast over the inputs.
    """
    check_range("d_um", d_um, 0.0, float("inf"), lo_open=True, unit="um")
    check_range("d_ref_um", d_ref_um, 0.0, float("inf"), lo_open=True, unit="um")
    d_um = jnp.asarray(d_um)
    return jnp.exp(k * (jnp.log(d_ref_um) - jnp.log(d_um)))


def roughness_from_grain(
    d_um: ArrayLike, m_ref: ArrayLike, d_ref_um: ArrayLike, beta: ArrayLike
) -> Float[Array, "..."]:
    r"""Beckmann roughness from grain size, :math:`m = m_{ref}(d/d_{ref})^\beta`; sizes in µm, m_ref > 0.

    The paper gives no formula: this power law is the project's parametrisation.

    Example: ``roughness_from_grain(40.0, 0.2, 10.0, 0.5)`` is 0.4.

    Args:
        d_um: grain size d, µm (> 0).
        m_ref: Beckmann roughness at the reference size (> 0).
        d_ref_um: reference grain size, µm (> 0).
        beta: the roughness exponent (dimensionless).

    Returns:
        m, dimensionless, broadcast over the inputs.
    """
    check_range("d_um", d_um, 0.0, float("inf"), lo_open=True, unit="um")
    check_range("m_ref", m_ref, 0.0, float("inf"), lo_open=True)
    check_range("d_ref_um", d_ref_um, 0.0, float("inf"), lo_open=True, unit="um")
    d_um = jnp.asarray(d_um)
    return jnp.exp(beta * (jnp.log(d_um) - jnp.log(d_ref_um))) * m_ref  # (the product commutes exactly)


class GrainLaw(abc.ABC):
    """One grain law: its name, its fitted exponent (if any) and its forward map.

    Class attributes:
        name: the registry key (the config's ``model.grain_law``, fit.json's ``model.grain_law``).
        summary: one line for tables, ``--help`` and the docs.
        exponent: the name of the law's fitted exponent (a field of
            :class:`~naraehon_fit.physics.pigment.PigmentParameters`: ``"k"`` or ``"gamma"``), or None when the
            law fits none.
        acts_on: where the size dependence enters: ``"scattering"`` (sigma_s'(d); the data-driven start then
            reads the exponent off the log-odds of the albedo) or ``"darkening"`` (the subsurface level; the start
            reads it off the log diffuse level).
        fixed: quantities the law fixes and reports as such (e.g. ``{"k": 1.0}``), physical units.
    """

    name: ClassVar[str]
    summary: ClassVar[str]
    exponent: ClassVar[Literal["k", "gamma"] | None]
    acts_on: ClassVar[Literal["scattering", "darkening"]]
    fixed: ClassVar[dict[str, float]] = {}

    @abc.abstractmethod
    def terms(
        self, d_um: ArrayLike, d_ref_um: ArrayLike, exponent: ArrayLike | None
    ) -> tuple[Float[Array, "..."] | float, Float[Array, "..."] | float]:
        """(sigma_s' multiplier, darkening factor of the subsurface term) at grain size ``d_um`` (µm).

        Arguments:
            d_um: grain size, µm (> 0).
            d_ref_um: reference grain size, µm (> 0).
            exponent: the value of :attr:`exponent` (ignored by a law without one).

        Returns:
            (sigma_s' multiplier, darkening factor), each dimensionless and 1 at ``d_um == d_ref_um``.
        """

    def coefficients(
        self,
        d_um: ArrayLike,
        d_ref_um: ArrayLike,
        sigma_a_ref: ArrayLike,
        sigma_s_ref: ArrayLike,
        eta: ArrayLike,
        exponent: ArrayLike | None,
    ) -> tuple[Float[Array, "..."] | ArrayLike, Float[Array, "..."] | ArrayLike, Float[Array, "..."] | float]:
        """(sigma_a(d), sigma_s'(d), darkening factor) at grain size ``d_um`` from the values at ``d_ref_um``.

        The forward map that :func:`naraehon_fit.physics.pigment.predict_spectrum` applies. The default is built
        from :meth:`terms`: sigma_a(d) = sigma_a_ref (returned as it is), sigma_s'(d) = sigma_s'_ref times the
        multiplier, and the darkening factor, so the laws defined by :meth:`terms` alone are unchanged bit for bit.
        A law in which the size acts through the grain's absorption (sigma_a and sigma_s' both change, e.g.
        ``hapke``) overrides it. Per wavelength: the values at a wavelength depend on the inputs at that
        wavelength only (the fit's structured Jacobian relies on it).

        Arguments:
            d_um: grain size d, µm (> 0), broadcasting against the spectral arrays (e.g. a column).
            d_ref_um: reference grain size, µm (> 0).
            sigma_a_ref: absorption coefficient at d_ref, mm^-1 (over wavelength).
            sigma_s_ref: reduced scattering coefficient at d_ref, mm^-1 (over wavelength).
            eta: relative refractive index (scalar or over wavelength).
            exponent: the value of :attr:`exponent` (ignored by a law without one).

        Returns:
            (sigma_a(d) in mm^-1, sigma_s'(d) in mm^-1, darkening factor of the subsurface term, dimensionless).
        """
        s_mult, dark = self.terms(d_um, d_ref_um, exponent)
        return sigma_a_ref, jnp.asarray(sigma_s_ref) * s_mult, dark

    def reference_albedo(
        self,
        albedo: Float[Array, "n_meas n_wl"],
        d_um: ArrayLike,
        d_ref_um: float,
        eta: ArrayLike,
        exponent: ArrayLike | None = None,
    ) -> tuple[Float[Array, " n_wl"], Float[Array, ""]] | None:
        """The data-driven start's (alpha'(lambda) at d_ref, the law's exponent) from each grain's albedo, or None.

        None (the default) leaves it to the generic start (:mod:`naraehon_fit.fit.start`), which reads the law's
        exponent off the albedo's log-odds or the log diffuse level (:attr:`acts_on`). A law whose albedo
        depends on the size in another way inverts its own relation here.

        Arguments:
            albedo: alpha' estimated per grain from its diffuse level, (n_meas, n_wl), in (0, 1).
            d_um: the grain sizes, µm, (n_meas,).
            d_ref_um: the reference size, µm.
            eta: the start's relative refractive index.
            exponent: the law's exponent when it is fixed (then used, not estimated), else None.
        """
        del albedo, d_um, d_ref_um, eta, exponent
        return None

    @property
    def needs_several_sizes(self) -> bool:
        """A law with a fitted exponent of the grain size needs at least two distinct sizes in the data."""
        return self.exponent is not None

    def __repr__(self) -> str:
        return f"GrainLaw({self.name!r})"
