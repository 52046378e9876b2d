# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""The adding relations: an element on top of a stack whose response to light from above is known.

For an upper element (R_a, T_a from above; R'_a, T'_a from below) on a lower stack (R_b, T_b from above), the
combined response to light from above is (van de Hulst 1980; Prahl 1995, eqs. 2.45-2.46)

    R = R_a + T'_a (I - R_b R'_a)^-1 R_b T_a,
    T = T_b (I - R'_a R_b)^-1 T_a,

on flux operators (columns: the incident direction). The geometric series of inter-reflections between the two
is summed by a linear solve.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float

from naraehon_fit.physics.adding_doubling.boundary import Interface
from naraehon_fit.physics.adding_doubling.layer import Layer, unscattered
from naraehon_fit.physics.adding_doubling.linalg import solve

__all__ = ["add_on_top", "layer_as_interface"]


def layer_as_interface(layer: Layer) -> Interface:
    """A homogeneous layer (the same from both sides) as a two-sided element."""
    t = layer.td + jnp.diag(unscattered(layer))
    return Interface(r_down=layer.r, t_down=t, r_up=layer.r, t_up=t)


def add_on_top(
    upper: Interface, r_below: Float[Array, "k k"], t_below: Float[Array, "k k"]
) -> tuple[Float[Array, "k k"], Float[Array, "k k"]]:
    """(R, T) for light from above of ``upper`` laid on a stack of reflection ``r_below`` and transmission
    ``t_below`` (module docstring)."""
    eye = jnp.eye(r_below.shape[0], dtype=r_below.dtype)
    x = solve(eye - r_below @ upper.r_up, r_below @ upper.t_down)
    r = upper.r_down + upper.t_up @ x
    y = solve(eye - upper.r_up @ r_below, upper.t_down)
    return r, t_below @ y
