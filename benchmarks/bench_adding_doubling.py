"""Adding-doubling solver (issue 15): accuracy and cost against its settings, against iadpython, against Mitsuba.

    python benchmarks/bench_adding_doubling.py [--pareto] [--iad] [--mitsuba] [--runs 5]

* ``--pareto``: reflectance factor of one wavelength and geometry (45/0 deg, eta 1.73, m 0.2), value and gradient
  in the albedo, warm (jitted) time and error against n_quad and the thin-layer fraction (which sets the number of
  doubling steps), the error taken against n_quad = 48 with a 1/32 fraction, over albedo 0.3/0.9/0.99 and optical
  thickness 1/inf;
* ``--iad``: the smooth-boundary grid of tests/physics/test_adding_doubling.py (180 slabs, normal incidence):
  iadpython (one ``Sample.rt()`` per slab) against one batched, jitted call, warm;
* ``--mitsuba``: the BENCHMARKS.md "export" render table against the solver (boundary "eq3" and "smith") and the
  dipole.
"""

from __future__ import annotations

import argparse
import itertools
import math
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from naraehon_fit.physics.adding_doubling import stack
from naraehon_fit.physics.adding_doubling.brf import adding_doubling_brf
from naraehon_fit.physics.adding_doubling.quadrature import slab_quadrature
from naraehon_fit.physics.adding_doubling.solve import adding_doubling_reflectance

PROBLEMS = list(itertools.product([0.3, 0.9, 0.99], [1.0, math.inf]))


def _median_time(f, runs: int) -> tuple[float, float, float]:
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        jax.block_until_ready(f())
        times.append(time.perf_counter() - t)
    return statistics.median(times), min(times), max(times)


def _values(n_quad: int) -> np.ndarray:
    a, tau = (np.array(c) for c in zip(*PROBLEMS, strict=True))
    return np.asarray(adding_doubling_brf(a, tau, 0.0, 1.73, 0.2, 45.0, 0.0, n_quad=n_quad))


def pareto(runs: int) -> None:
    stack.THIN_LAYER_FRACTION = 1.0 / 32.0
    jax.clear_caches()
    ref = _values(48)
    print("| n_quad | thin-layer fraction | max doublings (tau=1) | value+grad ms (median, min-max) | max abs error |")
    print("|---|---|---|---|---|")
    for n_quad, frac in itertools.product([8, 12, 16, 24, 32], [0.5, 0.125]):
        stack.THIN_LAYER_FRACTION = frac
        jax.clear_caches()
        err = float(np.max(np.abs(_values(n_quad) - ref)))

        def one(a: jax.Array, n: int = n_quad) -> jax.Array:
            return adding_doubling_brf(a, math.inf, 0.0, 1.73, 0.2, 45.0, 0.0, n_quad=n)

        vg = jax.jit(jax.value_and_grad(one))
        x = jnp.asarray(0.9)
        jax.block_until_ready(vg(x))
        med, lo, hi = _median_time(lambda vg=vg, x=x: vg(x), runs)
        min_mu = float(jnp.min(slab_quadrature(n_quad, jnp.asarray(1.73), jnp.asarray(0.7)).mu))
        k = math.ceil(math.log2(1.0 / (frac * min_mu)))
        print(f"| {n_quad} | {frac:g} | {k} | {1e3 * med:.1f} ({1e3 * lo:.1f}-{1e3 * hi:.1f}) | {err:.1e} |")
    stack.THIN_LAYER_FRACTION = 0.125
    jax.clear_caches()


def iad_side_by_side(runs: int) -> None:
    import iadpython as iad

    grid = list(
        itertools.product([0.0, 0.3, 0.8, 0.99, 0.999], [0.01, 1.0, 10.0, math.inf], [-0.5, 0.0, 0.9], [1.0, 1.4, 2.0])
    )
    a, b, g, eta = (np.array(c) for c in zip(*grid, strict=True))

    def ours() -> jax.Array:
        return adding_doubling_reflectance(a, b, g, eta, n_quad=16).r_total

    jax.block_until_ready(ours())
    med, lo, hi = _median_time(ours, runs)

    def theirs() -> list[float]:
        return [float(iad.Sample(a=x[0], b=x[1], g=x[2], n=x[3], quad_pts=16).rt()[0]) for x in grid]

    t_iad = []
    for _ in range(max(1, runs // 2)):
        t = time.perf_counter()
        theirs()
        t_iad.append(time.perf_counter() - t)
    m_iad = statistics.median(t_iad)
    print(f"| solver | {len(grid)} slabs, s (median, min-max) |")
    print("|---|---|")
    print(f"| iadpython 0.5.3, 16 points, one Sample.rt() per slab | {m_iad:.2f} ({min(t_iad):.2f}-{max(t_iad):.2f}) |")
    print(f"| naraehon_fit, 16 points, one batched jitted call (warm) | {med:.3f} ({lo:.3f}-{hi:.3f}) |")
    print(f"ratio iadpython / ours: {m_iad / med:.1f}x")


def mitsuba_table() -> None:
    import naraehon_fit as nf

    table = [
        (0.3, 0.0264, 0.0004),
        (0.5, 0.0450, 0.0008),
        (0.7, 0.0765, 0.0011),
        (0.8, 0.1106, 0.0014),
        (0.9, 0.1837, 0.0022),
        (0.95, 0.2625, 0.0028),
        (0.98, 0.3782, 0.0034),
        (0.99, 0.4665, 0.0041),
        (0.995, 0.5519, 0.0045),
    ]
    a, ref, se = (np.array(c) for c in zip(*table, strict=True))
    eq3 = np.asarray(adding_doubling_brf(a, 60.0, 0.0, 1.73, 0.2, 45.0, 0.0))
    smith = np.asarray(adding_doubling_brf(a, 60.0, 0.0, 1.73, 0.2, 45.0, 0.0, boundary="smith"))
    dip = np.asarray(nf.reflectance_factor(nf.Geometry(45.0, 0.0, 180.0, None), 1.0 - a, a, 1.73, 0.2))
    print(
        "| albedo a' | Mitsuba RF | +-1 s.e. | AD smith | smith/M - 1 | (smith-M)/s.e. | AD eq3 | eq3/M - 1 | "
        "dipole/M - 1 |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for i in range(len(a)):
        print(
            f"| {a[i]} | {ref[i]:.4f} | {se[i]:.4f} | {smith[i]:.4f} | {smith[i] / ref[i] - 1:+.3f} | "
            f"{(smith[i] - ref[i]) / se[i]:+.1f} | {eq3[i]:.4f} | {eq3[i] / ref[i] - 1:+.3f} | "
            f"{dip[i] / ref[i] - 1:+.3f} |"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pareto", action="store_true")
    parser.add_argument("--iad", action="store_true")
    parser.add_argument("--mitsuba", action="store_true")
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    everything = not (args.pareto or args.iad or args.mitsuba)
    if args.mitsuba or everything:
        mitsuba_table()
    if args.iad or everything:
        iad_side_by_side(args.runs)
    if args.pareto or everything:
        pareto(args.runs)


if __name__ == "__main__":
    main()
