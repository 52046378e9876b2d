"""The covariance of the fit and the identifiability of each physical quantity.

The covariance of theta is the SVD pseudo-inverse of J^T J at the solution (times the residual variance where
the residuals are not std-weighted); directions with singular values below ``rcond`` s_max are singular. A
physical quantity is propagated through its Jacobian; it is undetermined where its gradient loads on a singular
direction, where its value sits at a bound of its reparametrisation, or where it is coupled to a value that sits at
a bound (correlation above :data:`BOUND_COUPLING_TOL` in the propagated covariance; sigma_s' at its upper bound
excepted, see :func:`_coupling_source`): the bound, not the data, then decided where it lies, and its linearised 1 sigma, conditional on that bound, is not an interval the data
give (the recovery battery, BENCHMARKS.md "recovery": such values missed their truth by tens to hundreds of
sigma).
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

from naraehon_fit.fit.parametrisation import UNITS
from naraehon_fit.fit.problem import FitProblem
from naraehon_fit.fit.result import Quantity

__all__ = [
    "BOUND_COUPLING_TOL",
    "NULL_LOADING_TOL",
    "Covariance",
    "bound_coupled",
    "covariance",
    "quantities_with_sigma",
]

# A physical quantity whose gradient has more than this relative weight on a singular direction is "undetermined".
NULL_LOADING_TOL = 1e-3
# A quantity whose correlation with a value at a bound exceeds this (in absolute value) is "undetermined".
BOUND_COUPLING_TOL = 0.5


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
        cov_q: the propagated covariance of the flattened quantities, (n_q, n_q).
    """

    cov_theta: np.ndarray
    singular_values: np.ndarray
    null_directions: np.ndarray
    rank: int
    variance: float
    sigma_q: np.ndarray
    determined: np.ndarray
    cov_q: np.ndarray


def covariance(
    problem: FitProblem,
    r: np.ndarray,
    jac: np.ndarray,
    jq: np.ndarray,
    rcond: float,
) -> Covariance:
    """Covariance by SVD pseudo-inverse; propagation to the physical quantities; flags.

    Arguments:
        problem: the prepared problem; r: the residuals at the solution, (n_data,).
        jac: their Jacobian, (n_data, n), or any matrix with its singular values and right singular vectors (the
            square factor of :func:`naraehon_fit.fit.bordered.compress`); jq: the Jacobian of the flattened
            quantities, (n_q, n).
        rcond: the relative singular-value cut-off.

    Returns:
        The covariance summary.
    """
    n = problem.n_data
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
    cov_q = jq @ cov @ jq.T
    var_q = np.diagonal(cov_q).copy()
    norm_g = np.linalg.norm(jq, axis=1)
    load = np.linalg.norm(jq @ vnull, axis=1) if vnull.size else np.zeros(jq.shape[0])
    with np.errstate(invalid="ignore", divide="ignore"):
        rel_load = np.where(norm_g > 0, load / norm_g, 0.0)
    determined = rel_load < NULL_LOADING_TOL
    sigma_q = np.where(determined, np.sqrt(np.maximum(var_q, 0.0)), np.nan)
    return Covariance(cov, s, vnull, rank, s2, sigma_q, determined, cov_q)


def bound_shift(jac: np.ndarray, r: np.ndarray, jq: np.ndarray, held: np.ndarray, rcond: float) -> np.ndarray:
    """How far each quantity would move if the bounds were lifted: the linearised shift jq dtheta of the
    Gauss--Newton step dtheta that minimises |r + J dtheta| with the ``held`` entries of theta fixed.

    Taken at the released point (:meth:`~naraehon_fit.fit.parametrisation.Parametrisation.released`), where the
    columns of parameters pressed against a bound have not underflowed: the step moves those parameters on beyond
    their bound, towards where the data put them, and every value coupled to them with them. A value whose shift
    exceeds its 1 sigma is placed by the bound, not by the data (its 1 sigma is conditional on the bound); one that
    does not move is not. The step is the minimum-norm least-squares solution with J's columns scaled to unit norm
    (a column small only because of its parameter's scale is not cut; directions the columns' combinations leave
    undetermined, below ``rcond``, are).

    Arguments:
        jac, r: the Jacobian and residuals at the released point, or any (R, c) with the same least-squares problem
            (:func:`naraehon_fit.fit.bordered.compress`); jq: the quantities' Jacobian there, (n_q, n).
        held: (n,) entries of theta the step keeps (those at a bound that is a limit of the model, not of the data).
        rcond: the relative singular-value cut-off.

    Returns:
        The shift of every flattened quantity, (n_q,).
    """
    j = np.where(np.asarray(held, dtype=bool)[None, :], 0.0, jac)
    norms = np.linalg.norm(j, axis=0)
    d = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 0.0)
    step, *_ = np.linalg.lstsq(j * d[None, :], -np.asarray(r), rcond=rcond)
    return jq @ (step * d)


