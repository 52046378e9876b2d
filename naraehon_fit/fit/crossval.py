"""Cross-validation of a grain series: leave each grain fraction out in turn, fit the rest, predict it.

A fold is the whole series with the left-out fraction's measurements masked, not a smaller series: their
weights are multiplied by :data:`MASK_WEIGHT` (1e-6, so their share of the cost is 1e-12 of what it would be;
an exact zero would make the residuals' JVP rule divide 0 by 0), and their data are replaced, for the
data-driven start, by a log-size interpolation of the fractions kept (nothing of the left-out spectrum enters the
fold's fit). Every fold then has the same shapes and the same static structure, so all folds are solved by one
compiled program (a loop over the folds inside it on a CPU, vmapped on an accelerator), from the full series'
solution and each fold's data-driven start (:mod:`.folds`; ``batched=False``: one fit of its own per fold,
global search included, in a loop).

Because the masked weights must be per point, a fold is always a std-weighted fit: for a series without a std
every point gets the same std, the residual scale of the full-series fit (the minimiser does not depend on it;
it only puts the fit's stationarity test in the same units as the full fit's).

The reference size d_ref of the grain laws is the full series' for every fold (``model.d_ref_um``, else the
finest fraction of the whole series): under ``paper``/``power`` d_ref is part of the model (MODEL.md note 4),
and a fold leaving out the finest fraction would otherwise fit a different model.

Schemes: leave-one-out for up to :data:`MAX_LEAVE_ONE_OUT` fractions, else k-fold (``k`` folds, the fractions
dealt out by size rank so that every fold spans the series). A "fraction" is one grain size: every measurement
at that size (several geometries, say) is left out together. The left-out spectra are scored by the CIEDE2000
difference against their data (D65, CIE 1931 2 deg; :func:`naraehon_fit.outputs.colour.delta_e2000`) and by
their RMS residual (reflectance-factor units) and relative RMS (RMS / RMS of the data).
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from naraehon_fit.errors import FitFailed, InputError
from naraehon_fit.fit.folds import fit_folds
from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.fit.pipeline import fit_pigment
from naraehon_fit.fit.problem import FitProblem, prepare
from naraehon_fit.fit.result import FitResult
from naraehon_fit.spectra.measurement import Measurement

__all__ = [
    "MASK_WEIGHT",
    "MAX_LEAVE_ONE_OUT",
    "CrossValidation",
    "FoldPrediction",
    "cross_validate",
    "default_colour_difference",
    "fold_plan",
]

#: the factor on a left-out point's weight (its share of the cost is the square of it).
MASK_WEIGHT = 1e-6
#: the longest series cross-validated leave-one-out; longer ones are k-fold.
MAX_LEAVE_ONE_OUT = 8
#: the folds of k-fold cross-validation.
DEFAULT_K = 5

ColourDifference = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


@dataclasses.dataclass(frozen=True, eq=False)
class FoldPrediction:
    """One left-out measurement, predicted by the fit of the fractions kept.

    Attributes:
        fold: the fold's number (0-based); index: the measurement's position in the series.
        label: the measurement's label; grain_size_um: its grain size, µm.
        prediction: the predicted spectrum on the fit grid (reflectance factor), None when the fold failed.
        data: the measured spectrum on the fit grid.
        delta_e2000: CIEDE2000 between prediction and data (None when the fold failed).
        rms: RMS of prediction - data (reflectance factor); relative_rms: rms / RMS of the data.
        status: the fold's solver status (``successful``, ``stationary``) or the failure's message.
    """

    fold: int
    index: int
    label: str
    grain_size_um: float
    prediction: np.ndarray | None
    data: np.ndarray
    delta_e2000: float | None
    rms: float | None
    relative_rms: float | None
    status: str

    def to_json(self) -> dict[str, Any]:
        return {
            "fold": self.fold,
            "label": self.label,
            "grain_size_um": self.grain_size_um,
            "delta_e2000": self.delta_e2000,
            "rms": self.rms,
            "relative_rms": self.relative_rms,
            "status": self.status,
        }


@dataclasses.dataclass(frozen=True, eq=False)
class CrossValidation:
    """The cross-validation of one model on one series.

    Attributes:
        scheme: ``leave-one-out`` or ``k-fold``; n_folds: the number of folds.
        grain_law, eta_model: the model validated; d_ref_um: the reference size every fold used, µm.
        wavelength_nm: the fit grid, nm.
        predictions: one per measurement of the series, in the series' order.
        timings: seconds: ``total_s``, and ``folds_s`` (the batch of folds; ``batched`` true) or ``per_fold_s``
            (one fit per fold).
        warnings: the warnings the folds' fits raised (each once).
    """

    scheme: str
    n_folds: int
    grain_law: str
    eta_model: str
    d_ref_um: float
    wavelength_nm: np.ndarray
    predictions: tuple[FoldPrediction, ...]
    timings: dict[str, Any]
    warnings: tuple[str, ...] = ()

    @property
    def failed_folds(self) -> list[int]:
        """The folds whose fit failed (their measurements have no prediction)."""
        return sorted({p.fold for p in self.predictions if p.prediction is None})

    @property
    def median_delta_e2000(self) -> float:
        """Median CIEDE2000 over the left-out predictions of the folds that converged (``failed_folds`` lists the
        others); infinite when none did."""
        de = [p.delta_e2000 for p in self.predictions if p.delta_e2000 is not None]
        return float(np.median(de)) if de else math.inf

    @property
    def score(self) -> float:
        """The ranking score of the model: the median CIEDE2000 over every left-out measurement, a failed fold's
        counted as infinite (so a minority of failed folds does not decide, a majority does)."""
        return float(np.median([math.inf if p.delta_e2000 is None else p.delta_e2000 for p in self.predictions]))

    @property
    def median_relative_rms(self) -> float:
        """Median relative RMS over the left-out predictions of the folds that converged; infinite when none did."""
        rel = [p.relative_rms for p in self.predictions if p.relative_rms is not None]
        return float(np.median(rel)) if rel else math.inf

    def to_json(self) -> dict[str, Any]:
        """fit.json's ``cross_validation`` block (infinities are written as null)."""
        med = self.median_delta_e2000
        return {
            "scheme": self.scheme,
            "n_folds": self.n_folds,
            "grain_law": self.grain_law,
            "eta_model": self.eta_model,
            "d_ref_um": self.d_ref_um,
            "folds": [p.to_json() for p in self.predictions],
            "median_delta_e2000": med if math.isfinite(med) else None,
            "failed_folds": self.failed_folds,
            "mask_weight": MASK_WEIGHT,
            "timings": dict(self.timings),
            "warnings": list(self.warnings),
        }


