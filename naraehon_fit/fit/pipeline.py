"""The fit of one pigment's grain series, stage by stage: prepare, solve, report, covariance, result."""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from naraehon_fit.errors import FitFailed, FitWarning
from naraehon_fit.fit.global_search import search_enabled
from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.fit.parametrisation import ETA_B_BOUNDS
from naraehon_fit.fit.problem import FitProblem, prepare
from naraehon_fit.fit.result import FitResult, Quantity, RunReport, SolverReport
from naraehon_fit.fit.solve import SolveOutput, solve
from naraehon_fit.fit.solvers import selected_solvers, status_message
from naraehon_fit.fit.start import start_offsets
from naraehon_fit.fit.uncertainty import Covariance, covariance, quantities_with_sigma
from naraehon_fit.physics.pigment import PigmentParameters
from naraehon_fit.spectra.measurement import Measurement

__all__ = [
    "checked_result",
    "fit_pigment",
    "raise_unless_lowest",
    "raise_unless_usable",
    "run_reports",
    "solve_result",
    "start_labels",
]


def start_labels(out: SolveOutput, fit: FitOptions, n_offsets: int, n_extra: int) -> tuple[str, ...]:
    """Where each start came from, in the solve's order: the data-driven start, its offsets, the given starts,
    the kept design points of the global search (by their index in the design)."""
    labels = ["data-driven"] + [f"offset {i}" for i in range(1, n_offsets)] + [f"given {i}" for i in range(n_extra)]
    if out.profile_costs.size:
        kept = np.argsort(out.profile_costs, kind="stable")[: fit.global_search.keep]
        labels += [f"design point {int(i)}" for i in kept]
    return tuple(labels)


def run_reports(out: SolveOutput, fit: FitOptions, n_starts: int, labels: Sequence[str] = ()) -> tuple[RunReport, ...]:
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
        start = j % n_starts
        origin = labels[start] if start < len(labels) else ""
        reports.append(
            RunReport(
                name,
                start,
                int(out.steps[j]),
                float(out.costs[j]),
                float(out.decrease[j]),
                status,
                message,
                origin,
            )
        )
    return tuple(reports)


def raise_unless_usable(out: SolveOutput, runs: tuple[RunReport, ...], fit: FitOptions, n_starts: int) -> None:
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


def lower_cost_elsewhere(
    best_cost: float, run_costs: np.ndarray, profile_costs: np.ndarray, tol: float
) -> tuple[str, int, float] | None:
    """The honesty rule: a point the fit tried whose cost is below the best converged run's by more than
    ``tol``, as (``"run"`` or ``"design point"``, its index, its cost), or None when there is none.

    Arguments:
        best_cost: the cost of the run reported; run_costs: every run's cost (finite or not);
        profile_costs: every profiled design point's cost; tol: the cost difference that counts.
    """
    for kind, costs in (("run", np.asarray(run_costs)), ("design point", np.asarray(profile_costs))):
        finite = np.where(np.isfinite(costs), costs, np.inf)
        if finite.size and float(finite.min()) < best_cost - tol:
            i = int(np.argmin(finite))
            return kind, i, float(finite[i])
    return None


def raise_unless_lowest(out: SolveOutput, runs: tuple[RunReport, ...], problem: FitProblem, fit: FitOptions) -> None:
    """FitFailed (status ``not_lowest``) where a run that did not converge, or a profiled design point, found a
    lower cost than the best converged run: that run is then not the minimum the fit found, and is not reported
    as converged. The tolerance is ``fit.stationary_tol`` residual variances (at least 1e-9 of the cost)."""
    best = runs[out.best]
    variance = 1.0 if problem.weighted else 2.0 * best.cost / max(problem.n_data - problem.param.size, 1)
    tol = max(fit.stationary_tol * variance, 1e-9 * abs(best.cost))
    lower = lower_cost_elsewhere(best.cost, out.costs, out.profile_costs, tol)
    if lower is None:
        return
    kind, i, cost = lower
    where = f"{runs[i].solver} from start {runs[i].start} ({runs[i].message})" if kind == "run" else f"{kind} {i}"
    raise FitFailed(
        f"not the lowest cost found: the best converged run ({best.solver} from start {best.start}) ends at cost "
        f"{best.cost:.6g}, but {where} reached {cost:.6g}; raise fit.max_steps (or fit.global_search.steps)",
        status="not_lowest",
        steps=best.steps,
    )


