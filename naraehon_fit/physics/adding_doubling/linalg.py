# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""Typed wrappers of the dense linear algebra the solver uses (jax.numpy.linalg's results are untyped)."""

from __future__ import annotations

from typing import cast

import jax.numpy as jnp
from jaxtyping import Array, Float

__all__ = ["inv", "solve"]


def solve(a: Float[Array, "k k"], b: Float[Array, "k m"]) -> Float[Array, "k m"]:
    """X with A X = B (LU with partial pivoting)."""
    return cast(Array, jnp.linalg.solve(a, b))


def inv(a: Float[Array, "k k"]) -> Float[Array, "k k"]:
    """The inverse of A."""
    return cast(Array, jnp.linalg.inv(a))
