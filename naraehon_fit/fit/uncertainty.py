"""The covariance of the fit and the identifiability of each physical quantity.

The covariance of theta is the SVD pseudo-inverse of J^T J at the solution (times the residual variance where
the residuals are not std-weighted); directions with singular values below ``rcond`` s_max are singular. A
physical quantity is propagated through its Jacobian; it is undetermined where its gradient loads on a singular
direction, or where its value sits at a bound of its reparametrisation.
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

from naraehon_fit.fit.parametrisation import UNITS
from naraehon_fit.fit.problem import FitProblem
from naraehon_fit.fit.result import Quantity

__all__ = ["NULL_LOADING_TOL", "Covariance", "covariance", "quantities_with_sigma"]

# A physical quantity whose gradient has more than this relative weight on a singular direction is "undetermined".
NULL_LOADING_TOL = 1e-3


@dataclasses.dataclass(frozen=True, eq=False)
class Covariance:
    """The covariance at the solution and what the data determine.

    Attributes:
        cov_theta: covariance of theta, (n, n).
        singular_values: of the weighted Jacobian, (n,).
        null_directions: the singular directions in theta, (n, n_singular).
        rank: the number of singular values above ``rcond`` s_max.
        variance: the residual variance unit (1 for std-weighted residuals).
        sigma_q: the 1 sigma of each flattened quantity, NaN where undetermined.
        determined: which flattened quantities the data determine (no loading on a singular direction).
    """

    cov_theta: np.ndarray
    singular_values: np.ndarray
    null_directions: np.ndarray
    rank: int
    variance: float
    sigma_q: np.ndarray
    determined: np.ndarray


def covariance(problem: FitProblem, r: np.ndarray, jac: np.ndarray, jq: np.ndarray, rcond: float) -> Covariance:
    """Covariance by SVD pseudo-inverse; propagation to the physical quantities; flags.

    Arguments:
        problem: the prepared problem; r: the residuals at the solution, (n_data,).
        jac: their Jacobian, (n_data, n); jq: the Jacobian of the flattened quantities, (n_q, n).
        rcond: the relative singular-value cut-off.

    Returns:
        The covariance summary.
    """
    n, _ = jac.shape
    _, s, vt = np.linalg.svd(jac, full_matrices=False)
    smax = s[0] if s.size else 0.0
    keep = s > rcond * smax
    rank = int(keep.sum())
    rss = float(r @ r)
    if problem.weighted:
        s2 = 1.0
    else:
        dof = max(n - rank, 1)
        s2 = rss / dof
    v = vt.T
    vk = v[:, keep]
    cov = s2 * (vk / (s[keep] ** 2)) @ vk.T
    vnull = v[:, ~keep]
    var_q = np.einsum("ij,jk,ik->i", jq, cov, jq)
    norm_g = np.linalg.norm(jq, axis=1)
    load = np.linalg.norm(jq @ vnull, axis=1) if vnull.size else np.zeros(jq.shape[0])
    with np.errstate(invalid="ignore", divide="ignore"):
        rel_load = np.where(norm_g > 0, load / norm_g, 0.0)
    determined = rel_load < NULL_LOADING_TOL
    sigma_q = np.where(determined, np.sqrt(np.maximum(var_q, 0.0)), np.nan)
    return Covariance(cov, s, vnull, rank, s2, sigma_q, determined)


def quantities_with_sigma(
    problem: FitProblem, theta: np.ndarray, q: np.ndarray, cov: Covariance
) -> dict[str, Quantity]:
    """The reported quantities: the flattened values ``q`` at ``theta`` cut into named arrays (the order of
    :meth:`Parametrisation.quantities` as a pytree), with their 1 sigma and bound flags, and the fixed ones.

    Arguments:
        problem: the prepared problem; theta: the solution, (n,).
        q: the flattened quantities at theta; cov: their covariance summary.

    Returns:
        Name -> quantity.
    """
    param = problem.param
    shapes = jax.eval_shape(param.quantities, jax.ShapeDtypeStruct(theta.shape, theta.dtype))
    bounds_hit = param.at_bound(theta)
    quantities: dict[str, Quantity] = {}
    pos = 0
    for name, sds in shapes.items():
        size = int(np.prod(sds.shape))
        sl = slice(pos, pos + size)
        pos += size
        hit = bounds_hit.get(name)
        det = cov.determined[sl].reshape(sds.shape)
        sig = cov.sigma_q[sl].reshape(sds.shape)
        if hit is not None:
            hit = np.broadcast_to(hit, sds.shape).copy()
            det = det & (hit == 0)
            sig = np.where(det, sig, np.nan)
        quantities[name] = Quantity(name, q[sl].reshape(sds.shape), sig, det, UNITS.get(name, "1"), at_bound=hit)
    for name, value in param.fixed_quantities().items():
        if name not in quantities:
            quantities[name] = Quantity(
                name, np.asarray(value), np.asarray(0.0), np.asarray(True), UNITS.get(name, "1"), fixed=True
            )
        else:
            old = quantities[name]
            quantities[name] = dataclasses.replace(old, sigma=np.zeros_like(old.sigma), fixed=True)
    return quantities
