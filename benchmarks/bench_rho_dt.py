"""Time per point against error for ``naraehon_fit.optics.rho_dt`` (Eq. 3) and its quadrature settings.

Run ``.venv/bin/python -m benchmarks.bench_rho_dt`` (``--smoke`` for a tiny run that only checks the script).
Points: theta uniform in [0, 89.5] deg, m log-uniform in [0.01, 1], eta uniform in [1.05, 3] (seeded).
Timing: ``jax.jit`` compiled before timing; median and min-max of ``--runs`` calls on the whole batch.
Errors (float64): against the independent half-vector reference of ``benchmarks.rho_dt_reference`` on a random
subset of ``--n-ref`` points plus ``--n-grazing`` grazing-angle points and the 40 corners of the domain, and
against the library at a much higher setting on the whole batch. float32: largest difference from the float64
result of the same setting, relative to it.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

import naraehon_fit  # noqa: F401  (enables float64)
from naraehon_fit.optics import rho_dt
from naraehon_fit.optics import _rho_dt as impl

from .rho_dt_reference import rho_dt_reference

SETTINGS = [  # (n_tau, n_phi, n_fill)
    (8, 6, 1),
    (10, 8, 2),
    (12, 8, 2),
    (12, 10, 2),
    (14, 10, 2),
    (16, 10, 2),
    (14, 12, 3),
    (16, 12, 3),
]
HIGH = (28, 20, 8)


def sample(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0.0, 89.5, n)
    m = np.exp(rng.uniform(np.log(0.01), 0.0, n))
    eta = rng.uniform(1.05, 3.0, n)
    return theta, m, eta


def edge_points():
    """The corners of the accuracy domain (and two grazing angles inside it)."""
    pts = [(t, m, e) for t in (0.0, 45.0, 80.0, 88.0, 89.5) for m in (0.01, 0.1, 0.5, 1.0) for e in (1.05, 3.0)]
    return tuple(np.array(pts).T)


def grazing_points(n: int, seed: int = 1):
    """Points near the worst corner (theta close to 89.5 deg) where the quadrature converges slowest."""
    rng = np.random.default_rng(seed)
    theta = 89.5 - np.minimum(rng.exponential(2.0, n), 89.5)
    m = np.exp(rng.uniform(np.log(0.01), 0.0, n))
    eta = rng.uniform(1.05, 3.0, n)
    return theta, m, eta


def _timed(fn, args, runs: int):
    fn(*args).block_until_ready()  # compile
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn(*args).block_until_ready()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times), max(times)


def run(n_points: int, n_ref: int, n_grazing: int, runs: int, settings, high=HIGH, verbose=True):
    theta, m, eta = sample(n_points)
    mu = np.cos(np.radians(theta))
    idx = np.random.default_rng(2).choice(n_points, size=min(n_ref, n_points), replace=False)
    g_theta, g_m, g_eta = grazing_points(n_grazing)
    e_theta, e_m, e_eta = edge_points() if n_grazing > 1 else ((), (), ())
    r_theta = np.concatenate([theta[idx], g_theta, e_theta])
    r_m = np.concatenate([m[idx], g_m, e_m])
    r_eta = np.concatenate([eta[idx], g_eta, e_eta])
    t0 = time.perf_counter()
    ref = rho_dt_reference(r_theta, r_m, r_eta)
    t_ref = time.perf_counter() - t0
    r_mu = np.cos(np.radians(r_theta))
    high_val = np.asarray(rho_dt(mu, m, eta, n_tau=high[0], n_phi=high[1], n_fill=high[2]))
    rows = []
    for n_tau, n_phi, n_fill in settings:
        f = jax.jit(lambda c, mm, e: rho_dt(c, mm, e, n_tau=n_tau, n_phi=n_phi, n_fill=n_fill))
        row = {"n_tau": n_tau, "n_phi": n_phi, "n_fill": n_fill}
        for name, dt in (("f64", np.float64), ("f32", np.float32)):
            args = tuple(jnp.asarray(x, dt) for x in (mu, m, eta))
            med, lo, hi = _timed(f, args, runs)
            row[name] = (med / n_points * 1e6, lo / n_points * 1e6, hi / n_points * 1e6)
            out = np.asarray(f(*args))
            if name == "f64":
                at_ref = np.asarray(f(*(jnp.asarray(x) for x in (r_mu, r_m, r_eta))))
                row["err_ref"] = float(np.max(np.abs(at_ref - ref)))
                row["err_high"] = float(np.max(np.abs(out - high_val)))
                f64 = out
            else:
                row["rel32"] = float(np.max(np.abs(out.astype(np.float64) - f64) / np.abs(f64)))
        row["evals"] = (7 + n_fill) * n_tau * 3 * n_phi
        rows.append(row)
        if verbose:
            print(_fmt(row), flush=True)
    ok = [r for r in rows if max(r["err_ref"], r["err_high"]) <= 1e-8]
    best = min(ok, key=lambda r: r["f64"][0]) if ok else None
    return rows, best, t_ref, len(ref)


HEADER = (
    "| n_tau | n_phi | n_fill | evals/pt | f64 us/pt (min-max) | f32 us/pt (min-max) | max err vs ref | "
    "max err vs high | f32 rel diff |\n|---|---|---|---|---|---|---|---|---|"
)


def _fmt(r):
    f64, f32 = r["f64"], r["f32"]
    return (
        f"| {r['n_tau']} | {r['n_phi']} | {r['n_fill']} | {r['evals']} | {f64[0]:.2f} ({f64[1]:.2f}-{f64[2]:.2f}) | "
        f"{f32[0]:.2f} ({f32[1]:.2f}-{f32[2]:.2f}) | {r['err_ref']:.1e} | {r['err_high']:.1e} | {r['rel32']:.1e} |"
    )


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--smoke", action="store_true", help="tiny run (checks that the benchmark works)")
    p.add_argument("--n", type=int, default=10_000, help="batch size")
    p.add_argument("--n-ref", type=int, default=150, help="random points checked against the reference")
    p.add_argument("--n-grazing", type=int, default=50, help="grazing points added to the reference check")
    p.add_argument("--runs", type=int, default=5)
    a = p.parse_args(argv)
    if a.smoke:
        a.n, a.n_ref, a.n_grazing, a.runs = 64, 2, 1, 5
        settings = [(impl.N_TAU, impl.N_PHI, impl.N_FILL)]
        high = (16, 10, 3)
    else:
        settings, high = SETTINGS, HIGH
    print(f"# rho_dt benchmark: {a.n} points, {a.runs} runs, load {os.getloadavg()}, {platform.processor()}")
    print(f"# jax {jax.__version__}, devices {jax.devices()}; default setting "
          f"(n_tau, n_phi, n_fill) = {(impl.N_TAU, impl.N_PHI, impl.N_FILL)}")
    print(HEADER)
    rows, best, t_ref, n_ref = run(a.n, a.n_ref, a.n_grazing, a.runs, settings, high)
    print(f"# reference: {n_ref} points in {t_ref:.1f} s; high setting {high}; load after {os.getloadavg()}")
    if best is None:
        print("# no setting met 1e-8")
    else:
        print(f"# fastest setting meeting 1e-8 (float64): {(best['n_tau'], best['n_phi'], best['n_fill'])}, "
              f"{best['f64'][0]:.2f} us/pt")
    return rows, best


if __name__ == "__main__":
    main()
