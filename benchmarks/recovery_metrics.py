"""Metrics of one recovery fit against its known truth, and the cause of a miss (issue 18 §2).

* noise-free: the relative RMS of every fitted spectrum against its data, sqrt(mean_lambda (model/data - 1)^2);
  the case's figure is the largest over its spectra (target <= 1e-5);
* noisy: chi^2/dof = 2 cost / (n_data - rank of the Jacobian) (target in [0.8, 1.25]); the pulls
  z = (fitted - true) / sigma of every identifiable quantity (determined, not fixed, not at a bound, finite
  sigma): sigma_a, sigma_s', alpha' per wavelength and the scalars; the truth lies in the 68 % / 95 % interval
  when |z| <= 0.994 / 1.960;
* the truth's own cost: the truth projected into the fit's parametrisation (alpha' per wavelength is exact,
  log sigma_s' through the fit's B-spline of its bounded coordinate, the scalars exact), evaluated by the
  fit's own residuals.

A miss is classified (:func:`classify`), in this order: ``solver failure`` (FitFailed), ``local minimum`` (the
truth's cost is lower than the fit's), ``bound`` (a fitted quantity pressed against a bound of its
reparametrisation), ``unidentifiable`` (the Jacobian is rank-deficient), ``representation`` (the truth's own
projection misses the target: the truth is not exactly in the fitted family), ``statistical`` (noisy: the fit's
cost is at or below the truth's, chi^2/dof is outside the window by chance), else ``other``.
"""

from __future__ import annotations

import math
from typing import Any

import jax.numpy as jnp
import numpy as np

from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.fit.parametrisation import scalar_names
from naraehon_fit.fit.problem import FitProblem, prepare
from naraehon_fit.fit.result import FitResult
from naraehon_fit.spectra.measurement import Measurement

__all__ = [
    "CHI2_WINDOW",
    "RMS_CONVERGED_MAX",
    "RMS_TARGET",
    "Z68",
    "Z95",
    "classify",
    "fit_metrics",
    "pulls",
    "relative_rms",
    "truth_cost",
]

RMS_TARGET = 1e-5  # noise-free: every spectrum within this relative RMS
RMS_CONVERGED_MAX = 1e-3  # noise-free: no fit reporting "converged" may miss by more
CHI2_WINDOW = (0.8, 1.25)  # noisy: chi^2/dof target
Z68 = 0.9944578832097535  # the central 68 % of a standard normal: |z| <= Z68
Z95 = 1.959963984540054  # the central 95 %
SPECTRAL = ("sigma_a", "sigma_s_prime", "albedo")
COST_MARGIN = 1e-6  # relative margin of "the truth's cost is lower" (round-off of two evaluations)


def relative_rms(model: np.ndarray, data: np.ndarray) -> np.ndarray:
    """sqrt(mean over wavelengths of (model/data - 1)^2) of every spectrum, (n_meas,)."""
    return np.sqrt(np.mean((np.asarray(model) / np.asarray(data) - 1.0) ** 2, axis=-1))


def truth_theta(problem: FitProblem, truth_q: dict[str, np.ndarray]) -> np.ndarray:
    """The truth projected into the fit's unconstrained coordinates (module docstring)."""
    param = problem.param
    scalars = {name: float(truth_q[name]) for name in scalar_names(param.model) if name in truth_q}
    return param.theta_from_physical(truth_q["albedo"], truth_q["sigma_s_prime"], scalars, np.ones(param.n_scales))


def truth_cost(problem: FitProblem, truth_q: dict[str, np.ndarray]) -> tuple[float, np.ndarray]:
    """(1/2 |r|^2 at the projected truth, its model spectra (n_meas, n_wl)) with the fit's own residuals."""
    theta = jnp.asarray(truth_theta(problem, truth_q))
    r = np.asarray(problem.residuals(theta))
    pred = np.asarray(problem.predict_all(theta))
    return 0.5 * float(r @ r), pred


