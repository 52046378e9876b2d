"""Throughput of the forward model and what skipping saves (issue 7, section 2, items 2 and 5).

    python -m benchmarks.bench_forward [--runs 5] [--spectra 64] [--wavelengths 301]
    python -m benchmarks.bench_forward --smoke     # tiny sizes (the test suite runs this)

1. Throughput of :func:`naraehon_fit.reflectance_factor` and of its Jacobian over a batch of spectra (one grain
   each: its own roughness m, a shared eta; sigma_a and sigma_s' per wavelength), in spectral samples per second,
   float64 and float32, with rho_dt by the quadrature and by the shipped table (``rho_dt_method``). "Jacobian":
   every non-zero derivative of every sample with respect to sigma_a, sigma_s' (diagonal in wavelength), eta and
   m -- by four forward-mode JVPs (the structure a fitter uses), and by the dense ``jax.jacfwd`` that ignores it.
2. What skipping saves, float64, each pair timed side by side on the same inputs:
   - the closed-form disk (:func:`dipole_disk`) against radial Gauss--Legendre quadrature of
     :func:`dipole_profile` x 2 pi r over [0, a] (nodes graded as r = a u^3 towards the peak at r = 0), with the
     quadrature's largest relative error against the closed form;
   - rho_dt at the two directions a geometry needs (quadrature) against a full table over the polar angle (91
     nodes in cos theta, interpolated linearly), both recomputed per call since eta and m change at every fit
     step, and against the shipped Chebyshev table (``method="table"``) used as a full 3-D table (cos traced) and
     per geometry (cos concrete, its axis contracted ahead of time: the fit's path);
   - wavelength-independent terms hoisted (scalar eta and m: rho_dt evaluated once per spectrum) against
     recomputed per wavelength (eta and m broadcast to the wavelength grid: same values, rho_dt per sample).

Inputs are SYNTHETIC: the artificial-gunjo truth of ``naraehon_fit.spectra.synth`` on 400-700 nm, grain sizes of Table 1,
geometry 45 deg / 0 deg with a 0.5 mm spot (that of the synthetic set). Timings: compiled first, then the
median (min-max) of ``--runs`` runs; see benchmarks/_timing.py.
"""

from __future__ import annotations

import argparse
import functools
import math
import sys

import jax
import jax.numpy as jnp
import numpy as np

import naraehon_fit as nf
from naraehon_fit import optics

try:
    from ._timing import load, measure
except ImportError:  # run as a script
    sys.path.insert(0, __file__.rsplit("/", 1)[0])
    from _timing import load, measure

GEOMETRY = nf.Geometry(45.0, 0.0, 180.0, 0.5)


def inputs(n_spectra: int, n_wl: int, dtype):
    """sigma_a, sigma_s' (n_spectra, n_wl), m (n_spectra,), eta () from the synthetic truth."""
    from naraehon_fit.physics.grains import roughness_from_grain
    from naraehon_fit.spectra.synth import TRUTH, sigma_a_truth, sigma_s_truth

    t = TRUTH["gunjo-artificial"]
    wl = np.linspace(400.0, 700.0, n_wl)
    sizes = np.resize(np.array([100.0, 70.0, 50.0, 30.0, 15.0, 10.0, 7.0, 5.0]), n_spectra)
    sa = np.tile(sigma_a_truth("gunjo-artificial", wl), (n_spectra, 1))
    ss = sigma_s_truth("gunjo-artificial", wl)[None, :] * (5.0 / sizes)[:, None]
    m = np.asarray(roughness_from_grain(sizes, t["m_ref"], 5.0, t["beta"]))
    c = lambda x: jnp.asarray(x, dtype)
    return c(sa), c(ss), c(t["eta"]), c(m)


def spectrum(sa, ss, eta, m, method="quadrature"):
    return nf.reflectance_factor(GEOMETRY, sa, ss, eta, m, rho_dt_method=method)


