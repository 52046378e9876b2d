"""The solve: one jitted program that runs the selected solvers from every start and picks the best run.

The residuals carry their structured Jacobian in a JVP rule (:func:`residual_function`), so that each of
optimistix's linearisations costs one Jacobian. A run is usable when optimistix reports success, or when it
stopped at ``max_steps`` at a stationary point: a Gauss--Newton step from its end, limited to one unit per
singular direction, would lower the cost by at most ``fit.stationary_tol`` residual variances
(:func:`gauss_newton_decrease`). The program goes through the traced-program cache
(:func:`naraehon_fit.startup.programs.call_cached`), keyed by :func:`program_parts`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from naraehon_fit.fit.bordered import BorderedLayout, bordered_layout, compress, pieces_of_dense
from naraehon_fit.fit.global_search import global_starts, search_enabled
from naraehon_fit.fit.jacobian import residual_function
from naraehon_fit.fit.options import FitOptions
from naraehon_fit.fit.problem import FitProblem
from naraehon_fit.fit.solvers import MAX_STEPS_REACHED, SUCCESSFUL, RunOutput, selected_solvers
from naraehon_fit.fit.start import start_theta
from naraehon_fit.startup.programs import call_cached

__all__ = [
    "TIE_RTOL",
    "SolveOutput",
    "gauss_newton_decrease",
    "make_solve",
    "pick_best",
    "program_parts",
    "residual_function",
    "run_all",
    "solve",
]


#: relative cost difference below which two runs tie (:func:`pick_best`); far below the honesty rule's tolerance
TIE_RTOL = 1e-9


def gauss_newton_decrease(jac, r, rcond, max_step=1.0) -> Float[Array, ""]:
    """The cost decrease that a Gauss--Newton step from here predicts, each of its components along the right
    singular vectors v_k of the Jacobian limited to ``max_step`` (in the unconstrained parameters theta).

    With J = U S V^T and g = U^T r, the linear model's cost along v_k is 1/2 (g_k + s_k t)^2: the unlimited step
    t = -g_k / s_k gains g_k^2 / 2 (the whole Gauss--Newton decrease is 1/2 |P r|^2, P the projector onto the
    Jacobian's range), a step limited to |t| <= T gains |g_k| s_k T - s_k^2 T^2 / 2. The limit keeps a direction
    the data hardly determine (s_k tiny, where the linear model would ask for a step of tens of units, i.e. many
    e-folds of a bounded parameter's odds or scale) from counting with a gain that no nearby point offers.
    Directions with s_k <= rcond * s_max are left out. Zero at a stationary point of the cost.

    Arguments:
        jac: the Jacobian, (n_data, n); r: the residuals, (n_data,).
        rcond: the relative singular-value cut-off; max_step: the limit T per direction.

    Returns:
        The predicted decrease of 1/2 |r|^2.
    """
    u, sv, _ = jnp.linalg.svd(jac, full_matrices=False)
    keep = sv > rcond * sv[0]
    g = jnp.abs(u.T @ r)
    s_safe = jnp.where(keep, sv, 1.0)
    within = g <= s_safe * max_step
    gain = jnp.where(within, 0.5 * g * g, g * s_safe * max_step - 0.5 * (s_safe * max_step) ** 2)
    return jnp.sum(jnp.where(keep, gain, 0.0))


def _residual_variance(costs, problem: FitProblem):
    """The variance unit of the stationarity test: 1 for std-weighted residuals (the cost is chi^2 / 2), else
    the residual variance 2 cost / (n - p) of each run."""
    if problem.weighted:
        return jnp.ones_like(costs)
    return 2.0 * costs / max(problem.n_data - problem.param.size, 1)


def program_parts(problem: FitProblem, fit: FitOptions) -> list[bytes | str]:
    """Everything the solve program of :func:`make_solve` closes over (its key in the program cache): the
    options, the parametrisation (grid, bases, names), the grain sizes and geometries, the rho_dt method. The
    data and weights are arguments of the program, not part of it."""
    param = problem.param
    parts: list[bytes | str] = [
        "fit-solve-v3",
        fit.model_dump_json(),
        param.model.model_dump_json(),
        repr(param.d_ref_um),
        repr(param.n_scales),
        repr(param.names),
        repr(sorted((k, v.start, v.stop) for k, v in param.slices.items())),
        np.ascontiguousarray(param.wavelength_nm).tobytes(),
        np.ascontiguousarray(problem.d_um).tobytes(),
        problem.rho_dt_method,
        repr(problem.weighted),
        repr(len(problem.measurements)),
    ]
    for b in (param.basis, param.basis_s):
        parts.append(b"none" if b is None else np.ascontiguousarray(b).tobytes() + repr(b.shape).encode())
    for g in problem.groups:
        parts += [
            repr(g.geometry),
            np.ascontiguousarray(g.index).tobytes(),
            np.ascontiguousarray(g.d_um).tobytes(),
            np.ascontiguousarray(g.scale_index).tobytes(),
        ]
    return parts


def _compressible(problem: FitProblem, fit: FitOptions) -> BorderedLayout | None:
    """The bordered layout where the fit uses it and :func:`compress` applies (a spectrum per local value at least)."""
    layout = bordered_layout(problem) if fit.linear_solver == "auto" else None
    return None if layout is None or layout.n_meas < len(layout.local) else layout


def _decrease_function(problem: FitProblem, fit: FitOptions) -> Callable:
    """(jac, r) -> :func:`gauss_newton_decrease`, from the square R of :func:`~naraehon_fit.fit.bordered.compress`
    where the Jacobian is bordered (the same singular values and projections, an SVD of (n, n) instead of
    (n_data, n)), else from the dense Jacobian."""
    layout = _compressible(problem, fit)
    if layout is None:
        return functools.partial(gauss_newton_decrease, rcond=fit.rcond)

    def decrease(jac, r):
        return gauss_newton_decrease(*compress(layout, *pieces_of_dense(layout, jac), r), rcond=fit.rcond)

    return decrease


def _square_factor(problem: FitProblem, fit: FitOptions, jac, r):
    """The Jacobian, or where it is bordered the square R of its bordered QR (:func:`compress`): either has the
    Jacobian's singular values and right singular vectors, all the covariance needs."""
    layout = _compressible(problem, fit)
    if layout is None:
        return jac
    return compress(layout, *pieces_of_dense(layout, jac), r)[0]


def _released(problem: FitProblem, fit: FitOptions, jacobian, flat_q, theta, y, w) -> dict:
    """At the released point (:meth:`~naraehon_fit.fit.parametrisation.Parametrisation.released`): the Jacobian and
    residuals (or, where bordered, the square factor R and c = Q^T r of :func:`compress`) and the quantities'
    Jacobian, from which :func:`naraehon_fit.fit.uncertainty.bound_shift` says what a bound does to the values."""
    at = problem.param.released(theta)
    jac = jacobian(at, y, w)
    r = problem.residuals(at, y, w)
    layout = _compressible(problem, fit)
    if layout is not None:
        jac, r = compress(layout, *pieces_of_dense(layout, jac), r)
    return {"jac_released": jac, "r_released": r, "jq_released": jax.jacfwd(flat_q)(at)}


def pick_best(runs: RunOutput, problem: FitProblem, fit: FitOptions):
    """(index of the best run, predicted decreases, stationary flags, success flags) over the flattened runs:
    the lowest cost among the usable runs (successful or stationary), else the lowest cost. Runs whose costs
    tie within :data:`TIE_RTOL` go to the first successful one (else the first), the data-driven start's run where
    it is one: along a
    direction the data do not fix (sigma_s' under a wide spot) runs from other starts end at the same cost
    elsewhere, and the choice must not depend on the last digits of their costs."""
    decrease = jax.vmap(_decrease_function(problem, fit))(runs.jacobian, runs.residuals)
    ok = runs.status == SUCCESSFUL
    stationary = (
        (runs.status == MAX_STEPS_REACHED)
        & (decrease <= fit.stationary_tol * _residual_variance(runs.cost, problem))
        & (fit.stationary_tol > 0)
    )
    usable = ok | stationary
    masked = jnp.where(usable, runs.cost, jnp.inf)
    lowest = jnp.min(masked)
    tie = masked <= lowest + TIE_RTOL * jnp.abs(lowest)
    best = jnp.where(jnp.any(tie & ok), jnp.argmax(tie & ok), jnp.argmax(tie))
    best = jnp.where(jnp.any(usable), best, jnp.argmin(runs.cost))
    return best, decrease, stationary, ok


def run_all(solvers, fn, starts, y, w, fit: FitOptions, layout: BorderedLayout | None = None) -> RunOutput:
    """Every solver from every start, flattened solver-major. Several starts run one after the other
    (``lax.map``: one compiled loop; each run takes only its own steps, where under ``vmap`` every run would
    step until the slowest had finished). ``layout``: the Jacobian's bordered structure, or None (dense solves)."""
    per_solver = []
    for solver in solvers:

        def one(theta0, solver=solver):
            return solver.run(fn, theta0, (y, w), fit, layout)

        if starts.shape[0] == 1:
            per_solver.append(jax.tree_util.tree_map(lambda o: o[None], one(starts[0])))
        else:
            per_solver.append(jax.lax.map(one, starts))
    return jax.tree_util.tree_map(lambda *o: jnp.concatenate(o, axis=0), *per_solver)


def make_solve(problem: FitProblem, fit: FitOptions) -> Callable:
    """One jitted program: (y, weight, start offsets, extra starts) -> a dict of arrays: per run (solver-major
    over starts) theta, status code, steps, cost, predicted decrease, stationary and success flags; for the best
    run: its index, residuals, Jacobian (or its square factor), model spectra and the physical quantities with their Jacobian; the
    data-driven start; and, with the global search on, every design point's profiled cost.

    The starts, in order: the data-driven start plus each offset, the extra starts (thetas, (n_extra, n)), and
    the ``fit.global_search.keep`` best profiled design points (:func:`global_starts`)."""
    solvers = selected_solvers(fit)
    residuals, _, dense_jacobian = residual_function(problem)
    # A jit inside the program: optimistix traces the residuals (and their JVPs, batched for the Jacobian) many
    # times over for each solver; through a jitted function every retrace after the first reuses its jaxpr
    # (BENCHMARKS.md "fit").
    residuals = jax.jit(residuals)

    def fn(theta, args):
        return residuals(theta, *args)

    def flat_q(theta):
        # The pytree order (sorted keys), the same as jax.eval_shape's dict in the result's quantities.
        return jnp.concatenate([jnp.ravel(v) for v in jax.tree_util.tree_leaves(problem.param.quantities(theta))])

    # XLA's default options (other optimisation levels were measured slower overall: BENCHMARKS.md)
    @jax.jit
    def program(y, w, offsets, extra):
        theta0 = start_theta(problem, fit, y)
        starts = jnp.concatenate([theta0[None, :] + offsets, extra], axis=0)
        profile_costs = jnp.zeros((0,), y.dtype)
        if search_enabled(problem, fit):
            kept, profile_costs, _ = global_starts(problem, fit, y, w, theta0)
            starts = jnp.concatenate([starts, kept], axis=0)
        runs = run_all(solvers, fn, starts, y, w, fit, bordered_layout(problem))
        best, decrease, stationary, ok = pick_best(runs, problem, fit)
        theta = runs.theta[best]
        r = runs.residuals[best]
        return {
            "theta0": theta0,
            "thetas": runs.theta,
            "codes": runs.status,
            "steps": runs.steps,
            "costs": runs.cost,
            "best": best,
            "r": r,
            "jac_factor": _square_factor(problem, fit, runs.jacobian[best], r),
            "decrease": decrease,
            "stationary": stationary,
            "succeeded": ok,
            "q": flat_q(theta),
            "jq": jax.jacfwd(flat_q)(theta),
            **_released(problem, fit, dense_jacobian, flat_q, theta, y, w),
            "pred": y + jnp.reshape(r, y.shape) / w,
            "profile_costs": profile_costs,
        }

    return program


class SolveOutput(NamedTuple):
    """What the solve program returns (NumPy), and whether the program came from the cache.

    Per run (solver-major over starts): ``thetas`` (n_runs, n), ``codes`` (status codes), ``steps``, ``costs``,
    ``decrease`` (predicted Gauss--Newton decrease), ``stationary``, ``succeeded``. For the best run ``best``:
    ``r`` (n_data,), ``jac_factor`` (the Jacobian (n_data, n), or where it is bordered the square R (n, n) of its
    bordered QR: the same singular values and right singular vectors), ``pred`` the model spectra (n_meas, n_wl), ``q`` the flattened physical
    quantities and ``jq`` their Jacobian; ``jac_released``, ``r_released`` and ``jq_released`` the Jacobian (or its factor),
    the residuals (or their rotation) and the quantities' Jacobian at the released point (:func:`_released`). ``theta0`` is the data-driven start; ``profile_costs`` the profiled
    cost of every design point of the global search (empty when it is off); ``program_cache`` is ``memory``, ``hit``,
    ``stored`` or ``off`` (see :func:`naraehon_fit.startup.programs.call_cached`).
    """

    theta0: np.ndarray
    thetas: np.ndarray
    codes: np.ndarray
    steps: np.ndarray
    costs: np.ndarray
    best: int
    r: np.ndarray
    jac_factor: np.ndarray
    jac_released: np.ndarray
    r_released: np.ndarray
    jq_released: np.ndarray
    decrease: np.ndarray
    stationary: np.ndarray
    succeeded: np.ndarray
    q: np.ndarray
    jq: np.ndarray
    pred: np.ndarray
    profile_costs: np.ndarray
    program_cache: str


def solve(problem: FitProblem, fit: FitOptions, offsets: np.ndarray, starts: np.ndarray | None = None) -> SolveOutput:
    """Run the solve program of ``problem`` (through the program cache) from the start plus each offset, from
    each of ``starts`` and from the global search's best design points.

    Arguments:
        problem: the prepared problem; fit: the fit options.
        offsets: the start offsets in theta, (n_offsets, n) (see :func:`naraehon_fit.fit.start.start_offsets`).
        starts: further starts, thetas (n_extra, n), or None.

    Returns:
        The program's outputs as NumPy arrays (runs in the order of :func:`make_solve`).
    """
    dtype = jnp.result_type(float)
    extra = np.zeros((0, problem.param.size)) if starts is None else np.asarray(starts, dtype=np.float64)
    if extra.ndim != 2 or extra.shape[1] != problem.param.size:
        raise ValueError(f"starts must have shape (n, {problem.param.size}), got {extra.shape}")
    args = tuple(jnp.asarray(a, dtype) for a in (problem.y, problem.weight, offsets, extra))
    cache_info: dict[str, str] = {}
    out = call_cached(lambda: make_solve(problem, fit), program_parts(problem, fit), *args, stats=cache_info)
    out = {k: np.asarray(v) for k, v in jax.block_until_ready(out).items()}
    return SolveOutput(**{**out, "best": int(out["best"])}, program_cache=cache_info["program_cache"])
