"""Time per point against error for ``naraehon_fit.optics.rho_dt`` (Eq. 3) and its quadrature settings.

Run ``.venv/bin/python -m benchmarks.bench_rho_dt`` (``--smoke`` for a tiny run that only checks the script).
Points: theta uniform in [0, 89.5] deg, m log-uniform in [0.01, 1], eta uniform in [1.05, 3] (seeded).
Timing: ``jax.jit`` compiled before timing; median and min-max of ``--runs`` calls on the whole batch.
Errors (float64): against the independent half-vector reference of ``benchmarks.rho_dt_reference`` on a random
subset of ``--n-ref`` points plus ``--n-grazing`` grazing-angle points and the 40 corners of the domain, and
against the library at a much higher setting on the whole batch. float32: largest difference from the float64
result of the same setting, relative to it.

The tabulated method (``rho_dt(..., method="table")``, :mod:`naraehon_fit.physics.rho_dt_table`) covers
theta <= 75 deg and eta in [1, 3] only, so every method is also checked on a second sample inside that domain
(theta uniform in [0, 75] deg, same m and eta laws, plus its 32 corners theta in {0, 45, 60, 75} deg x
m in {0.01, 0.1, 0.5, 1} x eta in {1.05, 3}), against the same reference and against the high setting. The table
is timed two ways: with cos(theta) traced (a batch of arbitrary directions: the full 3-D table) and with a
concrete cos(theta) (one measurement direction, the cos axis contracted ahead of time: what a fit does), per
point of (m, eta). The time-against-error front (float64 and float32, table domain) is printed as a table and
drawn to ``benchmarks/rho_dt_pareto.png`` (``--plot PATH``; matplotlib, imported only there).
"""

from __future__ import annotations

import argparse
import importlib
import os
import platform
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

import naraehon_fit  # noqa: F401  (enables float64)
from naraehon_fit.optics import rho_dt, rho_dt_table

from .rho_dt_reference import rho_dt_reference

# The module, not the function: naraehon_fit.physics re-exports the function rho_dt under the module's name.
impl = importlib.import_module("naraehon_fit.physics.rho_dt")

SETTINGS = [  # (n_tau, n_phi, n_fill): the front from 1e-4 to 5e-11 (five settings keep make bench short)
    (8, 6, 1),
    (10, 8, 2),
    (12, 8, 2),
    (14, 10, 2),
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


TABLE_THETA_MAX = 75.0


def table_sample(n: int, seed: int = 4):
    """Points inside the table's domain: theta uniform in [0, 75] deg, m and eta as in :func:`sample`."""
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0.0, TABLE_THETA_MAX, n)
    m = np.exp(rng.uniform(np.log(0.01), 0.0, n))
    eta = rng.uniform(1.05, 3.0, n)
    return theta, m, eta


def table_edge_points():
    pts = [(t, m, e) for t in (0.0, 45.0, 60.0, TABLE_THETA_MAX) for m in (0.01, 0.1, 0.5, 1.0) for e in (1.05, 3.0)]
    return tuple(np.array(pts).T)


def grazing_points(n: int, seed: int = 1):
    """Points near the worst corner (theta close to 89.5 deg) where the quadrature converges slowest."""
    rng = np.random.default_rng(seed)
    theta = 89.5 - np.minimum(rng.exponential(2.0, n), 89.5)
    m = np.exp(rng.uniform(np.log(0.01), 0.0, n))
    eta = rng.uniform(1.05, 3.0, n)
    return theta, m, eta


def _time_dtypes(fn, arrays, runs: int, n_points: int, row: dict) -> np.ndarray:
    """Time ``fn`` on ``arrays`` in float64 and float32 (row["f64"], row["f32"]: µs per point, median, min, max)
    and record the float32 result's largest relative difference from float64 (row["rel32"]); returns the
    float64 result."""
    f64 = None
    for name, dt in (("f64", np.float64), ("f32", np.float32)):
        args = tuple(jnp.asarray(x, dt) for x in arrays)
        med, lo, hi = _timed(fn, args, runs)
        row[name] = (med / n_points * 1e6, lo / n_points * 1e6, hi / n_points * 1e6)
        out = np.asarray(fn(*args), np.float64)
        if f64 is None:
            f64 = out
        else:
            row["rel32"] = float(np.max(np.abs(out - f64) / np.abs(f64)))
    return f64


def _timed(fn, args, runs: int):
    fn(*args).block_until_ready()  # compile
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn(*args).block_until_ready()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times), max(times)