def _solver_report(
    problem: FitProblem, fit: FitOptions, out: SolveOutput, runs: tuple[RunReport, ...], cov: Covariance
) -> SolverReport:
    return SolverReport(
        runs=runs,
        best=out.best,
        solvers_run=tuple(s.name for s in selected_solvers(fit)),
        starts=len({run.start for run in runs}),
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
        global_search=_search_report(fit, out),
    )


def _search_report(fit: FitOptions, out: SolveOutput) -> dict[str, Any] | None:
    """The solver report's ``global_search`` entry (None where the search was off)."""
    gs = fit.global_search
    costs = np.asarray(out.profile_costs)
    if not costs.size:
        return None
    return {
        **gs.model_dump(),
        "best_design_cost": float(np.min(costs)) if costs.size else None,
        "kept": [int(i) for i in np.argsort(costs, kind="stable")[: gs.keep]],
    }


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


# Bounds that are physical limits (name, side -1 lower / +1 upper) -> the limit: ending there is no warning.
PHYSICAL_LIMITS = {("eta", -1): 1.0, ("eta_A", -1): 1.0, ("eta_B", -1): 0.0}
_BOUND_KEYS = {"eta_A": "eta_bounds", "sigma_s_prime": "sigma_s_bounds_per_mm"}


def _bound(model: ModelOptions, name: str) -> tuple[str, tuple[float, float] | None]:
    """(the option naming the bounds of ``name``, its (lo, hi)) ((lo, hi) None for one without bounds)."""
    if name == "eta_B":
        return "ETA_B_BOUNDS (naraehon_fit.fit.parametrisation)", ETA_B_BOUNDS
    key = _BOUND_KEYS.get(name, f"{name}_bounds")
    b = getattr(model, key, None)
    return f"model.{key}", (None if b is None else (b.lo, b.hi))


def bound_warnings(problem: FitProblem, quantities: dict[str, Quantity]) -> tuple[str, ...]:
    """One line per fitted quantity that ended at a bound of its range where no physical limit lies
    (:data:`PHYSICAL_LIMITS`): the bound, not the data, decided its value (sigma_a and sigma_t follow sigma_s')."""
    lines = []
    model = problem.param.model
    for name, q in quantities.items():
        if q.at_bound is None or q.fixed or name in ("sigma_a", "sigma_t"):
            continue
        flags = np.atleast_1d(q.at_bound)
        for side, word in ((-1, "lower"), (1, "upper")):
            hit = flags == side
            if not hit.any():
                continue
            key, b = _bound(model, name)
            value = None if b is None else b[0 if side < 0 else 1]
            if value is not None and PHYSICAL_LIMITS.get((name, side)) == value:
                continue
            where = "" if flags.size == 1 else f" at {int(hit.sum())}/{flags.size} wavelengths"
            bound = "" if value is None else f" {value:g}"
            lines.append(
                f"{name} ended at its {word} bound{bound}{where} ({key}), where no physical limit lies: the "
                f"bound, not the data, set it; widen the bound, fix the parameter or choose another model"
            )
    return tuple(lines)


def _bic(problem: FitProblem, cost: float) -> float:
    """The Bayesian information criterion: chi^2 + p ln n for std-weighted residuals, else n ln(RSS/n) + p ln n."""
    n, p = problem.n_data, problem.param.size
    if problem.weighted:
        return 2.0 * cost + p * math.log(n)
    return n * math.log(max(2.0 * cost, 1e-300) / n) + p * math.log(n)


