r"""Build the shipped rho_dt table, ``naraehon_fit/data/rho_dt_table.npz`` (run: ``python tools/build_rho_dt_table.py``).

The table (read by :mod:`naraehon_fit.physics.rho_dt_table`) holds, for each patch of a grid in
(cos theta, ln m, eta), the tensor-product Chebyshev coefficients (degree ``N - 1`` per axis) of the kink-split
quadrature :func:`naraehon_fit.physics.rho_dt.rho_dt` of Eq. (3), at its default orders. They are computed from
the quadrature's values at the Chebyshev points of the first kind of each patch, through the discrete
orthogonality of T_j at those points. The patch edges, and why they are where they are, are described in the
module docstring of :mod:`naraehon_fit.physics.rho_dt_table`; the loader reads them from the file itself.

Takes a few minutes on two CPU cores (float64). Computed, not measured: rebuilding gives the same table to
rounding.
"""

from __future__ import annotations

import io
import math
import pathlib
import sys
import time
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from naraehon_fit.files import write_bytes_atomic
from naraehon_fit.physics.rho_dt import N_FILL, N_PHI, N_TAU, rho_dt
from naraehon_fit.physics.rho_dt_table import TABLE_FILE

__all__ = [
    "ETA_EDGES",
    "LNM_EDGES",
    "THETA_SPLITS_DEG",
    "N",
    "build",
    "evaluate_in_batches",
    "patch_nodes",
    "run_builder",
    "values_to_coefs",
    "write_table",
]

# Patch edges: polar angle (degrees, cos theta on [cos 75 deg, 1]), ln m and eta; N Chebyshev points per axis.
THETA_SPLITS_DEG = (75.0, 60.0, 45.0, 0.0)
LNM_EDGES = (math.log(1e-4), -6.9, -4.6, -3.45, -2.3, -1.15, 0.0, 1.15, 2.3, 3.45, 4.6, math.log(1000.0))
ETA_EDGES = (1.0, 1.04, 1.1, 1.3, 1.75, 3.0)
N = 16

DEFAULT_PATH = pathlib.Path(__file__).resolve().parent.parent / "naraehon_fit" / "data" / TABLE_FILE


def _first_kind_points(n: int) -> np.ndarray:
    """The Chebyshev points of the first kind on [-1, 1], x_k = cos(pi (k + 1/2) / n), k = 0..n-1."""
    return np.cos(np.pi * (np.arange(n) + 0.5) / n)


def patch_nodes(edges: np.ndarray, n: int) -> np.ndarray:
    """Chebyshev points of the first kind mapped onto each patch [edges[p], edges[p + 1]], shape (P, n)."""
    x = _first_kind_points(n)
    lo, hi = edges[:-1, None], edges[1:, None]
    return lo + (hi - lo) * (x[None, :] + 1.0) / 2.0


def values_to_coefs(v: np.ndarray, n: int) -> np.ndarray:
    """Chebyshev coefficients a_j from values at the first-kind points, along the last axis:
    a_j = (2 - [j = 0]) / n * sum_k v_k T_j(x_k) (discrete orthogonality), so that sum_j a_j T_j(x_k) = v_k."""
    x = _first_kind_points(n)
    tm = np.cos(np.arange(n)[:, None] * np.arccos(x)[None, :])  # T_j(x_k)
    w = np.full(n, 2.0 / n)
    w[0] = 1.0 / n
    return np.einsum("...k,jk->...j", v, tm) * w


def _about(n: int) -> str:
    return (
        "rho_dt(cos theta, m, eta) of Eq. (3), unit Beckmann normalisation: piecewise Chebyshev coefficients "
        f"(degree {n - 1} per axis) of naraehon_fit.optics.rho_dt (n_tau={N_TAU}, n_phi={N_PHI}, "
        f"n_fill={N_FILL}) sampled at the first-kind Chebyshev points of each patch; axes cos theta, ln m, eta. "
        "Computed, not measured: rebuild with `python tools/build_rho_dt_table.py`."
    )


