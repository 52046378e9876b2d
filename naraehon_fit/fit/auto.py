"""The automatic model choice, for a series given without a ``model:`` block.

The candidates are every registered grain law (:func:`naraehon_fit.physics.grains.law_names`) under each eta
model (``scalar``, ``cauchy``), all with d_ref at the series' log-middle (the geometric mean of its smallest and
largest grain size), beta free and every other option at its default. The rule: the lowest median CIEDE2000 of
the cross-validated predictions of the fractions left out, a failed fold's counted as infinite
(:func:`naraehon_fit.fit.compare.rank_models`), then the lowest BIC. To keep the choice affordable it is made on
a coarser wavelength grid (every ``selection_step_nm``, default 20 nm, over the fit's range); the chosen model is
then fitted on the fit's own grid by the caller.

Why the log-middle: under the ``scattering`` law d_ref is only where sigma_s'_ref and m_ref are quoted, and
quoting them in the middle of the series keeps the roughness m = m_ref (d/d_ref)^beta inside its bounds at both
ends (with d_ref at the finest fraction of a series spanning two decades m reaches far beyond them); under
``paper``/``power`` it is part of the model (MODEL.md note 4) and the middle is the neutral choice.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from naraehon_fit.errors import InputError
from naraehon_fit.fit.compare import ETA_MODELS, ModelScore, rank_models, with_eta_model
from naraehon_fit.fit.crossval import ColourDifference
from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.fit.problem import fit_grid, prepare
from naraehon_fit.physics.grains import get_law, law_names
from naraehon_fit.spectra.measurement import Measurement

__all__ = ["RULE", "RULE_FEW", "ModelChoice", "candidate_models", "choose_model", "log_middle_um", "selection_options"]

RULE = (
    "lowest median CIEDE2000 of the cross-validated predictions of the fractions left out (a failed fold's "
    "counted as infinite), then lowest BIC; "
    "candidates: every registered grain law x eta model (scalar, cauchy), d_ref at the log-middle of the series "
    "(geometric mean of the smallest and largest grain size), beta free"
)

#: the rule for a series of fewer than 3 grain fractions, where no fraction can be left out.
RULE_FEW = (
    "lowest BIC (fewer than 3 grain fractions: nothing can be left out and predicted); candidates: every "
    "registered grain law x eta model (scalar, cauchy), d_ref at the log-middle of the series, beta free"
)


def log_middle_um(d_um: Sequence[float] | np.ndarray) -> float:
    """The geometric mean of the smallest and largest grain size, µm."""
    d = np.asarray(d_um, dtype=float)
    return float(math.sqrt(d.min() * d.max()))


def candidate_models(
    d_um: Sequence[float] | np.ndarray,
    wavelength_nm: np.ndarray,
    *,
    laws: Sequence[str] | None = None,
    eta_models: Sequence[str] = ETA_MODELS,
) -> list[ModelOptions]:
    """The candidates of the automatic choice (see the module docstring), law-major."""
    base = ModelOptions(d_ref_um=log_middle_um(d_um))
    return [
        with_eta_model(base.model_copy(update={"grain_law": law}), eta, wavelength_nm)
        for law in (law_names() if laws is None else laws)
        for eta in eta_models
    ]


def selection_options(fit: FitOptions, step_nm: float) -> FitOptions:
    """``fit`` on the selection's grid: the same range, a step of at least ``step_nm`` (nm)."""
    g = fit.wavelength_nm
    if step_nm <= g.step:
        return fit
    n = max(math.floor((g.stop - g.start) / step_nm + 1e-9), 1)
    step = (g.stop - g.start) / n  # the range kept exactly
    return fit.model_copy(update={"wavelength_nm": g.model_copy(update={"step": step})})


@dataclasses.dataclass(frozen=True, eq=False)
class ModelChoice:
    """The automatic choice: the chosen model, every candidate's score (best first) and the rule.

    Attributes:
        model: the chosen model options (fit it on the fit's grid).
        scores: the candidates, best first (their fits on the selection grid, cross-validated).
        rule: the rule, in words; selection_wavelength_nm: the selection grid (start, stop, step, nm).
        timings: seconds (``total_s``).
    """

    model: ModelOptions
    scores: tuple[ModelScore, ...]
    rule: str
    selection_wavelength_nm: dict[str, float]
    timings: dict[str, float]

    def to_json(self) -> dict[str, Any]:
        """fit.json's ``model_choice`` block."""
        return {
            "chosen": {
                "grain_law": self.model.grain_law,
                "eta_model": self.model.eta_model,
                "d_ref_um": self.model.d_ref_um,
            },
            "rule": self.rule,
            "selection_wavelength_nm": dict(self.selection_wavelength_nm),
            "candidates": [s.to_json() for s in self.scores],
            "timings": dict(self.timings),
        }


def choose_model(
    measurements: Sequence[Measurement],
    fit: FitOptions | None = None,
    *,
    laws: Sequence[str] | None = None,
    eta_models: Sequence[str] = ETA_MODELS,
    selection_step_nm: float = 20.0,
    k: int | None = None,
    progress: Callable[[str], None] | None = None,
    colour_difference: ColourDifference | None = None,
) -> ModelChoice:
    """Choose the model of a series by cross-validation (see the module docstring).

    Arguments:
        measurements: the series (at least 3 grain fractions).
        fit: the fit options (their grid's range; the selection uses a step of ``selection_step_nm``).
        laws: the candidate laws (default every registered one); eta_models: the eta models.
        selection_step_nm: the selection grid's step, nm (the fit's step where that is coarser).
        k, progress, colour_difference: as for :func:`naraehon_fit.fit.crossval.cross_validate`.

    Returns:
        The :class:`ModelChoice`.

    Raises:
        InputError: no candidate whose fit and folds all succeeded. With fewer than 3 grain fractions nothing
            can be left out: the rule is then the lowest BIC (:data:`RULE_FEW`).
    """
    t0 = time.perf_counter()
    fit = fit or FitOptions()
    sel = selection_options(fit, selection_step_nm)
    wl = fit_grid(sel)
    d_um = prepare(measurements, ModelOptions(), sel).d_um
    models = candidate_models(d_um, wl, laws=laws, eta_models=eta_models)
    by_cv = np.unique(d_um).size >= 3
    if not by_cv:  # nothing can be left out: the one-parameter-at-least laws need both sizes
        models = [m for m in models if not get_law(m.grain_law).needs_several_sizes or np.unique(d_um).size > 1]
    scores = rank_models(
        measurements, models, sel, k=k, progress=progress, colour_difference=colour_difference, cross_validated=by_cv
    )
    best = scores[0]
    if not math.isfinite(best.cv.score if by_cv and best.cv is not None else best.bic):
        raise InputError(
            "no candidate model could be fitted and cross-validated on this series (every fit or a fold of each "
            "failed); give a model: block",
            key="model",
        )
    g = sel.wavelength_nm
    return ModelChoice(
        model=best.model,
        scores=tuple(scores),
        rule=RULE if by_cv else RULE_FEW,
        selection_wavelength_nm={"start": g.start, "stop": g.stop, "step": g.step},
        timings={"total_s": time.perf_counter() - t0},
    )