def fold_plan(d_um: Sequence[float] | np.ndarray, *, k: int | None = None) -> tuple[str, list[np.ndarray]]:
    """The folds of a series: (scheme, the measurement indices each fold leaves out).

    Arguments:
        d_um: the grain size of each measurement, µm.
        k: the number of folds of k-fold; default leave-one-out up to :data:`MAX_LEAVE_ONE_OUT` fractions, else
            :data:`DEFAULT_K`. A ``k`` of at least the number of fractions is leave-one-out.

    Raises:
        InputError: fewer than 3 distinct grain sizes (a fold must keep two to tie the law's sizes together), or
            k < 2.
    """
    d = np.asarray(d_um, dtype=float)
    sizes = np.unique(d)
    if sizes.size < 3:
        raise InputError(
            f"cross-validation needs at least 3 grain fractions (distinct grain sizes); the series has {sizes.size}",
            key="measurements",
        )
    if k is not None and k < 2:
        raise InputError(f"k-fold cross-validation needs k >= 2 (got {k})", key="k")
    n_folds = (sizes.size if sizes.size <= MAX_LEAVE_ONE_OUT else DEFAULT_K) if k is None else min(k, sizes.size)
    scheme = "leave-one-out" if n_folds == sizes.size else "k-fold"
    fold_of_size = {float(s): r % n_folds for r, s in enumerate(sizes)}  # dealt out by size rank
    folds = [np.flatnonzero([fold_of_size[float(x)] == j for x in d]) for j in range(n_folds)]
    return scheme, folds