def _rel(a, b):
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


# ------------------------------------------------------------------------------------------------ throughput
def throughput(
    n_spectra: int, n_wl: int, runs: int, dense_max: int, dense_methods=("quadrature", "table")
) -> list[str]:
    rows = [
        (
            "| what | rho_dt | dtype | spectra x wavelengths | ms per batch, median (min-max) | samples/s | "
            "max rel. diff. vs float64 quadrature |"
        ),
        "|---|---|---|---|---|---|---|",
    ]
    n = n_spectra * n_wl
    ref = {}
    for method in ("quadrature", "table"):
        fwd = jax.jit(jax.vmap(functools.partial(spectrum, method=method), in_axes=(0, 0, None, 0)))

        def structured(sa, ss, eta, m, method=method):
            """Every non-zero of the Jacobian: d/dsigma_a, d/dsigma_s' (diagonal), d/deta, d/dm per sample."""
            f = lambda a, s, e, r: spectrum(a, s, e, r, method)
            one, zero = jnp.ones_like(sa), jnp.zeros_like(sa)
            s0 = jnp.zeros((), sa.dtype)
            _, da = jax.jvp(f, (sa, ss, eta, m), (one, zero, s0, s0))
            _, ds = jax.jvp(f, (sa, ss, eta, m), (zero, one, s0, s0))
            _, de = jax.jvp(f, (sa, ss, eta, m), (zero, zero, jnp.ones_like(s0), s0))
            _, dm = jax.jvp(f, (sa, ss, eta, m), (zero, zero, s0, jnp.ones_like(s0)))
            return jnp.stack([da, ds, de, dm])

        jac = jax.jit(jax.vmap(structured, in_axes=(0, 0, None, 0)))
        dense = jax.jit(
            jax.vmap(
                jax.jacfwd(functools.partial(spectrum, method=method), argnums=(0, 1, 2, 3)), in_axes=(0, 0, None, 0)
            )
        )
        for dtype in (jnp.float64, jnp.float32):
            args = inputs(n_spectra, n_wl, dtype)
            name = np.dtype(dtype).name
            for what, fn in (("reflectance_factor", fwd), ("Jacobian, 4 JVPs (structured)", jac)):
                out = np.asarray(fn(*args), np.float64)
                if dtype == jnp.float64 and method == "quadrature":
                    ref[what] = out
                t = measure(lambda fn=fn: fn(*args), runs)  # noqa: B023 (used within this iteration)
                diff = "-" if (dtype == jnp.float64 and method == "quadrature") else f"{_rel(out, ref[what]):.1e}"
                rows.append(
                    f"| {what} | {method} | {name} | {n_spectra} x {n_wl} | {t.fmt('ms')} | "
                    f"{n / t.median:.3g} | {diff} |"
                )
            if n_spectra * n_wl * (2 * n_wl + 2) <= dense_max and method in dense_methods:
                t = measure(lambda: dense(*args), runs)  # noqa: B023 (used within this iteration)
                rows.append(
                    f"| Jacobian, dense jax.jacfwd | {method} | {name} | {n_spectra} x {n_wl} | "
                    f"{t.fmt('ms')} | {n / t.median:.3g} | - |"
                )
    return rows


