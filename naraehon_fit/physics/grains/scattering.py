"""The scattering law: sigma_s'(d) = sigma_s'_ref (d_ref/d)^gamma, no darkening factor.

Physically, a layer of grains of size d has of order 1/d scattering interfaces per unit length, so sigma_s'
falls with the grain size (gamma near 1); absorption per unit length of pigment does not depend on d.
"""

from __future__ import annotations

from typing import ClassVar, Literal

from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.grains.base import GrainLaw, darkening_factor
from naraehon_fit.physics.grains.registry import register

__all__ = ["ScatteringLaw"]


@register
class ScatteringLaw(GrainLaw):
    r"""sigma_s'(d) = sigma_s'_ref (d_ref/d)^gamma with gamma fitted; sigma_a and the level are not scaled."""

    name: ClassVar[str] = "scattering"
    summary: ClassVar[str] = "sigma_s'(d) = sigma_s'_ref (d_ref/d)^gamma, gamma fitted, no darkening"
    exponent: ClassVar[Literal["k", "gamma"] | None] = "gamma"
    acts_on: ClassVar[Literal["scattering", "darkening"]] = "scattering"

    def terms(
        self, d_um: ArrayLike, d_ref_um: ArrayLike, exponent: ArrayLike | None
    ) -> tuple[Float[Array, "..."] | float, Float[Array, "..."] | float]:
        return darkening_factor(d_um, d_ref_um, 0.0 if exponent is None else exponent), 1.0
