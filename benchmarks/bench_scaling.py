"""Scaling of the fit (issue 7, section 2, item 6): fit time against the number of spectra (1 to 64) and of
wavelengths (31 to 401), with the growth exponent fitted and stated.

    python -m benchmarks.bench_scaling [--runs 5] [--cold-runs 5]
    python -m benchmarks.bench_scaling --smoke      # tiny sweep (the test suite runs this)

Data: SYNTHETIC, noise-free spectra of the artificial-gunjo truth of ``naraehon_fit.spectra.synth`` through
:func:`predict_spectrum` under the ``paper`` grain law, geometry 45/0 deg with a 0.5 mm spot, std 0.002 given;
grain sizes cycle through Table 1 (100 ... 5 µm), so that N spectra are N grains (repeating after 8). The fit is
:func:`naraehon_fit.fit_pigment`'s own program (law ``paper``, default options, grid 400-700 nm).

Per point: *warm* = the compiled solve (data-driven start, Levenberg--Marquardt to convergence, residuals and
Jacobian at the solution), median (min-max) of ``--runs`` runs; *cold* = a fresh ``jax.jit`` of the same program,
traced, compiled and run, median of ``--cold-runs``. The exponent b of t ~ x^b is a least-squares line through
log t against log x (x = spectra or wavelengths), over the points with x >= 2.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

try:
    from ._timing import load, measure
except ImportError:  # run as a script
    sys.path.insert(0, __file__.rsplit("/", 1)[0])
    from _timing import load, measure

SIZES_UM = (100.0, 70.0, 50.0, 30.0, 15.0, 10.0, 7.0, 5.0)


def series(n_spectra: int, n_wl: int):
    import naraehon_fit as nf
    from naraehon_fit.physics.pigment import predict_spectrum
    from naraehon_fit.spectra.synth import truth_parameters

    wl = np.linspace(400.0, 700.0, n_wl)
    p = truth_parameters("gunjo-artificial", wl)
    geom = nf.Geometry(45.0, 0.0, 180.0, 0.5)
    out = []
    cache = {}
    for i in range(n_spectra):
        d = SIZES_UM[i % len(SIZES_UM)]
        if d not in cache:
            cache[d] = np.asarray(predict_spectrum(p, geom, d, "paper"), np.float64)
        out.append(
            nf.Measurement(
                wavelength_nm=wl,
                values=cache[d],
                std=np.full(n_wl, 0.002),
                geometry=geom,
                grain_size_um=d,
                sample={"synthetic": True},
            )
        )
    return out


def one_point(n_spectra: int, n_wl: int, runs: int, cold_runs: int) -> dict:
    from naraehon_fit.fit import prepare
    from naraehon_fit.fit.options import FitOptions, ModelOptions
    from naraehon_fit.fit.solve import make_solve

    ms = series(n_spectra, n_wl)
    fit = FitOptions(wavelength_nm={"start": 400.0, "stop": 700.0, "step": 300.0 / (n_wl - 1)})
    model = ModelOptions(grain_law="paper")
    problem = prepare(ms, model, fit)
    assert problem.wavelength_nm.size == n_wl, problem.wavelength_nm.size
    n = problem.param.size
    args = (jnp.asarray(problem.y), jnp.asarray(problem.weight), jnp.zeros((1, n)), jnp.zeros((0, n)))
    cold = []
    solve = None
    for _ in range(max(1, cold_runs)):
        solve = make_solve(problem, fit)  # a new jit: traced and compiled again
        t = time.perf_counter()
        out = jax.block_until_ready(solve(*args))
        cold.append(time.perf_counter() - t)
    warm = measure(lambda: solve(*args), runs, warmup=0)
    ok = bool(np.asarray(out["succeeded"])[0])
    return {
        "spectra": n_spectra,
        "wavelengths": n_wl,
        "params": problem.param.size,
        "steps": int(np.asarray(out["steps"])[0]),
        "converged": ok,
        "warm": warm,
        "cold": (statistics.median(cold), min(cold), max(cold), len(cold)),
    }


def exponent(xs, ts) -> float:
    x = np.log(np.asarray(xs, float))
    y = np.log(np.asarray(ts, float))
    keep = np.asarray(xs) >= 2
    if keep.sum() < 2:
        return math.nan
    return float(np.polyfit(x[keep], y[keep], 1)[0])


def table(rows, key) -> list[str]:
    out = [
        (
            f"| {key} | parameters | LM steps | converged | warm ms, median (min-max) | ms per step | "
            "cold s (trace+compile+run), median (min-max) |"
        ),
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        w = r["warm"]
        c = r["cold"]
        out.append(
            f"| {r[key]} | {r['params']} | {r['steps']} | {'yes' if r['converged'] else 'NO'} | {w.fmt('ms')} | "
            f"{w.median * 1e3 / max(r['steps'], 1):.3g} | {c[0]:.3g} ({c[1]:.3g}-{c[2]:.3g}), {c[3]} runs |"
        )
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.bench_scaling", description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="warm runs per point")
    ap.add_argument("--cold-runs", type=int, default=None, help="cold (recompiled) runs per point (default --runs)")
    ap.add_argument("--spectra", default="1,2,4,8,16,32,64")
    ap.add_argument("--wavelengths", default="31,61,101,201,401")
    ap.add_argument("--fixed-spectra", type=int, default=8, help="spectra of the wavelength sweep")
    ap.add_argument("--fixed-wavelengths", type=int, default=31, help="wavelengths of the spectra sweep")
    ap.add_argument("--smoke", action="store_true", help="tiny sweep, 2 runs (checks that it works)")
    a = ap.parse_args(argv)
    import naraehon_fit  # noqa: F401  (float64)

    if a.smoke:
        a.runs, a.cold_runs, a.spectra, a.wavelengths, a.fixed_spectra, a.fixed_wavelengths = 2, 1, "1,2", "4,7", 2, 4
    cold_runs = a.runs if a.cold_runs is None else a.cold_runs
    ns = [int(x) for x in a.spectra.split(",")]
    nw = [int(x) for x in a.wavelengths.split(",")]
    print(
        f"Load average {load()} at the start. SYNTHETIC noise-free data, law 'paper', {a.runs} warm runs and "
        f"{cold_runs} cold runs per point."
    )
    done: dict[tuple[int, int], dict] = {}  # the point the two sweeps share is measured once

    def point(n, w):
        if (n, w) not in done:
            done[(n, w)] = one_point(n, w, a.runs, cold_runs)
        return done[(n, w)]

    rows_n = [point(n, a.fixed_wavelengths) for n in ns]
    rows_w = [point(a.fixed_spectra, w) for w in nw]
    print()
    print(f"**Number of spectra** ({a.fixed_wavelengths} wavelengths):")
    print()
    print("\n".join(table(rows_n, "spectra")))
    print()
    print(f"**Number of wavelengths** ({a.fixed_spectra} spectra):")
    print()
    print("\n".join(table(rows_w, "wavelengths")))
    print()
    for label, rows, key in (("spectra", rows_n, "spectra"), ("wavelengths", rows_w, "wavelengths")):
        xs = [r[key] for r in rows]
        bw = exponent(xs, [r["warm"].median for r in rows])
        bs = exponent(xs, [r["warm"].median / max(r["steps"], 1) for r in rows])
        bc = exponent(xs, [r["cold"][0] for r in rows])
        print(
            f"- growth with the number of {label}: warm fit time ~ {label}^{bw:.2f}, time per LM step ~ "
            f"{label}^{bs:.2f}, cold (compilation included) ~ {label}^{bc:.2f}"
        )
    print()
    print(f"Load average {load()} at the end.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
