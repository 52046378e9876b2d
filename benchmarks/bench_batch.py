"""Many fits at once (issue 19 §3): N independent series of one structure, fitted one after another with
``fit_pigment`` against one program of ``fit_many`` (a loop inside the program, and vmapped), in one process.

    python -m benchmarks.bench_batch [--runs 3] [--sizes 1,8,64]
    python -m benchmarks.bench_batch --smoke        # N = 1, 2 on a tiny grid (the test suite runs this)

Data: SYNTHETIC. The shipped gunjo example (``configs/gunjo.yaml``: 8 grains of synthetic artificial gunjo, 31
wavelengths, its own options: global search, two solvers, three starts), with N independent noise realisations
added to its spectra at the config's per-point std (numpy seed 0). Every program is compiled first (one untimed
call per N and way); then each way is timed ``--runs`` times, the three ways in turn within each run, so that
they share the machine's state. Reported: the median (min-max) wall time of the whole call, per series, the
fits per second, and the batch's time over the loop's (the issue's target: <= 1/4 at N = 64). The vmapped way runs
only up to N = ``--vmap-max`` (default 8; at 64 its first call alone takes many minutes here).
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import statistics
import sys
import time
import warnings

import numpy as np

try:
    from ._timing import load
except ImportError:  # run as a script
    sys.path.insert(0, __file__.rsplit("/", 1)[0])
    from _timing import load

REPO = pathlib.Path(__file__).resolve().parents[1]
WAYS = ("loop of fit_pigment", "fit_many, map", "fit_many, vmap")


def series(n: int, smoke: bool):
    """N noisy copies of the gunjo example's measurements (SYNTHETIC), its model and fit options."""
    from naraehon_fit.config import load_config

    cfg = load_config(REPO / "configs" / "gunjo.yaml")
    ms = cfg.load_measurements()
    fit = cfg.fit
    if smoke:
        ms = ms[:3]
        fit = fit.model_copy(update={"wavelength_nm": fit.wavelength_nm.model_copy(update={"step": 20.0})})
    rng = np.random.default_rng(0)
    out = [
        [dataclasses.replace(m, values=m.values + m.std * rng.standard_normal(m.values.shape)) for m in ms]
        for _ in range(n)
    ]
    return out, cfg.model, fit


def _way(name: str):
    from naraehon_fit.fit import fit_many, fit_pigment

    if name == WAYS[0]:
        return lambda ss, model, fit: [fit_pigment(s, model, fit) for s in ss]
    mode = "map" if name == WAYS[1] else "vmap"
    return lambda ss, model, fit: fit_many(ss, model, fit, mode=mode)


def one_size(n: int, runs: int, smoke: bool, vmap_max: int) -> dict:
    ss, model, fit = series(n, smoke)
    ways = {w: _way(w) for w in WAYS if w != WAYS[2] or n <= vmap_max}
    costs = {}
    for w, f in ways.items():  # compile (and check that every way fits every series)
        results = f(ss, model, fit)
        costs[w] = [getattr(r, "cost", float("nan")) for r in results]
    times: dict[str, list[float]] = {w: [] for w in ways}
    for _ in range(runs):
        for w, f in ways.items():
            t = time.perf_counter()
            f(ss, model, fit)
            times[w].append(time.perf_counter() - t)
    agree = {w: max(abs(a - b) / abs(b) for a, b in zip(costs[w], costs[WAYS[0]], strict=True)) for w in list(ways)[1:]}
    return {"n": n, "times": times, "agree": agree}


def _fmt(ts: list[float], n: int) -> str:
    return f"{statistics.median(ts):.2f} ({min(ts):.2f}-{max(ts):.2f}) | {statistics.median(ts) / n:.3f} | {n / statistics.median(ts):.1f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--sizes", default="1,8,64")
    ap.add_argument(
        "--vmap-max", type=int, default=8, help="largest N also run vmapped (default 8: at 64 it takes minutes)"
    )
    ap.add_argument("--smoke", action="store_true")
    a = ap.parse_args(argv)
    sizes = (1, 2) if a.smoke else tuple(int(s) for s in a.sizes.split(","))
    runs = 1 if a.smoke else a.runs
    warnings.simplefilter("ignore")
    before = load()
    rows = [one_size(n, runs, a.smoke, a.vmap_max) for n in sizes]
    print(f"Load average before {before}, after {load()}; {runs} timed runs per figure.\n")
    print("| N | way | wall s, median (min-max) | s per fit | fits per s | / loop |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        base = statistics.median(r["times"][WAYS[0]])
        for w in r["times"]:
            ratio = statistics.median(r["times"][w]) / base
            print(f"| {r['n']} | {w} | {_fmt(r['times'][w], r['n'])} | {ratio:.2f} |")
    print()
    for w in WAYS[1:]:
        worst = max(r["agree"].get(w, 0.0) for r in rows)
        print(f"Largest relative difference of a fit's cost under {w} from its own fit's: {worst:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
