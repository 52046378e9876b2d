"""Fitting every grain law to the same series: :func:`compare_laws` ranks them by the Bayesian information
criterion, :func:`compare_models` (laws and eta models) by the colour difference of their cross-validated
predictions of the fractions left out (:mod:`naraehon_fit.fit.crossval`), BIC beside it."""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from naraehon_fit.errors import FitFailed
from naraehon_fit.fit.crossval import ColourDifference, CrossValidation, cross_validate, default_colour_difference
from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.fit.parametrisation import ETA_B_BOUNDS
from naraehon_fit.fit.pipeline import fit_pigment
from naraehon_fit.fit.problem import fit_grid
from naraehon_fit.fit.result import FitResult
from naraehon_fit.physics.grains import get_law, law_names
from naraehon_fit.spectra.measurement import Measurement

__all__ = ["ETA_MODELS", "ModelScore", "compare_laws", "compare_models", "rank_models", "with_eta_model"]

#: the eta models compared (ModelOptions.eta_model).
ETA_MODELS = ("scalar", "cauchy")
#: the largest eta the shipped rho_dt table covers (``model.rho_dt: auto`` uses the table up to it).
TABLE_ETA_MAX = 3.0


def _options_for(model: ModelOptions, law_name: str) -> ModelOptions:
    """``model`` under another grain law; a parameter that law fixes itself (e.g. paper's k) is not also fixed
    by the options."""
    opts = model.model_copy(update={"grain_law": law_name})
    law = get_law(law_name)
    if any(name in opts.fixed for name in law.fixed):
        opts = opts.model_copy(update={"fixed": {a: b for a, b in opts.fixed.items() if a not in law.fixed}})
    return opts