def solve_result(
    problem: FitProblem, fit: FitOptions, out: SolveOutput, runs: tuple[RunReport, ...], timings: dict[str, float]
) -> FitResult:
    """The fit's result from a usable solve: covariance, quantities with 1 sigma, BIC, the solver's report."""
    t2 = time.perf_counter()
    theta = out.thetas[out.best]
    cov = covariance(problem, out.r, out.jac_factor, out.jq, fit.rcond)
    released = (out.jac_released, out.r_released, out.jq_released)
    quantities = quantities_with_sigma(problem, theta, out.q, cov, released, fit.rcond)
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
        warnings=bound_warnings(problem, quantities),
    )


def checked_result(
    problem: FitProblem, fit: FitOptions, out: SolveOutput, n_offsets: int, n_extra: int, timings: dict[str, float]
) -> FitResult:
    """A solve's :class:`FitResult` after the honesty checks: FitFailed unless its best run converged and no
    other run or design point found a lower cost (``n_offsets`` offset starts and ``n_extra`` given starts came
    before the global search's kept points)."""
    n_starts = n_offsets + n_extra + (fit.global_search.keep if search_enabled(problem, fit) else 0)
    runs = run_reports(out, fit, n_starts, start_labels(out, fit, n_offsets, n_extra))
    raise_unless_usable(out, runs, fit, n_starts)
    raise_unless_lowest(out, runs, problem, fit)
    return solve_result(problem, fit, out, runs, timings)


def fit_pigment(
    measurements: Sequence[Measurement],
    model: ModelOptions | None = None,
    fit: FitOptions | None = None,
    *,
    progress: Callable[[str], None] | None = None,
    starts: np.ndarray | None = None,
) -> FitResult:
    """Fit one shared parameter set to a pigment's grain series.

    The starts: the data-driven one (plus ``fit.multistart - 1`` perturbations of it), ``starts`` if given, and
    the best points of the global search (``fit.global_search``); every selected solver runs from each.

    Arguments:
        measurements: the series (any geometries; grain sizes from ``grain_size_um`` or Table 1).
        model: the model options (grain law, basis, eta model, d_ref, fixed parameters, nuisance scales).
        fit: the fit options (grid, solver, tolerances, starts, weighting, global search).
        progress: optional callback receiving a short message per stage.
        starts: further starts, unconstrained thetas (n, n_theta) in the layout of the problem's
            :class:`~naraehon_fit.fit.parametrisation.Parametrisation`, or None.

    Returns:
        A converged :class:`FitResult`: its best run converged, and no point the fit tried has a lower cost.

    Raises:
        InputError: bad input (missing sizes, fit range beyond the data, ...).
        FitFailed: the solver did not converge from any start, or a run that did not converge (or a profiled
            design point) found a lower cost than every converged run (status ``not_lowest``).

    Warns:
        FitWarning: a parameter ended at a bound of its range where no physical limit lies (also listed in
            :attr:`FitResult.warnings` and fit.json's ``warnings``).
    """
    model = model or ModelOptions()
    fit = fit or FitOptions()
    t0 = time.perf_counter()
    problem = prepare(measurements, model, fit)
    offsets = start_offsets(problem, fit.multistart, fit.seed)
    timings = {"prepare_s": time.perf_counter() - t0}
    n_extra = 0 if starts is None else int(np.shape(starts)[0])
    searched = search_enabled(problem, fit)
    n_starts = offsets.shape[0] + n_extra + (fit.global_search.keep if searched else 0)
    if progress is not None:
        search = f", global search over {fit.global_search.points} points" if searched else ""
        progress(
            f"solving {problem.param.size} parameters on {problem.n_data} data points ({fit.solver}, "
            f"{n_starts} start{'s' if n_starts > 1 else ''}{search})"
        )
    t1 = time.perf_counter()
    out = solve(problem, fit, offsets, starts)
    timings["solve_s"] = time.perf_counter() - t1
    result = checked_result(problem, fit, out, offsets.shape[0], n_extra, timings)
    for message in result.warnings:
        warnings.warn(message, FitWarning, stacklevel=2)
    return result
