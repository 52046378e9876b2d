"""Many fits of one structure in one compiled program: the solve run over the problems' data (issue 19 §3).

N independent series measured alike (the same geometries, grain sizes and fit grid: N pigments, N swatches of one
pigment, N noise realisations of a synthetic series) share one solve program; they differ only in their data
and weights, which are its arguments (:func:`naraehon_fit.fit.solve.program_parts`). :func:`fit_many` stacks them
and runs :func:`~naraehon_fit.fit.solve.make_solve`'s program over them, a loop inside the program on a CPU and
``vmap`` on an accelerator (:mod:`.batching`, which says why): one program and one dispatch for all N. Each
problem then gets the whole report of :func:`~naraehon_fit.fit.fit_pigment`: its best run, the honesty checks
(usable, no lower cost elsewhere) and the covariance. Each problem's result equals its own fit's to the solver's
tolerance (tests/fit/test_batch.py); what a batch saves against a loop of fits is measured in BENCHMARKS.md
("batched fits").
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from naraehon_fit.errors import FitFailed, FitWarning, InputError
from naraehon_fit.fit.batching import BatchMode, batch_mode, over_problems
from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.fit.pipeline import checked_result
from naraehon_fit.fit.problem import FitProblem, prepare
from naraehon_fit.fit.result import FitResult
from naraehon_fit.fit.solve import SolveOutput, make_solve, program_parts
from naraehon_fit.fit.start import start_offsets
from naraehon_fit.spectra.measurement import Measurement
from naraehon_fit.startup.programs import call_cached

__all__ = ["fit_many", "make_batch_solve"]


def make_batch_solve(problem: FitProblem, fit: FitOptions, mode: BatchMode = "auto") -> Callable:
    """The solve program of ``problem``'s structure over stacked (y, w): (ys, ws, offsets, extra) -> the solve
    program's dict with a leading problem axis (the starts' offsets and extra starts are shared; ``mode``: see
    :mod:`.batching`)."""
    return jax.jit(over_problems(make_solve(problem, fit), 2, mode))


def _same_structure(problems: Sequence[FitProblem], fit: FitOptions) -> list[bytes | str]:
    """The shared program key; InputError naming the first series whose structure differs from the first's."""
    parts = program_parts(problems[0], fit)
    for i, p in enumerate(problems[1:], start=1):
        if program_parts(p, fit) != parts:
            raise InputError(
                f"series {i} is not measured like series 0 (its geometries, grain sizes, measurement count, "
                "weighting or fit grid differ), so it cannot share one program; fit it on its own with fit_pigment",
                key=f"series[{i}]",
            )
    return parts


def _split(out: dict[str, np.ndarray], i: int, cache: str) -> SolveOutput:
    """Problem i's row of the batched outputs, as one solve's :class:`~naraehon_fit.fit.solve.SolveOutput`."""
    row = {k: v[i] for k, v in out.items()}
    return SolveOutput(**{**row, "best": int(row["best"])}, program_cache=cache)


def _stacked_arguments(problems: Sequence[FitProblem], offsets: np.ndarray) -> tuple:
    """The batched program's arguments: the stacked data and weights, the shared offsets, no extra starts."""
    dtype = jnp.result_type(float)
    return (
        jnp.asarray(np.stack([p.y for p in problems]), dtype),
        jnp.asarray(np.stack([p.weight for p in problems]), dtype),
        jnp.asarray(offsets, dtype),
        jnp.zeros((0, problems[0].param.size), dtype),
    )


def fit_many(
    series: Sequence[Sequence[Measurement]],
    model: ModelOptions | None = None,
    fit: FitOptions | None = None,
    *,
    mode: BatchMode = "auto",
    progress: Callable[[str], None] | None = None,
) -> list[FitResult | FitFailed]:
    """Fit N series of one structure at once (module docstring), each as :func:`~naraehon_fit.fit.fit_pigment`
    would, in one compiled program (:mod:`.batching`).

    Arguments:
        series: N grain series, each a list of measurements; every series measured alike (the same geometries
            and grain sizes in the same order, the same weighting), so that they share one program.
        model: the model options of every fit; fit: the fit options (the same starts for each series: the
            data-driven one with ``fit.multistart - 1`` offsets, and the global search's best design points).
        mode: how the problems share the program: ``auto`` (default), ``map`` or ``vmap`` (:mod:`.batching`).
        progress: optional callback receiving a line per stage.

    Returns:
        Per series, its converged :class:`FitResult`, or the :class:`FitFailed` that :func:`fit_pigment` would
        have raised for it (one failed series does not take the others with it). Each result's
        ``timings["solve_s"]`` is the batch's solve time divided by N.

    Raises:
        InputError: no series, a bad series (as for :func:`fit_pigment`) or series of different structures.

    Warns:
        FitWarning: as :func:`fit_pigment`, per series.
    """
    if len(series) == 0:
        raise InputError("fit_many needs at least one series", key="series")
    model, fit = model or ModelOptions(), fit or FitOptions()
    t0 = time.perf_counter()
    problems = [prepare(list(s), model, fit) for s in series]
    resolved = batch_mode(mode)
    parts = ["batched solve", resolved, *_same_structure(problems, fit)]
    offsets = start_offsets(problems[0], fit.multistart, fit.seed)
    prepare_s = (time.perf_counter() - t0) / len(problems)
    args = _stacked_arguments(problems, offsets)
    if progress is not None:
        progress(f"solving {len(problems)} problems of {problems[0].param.size} parameters in one program")
    t1 = time.perf_counter()
    info: dict[str, str] = {}
    out = call_cached(lambda: make_batch_solve(problems[0], fit, resolved), parts, *args, stats=info)
    out = {k: np.asarray(v) for k, v in jax.block_until_ready(out).items()}
    solve_s = (time.perf_counter() - t1) / len(problems)
    results: list[FitResult | FitFailed] = []
    for i, problem in enumerate(problems):
        timings = {"prepare_s": prepare_s, "solve_s": solve_s}
        try:
            result = checked_result(problem, fit, _split(out, i, info["program_cache"]), offsets.shape[0], 0, timings)
        except FitFailed as exc:
            results.append(exc)
            continue
        for message in result.warnings:
            warnings.warn(f"series {i}: {message}", FitWarning, stacklevel=2)
        results.append(result)
    return results
