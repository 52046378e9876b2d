"""The posterior step of ``fit-pigment``: what to sample for a least-squares fit, the sampler, the summary."""

from __future__ import annotations

import dataclasses
import os
import pathlib
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from naraehon_fit.fit import FitOptions, fit_pigment
from naraehon_fit.posterior.density import make_log_posterior
from naraehon_fit.posterior.options import PosteriorOptions
from naraehon_fit.posterior.priors import build_prior
from naraehon_fit.posterior.summary import PosteriorResult, summarise

__all__ = ["CHAIN_FILE", "PosteriorProblem", "posterior_problem", "sample_posterior"]

#: the emcee chain's file in the output folder (emcee's HDF5 layout)
CHAIN_FILE = "posterior_chain.h5"


class PosteriorProblem(NamedTuple):
    """What :func:`posterior_problem` chose to sample.

    Attributes:
        problem: the fit problem (:class:`naraehon_fit.fit.FitProblem`).
        theta0: its least-squares solution, (ndim,).
        noise_scale: s, dividing the weighted residuals (1 for data with a std; else the residual scale).
        note: the parametrisation sampled, in words (fit.json).
        fit: the least-squares result of ``problem`` (a B-spline refit, or the fit given).
    """

    problem: Any
    theta0: np.ndarray
    noise_scale: float
    note: str
    fit: Any


def _fit_options_of(problem) -> FitOptions:
    """Fit options covering the problem's wavelength grid (start, stop and mean step)."""
    wl = problem.wavelength_nm
    step = float(np.diff(wl).mean()) if wl.size > 1 else 1.0
    return FitOptions.model_validate({"wavelength_nm": {"start": float(wl[0]), "stop": float(wl[-1]), "step": step}})


def posterior_problem(
    fit_result, opts: PosteriorOptions, *, fit_options: FitOptions | None = None, progress=None
) -> PosteriorProblem:
    """What to sample for a least-squares result under ``opts``.

    ``parametrisation: auto`` keeps the fit's own parametrisation unless emcee would have more than
    ``max_emcee_dim`` dimensions: then the series is refitted by least squares with a B-spline spectral basis of
    ``n_basis`` coefficients, and that is sampled (``bspline``: always).

    **Arguments:** ``fit_result``: the least-squares :class:`naraehon_fit.FitResult`; ``opts``: the posterior
    options; ``fit_options``: the config's ``fit:`` for the refit (default: the problem's wavelength grid);
    ``progress``: callback for a line.

    **Returns:** the :class:`PosteriorProblem` (a named tuple: problem, theta0, noise_scale, note, fit).
    """
    problem = fit_result.problem
    model = problem.param.model
    switch = opts.parametrisation == "bspline" or (
        opts.parametrisation == "auto" and opts.sampler == "emcee" and problem.param.size > opts.max_emcee_dim
    )
    note = "the least-squares fit's parametrisation"
    if switch and not (model.spectral_basis == "bspline" and model.n_basis == opts.n_basis):
        say = progress or (lambda m: None)
        new_model = model.model_copy(update={"spectral_basis": "bspline", "n_basis": opts.n_basis})
        fit_opts = fit_options or _fit_options_of(problem)
        say(
            f"posterior: {problem.param.size} parameters are too many for emcee; refitting with a B-spline basis "
            f"of {opts.n_basis} coefficients"
        )
        fit_result = fit_pigment(list(problem.measurements), new_model, fit_opts)
        problem = fit_result.problem
        note = (
            f"B-spline spectral basis with {opts.n_basis} coefficients (refitted by least squares; the fit's own "
            f"parametrisation had too many dimensions for emcee)"
        )
    noise = 1.0 if problem.weighted else float(fit_result.residual_scale)
    return PosteriorProblem(problem, np.asarray(fit_result.theta, dtype=np.float64), noise, note, fit_result)


def sample_posterior(
    fit_result,
    opts: PosteriorOptions | None = None,
    *,
    out_dir: str | os.PathLike | None = None,
    resume: bool = False,
    progress: Callable[[str], None] | None = None,
    fit_options: FitOptions | None = None,
) -> PosteriorResult:
    """Sample the posterior of a least-squares fit and summarise it (the ``fit-pigment`` posterior step).

    **Arguments:**

    - ``fit_result``: the least-squares :class:`naraehon_fit.FitResult`.
    - ``opts``: the ``posterior:`` options (default: :class:`PosteriorOptions`'s).
    - ``out_dir``: where the emcee chain is stored, ``out_dir/posterior_chain.h5`` (emcee's HDF5 layout; None:
      in memory only).
    - ``resume``: continue the chain stored there.
    - ``progress``: callback for progress lines.
    - ``fit_options``: the config's ``fit:``, used for a B-spline refit under ``parametrisation: auto``.

    **Returns:** the :class:`~naraehon_fit.posterior.summary.PosteriorResult` (its ``fit``: the least-squares
    result of the problem sampled).
    """
    opts = opts or PosteriorOptions()
    problem, theta0, noise, note, used = posterior_problem(fit_result, opts, fit_options=fit_options, progress=progress)
    lp = make_log_posterior(problem, build_prior(problem.param, opts.priors), noise)
    # The sampler's module is imported when it runs: emcee and blackjax each take a large part of a second to
    # import, and `import naraehon_fit` stays free of them (tests/outputs/test_api.py::test_import_stays_light).
    if opts.sampler == "emcee":
        from naraehon_fit.posterior.emcee import run_emcee

        path = None if out_dir is None else pathlib.Path(out_dir) / CHAIN_FILE
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
        chain = run_emcee(lp, theta0, opts, chain_path=path, resume=resume, progress=progress)
    else:
        from naraehon_fit.posterior.nuts import run_nuts

        chain = run_nuts(lp, theta0, opts, progress=progress)
    res = summarise(lp, chain, opts)
    res.parametrisation["note"] = note
    return dataclasses.replace(res, fit=used)