def build(
    path: str | pathlib.Path | None = None, *, batch: int = 16384, progress: Callable[[str], object] = print
) -> pathlib.Path:
    """Evaluate the quadrature on every patch's Chebyshev points and write the coefficient file (npz, atomically).

    Arguments:
        path: where to write; the package's data file by default.
        batch: quadrature points per compiled call (the last batch is padded).
        progress: called with one line of progress per batch.

    Returns:
        The path written.
    """
    c_edges = np.cos(np.radians(np.asarray(THETA_SPLITS_DEG)))
    lnm_edges = np.asarray(LNM_EDGES)
    eta_edges = np.asarray(ETA_EDGES)
    n = N
    cn, ln, en = patch_nodes(c_edges, n), patch_nodes(lnm_edges, n), patch_nodes(eta_edges, n)
    cc, mm, ee = np.meshgrid(cn.ravel(), np.exp(ln.ravel()), en.ravel(), indexing="ij")
    flat = [a.ravel() for a in (cc, mm, ee)]
    out = evaluate_in_batches(jax.jit(lambda c, m, e: rho_dt(c, m, e)), flat, batch, "rho_dt table", progress)
    pc, pm, pe = c_edges.size - 1, lnm_edges.size - 1, eta_edges.size - 1
    v = out.reshape(pc, n, pm, n, pe, n).transpose(0, 2, 4, 1, 3, 5)  # (P_c, P_m, P_eta, n_c, n_m, n_eta)
    coefs = values_to_coefs(v, n)  # eta axis
    coefs = np.moveaxis(values_to_coefs(np.moveaxis(coefs, -2, -1), n), -1, -2)  # m axis
    coefs = np.moveaxis(values_to_coefs(np.moveaxis(coefs, -3, -1), n), -1, -3)  # c axis
    arrays = {"coefs": coefs, "c_edges": c_edges, "lnm_edges": lnm_edges, "eta_edges": eta_edges}
    return write_table(DEFAULT_PATH if path is None else path, arrays, _about(n))


def evaluate_in_batches(
    f: Callable, flat: list[np.ndarray], batch: int, label: str, progress: Callable[[str], object]
) -> np.ndarray:
    """f(*flat) in float64, ``batch`` nodes per compiled call (the last batch padded), a progress line per batch."""
    out = np.empty(flat[0].size)
    t0 = time.perf_counter()
    for s in range(0, out.size, batch):
        k = min(batch, out.size - s)
        args = [jnp.asarray(np.pad(a[s : s + k], (0, batch - k), mode="edge"), jnp.float64) for a in flat]
        out[s : s + k] = np.asarray(f(*args))[:k]
        progress(f"{label}: {s + k}/{out.size} nodes, {time.perf_counter() - t0:.0f} s")
    return out


def write_table(path: str | pathlib.Path, arrays: dict[str, np.ndarray], about: str) -> pathlib.Path:
    """The arrays and the ``about`` text as an npz file, written atomically; the path written."""
    buf = io.BytesIO()
    named: dict[str, Any] = {**arrays, "about": np.asarray(about)}  # (Any: pyright would match allow_pickle)
    np.savez(buf, **named)
    target = pathlib.Path(path)
    write_bytes_atomic(target, buf.getvalue())
    return target


def run_builder(build_fn: Callable, argv: list[str] | None) -> int:
    """A builder's command line: ``[PATH]`` (default the package's file), the quadrature in float64."""
    args = sys.argv[1:] if argv is None else argv
    jax.config.update("jax_enable_x64", True)  # the quadrature runs in float64 (whatever NARAEHON_FIT_X64 says)
    print(build_fn(args[0] if args else None))
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python tools/build_rho_dt_table.py [PATH]``: rebuild the table (into PATH, default the package's file)."""
    return run_builder(build, argv)


if __name__ == "__main__":
    raise SystemExit(main())