def compare_laws(
    measurements: Sequence[Measurement],
    model: ModelOptions | None = None,
    fit: FitOptions | None = None,
    *,
    laws: Sequence[str] | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[tuple[str, FitResult | FitFailed]]:
    """Fit every grain law to the same data.

    Arguments:
        measurements: the series; model, fit: the options (the grain law is replaced by each law in turn).
        laws: the law names (default every registered law, :func:`naraehon_fit.physics.grains.law_names`).
        progress: optional callback receiving a short message per stage.

    Returns:
        (law, result or the failure) per law, best (lowest BIC) first; failures last.
    """
    model = model or ModelOptions()
    out: list[tuple[str, FitResult | FitFailed]] = []
    for law in law_names() if laws is None else laws:
        try:
            out.append((law, fit_pigment(measurements, _options_for(model, law), fit, progress=progress)))
        except FitFailed as e:
            out.append((law, e))
    return sorted(out, key=lambda lr: lr[1].bic if isinstance(lr[1], FitResult) else math.inf)


def with_eta_model(model: ModelOptions, eta_model: str, wavelength_nm: np.ndarray) -> ModelOptions:
    """``model`` with ``eta_model`` (``scalar`` or ``cauchy``): fixed values of the other model's eta parameters
    dropped; for ``cauchy``, eta_bounds.hi lowered where needed so that A + B / lambda^2 stays within the rho_dt
    table's eta <= 3 on the grid (B < 0.1 um^2; the table is ~40x cheaper than the quadrature)."""
    if eta_model == model.eta_model:
        return model
    drop = ("eta",) if eta_model == "cauchy" else ("eta_A", "eta_B")
    update: dict[str, Any] = {"eta_model": eta_model, "fixed": {a: b for a, b in model.fixed.items() if a not in drop}}
    if eta_model == "cauchy":
        lam_um = float(np.min(wavelength_nm)) * 1e-3
        hi = TABLE_ETA_MAX - ETA_B_BOUNDS[1] / lam_um**2 - 0.05
        if model.eta_bounds.hi > hi > model.eta_bounds.lo:
            update["eta_bounds"] = model.eta_bounds.model_copy(update={"hi": hi})
    return model.model_copy(update=update)


@dataclasses.dataclass(frozen=True, eq=False)
class ModelScore:
    """A model fitted to the whole series and cross-validated.

    Attributes:
        model: the model options; result: the whole-series fit or its failure; cv: its cross-validation (None
        when the whole-series fit failed); fitted_delta_e2000: CIEDE2000 per measurement of the whole-series fit.
        time_s: seconds for the fit and its folds; warnings: those the whole-series fit raised (each once; the
        folds' are in ``cv.warnings``).
    """

    model: ModelOptions
    result: FitResult | FitFailed
    cv: CrossValidation | None
    fitted_delta_e2000: np.ndarray | None
    time_s: float
    warnings: tuple[str, ...] = ()

    @property
    def cv_median_delta_e2000(self) -> float:
        """Median CIEDE2000 of the left-out predictions of the folds that converged (infinite without any)."""
        return math.inf if self.cv is None else self.cv.median_delta_e2000

    @property
    def rank_key(self) -> tuple[bool, float, float]:
        """(whole-series fit failed, the cross-validation's :attr:`~CrossValidation.score`, BIC): lower first."""
        failed = not isinstance(self.result, FitResult)
        return failed, math.inf if self.cv is None else self.cv.score, self.bic

    @property
    def bic(self) -> float:
        return self.result.bic if isinstance(self.result, FitResult) else math.inf

    def to_json(self) -> dict[str, Any]:
        """A row of fit.json's ``law_comparison`` / ``model_choice.candidates`` (None where nothing is known)."""
        r = self.result
        row: dict[str, Any] = {"law": self.model.grain_law, "eta_model": self.model.eta_model}
        if isinstance(r, FitFailed):
            status = r.status or str(r)
            return {**row, "converged": False, "status": status, "cost": None, "bic": None, "message": str(r)}
        de = self.fitted_delta_e2000
        cv = self.cv_median_delta_e2000
        return {
            **row,
            "converged": True,
            "cost": r.cost,
            "bic": r.bic,
            "n_parameters": r.n_params,
            "median_delta_e2000": None if de is None else float(np.median(de)),
            "max_delta_e2000": None if de is None else float(np.max(de)),
            "cv_median_delta_e2000": cv if math.isfinite(cv) else None,
            "cv_score": None if self.cv is None or not math.isfinite(self.cv.score) else self.cv.score,
            "cv_scheme": None if self.cv is None else self.cv.scheme,
            "cv_failed_folds": [] if self.cv is None else self.cv.failed_folds,
            "steps": r.solver["steps"],
            "time_s": self.time_s,
            "warnings": list(self.warnings),
        }


def _score(
    measurements: Sequence[Measurement],
    model: ModelOptions,
    fit: FitOptions | None,
    k: int | None,
    progress: Callable[[str], None] | None,
    colour_difference: ColourDifference,
    cross_validated: bool = True,
) -> ModelScore:
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:  # a candidate's warnings are part of its score
        warnings.simplefilter("always")
        try:
            result = fit_pigment(measurements, model, fit, progress=progress)
        except FitFailed as e:
            return ModelScore(model, e, None, None, time.perf_counter() - t0, _messages(caught))
    de = np.atleast_1d(colour_difference(result.wavelength_nm, result.model_spectra, result.problem.y))
    cv = None
    if cross_validated:
        cv = cross_validate(
            measurements, model, fit, reference=result, k=k, progress=progress, colour_difference=colour_difference
        )
    return ModelScore(model, result, cv, de, time.perf_counter() - t0, _messages(caught))


def _messages(records: list[warnings.WarningMessage]) -> tuple[str, ...]:
    return tuple(dict.fromkeys(str(r.message) for r in records))


def rank_models(
    measurements: Sequence[Measurement],
    models: Sequence[ModelOptions],
    fit: FitOptions | None = None,
    *,
    k: int | None = None,
    progress: Callable[[str], None] | None = None,
    colour_difference: ColourDifference | None = None,
    cross_validated: bool = True,
) -> list[ModelScore]:
    """Fit and cross-validate each model; best first: the lowest median CIEDE2000 of the left-out predictions
    (a failed fold's counted as infinite; a failed whole-series fit last), then the lowest BIC.

    Arguments:
        measurements: the series (at least 3 grain fractions); models: the candidates; fit: the fit options.
        k: folds (see :func:`naraehon_fit.fit.crossval.fold_plan`); progress: a callback per stage.
        colour_difference: as for :func:`~naraehon_fit.fit.crossval.cross_validate`.
        cross_validated: False: no cross-validation (the ranking is then by BIC alone).
    """
    score = colour_difference or default_colour_difference()
    out = []
    for i, m in enumerate(models):
        if progress is not None:
            progress(f"model {i + 1}/{len(models)}: grain law {m.grain_law}, eta {m.eta_model}")
        out.append(_score(measurements, m, fit, k, progress, score, cross_validated))
    return sorted(out, key=lambda s: s.rank_key)


def compare_models(
    measurements: Sequence[Measurement],
    model: ModelOptions | None = None,
    fit: FitOptions | None = None,
    *,
    laws: Sequence[str] | None = None,
    eta_models: Sequence[str] = ETA_MODELS,
    k: int | None = None,
    progress: Callable[[str], None] | None = None,
    colour_difference: ColourDifference | None = None,
) -> list[ModelScore]:
    """Every grain law under every eta model, each on ``model``'s other options, ranked by :func:`rank_models`
    (the median CIEDE2000 of the cross-validated predictions, BIC beside it).

    Arguments:
        measurements: the series; model, fit: the options (law and eta model replaced in turn).
        laws: the law names (default every registered law); eta_models: ``scalar`` and/or ``cauchy``.
        k, progress, colour_difference: as for :func:`rank_models`.
    """
    model = model or ModelOptions()
    wl = fit_grid(fit or FitOptions())
    models = [
        with_eta_model(_options_for(model, law), eta, wl)
        for law in (law_names() if laws is None else laws)
        for eta in eta_models
    ]
    return rank_models(measurements, models, fit, k=k, progress=progress, colour_difference=colour_difference)
