"""The recovery battery (issue 18 §2): fits of known truths drawn from a documented box, with default settings.

    python -m benchmarks.recovery [--n 200] [--truths-per-shape 5] [--quick] [--out DIR] [--workers 1]

Each truth (:mod:`benchmarks.recovery_box`: the box, the geometries, the grain series) is generated noise-free
and with 0.3 % relative Gaussian noise by :func:`naraehon_fit.physics.pigment.predict_spectrum`, and each copy
is fitted by :func:`naraehon_fit.fit.fit_pigment` with ``ModelOptions(grain_law, d_ref_um)`` and
``FitOptions(wavelength_nm)`` only: nothing is tuned per case. The metrics and the causes of the misses are
those of :mod:`benchmarks.recovery_metrics`.

Speed: truths come in *shapes* (law, geometries, grain sizes, d_ref, grid) of ``--truths-per-shape`` truths
each, so that the 2 x truths-per-shape fits of a shape share one traced and compiled solve program (the
traced-program cache and JAX's persistent compilation cache, turned on here in a fresh folder unless
``--cache-dir`` names one: the time measured is that of a cold cache). ``--workers 2`` fits shapes in two
processes.

Written: ``DIR/recovery.json`` (every case: truth, fit, metrics, status, cause, time), ``DIR/recovery.png``
(relative RMS, chi^2/dof and pulls), a summary table (rich, on standard error) and, on standard output, the
Markdown section that ``make bench`` puts under "## recovery" in BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import multiprocessing
import os
import pathlib
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from benchmarks import recovery_box as box, recovery_metrics as rm
from benchmarks.recovery_report import console_table, markdown, plot, summarise
from naraehon_fit.errors import FitFailed
from naraehon_fit.fit import fit_pigment

__all__ = ["main", "run_case", "run_shape"]

REPO = pathlib.Path(__file__).resolve().parents[1]


def _truth_json(case: box.Case) -> dict[str, Any]:
    return {**case.truth.numbers, "law": case.truth.shape.law}


def _fit(case: box.Case, ms):
    """(result or None, error kind or None, message, the warnings the fit issued)."""
    shape = case.truth.shape
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result, error, message = fit_pigment(ms, shape.model_options(), shape.fit_options()), None, ""
        except FitFailed as e:
            result, error, message = None, "FitFailed", f"{e} (status {getattr(e, 'status', '')})"
        except Exception as e:  # noqa: BLE001 - any other error is recorded as the case's outcome, not raised
            result, error, message = None, type(e).__name__, str(e)
    return result, error, message, [f"{w.category.__name__}: {w.message}" for w in caught]


def _truth_side(case: box.Case, ms, result, truth_q) -> tuple[float | None, float | None]:
    """(the projected truth's cost, its largest relative RMS against the data), None where it cannot be had."""
    shape = case.truth.shape
    try:
        problem = result.problem if result is not None else rm.prepared(ms, shape.model_options(), shape.fit_options())
        cost, pred = rm.truth_cost(problem, truth_q)
        return cost, float(np.max(rm.relative_rms(pred, problem.y)))
    except Exception:  # noqa: BLE001 - a parametrisation this harness does not know: no truth cost
        return None, None


def run_case(case: box.Case, clean=None) -> dict[str, Any]:
    """Fit one case and measure it against its truth (a JSON-ready row)."""
    shape = case.truth.shape
    clean = box.spectra(case.truth) if clean is None else clean
    ms = box.measurements(case, clean)
    truth_q = box.truth_quantities(case.truth)
    t0 = time.perf_counter()
    result, error, message, caught = _fit(case, ms)
    seconds = time.perf_counter() - t0
    cost_truth, truth_rms = _truth_side(case, ms, result, truth_q)
    row: dict[str, Any] = {
        "case": case.name,
        "shape": shape.index,
        "law": shape.law,
        "geometry_kind": shape.geometry_kind,
        "n_sizes": len(shape.sizes_um),
        "noisy": case.noisy,
        "truth": _truth_json(case),
        "time_s": seconds,
        "error": error,
        "message": message,
        "warnings": caught,
        "cost_truth": cost_truth,
        "truth_rel_rms": truth_rms,
    }
    if result is not None:
        y_clean = np.stack([y for _, _, y in clean])
        row.update(rm.fit_metrics(result, y_clean, truth_q, cost_truth if cost_truth is not None else float("nan")))
        row["cost_truth"] = cost_truth
    row["miss"] = result is None or rm.missed(row, case.noisy)
    row["false_converged"] = result is not None and not case.noisy and max(row["rel_rms"]) > rm.RMS_CONVERGED_MAX
    row["cause"] = _cause(row, case.noisy) if row["miss"] else None
    return row


def _cause(row: dict[str, Any], noisy: bool) -> str:
    if row["error"] is not None and row["error"] != "FitFailed":
        return f"error ({row['error']})"
    return rm.classify(
        noisy=noisy,
        failed=row["error"] == "FitFailed",
        cost_fit=row.get("cost", float("nan")),
        cost_truth=row["cost_truth"],
        at_bounds=row.get("at_bounds", []),
        rank=row.get("rank", 0),
        n_parameters=row.get("n_parameters", 0),
        truth_rms=row["truth_rel_rms"],
    )


def run_shape(
    shape: box.Shape, n_truths: int, seed: int, on_case: Callable[[dict[str, Any]], None] | None = None
) -> list[dict[str, Any]]:
    """Every case of one shape: ``n_truths`` truths, each noise-free then noisy (one compiled program)."""
    rows = []
    for t in range(n_truths):
        truth = box.draw_truth(shape, t, seed)
        clean = box.spectra(truth)
        for noisy in (False, True):
            row = run_case(box.Case(truth, noisy), clean)
            row["shape_json"] = shape.to_json() if t == 0 and not noisy else None
            rows.append(row)
            if on_case is not None:
                on_case(row)
    return rows


def _enable_cache(cache_dir: str) -> None:
    os.environ["NARAEHON_FIT_CACHE_DIR"] = cache_dir
    from naraehon_fit.startup.jax_cache import enable_compilation_cache

    enable_compilation_cache()


def _disable_cache() -> None:
    """Turn JAX's persistent compilation cache off again (its temporary folder is about to go)."""
    import jax

    jax.config.update("jax_compilation_cache_dir", None)


def _worker(shape: box.Shape, n_truths: int, seed: int, cache_dir: str) -> list[dict[str, Any]]:
    _enable_cache(cache_dir)
    return run_shape(shape, n_truths, seed)


def _plan(n: int, per_shape: int, seed: int, step_nm: float) -> list[tuple[box.Shape, int]]:
    """(shape, its number of truths) for ``n`` truths in shapes of ``per_shape``."""
    n_shapes = -(-n // per_shape)
    shapes = box.draw_shapes(n_shapes, seed, step_nm)
    return [(s, min(per_shape, n - i * per_shape)) for i, s in enumerate(shapes)]


def run_battery(
    plan, seed: int, workers: int, cache_dir: str, partial: pathlib.Path | None = None
) -> list[dict[str, Any]]:
    """Every case of the plan, with a rich progress bar on standard error; each row is also appended to
    ``partial`` (JSON lines) as it comes, so that an interrupted battery keeps what it measured."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    total = 2 * sum(k for _, k in plan)
    cols = (
        TextColumn("recovery"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("{task.fields[last]}"),
    )
    rows: list[dict[str, Any]] = []
    with Progress(*cols, console=Console(stderr=True), transient=False) as bar:
        task = bar.add_task("fits", total=total, last="")

        def done(row: dict[str, Any]) -> None:
            miss = f"MISS ({row['cause']})" if row["miss"] else "ok"
            bar.update(task, advance=1, last=f"{row['case']} {row['law']} {row['geometry_kind']}: {miss}")
            if partial is not None:
                with partial.open("a") as f:
                    f.write(json.dumps(row) + "\n")

        if workers <= 1:
            _enable_cache(cache_dir)
            for shape, k in plan:
                rows += run_shape(shape, k, seed, done)
            return rows
        ctx = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = [pool.submit(_worker, shape, k, seed, cache_dir) for shape, k in plan]
            for fut in cf.as_completed(futures):
                for row in fut.result():
                    rows.append(row)
                    done(row)
    return sorted(rows, key=lambda r: r["case"])


def _write_json(path: pathlib.Path, payload: dict[str, Any]) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(payload, indent=1, allow_nan=True) + "\n")
    os.replace(tmp, path)


def _report(rows: list[dict[str, Any]], wall: float, out: pathlib.Path, settings: dict[str, Any]) -> None:
    """recovery.json, recovery.png, the rich table (standard error) and the Markdown section (standard output)."""
    summary = summarise(rows, wall, settings)
    _write_json(out / "recovery.json", {"summary": summary, "box": box.BOX, "cases": rows})
    png = plot(rows, out / "recovery.png")
    console_table(summary)
    shown = out.resolve().relative_to(REPO) if out.resolve().is_relative_to(REPO) else out
    print(markdown(summary, rows, shown, None if png is None else shown / png.name))


def _summarise_only(partial: pathlib.Path, out: pathlib.Path, a: argparse.Namespace) -> int:
    """The report of the rows already in ``partial`` (an interrupted battery): wall time = the sum of fit times."""
    rows = sorted(
        (json.loads(line) for line in partial.read_text().splitlines() if line.strip()), key=lambda r: r["case"]
    )
    out.mkdir(parents=True, exist_ok=True)
    settings = {k: getattr(a, k) for k in ("n", "truths_per_shape", "seed", "step", "workers", "quick")}
    settings["n"] = len({r["case"][:-1] for r in rows})
    steps = [r["shape_json"]["step_nm"] for r in rows if r.get("shape_json")]
    settings["step"] = steps[0] if steps else a.step
    settings["partial"] = str(partial)
    _report(rows, float(sum(r["time_s"] for r in rows)), out, settings)
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.recovery", description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="number of truths (default %(default)s)")
    ap.add_argument("--truths-per-shape", type=int, default=5, help="truths sharing one compiled program")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--step", type=float, default=10.0, help="fit grid step, nm (400-700 nm)")
    ap.add_argument("--workers", type=int, default=1, help="processes fitting shapes in parallel")
    ap.add_argument("--cache-dir", default=None, help="JAX compilation cache (default: a fresh temporary one)")
    ap.add_argument("--out", default=str(REPO / "out" / "recovery"), help="folder of recovery.json/.png")
    ap.add_argument("--quick", action="store_true", help="6 truths on a 30 nm grid: proves the pipeline only")
    ap.add_argument("--summarise", default=None, help="no fits: summarise the rows of a (partial) JSON-lines file")
    a = ap.parse_args(argv)
    if a.summarise:
        return _summarise_only(pathlib.Path(a.summarise), pathlib.Path(a.out), a)
    if a.quick:
        a.n, a.truths_per_shape, a.step = 6, 3, 30.0
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    plan = _plan(a.n, a.truths_per_shape, a.seed, a.step)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="recovery-jax-") as tmp:
        partial = out / "recovery.partial.jsonl"
        partial.unlink(missing_ok=True)
        rows = run_battery(plan, a.seed, a.workers, a.cache_dir or tmp, partial)
        _disable_cache()
    wall = time.perf_counter() - t0
    settings = {k: getattr(a, k) for k in ("n", "truths_per_shape", "seed", "step", "workers", "quick")}
    _report(rows, wall, out, settings)
    return 0


if __name__ == "__main__":
    sys.exit(main())
