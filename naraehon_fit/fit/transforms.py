"""The fit's reparametrisations onto open intervals, and the B-spline basis of its smooth spectra.

Bounds of the fit are reparametrisations, never clipping: an unconstrained number u maps through a scaled
sigmoid onto (lo, hi), or through a sigmoid in log onto (lo, hi) uniformly in log. The forward maps are JAX
(traced in the residuals); their inverses are NumPy (for starts only).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

__all__ = ["bounded", "bspline_basis", "log_bounded", "log_unbounded", "logit", "unbounded"]


def bounded(u: ArrayLike, lo: float, hi: float) -> Float[Array, "*shape"]:
    """lo + (hi - lo) sigmoid(u): R -> (lo, hi).

    Arguments:
        u: the unconstrained value(s).
        lo, hi: the open interval, in the physical unit of the parameter.

    Returns:
        The value(s) in (lo, hi), the shape of ``u``.
    """
    return lo + (hi - lo) * jax.nn.sigmoid(u)


def unbounded(x: ArrayLike, lo: float, hi: float) -> np.ndarray:
    """Inverse of :func:`bounded` (NumPy, for starts): a value on or beyond a bound is moved just inside.

    Arguments:
        x: value(s) in (lo, hi).
        lo, hi: the open interval.

    Returns:
        The unconstrained value(s), float64, the shape of ``x``.
    """
    p = (np.asarray(x, dtype=np.float64) - lo) / (hi - lo)
    p = np.clip(p, 1e-12, 1 - 1e-12)  # a start on the boundary is moved inside (starts only, not the fit)
    return np.log(p) - np.log1p(-p)


def log_bounded(u: ArrayLike, lo: float, hi: float) -> Float[Array, "*shape"]:
    """exp(log lo + (log hi - log lo) sigmoid(u)): R -> (lo, hi), uniform in log (0 < lo < hi).

    Arguments:
        u: the unconstrained value(s).
        lo, hi: the open interval, in the physical unit of the parameter.

    Returns:
        The value(s) in (lo, hi), the shape of ``u``.
    """
    return jnp.exp(bounded(u, math.log(lo), math.log(hi)))


def log_unbounded(x: ArrayLike, lo: float, hi: float) -> np.ndarray:
    """Inverse of :func:`log_bounded` (NumPy, for starts).

    Arguments:
        x: value(s) in (lo, hi).
        lo, hi: the open interval (0 < lo < hi).

    Returns:
        The unconstrained value(s), float64, the shape of ``x``.
    """
    return unbounded(np.log(x), math.log(lo), math.log(hi))


def logit(p: ArrayLike) -> Float[Array, "*shape"]:
    """log(p / (1 - p)), the inverse of the logistic sigmoid (JAX), for p in (0, 1)."""
    p = jnp.asarray(p)
    return jnp.log(p) - jnp.log1p(-p)


def bspline_basis(x: np.ndarray, n_basis: int, degree: int = 3) -> np.ndarray:
    """Clamped B-spline basis (Cox--de Boor) on [x[0], x[-1]] with uniform interior knots.

    Rows sum to one (partition of unity).

    Arguments:
        x: increasing abscissae, shape (n,) (the fit uses log(lambda)).
        n_basis: number of basis functions (> ``degree``).
        degree: the spline degree (3: cubic).

    Returns:
        The basis evaluated at ``x``, shape (n, n_basis).
    """
    a, b = float(x[0]), float(x[-1])
    n_interior = n_basis - degree - 1
    interior = np.linspace(a, b, n_interior + 2)[1:-1] if n_interior > 0 else np.array([])
    t = np.concatenate([np.full(degree + 1, a), interior, np.full(degree + 1, b)])
    xx = np.clip(x, a, b)
    # degree 0
    basis = np.zeros((x.size, t.size - 1))
    for i in range(t.size - 1):
        if t[i] < t[i + 1]:
            basis[:, i] = (xx >= t[i]) & (xx < t[i + 1])
    last = np.nonzero(t[:-1] < t[1:])[0][-1]
    basis[xx == b, last] = 1.0
    # degrees 1 .. degree, by the Cox--de Boor recursion
    for p in range(1, degree + 1):
        new = np.zeros((x.size, t.size - 1 - p))
        for i in range(t.size - 1 - p):
            d1 = t[i + p] - t[i]
            d2 = t[i + p + 1] - t[i + 1]
            left = (xx - t[i]) / d1 * basis[:, i] if d1 > 0 else 0.0
            right = (t[i + p + 1] - xx) / d2 * basis[:, i + 1] if d2 > 0 else 0.0
            new[:, i] = left + right
        basis = new
    return basis