def run(n_points: int, n_ref: int, n_grazing: int, runs: int, settings, high=HIGH, verbose=True, n_table_ref=None):
    """Rows of the front: one per quadrature setting and two for the table (traced cos, concrete cos)."""
    n_table_ref = n_ref if n_table_ref is None else n_table_ref
    theta, m, eta = sample(n_points)
    mu = np.cos(np.radians(theta))
    idx = np.random.default_rng(2).choice(n_points, size=min(n_ref, n_points), replace=False)
    g_theta, g_m, g_eta = grazing_points(n_grazing)
    e_theta, e_m, e_eta = edge_points() if n_grazing > 1 else ((), (), ())
    r_theta = np.concatenate([theta[idx], g_theta, e_theta])
    r_m = np.concatenate([m[idx], g_m, e_m])
    r_eta = np.concatenate([eta[idx], g_eta, e_eta])
    # the table's domain: its own batch and reference points
    t_theta, t_m, t_eta = table_sample(n_points)
    t_mu = np.cos(np.radians(t_theta))
    tidx = np.random.default_rng(5).choice(n_points, size=min(n_table_ref, n_points), replace=False)
    te_theta, te_m, te_eta = table_edge_points() if n_grazing > 1 else ((), (), ())
    rt_theta = np.concatenate([t_theta[tidx], te_theta])
    rt_m = np.concatenate([t_m[tidx], te_m])
    rt_eta = np.concatenate([t_eta[tidx], te_eta])
    t0 = time.perf_counter()
    ref = rho_dt_reference(r_theta, r_m, r_eta)
    ref_t = rho_dt_reference(rt_theta, rt_m, rt_eta)
    t_ref = time.perf_counter() - t0
    r_mu = np.cos(np.radians(r_theta))
    rt_mu = np.cos(np.radians(rt_theta))
    hq = jax.jit(lambda c, mm, e: rho_dt(c, mm, e, n_tau=high[0], n_phi=high[1], n_fill=high[2]))
    high_val = np.asarray(hq(mu, m, eta))
    high_t = np.asarray(hq(t_mu, t_m, t_eta))
    rows = []

    def check(row, f):
        """Errors of a (cos, m, eta) -> rho_dt function, float64 and float32."""
        for name, dt in (("f64", np.float64), ("f32", np.float32)):
            at_t = np.asarray(f(*(jnp.asarray(x, dt) for x in (rt_mu, rt_m, rt_eta))), np.float64)
            row[f"err_tref_{name}"] = float(np.max(np.abs(at_t - ref_t)))
        row["err_thigh"] = float(np.max(np.abs(np.asarray(f(*(jnp.asarray(x) for x in (t_mu, t_m, t_eta)))) - high_t)))

    for n_tau, n_phi, n_fill in settings:
        f = jax.jit(lambda c, mm, e: rho_dt(c, mm, e, n_tau=n_tau, n_phi=n_phi, n_fill=n_fill))  # noqa: B023 (used within this iteration)
        row = {
            "method": "quadrature",
            "setting": f"({n_tau}, {n_phi}, {n_fill})",
            "n_tau": n_tau,
            "n_phi": n_phi,
            "n_fill": n_fill,
            "evals": (7 + n_fill) * n_tau * 3 * n_phi,
        }
        out64 = _time_dtypes(f, (mu, m, eta), runs, n_points, row)
        at_ref = np.asarray(f(*(jnp.asarray(x) for x in (r_mu, r_m, r_eta))))
        row["err_ref"] = float(np.max(np.abs(at_ref - ref)))
        row["err_high"] = float(np.max(np.abs(out64 - high_val)))
        check(row, f)
        rows.append(row)
        if verbose:
            print(_fmt(row), flush=True)

    # the table, cos traced: a batch of arbitrary directions (the full 3-D table)
    ft = jax.jit(lambda c, mm, e: rho_dt(c, mm, e, method="table"))
    row = {"method": "table, cos traced", "setting": "3-D Chebyshev", "evals": 16**3}
    _time_dtypes(ft, (t_mu, t_m, t_eta), runs, n_points, row)
    check(row, ft)
    row["err_ref"] = row["err_high"] = None  # outside its domain (theta > 75 deg)
    rows.append(row)
    if verbose:
        print(_fmt(row), flush=True)

    # the table, cos concrete (one direction per geometry, the c axis contracted ahead of time): time per (m, eta)
    # at 45 deg; errors at every reference cos (one contraction per distinct cos)
    def per_direction(c_arr, mm, e):
        c_arr = np.asarray(c_arr)
        out = np.empty(c_arr.shape, np.float64)
        for c in np.unique(c_arr):
            k = c_arr == c
            out[k] = np.asarray(rho_dt_table(float(c), mm[k], e[k]), np.float64)
        return out

    c45 = float(np.cos(np.radians(45.0)))
    fc = jax.jit(lambda mm, e: rho_dt_table(c45, mm, e))
    row = {"method": "table, cos concrete", "setting": "2-D Chebyshev per direction", "evals": 16**2}
    _time_dtypes(fc, (t_m, t_eta), runs, n_points, row)
    for name, dt in (("f64", np.float64), ("f32", np.float32)):
        # the direction is a geometry constant (a Python float, contracted in float64); m and eta in the dtype
        got = per_direction(rt_mu, jnp.asarray(rt_m, dt), jnp.asarray(rt_eta, dt))
        row[f"err_tref_{name}"] = float(np.max(np.abs(got - ref_t)))
    row["err_thigh"] = float(np.max(np.abs(per_direction(t_mu, jnp.asarray(t_m), jnp.asarray(t_eta)) - high_t)))
    row["err_ref"] = row["err_high"] = None
    rows.append(row)
    if verbose:
        print(_fmt(row), flush=True)

    quad = [r for r in rows if r["method"] == "quadrature"]
    ok = [r for r in quad if max(r["err_ref"], r["err_high"]) <= 1e-8]
    best = min(ok, key=lambda r: r["f64"][0]) if ok else None
    return rows, best, t_ref, len(ref) + len(ref_t)


