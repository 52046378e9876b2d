"""Every fold of a cross-validation in one compiled program, not a loop of fits.

The folds of :mod:`.crossval` share the full series' shapes and static structure and differ only in their data
and weights (a left-out fraction is masked, not removed), so one program solves them all, looping over the
folds' (y, w) inside the program on a CPU and vmapping over them on an accelerator (:mod:`.batching`). Each fold
runs the selected solvers from two starts, one after the other (``lax.map``):

1. the full series' solution (its minimum is the nearest one to a fold's: the fold has lost one fraction of the
   cost, 1/n of it), and
2. the fold's own data-driven start (the start of :func:`~naraehon_fit.fit.start.start_theta`, from the fold's
   data with the left-out fraction interpolated).

The best run of a fold is picked as in a fit (:func:`~naraehon_fit.fit.solve.pick_best`: the lowest cost of the
successful or stationary runs). The global search (:mod:`.global_search`) does not run in a fold: the full fit
ran it on the whole series, and its solution is the first start. This is what makes a cross-validation cost a
few fits' time rather than ``n_folds`` fits with their searches (BENCHMARKS.md "real grain series", §6 of issue
18). :func:`naraehon_fit.fit.crossval.cross_validate` with ``batched=False`` runs every fold as a fit of its own
(search included), the second method its test compares with.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from naraehon_fit.fit.batching import BatchMode, batch_mode, over_problems
from naraehon_fit.fit.bordered import bordered_layout
from naraehon_fit.fit.jacobian import residual_function
from naraehon_fit.fit.options import FitOptions
from naraehon_fit.fit.problem import FitProblem
from naraehon_fit.fit.solve import pick_best, program_parts, run_all
from naraehon_fit.fit.solvers import selected_solvers, status_message
from naraehon_fit.fit.start import start_theta
from naraehon_fit.startup.programs import call_cached

__all__ = ["FoldFits", "fit_folds", "make_folds_program"]


class FoldFits(NamedTuple):
    """The fold fits (NumPy), one row per fold.

    Attributes:
        theta: the best run's unconstrained parameters, (n_folds, n).
        prediction: its model spectra on the fit grid, (n_folds, n_meas, n_wl) (reflectance factor).
        status: ``successful`` or ``stationary`` for a usable best run, else the solver's message.
        usable: whether the best run converged or is stationary.
        cost: the best run's cost, 1/2 |r|^2, and lowest: the lowest cost of any run of the fold.
        program_cache: ``memory``, ``hit``, ``stored`` or ``off`` (:func:`~naraehon_fit.startup.programs.call_cached`).
    """

    theta: np.ndarray
    prediction: np.ndarray
    status: tuple[str, ...]
    usable: np.ndarray
    cost: np.ndarray
    lowest: np.ndarray
    program_cache: str


def make_folds_program(problem: FitProblem, fit: FitOptions, mode: BatchMode = "auto") -> Callable:
    """The jitted program (ys, ws, theta_full) -> per fold (leading axis) the best run's theta, status code,
    stationary and success flags, cost, the lowest cost of its runs and its model spectra (module docstring).

    Arguments:
        problem: a fold's prepared problem (every fold has its structure); fit: the folds' fit options.
        mode: how the folds share the program (:mod:`.batching`: ``auto``, ``map`` or ``vmap``).
    """
    solvers = selected_solvers(fit)
    residuals, _, _ = residual_function(problem)
    residuals = jax.jit(residuals)

    def fn(theta, args):
        return residuals(theta, *args)

    def one(y, w, theta_full):
        starts = jnp.stack([theta_full, start_theta(problem, fit, y)])
        runs = run_all(solvers, fn, starts, y, w, fit, bordered_layout(problem))
        best, _, stationary, ok = pick_best(runs, problem, fit)
        r = runs.residuals[best]
        return {
            "theta": runs.theta[best],
            "code": runs.status[best],
            "stationary": stationary[best],
            "succeeded": ok[best],
            "cost": runs.cost[best],
            "lowest": jnp.min(runs.cost),
            "pred": y + jnp.reshape(r, y.shape) / w,
        }

    return jax.jit(over_problems(one, 2, mode))


def fit_folds(
    problem: FitProblem,
    fit: FitOptions,
    ys: np.ndarray,
    ws: np.ndarray,
    theta_full: np.ndarray,
    mode: BatchMode = "auto",
) -> FoldFits:
    """Solve every fold at once (module docstring).

    Arguments:
        problem: a fold's prepared problem (the structure every fold shares); fit: the folds' fit options.
        ys, ws: the folds' data and weights on the fit grid, (n_folds, n_meas, n_wl).
        theta_full: the full series' solution, (n,), in the layout of ``problem.param``.
        mode: how the folds share the program (:mod:`.batching`).

    Returns:
        The :class:`FoldFits`.

    Raises:
        ValueError: shapes that do not match the problem.
    """
    n = problem.param.size
    if ys.shape != ws.shape or ys.shape[1:] != problem.y.shape or np.shape(theta_full) != (n,):
        raise ValueError(
            f"folds: ys {ys.shape}, ws {ws.shape} must be (n_folds, {problem.y.shape}) and theta ({n},), "
            f"got {np.shape(theta_full)}"
        )
    dtype = jnp.result_type(float)
    args = tuple(jnp.asarray(a, dtype) for a in (ys, ws, theta_full))
    info: dict[str, str] = {}
    mode = batch_mode(mode)
    parts = ["cross-validation folds", mode, *program_parts(problem, fit)]
    out = call_cached(lambda: make_folds_program(problem, fit, mode), parts, *args, stats=info)
    out = {k: np.asarray(v) for k, v in jax.block_until_ready(out).items()}
    usable = out["succeeded"] | out["stationary"]
    status = tuple(
        "successful" if s else "stationary" if st else status_message(int(c))
        for s, st, c in zip(out["succeeded"], out["stationary"], out["code"], strict=True)
    )
    return FoldFits(out["theta"], out["pred"], status, usable, out["cost"], out["lowest"], info["program_cache"])