def bound_coupled(cov_q: np.ndarray, at_bound: np.ndarray) -> np.ndarray:
    """Which flattened quantities are correlated, beyond :data:`BOUND_COUPLING_TOL`, with one at a bound.

    Arguments:
        cov_q: the propagated covariance of the flattened quantities, (n_q, n_q).
        at_bound: which of them sit at a bound, (n_q,).

    Returns:
        (n_q,) flags (False where nothing is at a bound; the values at a bound themselves included).
    """
    hit = np.asarray(at_bound, dtype=bool)
    if not hit.any():
        return np.zeros(hit.shape, dtype=bool)
    sd = np.sqrt(np.maximum(np.diagonal(cov_q), 0.0))
    ok = np.isfinite(sd) & (sd > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_q[:, hit] / (np.where(ok, sd, 1.0)[:, None] * np.where(ok[hit], sd[hit], 1.0)[None, :])
    corr = np.where(ok[:, None] & ok[hit][None, :], corr, 0.0)
    return hit | (np.max(np.abs(corr), axis=1) > BOUND_COUPLING_TOL)


def _coupling_source(name: str, bounds_hit: dict[str, np.ndarray]) -> np.ndarray:
    """Where ``name``'s values at a bound make the values coupled to them undetermined: every bound of a scalar;
    for sigma_s' (and sigma_a, sigma_t, which share its scale) only the lower bound. At its upper bound the mean
    free path is far below every length of the measurement (the spot, the grain), the limit in which the length
    scale drops out of the reflectance (wide illumination): what is coupled to it is the value of that limit,
    which the data do determine (the shipped gunjo example: eta, m_ref and beta within 0.4 sigma of the truth)."""
    if name in ("sigma_s_prime", "sigma_a", "sigma_t"):
        return np.asarray(bounds_hit["sigma_s_prime"]) == -1
    return np.asarray(bounds_hit[name]) != 0


def _shifted_by_bounds(problem: FitProblem, theta: np.ndarray, cov: Covariance, released, rcond: float) -> np.ndarray:
    """(n_q,) which flattened quantities a bound moves by more than their 1 sigma (:func:`bound_shift`); the upper
    bound of sigma_s' is held, as in :func:`_coupling_source`. All False without ``released`` or with nothing at a
    bound."""
    pressed = problem.param.pressed(theta)
    sl = problem.param.slices["log_sigma_s"]
    held = np.zeros(pressed.shape, dtype=bool)
    held[sl] = pressed[sl] == 1
    if released is None or not np.any((pressed != 0) & ~held):
        return np.zeros(cov.sigma_q.shape, dtype=bool)
    jac, r, jq = released
    shift = bound_shift(jac, r, jq, held, rcond)
    with np.errstate(invalid="ignore"):
        return np.isfinite(cov.sigma_q) & (np.abs(shift) > cov.sigma_q)


def quantities_with_sigma(
    problem: FitProblem,
    theta: np.ndarray,
    q: np.ndarray,
    cov: Covariance,
    released: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    rcond: float = 1e-8,
) -> dict[str, Quantity]:
    """The reported quantities: the flattened values ``q`` at ``theta`` cut into named arrays (the order of
    :meth:`Parametrisation.quantities` as a pytree), with their 1 sigma and bound flags, and the fixed ones.

    Arguments:
        problem: the prepared problem; theta: the solution, (n,).
        q: the flattened quantities at theta; cov: their covariance summary.
        released: (jac, r, jq) at the released point, for :func:`bound_shift`; None: only the correlation rule.
        rcond: the relative singular-value cut-off of :func:`bound_shift`.

    Returns:
        Name -> quantity.
    """
    param = problem.param
    shapes = jax.eval_shape(param.quantities, jax.ShapeDtypeStruct(theta.shape, theta.dtype))
    bounds_hit = param.at_bound(theta)
    slices: dict[str, slice] = {}
    flat_hit = np.zeros(q.shape, dtype=bool)
    pos = 0
    for name, sds in shapes.items():
        slices[name] = slice(pos, pos + int(np.prod(sds.shape)))
        pos = slices[name].stop
        if name in bounds_hit:
            flat_hit[slices[name]] = np.broadcast_to(_coupling_source(name, bounds_hit), sds.shape).ravel()
    coupled = bound_coupled(cov.cov_q, flat_hit)
    shifted = _shifted_by_bounds(problem, theta, cov, released, rcond)
    quantities: dict[str, Quantity] = {}
    for name, sds in shapes.items():
        sl = slices[name]
        hit = bounds_hit.get(name)
        if hit is not None:
            hit = np.broadcast_to(hit, sds.shape).copy()
        # a spectrum the bound moves beyond its 1 sigma anywhere is conditional on the bound everywhere (where the
        # linearised shift changes sign, it says nothing of the curve's independence of the bound)
        det = (cov.determined[sl] & ~coupled[sl] & ~np.any(shifted[sl])).reshape(sds.shape)
        sig = np.where(det, cov.sigma_q[sl].reshape(sds.shape), np.nan)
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