def _start_substitute(y: np.ndarray, d_um: np.ndarray, keep: np.ndarray, i: int, same_geometry: np.ndarray):
    """A stand-in for the left-out spectrum ``i`` in the start: per wavelength a linear interpolation in log d
    of the kept measurements of its geometry (held at the end values beyond them), else their mean."""
    pool = np.flatnonzero(keep & same_geometry)
    if pool.size == 0:
        pool = np.flatnonzero(keep)
    x = np.log(d_um[pool])
    xs, inv = np.unique(x, return_inverse=True)
    ys = np.stack([y[pool][inv == j].mean(axis=0) for j in range(xs.size)])
    if xs.size == 1:
        return ys[0]
    xi = math.log(d_um[i])
    return np.array([np.interp(xi, xs, ys[:, w]) for w in range(y.shape[1])])


def _masked_series(problem: FitProblem, sigma0: float, left_out: np.ndarray) -> list[Measurement]:
    """The series on the fit grid with the measurements ``left_out`` masked (see the module docstring)."""
    n = len(problem.measurements)
    keep = np.ones(n, dtype=bool)
    keep[left_out] = False
    std = 1.0 / problem.weight if problem.weighted else np.full(problem.y.shape, sigma0)
    geoms = [m.geometry for m in problem.measurements]
    out = []
    for i, m in enumerate(problem.measurements):
        values, s = problem.y[i], std[i]
        if not keep[i]:
            same = np.array([g == m.geometry for g in geoms])
            values = _start_substitute(problem.y, problem.d_um, keep, i, same)
            s = s / MASK_WEIGHT
        out.append(
            dataclasses.replace(
                m, wavelength_nm=problem.wavelength_nm, values=values, std=s, grain_size_um=float(problem.d_um[i])
            )
        )
    return out


def _fold_options(model: ModelOptions, fit: FitOptions, d_ref_um: float) -> tuple[ModelOptions, FitOptions]:
    if model.instrument_scale == "per_measurement":
        raise InputError(
            "cross-validation cannot predict a left-out spectrum whose instrument scale is its own; use "
            "instrument_scale: shared or none",
            key="model.instrument_scale",
        )
    return model.model_copy(update={"d_ref_um": d_ref_um}), fit.model_copy(update={"weighting": "std"})


def default_colour_difference() -> ColourDifference:
    """The CIEDE2000 colour difference per spectrum (:func:`naraehon_fit.outputs.colour.delta_e2000`)."""
    # The one edge from fit/ to outputs/: colour lives in outputs.colour (numpy only, no JAX, nothing of the
    # package above it), and the left-out predictions are scored by their colour difference.
    from naraehon_fit.outputs.colour import delta_e2000

    return delta_e2000


def _label(problem: FitProblem, i: int) -> str:
    """The measurement's label: its ``sample.label`` (the config's), else the problem's (its file)."""
    return str((problem.measurements[i].sample or {}).get("label") or problem.labels[i])


