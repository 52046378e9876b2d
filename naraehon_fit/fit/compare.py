"""Fitting every grain law to the same series, ranked by the Bayesian information criterion."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from naraehon_fit.errors import FitFailed
from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.fit.pipeline import fit_pigment
from naraehon_fit.fit.result import FitResult
from naraehon_fit.physics.grains import get_law, law_names
from naraehon_fit.spectra.measurement import Measurement

__all__ = ["compare_laws"]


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
