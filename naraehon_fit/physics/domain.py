# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""Domain checks for concrete inputs.

Every public function of the forward model accepts JAX tracers (under ``jit``, ``vmap`` and ``grad``) as well as
concrete arrays. Only concrete values can be checked: for them an out-of-domain value raises ``ValueError``
naming the parameter and its valid range. Traced values are passed through unchecked (a check inside a traced
function would need ``equinox.error_if`` and would cost every call).
"""

from __future__ import annotations

import math

import numpy as np
from jax.core import Tracer
from jaxtyping import ArrayLike

__all__ = ["check_range", "is_concrete"]


def is_concrete(x: object) -> bool:
    """True when ``x`` holds values that can be inspected now (not a tracer)."""
    return not isinstance(x, Tracer)


def check_range(
    name: str,
    x: ArrayLike | None,
    lo: float = -math.inf,
    hi: float = math.inf,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    unit: str = "",
) -> None:
    """Raise ``ValueError`` if a concrete ``x`` has NaN or values outside ``[lo, hi]``.

    ``lo_open``/``hi_open`` make the corresponding bound exclusive. Infinite bounds are always allowed values
    only if they are inclusive (``hi=inf`` with ``hi_open=False`` admits ``+inf``).
    """
    if x is None or not is_concrete(x):
        return
    a = np.asarray(x)
    if a.dtype.kind not in "fiub":
        raise ValueError(f"{name}: expected a real number or array, got dtype {a.dtype}")
    if a.size == 0:
        return
    a = a.astype(np.float64)
    lb = "(" if lo_open else "["
    rb = ")" if hi_open else "]"
    rng = f"{lb}{lo:g}, {hi:g}{rb}" + (f" {unit}" if unit else "")
    if np.isnan(a).any():
        raise ValueError(f"{name} contains NaN; valid range is {rng}")
    bad = (a <= lo) if lo_open else (a < lo)
    bad |= (a >= hi) if hi_open else (a > hi)
    if bad.any():
        offending = a[bad].ravel()[0]
        raise ValueError(f"{name}={offending:g} is outside its valid range {rng}")
