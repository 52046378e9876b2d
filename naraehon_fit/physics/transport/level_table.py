# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
r"""The adding-doubling level as a Chebyshev interpolant: what the fit evaluates instead of the solver.

:math:`R_{AD}(\alpha', \eta, \mu_i)` (:func:`~naraehon_fit.physics.transport.solver_level.adding_doubling_level`)
is smooth in :math:`s = \sqrt{1 - \alpha'}` (the diffusion regime's square root becomes linear) and in eta. For
each incidence cosine mu_i (a fit has one per geometry) the solver is run once on the tensor product of
``N_S`` x ``N_ETA`` Chebyshev--Gauss nodes in s in [0, 1] and eta in ``ETA_RANGE``, and the level is the
interpolating Chebyshev series there: a few hundred flops per point instead of the solver's doublings, so that a
fit with ``model.transport: adding_doubling`` costs about what a dipole fit costs, and differentiable to any
order. Its error against the solver: tests/physics/test_transport_table.py (within 2e-6 relative for
alpha' <= 0.9999 and eta in [1.05, 3]).
"""

from __future__ import annotations

import concurrent.futures
import functools
import math

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.transport.solver_level import exact_level

__all__ = ["ETA_RANGE", "N_ETA", "N_S", "chebyshev_coefficients", "tabulated_level"]

#: the relative indices the interpolant covers (a fit's eta bounds must lie inside)
ETA_RANGE = (1.0, 3.0)
#: Chebyshev nodes in s = sqrt(1 - alpha') and in eta
N_S = 40
N_ETA = 24


def _nodes(n: int) -> np.ndarray:
    """Chebyshev--Gauss nodes cos(pi (k + 1/2) / n) on [-1, 1], k = 0 .. n-1."""
    return np.cos(math.pi * (np.arange(n) + 0.5) / n)


def _cos_table(n: int) -> np.ndarray:
    """T_j(x_a) = cos(j pi (a + 1/2) / n) for j, a = 0 .. n-1 (rows j)."""
    j = np.arange(n, dtype=np.float64).reshape(n, 1)
    a = np.arange(n, dtype=np.float64).reshape(1, n)
    return np.cos(j * (math.pi * (a + 0.5) / n))


def _fit(values: np.ndarray) -> np.ndarray:
    """Chebyshev coefficients c_jk of the values on the node grid (discrete orthogonality of T_j at the nodes)."""
    n, m = values.shape
    tx = _cos_table(n)  # T_j(x_a)
    ty = _cos_table(m)
    c = (2.0 / n) * (2.0 / m) * (tx @ values @ ty.T)
    c[0, :] *= 0.5
    c[:, 0] *= 0.5
    return c


@functools.cache
def chebyshev_coefficients(mu_i: float) -> np.ndarray:
    """The (N_S, N_ETA) coefficients for incidence cosine ``mu_i``, from the solver on the nodes (float64; computed
    once per mu_i and kept)."""
    s = 0.5 * (_nodes(N_S) + 1.0)
    lo, hi = ETA_RANGE
    eta = lo + 0.5 * (hi - lo) * (_nodes(N_ETA) + 1.0)

    # one eta (N_S albedos) per call, one compiled shape. In a
    # thread of its own: JAX's tracing state is per thread, so the solver runs now even when the coefficients are
    # first asked for inside a trace (a fit's jitted program).
    def solve() -> np.ndarray:
        albedo = jnp.asarray(1.0 - s * s)
        return np.stack([np.asarray(exact_level(albedo, jnp.asarray(e), mu_i), dtype=np.float64) for e in eta], axis=1)

    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as pool:
        values = pool.submit(solve).result()
    return _fit(values)


def _basis(x: Array, n: int) -> Array:
    """T_0(x) .. T_{n-1}(x) along a new last axis (the three-term recurrence)."""
    out = [jnp.ones_like(x), x]
    for _ in range(n - 2):
        out.append(2.0 * x * out[-1] - out[-2])
    return jnp.stack(out[:n], axis=-1)


def tabulated_level(albedo: ArrayLike, eta: ArrayLike, mu_i: float) -> Float[Array, "..."]:
    """R_AD(alpha', eta, mu_i) from the interpolant (module docstring), in the dtype of the inputs.

    Arguments:
        albedo: alpha' in [0, 1].
        eta: relative index in ``ETA_RANGE`` (outside it the series extrapolates: the caller checks the range).
        mu_i: the incidence cosine (a Python float: one interpolant each).

    Returns:
        The level, broadcast over ``albedo`` and ``eta``.
    """
    albedo, eta = jnp.asarray(albedo), jnp.asarray(eta)
    dtype = jnp.result_type(albedo, eta, float)
    albedo, eta = jnp.broadcast_arrays(albedo.astype(dtype), eta.astype(dtype))
    one_minus = 1.0 - albedo
    # double-where: sqrt has an infinite slope at 0 (alpha' = 1); a tiny floor keeps the gradient finite there
    floor = jnp.asarray(float(np.finfo(dtype).tiny), dtype) ** 0.5
    s = jnp.sqrt(jnp.where(one_minus > floor, one_minus, floor))
    lo, hi = ETA_RANGE
    x = 2.0 * s - 1.0
    y = (2.0 * eta - (lo + hi)) / (hi - lo)
    c = jnp.asarray(chebyshev_coefficients(float(mu_i)), dtype)
    return jnp.einsum("...j,jk,...k->...", _basis(x, N_S), c, _basis(y, N_ETA))