def _score_fold(
    j: int,
    idx: np.ndarray,
    problem: FitProblem,
    spectra: np.ndarray | None,
    status: str,
    colour_difference: ColourDifference,
) -> list[FoldPrediction]:
    """The predictions of fold ``j`` for its left-out measurements ``idx``, from the fold's model spectra of the
    whole series (n_meas, n_wl), or None where the fold failed (``status`` then says why)."""
    out = []
    data = problem.y[idx]
    if spectra is None:
        for i in idx:
            label, d = _label(problem, int(i)), float(problem.d_um[i])
            out.append(FoldPrediction(j, int(i), label, d, None, problem.y[i], None, None, None, status))
        return out
    pred = np.asarray(spectra)[idx]
    de = np.atleast_1d(colour_difference(problem.wavelength_nm, pred, data))
    for row, i in enumerate(idx):
        rms = float(np.sqrt(np.mean((pred[row] - data[row]) ** 2)))
        rel = rms / float(np.sqrt(np.mean(data[row] ** 2)))
        label, d = _label(problem, int(i)), float(problem.d_um[i])
        out.append(FoldPrediction(j, int(i), label, d, pred[row], data[row], float(de[row]), rms, rel, status))
    return out


def _fit_fold(series: list[Measurement], model: ModelOptions, fit: FitOptions, caught: list[str]):
    """One fold's fit, or its failure; the warnings it raises (a parameter at a bound, ...) go to ``caught``
    as "fold: message" lines instead of to the caller (they are reported in the cross-validation's result)."""
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        try:
            result: FitResult | FitFailed = fit_pigment(series, model, fit)
        except FitFailed as e:
            result = e
    caught += [str(r.message) for r in records]
    return result


@dataclasses.dataclass(frozen=True)
class _Folds:
    """What every fold's fit shares: the full series' problem, the folds (measurement indices), the folds' model
    and fit options, the std of a series without one, the colour difference and the progress callback."""

    problem: FitProblem
    folds: list[np.ndarray]
    model: ModelOptions
    fit: FitOptions
    sigma0: float
    score: ColourDifference
    progress: Callable[[str], None] | None


def _run_folds(f: _Folds) -> tuple[list[FoldPrediction], list[float], list[str]]:
    """Every fold fitted and scored: (the predictions in the series' order, seconds per fold, warnings)."""
    caught: list[str] = []
    predictions: list[FoldPrediction] = []
    per_fold = []
    for j, idx in enumerate(f.folds):
        if f.progress is not None:
            left = ", ".join(f"{f.problem.d_um[i]:g} µm" for i in idx)
            f.progress(f"cross-validation: fold {j + 1}/{len(f.folds)} (left out: {left})")
        t1 = time.perf_counter()
        result = _fit_fold(_masked_series(f.problem, f.sigma0, idx), f.model, f.fit, caught)
        per_fold.append(time.perf_counter() - t1)
        if isinstance(result, FitFailed):
            predictions += _score_fold(j, idx, f.problem, None, str(result), f.score)
        else:
            predictions += _score_fold(j, idx, f.problem, result.model_spectra, result.report.status, f.score)
    predictions.sort(key=lambda p: p.index)
    return predictions, per_fold, caught


def _run_folds_batched(f: _Folds, reference: FitResult) -> tuple[list[FoldPrediction], float] | None:
    """Every fold solved in one program (:func:`~naraehon_fit.fit.folds.fit_folds`) and scored: (the
    predictions in the series' order, seconds); None when ``reference``'s parameters are not laid out as the
    folds' (it was fitted with other options)."""
    t1 = time.perf_counter()
    if f.progress is not None:
        f.progress(f"cross-validation: {len(f.folds)} folds in one batch")
    fold_problems = [prepare(_masked_series(f.problem, f.sigma0, idx), f.model, f.fit) for idx in f.folds]
    ys = np.stack([fp.y for fp in fold_problems])
    ws = np.stack([fp.weight for fp in fold_problems])
    theta_full = np.asarray(reference.theta)
    if theta_full.shape != (fold_problems[0].param.size,):
        return None  # the full fit's parameters are laid out otherwise (other options): no shared start
    fits = fit_folds(fold_problems[0], f.fit, ys, ws, theta_full)
    predictions: list[FoldPrediction] = []
    for j, idx in enumerate(f.folds):
        spectra = fits.prediction[j] if fits.usable[j] else None
        predictions += _score_fold(j, idx, f.problem, spectra, fits.status[j], f.score)
    predictions.sort(key=lambda p: p.index)
    return predictions, time.perf_counter() - t1