def pareto(rows) -> list[dict]:
    """The time-against-error front inside the table domain: (method, dtype, us/pt, max |error| vs reference)
    points not beaten in both by another."""
    pts = [
        {"method": r["method"], "setting": r["setting"], "dtype": d, "us": r[d][0], "err": r[f"err_tref_{d}"]}
        for r in rows
        for d in ("f64", "f32")
    ]
    front = [
        p
        for p in pts
        if not any(
            q["us"] <= p["us"] and q["err"] <= p["err"] and (q["us"] < p["us"] or q["err"] < p["err"]) for q in pts
        )
    ]
    return sorted(pts, key=lambda p: p["us"]), sorted(front, key=lambda p: p["us"])


def plot(rows, path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts, front = pareto(rows)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    style = {"quadrature": "o", "table, cos traced": "s", "table, cos concrete": "D"}
    for p in pts:
        ax.scatter(
            p["us"], max(p["err"], 1e-17), marker=style[p["method"]], color="C0" if p["dtype"] == "f64" else "C1", s=30
        )
        if p["method"] == "quadrature" and p["dtype"] == "f64":
            ax.annotate(
                p["setting"], (p["us"], max(p["err"], 1e-17)), fontsize=6, xytext=(3, 3), textcoords="offset points"
            )
    ax.plot([p["us"] for p in front], [max(p["err"], 1e-17) for p in front], "k--", lw=0.8, label="front")
    for lab, mk in style.items():
        ax.scatter([], [], marker=mk, color="gray", label=lab)
    ax.scatter([], [], color="C0", label="float64")
    ax.scatter([], [], color="C1", label="float32")
    ax.axhline(1e-8, color="r", lw=0.6)
    ax.axvline(10.0, color="r", lw=0.6)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("time per point (us), median of the runs")
    ax.set_ylabel("max |rho_dt - reference| (theta <= 75 deg)")
    ax.set_title("rho_dt: time against error (red: the 10 us / 1e-8 target)", fontsize=9)
    ax.legend(fontsize=6, loc="upper right")
    fig.tight_layout()
    import os
    import tempfile

    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), suffix=".png")
    os.close(fd)
    fig.savefig(tmp, dpi=130)
    plt.close(fig)
    os.replace(tmp, path)
    return path


