r"""Build the shipped table of the hemispherical average of rho_dt, ``naraehon_fit/data/rho_dt_average_table.npz``
(run: ``python -m tools.build_rho_dt_average_table [PATH]``).

The table (read by :mod:`naraehon_fit.physics.rho_dt_average_table`) holds, for each patch of a grid in
(ln m, eta), the tensor-product Chebyshev coefficients (degree ``N - 1`` per axis) of
:func:`naraehon_fit.physics.rho_dt.rho_dt_hemispherical_average` with its default orders: Gauss--Legendre in
mu = cos(theta) over the kink-split quadrature of rho_dt, Eq. (3). The ln m patches are those of the rho_dt
table (:mod:`tools.build_rho_dt_table`: the same steepness in m); the eta patches are the rho_dt table's with
three more, geometrically smaller, towards eta = 1, where the average behaves like (eta - 1) ln(eta - 1) (the
Fresnel term's branch point): with the rho_dt table's eta patches the table was 1e-6 off at eta = 1, with these
4e-8. The coefficients come from the values at the first-kind Chebyshev points of each patch.

About a minute on two CPU cores (float64). Computed, not measured: rebuilding gives the same table to rounding.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable

import jax
import numpy as np

from naraehon_fit.physics.rho_dt import N_FILL, N_PHI, N_TAU, rho_dt_hemispherical_average
from naraehon_fit.physics.rho_dt_average_table import N_MU, TABLE_FILE
from tools.build_rho_dt_table import (
    LNM_EDGES,
    N,
    evaluate_in_batches,
    patch_nodes,
    run_builder,
    values_to_coefs,
    write_table,
)

__all__ = ["ETA_EDGES", "build"]

#: eta patch edges (module docstring)
ETA_EDGES = (1.0, 1.0001, 1.001, 1.01, 1.04, 1.1, 1.3, 1.75, 3.0)

DEFAULT_PATH = pathlib.Path(__file__).resolve().parent.parent / "naraehon_fit" / "data" / TABLE_FILE


def _about(n: int) -> str:
    return (
        "2 int_0^1 rho_dt(mu) mu dmu of Eq. (3), unit Beckmann normalisation: piecewise Chebyshev coefficients "
        f"(degree {n - 1} per axis) of naraehon_fit.optics.rho_dt_hemispherical_average (n_mu={N_MU}, "
        f"n_tau={N_TAU}, n_phi={N_PHI}, n_fill={N_FILL}) sampled at the first-kind Chebyshev points of each patch; "
        "axes ln m, eta. Computed, not measured: rebuild with `python -m tools.build_rho_dt_average_table`."
    )


def build(
    path: str | pathlib.Path | None = None, *, batch: int = 256, progress: Callable[[str], object] = print
) -> pathlib.Path:
    """Evaluate the average on every patch's Chebyshev points and write the coefficient file (npz, atomically).

    Arguments:
        path: where to write; the package's data file by default.
        batch: (m, eta) nodes per compiled call (the last batch is padded).
        progress: called with one line of progress per batch.

    Returns:
        The path written.
    """
    lnm_edges, eta_edges, n = np.asarray(LNM_EDGES), np.asarray(ETA_EDGES), N
    mm, ee = np.meshgrid(np.exp(patch_nodes(lnm_edges, n).ravel()), patch_nodes(eta_edges, n).ravel(), indexing="ij")
    flat = [mm.ravel(), ee.ravel()]
    f = jax.jit(lambda m, e: rho_dt_hemispherical_average(m, e, n_mu=N_MU))
    out = evaluate_in_batches(f, flat, batch, "rho_dt average table", progress)
    pm, pe = lnm_edges.size - 1, eta_edges.size - 1
    v = out.reshape(pm, n, pe, n).transpose(0, 2, 1, 3)  # (P_m, P_eta, n_m, n_eta)
    coefs = values_to_coefs(v, n)  # eta axis
    coefs = np.moveaxis(values_to_coefs(np.moveaxis(coefs, -2, -1), n), -1, -2)  # m axis
    arrays = {"coefs": coefs, "lnm_edges": lnm_edges, "eta_edges": eta_edges}
    return write_table(DEFAULT_PATH if path is None else path, arrays, _about(n))


def main(argv: list[str] | None = None) -> int:
    """``python -m tools.build_rho_dt_average_table [PATH]``: rebuild the table (default: the package's file)."""
    return run_builder(build, argv)


if __name__ == "__main__":
    raise SystemExit(main())
