"""The typed results of a fit: each physical quantity with its 1 sigma, the solver's report, the fit itself."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Literal

import numpy as np

from naraehon_fit.fit.parametrisation import DESCRIPTIONS
from naraehon_fit.fit.predict import FittedModel
from naraehon_fit.fit.problem import FitProblem
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.pigment import PigmentParameters

__all__ = ["POOR_REL_SIGMA", "FitResult", "Quantity", "RunReport", "SolverReport"]

# Relative 1 sigma above which a determined quantity is reported as "poorly determined".
POOR_REL_SIGMA = 0.5


def _json_list(a, f=float):
    """An array as JSON: a number or a list, non-finite values as null."""
    a = np.asarray(a)
    if a.ndim == 0:
        v = a.item()
        return None if (isinstance(v, float) and not math.isfinite(v)) else f(v)
    return [None if (isinstance(v, float) and not math.isfinite(v)) else f(v) for v in a.tolist()]


@dataclasses.dataclass(frozen=True, eq=False)
class Quantity:
    """A physical quantity with its 1 sigma.

    Attributes:
        name: the quantity's name (a key of ``UNITS``).
        value: its value, scalar or per wavelength of the fit grid.
        sigma: its 1 sigma, NaN where the data do not determine it (a singular direction of the Jacobian, or a
            value pushed against its bound).
        determined: which values the data determine.
        unit: its unit.
        fixed: held fixed (by the options or the grain law).
        at_bound: -1 / +1 where the value sits at its lower / upper bound (1 for sigma_a and sigma_t where
            sigma_s' does), 0 elsewhere; None for a quantity without a bound.
    """

    name: str
    value: np.ndarray
    sigma: np.ndarray
    determined: np.ndarray
    unit: str
    fixed: bool = False
    at_bound: np.ndarray | None = None

    def to_json(self) -> dict:
        """The quantity as in fit.json's ``quantities``."""
        return {
            "value": _json_list(self.value),
            "sigma": _json_list(self.sigma),
            "determined": _json_list(self.determined, bool),
            "at_bound": None if self.at_bound is None else _json_list(self.at_bound, int),
            "unit": self.unit,
            "fixed": self.fixed,
            "description": DESCRIPTIONS.get(self.name, ""),
        }


@dataclasses.dataclass(frozen=True)
class RunReport:
    """One solver run from one start.

    Attributes:
        solver: the solver's name; start: the start's index (0: the data-driven start).
        steps: the steps it took; cost: 1/2 |r|^2 at its end.
        predicted_decrease: the cost decrease a limited Gauss--Newton step from its end predicts.
        status: ``successful`` (optimistix converged), ``stationary`` (``max_steps`` at a stationary point) or
            ``failed``.
        message: the status in words (fit.json's ``status``).
        origin: where the start came from (``data-driven``, ``offset i``, ``given i``, ``design point i``).
    """

    solver: str
    start: int
    steps: int
    cost: float
    predicted_decrease: float
    status: Literal["successful", "stationary", "failed"]
    message: str
    origin: str = ""

    @property
    def converged(self) -> bool:
        """A usable run: successful or stationary."""
        return self.status != "failed"

    @property
    def stationary(self) -> bool:
        return self.status == "stationary"

    def to_json(self) -> dict:
        """The run as in fit.json's ``solver.per_start``."""
        return {
            "solver": self.solver,
            "start": self.start,
            "steps": self.steps,
            "cost": self.cost,
            "predicted_decrease": self.predicted_decrease,
            "status": self.message,
            **({"origin": self.origin} if self.origin else {}),
        }


@dataclasses.dataclass(frozen=True)
class SolverReport:
    """What the solve did: every run, the best one, the settings and the rank of the Jacobian.

    Attributes:
        runs: every (solver, start) run, solver-major; best: the index of the run kept.
        solvers_run: the names of the solvers run; starts: the number of starts.
        jacobian, rho_dt, rtol, atol, max_steps, stationary_tol: the settings (rho_dt: its method).
        program_cache: ``memory``, ``hit``, ``stored`` or ``off``.
        rank: the rank of the Jacobian at the solution under ``rcond``; n_parameters, n_data: its shape.
        global_search: what the global search did (``points``, ``keep``, ``steps``, ``profile_steps``,
            ``best_design_cost``: the lowest cost of its short solves, ``kept``: the design points that started
            full solves), or None where it was off (then absent from fit.json, as before the search existed).
    """

    runs: tuple[RunReport, ...]
    best: int
    solvers_run: tuple[str, ...]
    starts: int
    jacobian: str
    rho_dt: str
    rtol: float
    atol: float
    max_steps: int
    stationary_tol: float
    program_cache: str
    rank: int
    rcond: float
    n_parameters: int
    n_data: int
    global_search: dict[str, Any] | None = None

    @property
    def best_run(self) -> RunReport:
        return self.runs[self.best]

    @property
    def solver(self) -> str:
        """The name of the solver of the best run."""
        return self.best_run.solver

    @property
    def status(self) -> str:
        """``successful``, ``stationary`` or ``failed`` (of the best run)."""
        return self.best_run.status

    @property
    def message(self) -> str:
        """The best run's status in words."""
        return self.best_run.message

    @property
    def steps(self) -> int:
        return self.best_run.steps

    @property
    def cost(self) -> float:
        return self.best_run.cost

    @property
    def converged(self) -> bool:
        return self.best_run.converged

    @property
    def stationary(self) -> bool:
        return self.best_run.stationary

    def to_json(self) -> dict[str, Any]:
        """The report as in fit.json's ``solver``."""
        best = self.best_run
        return {
            "solver": best.solver,
            "solvers_run": list(self.solvers_run),
            "jacobian": self.jacobian,
            "rho_dt": self.rho_dt,
            "rtol": self.rtol,
            "atol": self.atol,
            "max_steps": self.max_steps,
            "stationary_tol": self.stationary_tol,
            "program_cache": self.program_cache,
            "starts": self.starts,
            "best_start": best.start,
            "steps": best.steps,
            "status": best.message,
            "stationary": best.stationary,
            "predicted_decrease": best.predicted_decrease,
            "per_start": [run.to_json() for run in self.runs],
            "rank": self.rank,
            "rcond": self.rcond,
            "n_parameters": self.n_parameters,
            "n_data": self.n_data,
            **({"global_search": self.global_search} if self.global_search is not None else {}),
        }


@dataclasses.dataclass(frozen=True, eq=False)
class FitResult:
    """A converged fit (a non-converged one raises :class:`naraehon_fit.errors.FitFailed`).

    Attributes:
        problem: the prepared problem (data, parametrisation, residuals).
        params: the fitted PigmentParameters (at d_ref).
        scales: the instrument scales (empty if none).
        theta: the unconstrained solution; cov_theta its covariance (pseudo-inverse; NaN-free).
        quantities: name -> Quantity, physical units with 1 sigma.
        model_spectra: (n_meas, n_wl) fitted spectra on the fit grid.
        cost: 1/2 sum of squared (weighted) residuals; chi2 = 2 cost.
        bic: Bayesian information criterion.
        residual_scale: the residuals' 1 sigma unit (1 for std-weighted residuals).
        singular_values: of the (weighted) Jacobian; null_directions: (n_theta, n_singular) the singular
            directions in theta.
        report: the solver's report (:attr:`solver` is its fit.json form).
        timings: seconds per stage.
        theta_start: the data-driven start.
        warnings: one line per parameter that ended at a bound where no physical limit lies (emitted as
            :class:`naraehon_fit.errors.FitWarning` by :func:`~naraehon_fit.fit.pipeline.fit_pigment`).
    """

    problem: FitProblem
    params: PigmentParameters
    scales: np.ndarray
    theta: np.ndarray
    cov_theta: np.ndarray
    quantities: dict[str, Quantity]
    model_spectra: np.ndarray
    cost: float
    bic: float
    residual_scale: float
    singular_values: np.ndarray
    null_directions: np.ndarray
    report: SolverReport
    timings: dict[str, float]
    theta_start: np.ndarray | None = None
    warnings: tuple[str, ...] = ()

    @property
    def solver(self) -> dict[str, Any]:
        """The solver's report as in fit.json (steps, status, starts, rank, ...)."""
        return self.report.to_json()

    @property
    def converged(self) -> bool:
        """True: a fit that did not converge raises instead."""
        return self.report.converged

    @property
    def wavelength_nm(self) -> np.ndarray:
        return self.problem.wavelength_nm

    @property
    def grain_law(self) -> str:
        return self.problem.param.model.grain_law

    @property
    def n_params(self) -> int:
        return self.problem.param.size

    def undetermined(self) -> list[str]:
        """Names (with wavelength where spectral) of quantities the data do not determine."""
        out = []
        for q in self.quantities.values():
            det = np.atleast_1d(q.determined)
            if det.size == 1:
                if not det[0]:
                    out.append(q.name)
            elif not det.all():
                n_bad = int((~det).sum())
                out.append(f"{q.name} ({n_bad}/{det.size} wavelengths)")
        return out

    def at_bounds(self) -> list[str]:
        """Names (with the count of wavelengths where spectral) of quantities pushed against a bound."""
        out = []
        for q in self.quantities.values():
            if q.at_bound is None or q.fixed:
                continue
            hit = np.atleast_1d(q.at_bound) != 0
            if hit.any():
                out.append(q.name if hit.size == 1 else f"{q.name} ({int(hit.sum())}/{hit.size} wavelengths)")
        return out

    def poorly_determined(self) -> list[str]:
        """Names of determined quantities whose 1 sigma exceeds ``POOR_REL_SIGMA`` of their value."""
        out = []
        for q in self.quantities.values():
            if q.fixed:
                continue
            v = np.atleast_1d(q.value)
            s = np.atleast_1d(q.sigma)
            det = np.atleast_1d(q.determined)
            with np.errstate(invalid="ignore", divide="ignore"):
                poor = det & (s > POOR_REL_SIGMA * np.abs(v))
            if poor.any():
                out.append(q.name if v.size == 1 else f"{q.name} ({int(poor.sum())}/{v.size} wavelengths)")
        return out

    def predict(
        self,
        grain_size_um: float,
        geometry: Geometry | None = None,
        wavelength_nm: np.ndarray | None = None,
    ) -> np.ndarray:
        """Spectrum of a grain size (µm), measured or not, with the fitted parameters (see :class:`FittedModel`)."""
        return self.fitted_model().predict(grain_size_um, geometry, wavelength_nm)

    def fitted_model(self) -> FittedModel:
        """The fit as a forward model (what fit.json stores)."""
        p = self.params
        return FittedModel(
            wavelength_nm=self.wavelength_nm,
            sigma_a=np.asarray(p.sigma_a),
            sigma_s_prime=np.asarray(p.sigma_s_prime),
            eta=np.asarray(p.eta),
            eta_cauchy=(
                None
                if self.problem.param.model.eta_model == "scalar"
                else (float(self.quantities["eta_A"].value), float(self.quantities["eta_B"].value))
            ),
            m_ref=float(p.m_ref),
            beta=float(p.beta),
            k=float(p.k),
            gamma=float(p.gamma),
            d_ref_um=p.d_ref_um,
            grain_law=self.grain_law,
            normalization=self.problem.param.model.beckmann_normalization,
            geometry=self.problem.measurements[0].geometry,
            transport=self.problem.param.model.transport,
        )
