"""The fit of one pigment's grain series, stage by stage: prepare, solve, report, covariance, result."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from naraehon_fit.errors import FitFailed
from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.fit.problem import FitProblem, prepare
from naraehon_fit.fit.result import FitResult, Quantity, RunReport, SolverReport
from naraehon_fit.fit.solve import SolveOutput, solve
from naraehon_fit.fit.solvers import selected_solvers, status_message
from naraehon_fit.fit.start import start_offsets
from naraehon_fit.fit.uncertainty import Covariance, covariance, quantities_with_sigma
from naraehon_fit.physics.pigment import PigmentParameters
from naraehon_fit.spectra.measurement import Measurement

__all__ = ["fit_pigment"]


def _run_reports(out: SolveOutput, fit: FitOptions, n_starts: int) -> tuple[RunReport, ...]:
    """One report per (solver, start) run, in the order of the solve's flattened outputs (solver-major)."""
    names = [s.name for s in selected_solvers(fit) for _ in range(n_starts)]
    reports = []
    for j, name in enumerate(names):
        if out.succeeded[j]:
            status, message = "successful", "successful"
        elif out.stationary[j]:
            status = "stationary"
            message = (
                f"stationary: max_steps reached, but a Gauss-Newton step (at most one unit per direction) "
                f"would lower the cost by only {float(out.decrease[j]):.3g} (fit.stationary_tol = "
                f"{fit.stationary_tol:g} residual variances)"
            )
        else:
            status, message = "failed", status_message(int(out.codes[j]))
        reports.append(
            RunReport(
                name, j % n_starts, int(out.steps[j]), float(out.costs[j]), float(out.decrease[j]), status, message
            )
        )
    return tuple(reports)


def _raise_unless_usable(out: SolveOutput, runs: tuple[RunReport, ...], fit: FitOptions, n_starts: int) -> None:
    """FitFailed unless the best run converged (successful or stationary) to a finite point."""
    best = runs[out.best]
    if best.converged and np.all(np.isfinite(out.thetas[out.best])) and math.isfinite(best.cost):
        return
    solvers = " and ".join(s.name for s in selected_solvers(fit))
    raise FitFailed(
        f"{solvers} did not converge from any of {n_starts} start(s): "
        f"{best.message} after {best.steps} steps (max_steps={fit.max_steps}; a further "
        f"Gauss-Newton step would lower the cost by {best.predicted_decrease:.3g}, above fit.stationary_tol)",
        status=best.message,
        steps=best.steps,
    )


def _solver_report(
    problem: FitProblem, fit: FitOptions, out: SolveOutput, runs: tuple[RunReport, ...], cov: Covariance
) -> SolverReport:
    return SolverReport(
        runs=runs,
        best=out.best,
        solvers_run=tuple(s.name for s in selected_solvers(fit)),
        starts=fit.multistart,
        jacobian="forward-mode (jax.jacfwd)",
        rho_dt=problem.rho_dt_method,
        rtol=fit.rtol,
        atol=fit.atol,
        max_steps=fit.max_steps,
        stationary_tol=fit.stationary_tol,
        program_cache=out.program_cache,
        rank=cov.rank,
        rcond=fit.rcond,
        n_parameters=problem.param.size,
        n_data=problem.n_data,
    )


def _pigment_parameters(quantities: dict[str, Quantity], d_ref_um: float) -> PigmentParameters:
    """The fitted parameters from the reported quantities (an exponent the law does not fit is neutral)."""
    # NumPy values (the host copy of the solution): the pytree holds them as it holds JAX arrays.
    host: dict[str, Any] = {
        "sigma_a": quantities["sigma_a"].value,
        "sigma_s_prime": quantities["sigma_s_prime"].value,
        "eta": quantities["eta"].value,
        "m_ref": quantities["m_ref"].value,
        "beta": quantities["beta"].value,
        "k": quantities["k"].value if "k" in quantities else np.asarray(1.0),
        "gamma": quantities["gamma"].value if "gamma" in quantities else np.asarray(0.0),
    }
    return PigmentParameters(**host, d_ref_um=d_ref_um)


def _bic(problem: FitProblem, cost: float) -> float:
    """The Bayesian information criterion: chi^2 + p ln n for std-weighted residuals, else n ln(RSS/n) + p ln n."""
    n, p = problem.n_data, problem.param.size
    if problem.weighted:
        return 2.0 * cost + p * math.log(n)
    return n * math.log(max(2.0 * cost, 1e-300) / n) + p * math.log(n)


def _result(
    problem: FitProblem, fit: FitOptions, out: SolveOutput, runs: tuple[RunReport, ...], timings: dict[str, float]
) -> FitResult:
    """The fit's result from a usable solve: covariance, quantities with 1 sigma, BIC, the solver's report."""
    t2 = time.perf_counter()
    theta = out.thetas[out.best]
    cov = covariance(problem, out.r, out.jac, out.jq, fit.rcond)
    quantities = quantities_with_sigma(problem, theta, out.q, cov)
    scales = quantities["scale"].value if "scale" in quantities else np.ones(0)
    cost = float(out.costs[out.best])
    bic = _bic(problem, cost)
    timings["covariance_s"] = time.perf_counter() - t2
    return FitResult(
        problem=problem,
        params=_pigment_parameters(quantities, problem.param.d_ref_um),
        scales=np.atleast_1d(scales),
        theta=theta,
        cov_theta=cov.cov_theta,
        quantities=quantities,
        model_spectra=out.pred,
        cost=cost,
        bic=float(bic),
        residual_scale=math.sqrt(cov.variance),
        singular_values=cov.singular_values,
        null_directions=cov.null_directions,
        report=_solver_report(problem, fit, out, runs, cov),
        timings=timings,
        theta_start=out.theta0,
    )


def fit_pigment(
    measurements: Sequence[Measurement],
    model: ModelOptions | None = None,
    fit: FitOptions | None = None,
    *,
    progress: Callable[[str], None] | None = None,
) -> FitResult:
    """Fit one shared parameter set to a pigment's grain series.

    Arguments:
        measurements: the series (any geometries; grain sizes from ``grain_size_um`` or Table 1).
        model: the model options (grain law, basis, eta model, d_ref, fixed parameters, nuisance scales).
        fit: the fit options (grid, solver, tolerances, starts, weighting).
        progress: optional callback receiving a short message per stage.

    Returns:
        A converged :class:`FitResult`.

    Raises:
        InputError: bad input (missing sizes, fit range beyond the data, ...).
        FitFailed: the solver did not converge from any start.
    """
    model = model or ModelOptions()
    fit = fit or FitOptions()
    t0 = time.perf_counter()
    problem = prepare(measurements, model, fit)
    offsets = start_offsets(problem, fit.multistart, fit.seed)
    timings = {"prepare_s": time.perf_counter() - t0}
    n_starts = offsets.shape[0]
    if progress is not None:
        progress(
            f"solving {problem.param.size} parameters on {problem.n_data} data points ({fit.solver}, "
            f"{n_starts} start{'s' if n_starts > 1 else ''})"
        )
    t1 = time.perf_counter()
    out = solve(problem, fit, offsets)
    timings["solve_s"] = time.perf_counter() - t1
    runs = _run_reports(out, fit, n_starts)
    _raise_unless_usable(out, runs, fit, n_starts)
    return _result(problem, fit, out, runs, timings)