# ------------------------------------------------------------------------------------------------ skipping
def disk_vs_quadrature(n_points: int, runs: int, orders=(16, 64, 256, 1024)) -> list[str]:
    rng = np.random.default_rng(1)
    a = 10.0 ** rng.uniform(-1.3, 0.7, n_points)  # 0.05 .. 5 mm
    sa = 10.0 ** rng.uniform(-2.0, 1.7, n_points)  # 0.01 .. 50 mm^-1
    ss = 10.0 ** rng.uniform(1.0, 3.0, n_points)  # 10 .. 1000 mm^-1
    eta = rng.uniform(1.3, 2.0, n_points)
    args = tuple(jnp.asarray(x) for x in (a, sa, ss, eta))
    closed = jax.jit(optics.dipole_disk)
    exact = np.asarray(closed(*args))
    t_closed = measure(lambda: closed(*args), runs)
    rows = [
        "| method | us per disk, median (min-max) | max rel. error vs closed form | time / closed form |",
        "|---|---|---|---|",
        f"| closed form (`dipole_disk`) | {t_closed.per(n_points).fmt('us')} | - | 1 |",
    ]
    for n in orders:
        x, w = np.polynomial.legendre.leggauss(n)
        u = jnp.asarray(0.5 * (x + 1.0))
        wu = jnp.asarray(0.5 * w)

        @jax.jit
        def quad(a, sa, ss, eta, u=u, wu=wu):
            r = a[:, None] * u[None, :] ** 3
            jac = 3.0 * a[:, None] * u[None, :] ** 2
            prof = optics.dipole_profile(r, sa[:, None], ss[:, None], eta[:, None])
            return jnp.sum(prof * 2.0 * math.pi * r * jac * wu[None, :], axis=-1)

        err = _rel(quad(*args), exact)
        t = measure(lambda quad=quad: quad(*args), runs)
        rows.append(
            f"| radial Gauss-Legendre, {n} nodes | {t.per(n_points).fmt('us')} | {err:.1e} | "
            f"{t.median / t_closed.median:.3g} |"
        )
    return rows


def rho_dt_geometry_vs_table(n_spectra: int, runs: int, n_table: int = 91) -> list[str]:
    """Per call (fresh eta and m per spectrum, as in a fit step): rho_dt at cos_i, cos_o against tables."""
    _, _, eta, m = inputs(n_spectra, 2, jnp.float64)
    ci = math.cos(math.radians(GEOMETRY.incidence_deg))
    co = math.cos(math.radians(GEOMETRY.view_deg))
    cos = jnp.asarray([ci, co])
    nodes = jnp.linspace(0.0, 1.0, n_table)

    @jax.jit
    def direct(m, eta):
        return optics.rho_dt(cos[None, :], m[:, None], eta)

    @jax.jit
    def table(m, eta):
        tab = optics.rho_dt(nodes[None, :], m[:, None], eta)
        return jax.vmap(lambda row: jnp.interp(cos, nodes, row))(tab)

    @jax.jit
    def shipped_3d(c, m, eta):
        return optics.rho_dt(c[None, :], m[:, None], eta, method="table")

    @jax.jit
    def shipped_geometry(m, eta):
        # the fit's path: each direction's cosine is a concrete float, so the table's cos axis is contracted
        # once ahead of time and the traced program evaluates a 2-D (ln m, eta) Chebyshev series
        return jnp.stack([optics.rho_dt(c, m, eta, method="table") for c in (ci, co)], axis=-1)

    ref = np.asarray(direct(m, eta))
    cases = [
        (f"direct quadrature: the 2 directions needed ({n_spectra} spectra)", lambda: direct(m, eta)),
        (f"quadrature over a full table of {n_table} polar angles + linear interpolation", lambda: table(m, eta)),
        ("shipped Chebyshev table, full 3-D (cos traced)", lambda: shipped_3d(cos, m, eta)),
        ("shipped Chebyshev table, per geometry (cos contracted ahead of time)", lambda: shipped_geometry(m, eta)),
    ]
    out = [
        (
            "| rho_dt for a geometry | ms per batch of spectra, median (min-max) | max rel. diff. vs direct | "
            "time / direct |"
        ),
        "|---|---|---|---|",
    ]
    t_d = None
    for label, fn in cases:
        err = _rel(fn(), ref)
        t = measure(fn, runs)
        t_d = t_d or t
        out.append(f"| {label} | {t.fmt('ms')} | {'-' if t is t_d else f'{err:.1e}'} | {t.median / t_d.median:.3g} |")
    return out