def _predict(f: _Folds, reference: FitResult, batched: bool) -> tuple[list[FoldPrediction], dict[str, Any], list[str]]:
    """(the predictions, the folds' timings, their warnings): in one batch where ``batched`` and the full fit's
    parameters fit the folds' layout, else one fit per fold."""
    batch = _run_folds_batched(f, reference) if batched else None
    if batch is not None:
        return batch[0], {"folds_s": batch[1], "batched": True}, []
    predictions, per_fold, caught = _run_folds(f)
    return predictions, {"per_fold_s": per_fold, "batched": False}, caught


def cross_validate(
    measurements: Sequence[Measurement],
    model: ModelOptions | None = None,
    fit: FitOptions | None = None,
    *,
    reference: FitResult | None = None,
    k: int | None = None,
    progress: Callable[[str], None] | None = None,
    colour_difference: ColourDifference | None = None,
    batched: bool = True,
) -> CrossValidation:
    """Cross-validate a model on a grain series: each fold's fit predicts the fractions it leaves out.

    Arguments:
        measurements: the series (at least 3 distinct grain sizes).
        model, fit: the options of the fit (as for :func:`~naraehon_fit.fit.fit_pigment`); every fold uses them,
            with d_ref fixed at the full series' value.
        reference: the fit of the whole series with the same options, if already done (else it is fitted here):
            its residual scale is the std of a series without one, and its d_ref every fold's.
        k: the number of folds (default: leave-one-out up to 8 fractions, else 5-fold; :func:`fold_plan`).
        progress: optional callback receiving a message per fold.
        colour_difference: ``f(wavelength_nm, predicted, measured) -> CIEDE2000 per spectrum``; default
            :func:`naraehon_fit.outputs.colour.delta_e2000`.
        batched: solve all folds in one program from the full series' solution (default; :mod:`.folds`), or
            (False) fit each fold on its own with every option of ``fit`` (global search included).

    Returns:
        The :class:`CrossValidation`: one :class:`FoldPrediction` per measurement. A fold whose fit fails is
        recorded as failed (no prediction; ``failed_folds``), not raised.

    Raises:
        InputError: fewer than 3 grain fractions, per-measurement instrument scales, bad input.
        FitFailed: the fit of the whole series (``reference`` not given) failed.
    """
    t0 = time.perf_counter()
    model = model or ModelOptions()
    fit = fit or FitOptions()
    problem = prepare(measurements, model, fit)
    scheme, folds = fold_plan(problem.d_um, k=k)
    _fold_options(model, fit, problem.param.d_ref_um)  # its input errors before any fit
    if reference is None:
        if progress is not None:
            progress("cross-validation: fitting the whole series")
        reference = fit_pigment(measurements, model, fit, progress=progress)
    fold_model, fold_fit = _fold_options(model, fit, reference.problem.param.d_ref_um)
    sigma0 = max(reference.residual_scale, 1e-12 * float(np.max(np.abs(problem.y))))
    score = colour_difference or default_colour_difference()
    setup = _Folds(problem, folds, fold_model, fold_fit, sigma0, score, progress)
    predictions, timings, caught = _predict(setup, reference, batched)
    return CrossValidation(
        scheme=scheme,
        n_folds=len(folds),
        grain_law=model.grain_law,
        eta_model=model.eta_model,
        d_ref_um=float(reference.problem.param.d_ref_um),
        wavelength_nm=problem.wavelength_nm,
        predictions=tuple(predictions),
        timings={"total_s": time.perf_counter() - t0, **timings},
        warnings=tuple(dict.fromkeys(caught)),
    )
