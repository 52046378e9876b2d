"""The paper's grain law (section 4-3): the subsurface term times (d_ref/d)^1, i.e. R_d / sigma_p."""

from __future__ import annotations

from typing import ClassVar, Literal

from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.grains.base import GrainLaw, darkening_factor
from naraehon_fit.physics.grains.registry import register

__all__ = ["PaperLaw"]


@register
class PaperLaw(GrainLaw):
    r"""R(d) = specular + t_i t_o R_d (d_ref/d): the darkening of the paper, with no free exponent.

    sigma_s' does not depend on d; d_ref absorbs the paper's unknown constant (MODEL.md note 4).
    """

    name: ClassVar[str] = "paper"
    summary: ClassVar[str] = "R_d (d_ref/d)^1, the paper's R_d / sigma_p (no exponent fitted)"
    exponent: ClassVar[Literal["k", "gamma"] | None] = None
    acts_on: ClassVar[Literal["scattering", "darkening"]] = "darkening"
    fixed: ClassVar[dict[str, float]] = {"k": 1.0}

    def terms(
        self, d_um: ArrayLike, d_ref_um: ArrayLike, exponent: ArrayLike | None
    ) -> tuple[Float[Array, "..."] | float, Float[Array, "..."] | float]:
        return 1.0, darkening_factor(d_um, d_ref_um, 1.0)