def hoisted_vs_recomputed(n_spectra: int, n_wl: int, runs: int, method: str = "quadrature") -> list[str]:
    sa, ss, eta, m = inputs(n_spectra, n_wl, jnp.float64)
    hoisted = jax.jit(jax.vmap(functools.partial(spectrum, method=method), in_axes=(0, 0, None, 0)))

    @jax.jit
    def recomputed(sa, ss, eta, m):
        e = jnp.full(sa.shape, eta)
        r = jnp.broadcast_to(m[:, None], sa.shape)
        return jax.vmap(functools.partial(spectrum, method=method))(sa, ss, e, r)

    diff = _rel(recomputed(sa, ss, eta, m), np.asarray(hoisted(sa, ss, eta, m)))
    t_h = measure(lambda: hoisted(sa, ss, eta, m), runs)
    t_r = measure(lambda: recomputed(sa, ss, eta, m), runs)
    return [
        "| wavelength-independent terms | ms per batch, median (min-max) | samples/s | time / hoisted |",
        "|---|---|---|---|",
        (
            f"| hoisted: scalar eta, m (rho_dt once per spectrum) | {t_h.fmt('ms')} | "
            f"{n_spectra * n_wl / t_h.median:.3g} | 1 |"
        ),
        (
            f"| recomputed: eta, m per wavelength (rho_dt per sample) | {t_r.fmt('ms')} | "
            f"{n_spectra * n_wl / t_r.median:.3g} | {t_r.median / t_h.median:.3g} |"
        ),
        "",
        (
            f"Same values either way (largest relative difference {diff:.1e}); batch {n_spectra} spectra x {n_wl} "
            f"wavelengths, rho_dt by the {method}."
        ),
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.bench_forward", description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--spectra", type=int, default=64)
    ap.add_argument("--wavelengths", type=int, default=301)
    ap.add_argument("--disk-points", type=int, default=4096)
    ap.add_argument("--dense-max", type=int, default=4_000_000, help="largest dense Jacobian (entries) timed")
    ap.add_argument("--smoke", action="store_true", help="tiny sizes, 2 runs (checks that it works)")
    a = ap.parse_args(argv)
    if a.smoke:
        # the quadrature's dense Jacobian and per-wavelength rho_dt are what compile slowest: the smoke run
        # exercises that code with the table (same code path, a different rho_dt_method)
        a.runs, a.spectra, a.wavelengths, a.disk_points = 2, 2, 8, 16
        orders, dense_methods, hoist_method = (16,), ("table",), "table"
    else:
        orders, dense_methods, hoist_method = (16, 64, 256, 1024), ("quadrature", "table"), "quadrature"
    print(
        f"Load average {load()} at the start; {a.runs} runs per figure; SYNTHETIC inputs (artificial-gunjo truth), "
        f"geometry 45/0 deg, 0.5 mm spot."
    )
    print()
    print("**Throughput** (batch of spectra, one grain each; a sample = one wavelength of one spectrum):")
    print()
    print("\n".join(throughput(a.spectra, a.wavelengths, a.runs, a.dense_max, dense_methods)))
    print()
    print(
        f"**Closed-form disk against radial quadrature** ({a.disk_points} random disks: a 0.05-5 mm, sigma_a "
        "0.01-50, sigma_s' 10-1000 mm^-1, eta 1.3-2):"
    )
    print()
    print("\n".join(disk_vs_quadrature(a.disk_points, a.runs, orders)))
    print()
    print("**rho_dt per geometry against a full table** (recomputed per call: eta and m change at every fit step):")
    print()
    print("\n".join(rho_dt_geometry_vs_table(a.spectra, a.runs)))
    print()
    print("**Wavelength-independent terms hoisted against recomputed:**")
    print()
    print("\n".join(hoisted_vs_recomputed(a.spectra, a.wavelengths, a.runs, hoist_method)))
    print()
    print(f"Load average {load()} at the end.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