HEADER = (
    "| method | n_tau | n_phi | n_fill | evals/pt | f64 us/pt (min-max) | f32 us/pt (min-max) | "
    "full domain: max err vs ref | full domain: max err vs high | theta <= 75: max err vs ref | "
    "theta <= 75: max err vs high | theta <= 75: f32 max err vs ref | f32 rel diff |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def _e(x):
    return "n/a" if x is None else f"{x:.1e}"


def _fmt(r):
    f64, f32 = r["f64"], r["f32"]
    return (
        f"| {r['method']} | {r.get('n_tau', '-')} | {r.get('n_phi', '-')} | {r.get('n_fill', '-')} | {r['evals']} | {f64[0]:.3g} ({f64[1]:.3g}-{f64[2]:.3g}) | "
        f"{f32[0]:.3g} ({f32[1]:.3g}-{f32[2]:.3g}) | {_e(r['err_ref'])} | {_e(r['err_high'])} | "
        f"{_e(r['err_tref_f64'])} | {_e(r['err_thigh'])} | {_e(r['err_tref_f32'])} | {r['rel32']:.1e} |"
    )


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--smoke", action="store_true", help="tiny run (checks that the benchmark works)")
    p.add_argument("--n", type=int, default=10_000, help="batch size")
    p.add_argument("--n-ref", type=int, default=150, help="random points checked against the reference")
    p.add_argument("--n-grazing", type=int, default=50, help="grazing points added to the reference check")
    p.add_argument("--n-table-ref", type=int, default=200, help="random points of the table domain checked")
    p.add_argument("--runs", type=int, default=5)
    p.add_argument(
        "--plot",
        default=None,
        help="where the front is drawn (default benchmarks/rho_dt_pareto.png; "
        "'none' for no plot; --smoke draws none unless given)",
    )
    a = p.parse_args(argv)
    if a.smoke:
        a.n, a.n_ref, a.n_grazing, a.n_table_ref, a.runs = 64, 2, 1, 2, 5
        settings = [(impl.N_TAU, impl.N_PHI, impl.N_FILL)]
        high = (16, 10, 3)
    else:
        settings, high = SETTINGS, HIGH
    plot_path = a.plot or (None if a.smoke else os.path.join(os.path.dirname(__file__), "rho_dt_pareto.png"))
    if plot_path == "none":
        plot_path = None
    print(f"# rho_dt benchmark: {a.n} points, {a.runs} runs, load {os.getloadavg()}, {platform.processor()}")
    print(
        f"# jax {jax.__version__}, devices {jax.devices()}; default quadrature setting "
        f"(n_tau, n_phi, n_fill) = {(impl.N_TAU, impl.N_PHI, impl.N_FILL)}"
    )
    print(
        "# Quadrature rows are timed on the full-domain batch (theta in [0, 89.5] deg), table rows on the batch "
        "inside the table domain (theta <= 75 deg); the cost per point of either does not depend on where the "
        "points lie. 'table, cos concrete': time per (m, eta) point at one fixed direction (45 deg). "
        "'full domain' errors: n/a for the table (theta > 75 deg is outside it)."
    )
    print(HEADER)
    rows, best, t_ref, n_ref = run(a.n, a.n_ref, a.n_grazing, a.runs, settings, high, n_table_ref=a.n_table_ref)
    print(f"# reference: {n_ref} points in {t_ref:.1f} s; high setting {high}; load after {os.getloadavg()}")
    if best is None:
        print("# no quadrature setting met 1e-8 on the full domain")
    else:
        print(
            f"# fastest quadrature setting meeting 1e-8 on the full domain (float64): "
            f"{(best['n_tau'], best['n_phi'], best['n_fill'])}, {best['f64'][0]:.3g} us/pt"
        )
    _, front = pareto(rows)
    print("#")
    print(
        "# Time-against-error front inside the table domain (theta <= 75 deg; error = max |value - reference| "
        "over its reference points, float32 included):"
    )
    print("#")
    print("| method | setting | dtype | us/pt | max err vs ref |\n|---|---|---|---|---|")
    for q in front:
        print(f"| {q['method']} | {q['setting']} | {q['dtype']} | {q['us']:.3g} | {q['err']:.1e} |")
    print("#")
    for r in rows:
        if r["method"].startswith("table"):
            err = max(r["err_tref_f64"], r["err_thigh"])
            meets = err <= 1e-8 and r["f64"][0] <= 10.0
            print(
                f"# issue 2 target (1e-8 at <= 10 us/pt), {r['method']}, float64, theta <= 75 deg: "
                f"{r['f64'][0]:.3g} us/pt, max error {err:.1e} against the reference and the high setting: "
                f"{'MET' if meets else 'NOT met'} (theta > 75 deg: the quadrature)."
            )
    if plot_path:
        print(f"# front drawn to {os.path.relpath(plot(rows, plot_path), os.path.dirname(os.path.dirname(__file__)))}")
    return rows, best


if __name__ == "__main__":
    main()
