"""``fit-pigment --config X.yaml``: fit one shared parameter set to a pigment's grain series, write fit.json.

The steps: read the config and its measurements (:func:`_read_inputs`), fit, compare the grain laws, sample the
posterior and write the files (:func:`_fit_and_write`), print the summary (:func:`_print_summary`). Exit status
0, 1 (the fit failed), 2 (usage or input error) or 3 (the posterior did not converge); see
:mod:`naraehon_fit.cli.main`.
"""

from __future__ import annotations

import argparse
import pathlib
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.status import Status

from naraehon_fit.cli.messages import print_error
from naraehon_fit.cli.summary import posterior_lines, posterior_verdict, summary_tables
from naraehon_fit.config import Config, load_config
from naraehon_fit.errors import FitFailed, FitWarning, InputError
from naraehon_fit.fit import (
    CrossValidation,
    FitOptions,
    FitResult,
    ModelChoice,
    ModelOptions,
    choose_model,
    compare_laws,
    compare_models,
    cross_validate,
    fit_pigment,
)
from naraehon_fit.fit.crossval import fold_plan
from naraehon_fit.outputs import delta_e2000
from naraehon_fit.outputs.save import law_row, write_fit
from naraehon_fit.physics.grains import grain_size_um
from naraehon_fit.posterior import PosteriorResult, sample_posterior
from naraehon_fit.spectra.measurement import Measurement
from naraehon_fit.startup import helper
from naraehon_fit.startup.jax_cache import enable_compilation_cache

__all__ = ["main"]

PROG = "fit-pigment"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Fit one shared parameter set to a pigment's grain series (see also: fit-pigment predict -h).",
    )
    p.add_argument("--config", required=True, help="the pigment's YAML config")
    p.add_argument("--out", help="output folder (default: the config's output)")
    p.add_argument("--data-root", help="folder the measurement files are relative to (or $NARAEHON_DATA)")
    p.add_argument("--no-posterior", action="store_true", help="least squares only, no posterior sampling")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the posterior chain stored in the output directory (posterior_chain.h5)",
    )
    p.add_argument(
        "--compare-laws",
        action="store_true",
        help="fit every grain law under each eta model (scalar, cauchy) too, ranked by cross-validated ΔE2000",
    )
    p.add_argument(
        "--cross-validate",
        action="store_true",
        help="leave each grain fraction out in turn (k-fold beyond 8), predict it from the others (cv.png)",
    )
    p.add_argument("--seed", type=int, help="seed of the extra starts (and of the sampler)")
    p.add_argument("--quiet", action="store_true", help="no progress and no summary table (errors are printed)")
    return p


class _Inputs(NamedTuple):
    config: Config
    fit_options: FitOptions
    out_dir: pathlib.Path
    measurements: list[Measurement]


class _Outcome(NamedTuple):
    result: FitResult
    delta_e: np.ndarray
    comparison: list[dict[str, Any]] | None
    posterior: PosteriorResult | None
    written: list[Any]
    cv: CrossValidation | None = None
    choice: ModelChoice | None = None


def main(argv: Sequence[str], *, t_start: float) -> int:
    """Run a fit with the command line ``argv``; returns the exit status.

    **Arguments:** ``argv`` (the arguments after ``fit-pigment``), ``t_start`` (when the process started,
    ``time.perf_counter``, for fit.json's ``process_s``)."""
    args = _parser().parse_args(argv)
    progress = Console(stderr=True, quiet=args.quiet)
    cache = enable_compilation_cache()
    t0 = time.perf_counter()
    try:
        inputs = _read_inputs(args, progress)
    except (OSError, ValueError) as e:  # InputError included; an unreadable file too
        print_error(PROG, "input error", e)
        return 2
    timings: dict[str, Any] = {"read_s": time.perf_counter() - t0}
    try:
        with progress.status("fitting") as status:
            outcome = _fit_and_write(args, inputs, status, timings, cache, t_start)
    except InputError as e:
        print_error(PROG, "input error", e)
        return 2
    except FitFailed as e:
        print_error(PROG, "the fit failed", f"{e}\nnothing was written.")
        return 1
    _print_summary(Console(quiet=args.quiet), outcome, t_start)
    post = outcome.posterior
    if post is not None and not post.converged:
        multiple = inputs.config.posterior.convergence.min_tau_multiple
        print_error(PROG, "the posterior did not converge", f"{post.chain.reason}\n{posterior_verdict(post, multiple)}")
        return 3
    return 0


def _read_inputs(args: argparse.Namespace, progress: Console) -> _Inputs:
    """The config (with ``--seed`` applied to the fit's options), the output folder and the measurements."""
    cfg = load_config(args.config, data_root=args.data_root)
    fit_options = cfg.fit
    if args.seed is not None:
        fit_options = fit_options.model_copy(update={"seed": int(args.seed)})
    out_dir = pathlib.Path(args.out) if args.out else cfg.output_dir
    with progress.status("reading measurements"):
        measurements = cfg.load_measurements(include_held_out=False)
    return _Inputs(cfg, fit_options, out_dir, measurements)


def _fit_and_write(
    args: argparse.Namespace,
    inputs: _Inputs,
    status: Status,
    timings: dict[str, Any],
    cache: str | None,
    t_start: float,
) -> _Outcome:
    """Fit, compare the laws (``--compare-laws``), sample the posterior (unless ``--no-posterior`` or the config
    turns it off) and write fit.json, fit.png and the posterior's files; ``timings`` receives the stages'."""
    with warnings.catch_warnings():
        # the fit's warnings (a parameter at a bound, ...) are in result.warnings: the summary prints them once
        warnings.simplefilter("ignore", FitWarning)
        return _fit_and_write_all(args, inputs, status, timings, cache, t_start)