def pulls(result: FitResult, truth_q: dict[str, np.ndarray]) -> dict[str, list[float]]:
    """Quantity name -> the pulls (fitted - true)/sigma of its identifiable values (module docstring)."""
    out: dict[str, list[float]] = {}
    for name, true in truth_q.items():
        q = result.quantities.get(name)
        if q is None or q.fixed:
            continue
        v, s = np.atleast_1d(q.value), np.atleast_1d(q.sigma)
        ok = np.atleast_1d(q.determined) & np.isfinite(s) & (s > 0)
        if q.at_bound is not None:
            ok &= np.atleast_1d(q.at_bound) == 0
        z = (v - np.broadcast_to(true, v.shape)) / np.where(ok, s, 1.0)
        out[name] = [float(x) for x in z[ok]]
    return out


def fit_metrics(
    result: FitResult, clean: np.ndarray, truth_q: dict[str, np.ndarray], cost_truth: float
) -> dict[str, Any]:
    """The metrics of a converged fit (module docstring); ``clean`` the noise-free spectra (n_meas, n_wl)."""
    rep = result.report
    dof = max(rep.n_data - rep.rank, 1)
    return {
        "status": rep.status,
        "solver": rep.solver,
        "steps": rep.steps,
        "cost": result.cost,
        "cost_truth": cost_truth,
        "rank": rep.rank,
        "n_parameters": rep.n_parameters,
        "n_data": rep.n_data,
        "chi2_dof": 2.0 * result.cost / dof,
        "dof": dof,
        "rel_rms": relative_rms(result.model_spectra, result.problem.y).tolist(),
        "rel_rms_vs_clean": relative_rms(result.model_spectra, clean).tolist(),
        "at_bounds": result.at_bounds(),
        "undetermined": result.undetermined(),
        "fitted": {
            n: np.asarray(q.value).tolist()
            for n, q in result.quantities.items()
            if n in truth_q or np.asarray(q.value).ndim == 0
        },
        "pulls": pulls(result, truth_q),
        "program_cache": rep.program_cache,
    }


def classify(
    *,
    noisy: bool,
    failed: bool,
    cost_fit: float,
    cost_truth: float | None,
    at_bounds: list[str],
    rank: int,
    n_parameters: int,
    truth_rms: float | None,
) -> str:
    """The cause of a miss, in the order of the module docstring.

    Arguments:
        noisy: the case's data carry noise; failed: the fit raised FitFailed.
        cost_fit: the fit's cost (1/2 chi^2); cost_truth: the projected truth's (None: not computed).
        at_bounds: the fitted quantities at a bound; rank, n_parameters: of the Jacobian at the fit.
        truth_rms: the largest relative RMS of the projected truth's spectra against the data (noise-free).

    Returns:
        One of ``solver failure``, ``local minimum``, ``bound``, ``unidentifiable``, ``representation``,
        ``statistical``, ``other``.
    """
    if failed:
        return "solver failure"
    if cost_truth is not None and math.isfinite(cost_fit) and cost_fit > cost_truth * (1 + COST_MARGIN) + 1e-9:
        return "local minimum"
    if at_bounds:
        return "bound"
    if rank < n_parameters:
        return "unidentifiable"
    if not noisy and truth_rms is not None and truth_rms > RMS_TARGET:
        return "representation"
    if noisy:
        return "statistical"
    return "other"


def missed(metrics: dict[str, Any], noisy: bool) -> bool:
    """Whether a converged fit misses its target (noise-free: RMS; noisy: the chi^2/dof window)."""
    if noisy:
        return not (CHI2_WINDOW[0] <= metrics["chi2_dof"] <= CHI2_WINDOW[1])
    return max(metrics["rel_rms"]) > RMS_TARGET


def prepared(ms: list[Measurement], model: ModelOptions, fit: FitOptions) -> FitProblem:
    """The fit's problem for ``ms`` (what fit_pigment prepares), for the truth's cost of a failed fit too."""
    return prepare(ms, model, fit)
