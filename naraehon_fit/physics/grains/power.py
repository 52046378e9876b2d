"""The power darkening law: the subsurface term times (d_ref/d)^k, k fitted (the paper's law for k = 1)."""

from __future__ import annotations

from typing import ClassVar, Literal

from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.grains.base import GrainLaw, darkening_factor
from naraehon_fit.physics.grains.registry import register

__all__ = ["PowerLaw"]


@register
class PowerLaw(GrainLaw):
    r"""R(d) = specular + t_i t_o R_d (d_ref/d)^k, with k fitted; sigma_s' does not depend on d."""

    name: ClassVar[str] = "power"
    summary: ClassVar[str] = "R_d (d_ref/d)^k, k fitted"
    exponent: ClassVar[Literal["k", "gamma"] | None] = "k"
    acts_on: ClassVar[Literal["scattering", "darkening"]] = "darkening"

    def terms(
        self, d_um: ArrayLike, d_ref_um: ArrayLike, exponent: ArrayLike | None
    ) -> tuple[Float[Array, "..."] | float, Float[Array, "..."] | float]:
        return 1.0, darkening_factor(d_um, d_ref_um, 1.0 if exponent is None else exponent)