def _fit_and_write_all(
    args: argparse.Namespace,
    inputs: _Inputs,
    status: Status,
    timings: dict[str, Any],
    cache: str | None,
    t_start: float,
) -> _Outcome:
    cfg, fit_options = inputs.config, inputs.fit_options

    def progress(msg: str) -> None:
        status.update(msg)

    sizes = [grain_size_um(m.grain, m.grain_size_um) for m in inputs.measurements]
    if args.cross_validate:
        fold_plan(sizes)  # too few fractions is an input error before any fit
    choice, model = _model_choice(inputs, progress, timings)
    t1 = time.perf_counter()
    result = fit_pigment(inputs.measurements, model, fit_options, progress=progress)
    timings["fit_s"] = time.perf_counter() - t1
    comparison = None
    if args.compare_laws:
        comparison = _comparison(inputs, model, choice, progress, timings)
    cv = None
    if args.cross_validate:
        t4 = time.perf_counter()
        cv = cross_validate(inputs.measurements, model, fit_options, reference=result, progress=progress)
        timings["cross_validation_s"] = time.perf_counter() - t4
    status.update("colour differences and plot")
    t2 = time.perf_counter()
    de = delta_e2000(result.wavelength_nm, result.model_spectra, result.problem.y)
    post = None
    if not args.no_posterior and cfg.posterior.enabled:
        post = _sample_posterior(args, inputs, result, status, progress, timings)
    written = write_fit(
        result,
        inputs.out_dir,
        posterior=post,
        comparison=comparison,
        config_path=str(cfg.path) if cfg.path else None,
        config_sha256=cfg.sha256,
        delta_e=de,
        cross_validation=cv,
        model_choice=choice,
        timings={
            **timings,
            "compilation_cache": cache,
            "colour_helper": _helper_status(),
            "process_s": time.perf_counter() - t_start,
        },
    )
    timings["report_s"] = time.perf_counter() - t2
    return _Outcome(result, de, comparison, post, written, cv, choice)


def _model_choice(
    inputs: _Inputs, progress: Callable[[str], None], timings: dict[str, Any]
) -> tuple[ModelChoice | None, ModelOptions]:
    """The config's model, or (without a ``model:`` block) the automatic choice and its model."""
    if inputs.config.model_given:
        return None, inputs.config.model
    t0 = time.perf_counter()
    progress("no model: block: choosing the grain law and eta model by cross-validation")
    choice = choose_model(inputs.measurements, inputs.fit_options, progress=progress)
    timings["model_choice_s"] = time.perf_counter() - t0
    return choice, choice.model


def _comparison(
    inputs: _Inputs,
    model: ModelOptions,
    choice: ModelChoice | None,
    progress: Callable[[str], None],
    timings: dict[str, Any],
) -> list[dict[str, Any]]:
    """fit.json's ``law_comparison`` rows, best (lowest cross-validated ΔE2000) first: the automatic choice's
    candidates where it ran (on its selection grid), else every law x eta model on the config's other options."""
    if choice is not None:
        return choice.to_json()["candidates"]
    t0 = time.perf_counter()
    progress("comparing grain laws and eta models")
    if len({grain_size_um(m.grain, m.grain_size_um) for m in inputs.measurements}) >= 3:  # else nothing to leave out
        scores = compare_models(inputs.measurements, model, inputs.fit_options, progress=progress)
        rows = [s.to_json() for s in scores]
    else:  # fewer than 3 fractions: nothing to leave out and predict; ranked by BIC alone
        laws = compare_laws(inputs.measurements, model, inputs.fit_options, progress=progress)
        rows = [law_row(law, r) for law, r in laws]
    timings["compare_laws_s"] = time.perf_counter() - t0
    return rows


def _sample_posterior(
    args: argparse.Namespace,
    inputs: _Inputs,
    result: FitResult,
    status: Status,
    progress: Callable[[str], None],
    timings: dict[str, Any],
) -> PosteriorResult:
    """The posterior of the config's ``posterior`` options (``--seed`` applied; ``--resume`` continues)."""
    t3 = time.perf_counter()
    popts = inputs.config.posterior
    if args.seed is not None:
        popts = popts.model_copy(update={"seed": int(args.seed)})
    status.update(f"sampling the posterior ({popts.sampler})")
    post = sample_posterior(
        result, popts, out_dir=inputs.out_dir, resume=args.resume, progress=progress, fit_options=inputs.fit_options
    )
    timings["posterior_s"] = time.perf_counter() - t3
    return post


def _helper_status() -> dict | str:
    st = helper.status()
    return "none (colour work done in this process)" if st is None else st


def _print_summary(out: Console, outcome: _Outcome, t_start: float) -> None:
    """The summary tables, the parameters at a bound, undetermined or poorly determined, the posterior's
    summary and the files written (nothing with ``--quiet``)."""
    result = outcome.result
    for tbl in summary_tables(result, outcome.delta_e, outcome.comparison, outcome.cv, outcome.choice):
        out.print(tbl)
    for line in result.warnings:
        out.print("[yellow]warning:[/] " + escape(line))
    pinned = result.at_bounds()
    if pinned:
        out.print("[yellow]at a bound of its range (the data push it there; no 1σ):[/] " + "; ".join(pinned))
    und = result.undetermined()
    if und:
        out.print("[yellow]not determined by the data:[/] " + "; ".join(und))
    poor = result.poorly_determined()
    if poor:
        out.print("[yellow]poorly determined (1σ > 50%):[/] " + "; ".join(poor))
    if outcome.posterior is not None:
        for line in posterior_lines(outcome.posterior):
            out.print(line, highlight=False, markup=False)
    out.print(f"wrote {', '.join(str(p) for p in outcome.written)} in {time.perf_counter() - t_start:.2f} s")
