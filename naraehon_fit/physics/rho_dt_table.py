r"""Tabulated directional transmittance rho_dt(cos theta, m, eta) of Eq. (3): a piecewise Chebyshev interpolant
of the kink-split quadrature of :mod:`._rho_dt`.

Why: the quadrature evaluates ~3800 integrand points per direction; inside a fit it is traced, differentiated
and compiled many times over, and that dominates compile and run time. The table replaces it by a tensor-product
Chebyshev polynomial of degree 15 per axis on each patch of a grid of patches, in

* ``c = cos(theta)`` on [cos 75 deg, 1], split at 60 and 45 deg (the kinks of the integrand cross the
  half-vector axis at angles that depend on theta; the splits keep each patch smooth),
* ``ln m`` on [ln 1e-4, ln 1000], split every ~1.15 from m = 0.01 to 100 (rho_dt varies as
  e^{-tan^2(alpha*)/m^2} for each critical slope alpha*: smooth but steep in m),
* ``eta`` on [1, 3], split at 1.04, 1.1, 1.3 and 1.75 (near grazing the Fresnel term has a square-root branch
  point just below eta = 1),

built by evaluating the quadrature (default orders) at the Chebyshev points of the first kind of each patch.
Outside the ln m range the limits of rho_dt are used: below m = 1e-4 the smooth-boundary value (rho_dt - its
m -> 0 limit is O(m^2), below 1e-8 there), above m = 1000 the tail 1 - rho_dt ~ 1/m^2, scaled from there.

Accuracy and cost against the quadrature: BENCHMARKS.md ("rho_dt"); ``tests/test_rho_dt_table.py`` checks it at
random points of the domain, gradients included. The table is data shipped with the package
(``naraehon_fit/data/rho_dt_table.npz``); rebuild it with ``python -m naraehon_fit.physics.rho_dt_table``.
"""

from __future__ import annotations

import functools
import importlib.resources
import math

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.domain import check_range

__all__ = ["rho_dt_table", "table_domain", "in_table_domain"]

TABLE_FILE = "rho_dt_table.npz"

# The layout the builder uses (the loader reads everything from the file itself).
_THETA_SPLITS_DEG = (75.0, 60.0, 45.0, 0.0)
_LNM_EDGES = (math.log(1e-4), -6.9, -4.6, -3.45, -2.3, -1.15, 0.0, 1.15, 2.3, 3.45, 4.6, math.log(1000.0))
_ETA_EDGES = (1.0, 1.04, 1.1, 1.3, 1.75, 3.0)
_N = 16
# Above this many points the general (traced cos theta) evaluation runs in batches, to bound the memory of the
# gathered coefficient blocks (N^3 per point).
_BATCH = 2048


@functools.cache
def _table() -> dict[str, np.ndarray]:
    ref = importlib.resources.files("naraehon_fit") / "data" / TABLE_FILE
    with ref.open("rb") as fh, np.load(fh) as z:
        return {k: np.asarray(z[k]) for k in z.files}


def table_domain() -> dict[str, tuple[float, float]]:
    """The table's domain: ``cos_theta`` and ``eta`` intervals (closed), and the ``m`` interval tabulated (any
    m > 0 is accepted; outside it the limits are used, see the module docstring)."""
    t = _table()
    return {
        "cos_theta": (float(t["c_edges"][0]), float(t["c_edges"][-1])),
        "eta": (float(t["eta_edges"][0]), float(t["eta_edges"][-1])),
        "m": (float(np.exp(t["lnm_edges"][0])), float(np.exp(t["lnm_edges"][-1]))),
    }


def in_table_domain(cos_theta: float, eta_lo: float, eta_hi: float) -> bool:
    """Whether a direction with this cosine, and every eta in [eta_lo, eta_hi], lie inside the table."""
    d = table_domain()
    c0, c1 = d["cos_theta"]
    e0, e1 = d["eta"]
    return bool(c0 <= cos_theta <= c1 and e0 <= eta_lo and eta_hi <= e1)


def _clenshaw(a, x):
    """sum_k a[..., k] T_k(x) by Clenshaw's recurrence, ``x`` broadcasting against ``a[..., 0]``.

    The same polynomial as contracting the coefficients with the stacked T_0..T_{n-1}(x), but with one output
    instead of n: XLA compiles it several times faster (the stacked recurrence was most of the fit's compile
    time), and it runs faster too.
    Only products and sums: exact derivatives everywhere, also at |x| = 1."""
    b1 = jnp.zeros_like(a[..., 0] * x)
    b2 = b1
    for k in range(a.shape[-1] - 1, 0, -1):
        b1, b2 = a[..., k] + 2.0 * x * b1 - b2, b1
    return a[..., 0] + x * b1 - b2


def _locate(v, edges: np.ndarray):
    """Patch index and local coordinate in [-1, 1] of v (already inside [edges[0], edges[-1]])."""
    e = jnp.asarray(edges, v.dtype)
    # A handful of edges: comparing against all of them compiles to a few element-wise ops (the default
    # 'scan' search is a loop, several times slower to compile).
    i = jnp.clip(jnp.searchsorted(e[1:-1], v, side="right", method="compare_all"), 0, edges.size - 2)
    lo, hi = e[i], e[i + 1]
    return i, 2.0 * (v - lo) / (hi - lo) - 1.0


def _chebyshev_np(x: float, n: int) -> np.ndarray:
    return np.cos(np.arange(n) * np.arccos(np.clip(x, -1.0, 1.0)))


@functools.lru_cache(maxsize=64)
def _contract_cos(cos_theta: float) -> np.ndarray:
    """Coefficients over (ln m, eta) for one fixed, concrete cos(theta): the c axis contracted in NumPy (cached:
    eager calls at a measurement geometry repeat it)."""
    t = _table()
    edges = t["c_edges"]
    i = int(np.clip(np.searchsorted(edges[1:-1], cos_theta, side="right"), 0, edges.size - 2))
    x = 2.0 * (cos_theta - edges[i]) / (edges[i + 1] - edges[i]) - 1.0
    out = np.einsum("abijk,i->abjk", t["coefs"][i], _chebyshev_np(x, t["coefs"].shape[3]))
    out.setflags(write=False)
    return out


def _concrete_scalar(x) -> float | None:
    try:
        a = np.asarray(x)
    except (TypeError, jax.errors.TracerArrayConversionError):
        return None
    return float(a) if a.ndim == 0 else None


def rho_dt_table(
    cos_theta: ArrayLike,
    roughness: ArrayLike,
    eta: ArrayLike,
) -> Float[Array, "..."]:
    r"""rho_dt of Eq. (3) (unit Beckmann normalisation) from the shipped table (module docstring).

    Args:
        cos_theta: cosine of the direction's polar angle, in [cos 75 deg, 1] (``table_domain()``).
        roughness: Beckmann m (> 0), dimensionless.
        eta: relative refractive index, in [1, 3].

    Returns:
        rho_dt, dimensionless, broadcast over the inputs, in their float dtype. When ``cos_theta`` is a
        concrete scalar (a measurement geometry) the cos axis is contracted once, outside the traced program.
    """
    t = _table()
    d = table_domain()
    cos_theta, roughness, eta = (np.asarray(a) if isinstance(a, (list, tuple)) else a for a in (cos_theta, roughness, eta))
    check_range("cos_theta", cos_theta, *d["cos_theta"])
    check_range("roughness", roughness, 0.0, float("inf"), lo_open=True, hi_open=True)
    check_range("eta", eta, *d["eta"])
    dtype = jnp.result_type(cos_theta, roughness, eta, float)
    m = jnp.asarray(roughness, dtype)
    e = jnp.asarray(eta, dtype)
    lnm_edges, eta_edges = t["lnm_edges"], t["eta_edges"]
    m_lo, m_hi = float(np.exp(lnm_edges[0])), float(np.exp(lnm_edges[-1]))
    # Double where: the table's argument stays in range, and so do the gradients of log and of the tail factor.
    inside_lo = m > m_lo
    above = m > m_hi
    m_tab = jnp.where(inside_lo, jnp.where(above, m_hi, m), m_lo)
    lnm = jnp.log(m_tab)
    tail = jnp.where(above, (m_hi / jnp.where(above, m, m_hi)) ** 2, 1.0)

    c_static = _concrete_scalar(cos_theta)
    if c_static is not None:
        coefs = jnp.asarray(_contract_cos(c_static), dtype)  # (P_m, P_eta, n, n)
        lnm, e = jnp.broadcast_arrays(lnm, e)
        im, xm = _locate(lnm, lnm_edges)
        ie, xe = _locate(e, eta_edges)
        block = coefs[im, ie]
        val = _clenshaw(_clenshaw(block, xe[..., None]), xm)  # block[..., j, k]: j over ln m, k over eta
    else:
        c = jnp.asarray(cos_theta, dtype)
        c, lnm, e = jnp.broadcast_arrays(c, lnm, e)
        coefs = jnp.asarray(t["coefs"], dtype)  # (P_c, P_m, P_eta, n, n, n)

        def one(args):
            cc, ll, ee = args
            ic, xc = _locate(cc, t["c_edges"])
            im, xm = _locate(ll, lnm_edges)
            ie, xe = _locate(ee, eta_edges)
            block = coefs[ic, im, ie]
            # block[..., i, j, k]: i over cos, j over ln m, k over eta
            return _clenshaw(_clenshaw(_clenshaw(block, xe[..., None, None]), xm[..., None]), xc)

        shape = c.shape
        flat = tuple(jnp.ravel(a) for a in (c, lnm, e))
        if flat[0].size > _BATCH:
            val = jax.lax.map(one, flat, batch_size=_BATCH).reshape(shape)
        else:
            val = one(flat).reshape(shape)
    return 1.0 - (1.0 - val) * tail


# --- building the table ------------------------------------------------------------------------------------


def _patch_nodes(edges: np.ndarray, n: int) -> np.ndarray:
    """Chebyshev points of the first kind on each patch, shape (P, n)."""
    x = np.cos(np.pi * (np.arange(n) + 0.5) / n)
    lo, hi = edges[:-1, None], edges[1:, None]
    return lo + (hi - lo) * (x[None, :] + 1.0) / 2.0


def _values_to_coefs(v: np.ndarray, n: int) -> np.ndarray:
    """Chebyshev coefficients from values at the first-kind points, along the last axis (discrete orthogonality)."""
    x = np.cos(np.pi * (np.arange(n) + 0.5) / n)
    tm = np.cos(np.arange(n)[:, None] * np.arccos(x)[None, :])  # T_j(x_k)
    w = np.full(n, 2.0 / n)
    w[0] = 1.0 / n
    return np.einsum("...k,jk->...j", v, tm) * w


def build(path=None, *, batch: int = 16384, progress=print) -> str:
    """Evaluate the quadrature on every patch's Chebyshev points and write the coefficient file (npz)."""
    import os
    import time

    from naraehon_fit.physics.rho_dt import N_FILL, N_PHI, N_TAU, rho_dt
    from naraehon_fit.outputs.report import atomic_write_bytes

    c_edges = np.cos(np.radians(np.asarray(_THETA_SPLITS_DEG)))
    lnm_edges = np.asarray(_LNM_EDGES)
    eta_edges = np.asarray(_ETA_EDGES)
    n = _N
    cn, ln, en = _patch_nodes(c_edges, n), _patch_nodes(lnm_edges, n), _patch_nodes(eta_edges, n)
    cc, mm, ee = np.meshgrid(cn.ravel(), np.exp(ln.ravel()), en.ravel(), indexing="ij")
    flat = [a.ravel() for a in (cc, mm, ee)]
    f = jax.jit(lambda c, m, e: rho_dt(c, m, e))
    out = np.empty(flat[0].size)
    t0 = time.perf_counter()
    for s in range(0, out.size, batch):
        k = min(batch, out.size - s)
        args = [jnp.asarray(np.pad(a[s : s + k], (0, batch - k), mode="edge"), jnp.float64) for a in flat]
        out[s : s + k] = np.asarray(f(*args))[:k]
        progress(f"rho_dt table: {s + k}/{out.size} nodes, {time.perf_counter() - t0:.0f} s")
    pc, pm, pe = c_edges.size - 1, lnm_edges.size - 1, eta_edges.size - 1
    v = out.reshape(pc, n, pm, n, pe, n).transpose(0, 2, 4, 1, 3, 5)  # (P_c, P_m, P_eta, n_c, n_m, n_eta)
    coefs = _values_to_coefs(v, n)  # eta axis
    coefs = np.moveaxis(_values_to_coefs(np.moveaxis(coefs, -2, -1), n), -1, -2)  # m axis
    coefs = np.moveaxis(_values_to_coefs(np.moveaxis(coefs, -3, -1), n), -1, -3)  # c axis
    if path is None:
        path = os.path.join(os.path.dirname(os.path.dirname(__file__)), "data", TABLE_FILE)
    import io

    buf = io.BytesIO()
    np.savez(
        buf,
        coefs=coefs,
        c_edges=c_edges,
        lnm_edges=lnm_edges,
        eta_edges=eta_edges,
        about=np.asarray(
            "rho_dt(cos theta, m, eta) of Eq. (3), unit Beckmann normalisation: piecewise Chebyshev coefficients "
            f"(degree {n - 1} per axis) of naraehon_fit.optics.rho_dt (n_tau={N_TAU}, n_phi={N_PHI}, "
            f"n_fill={N_FILL}) sampled at the first-kind Chebyshev points of each patch; axes cos theta, ln m, eta. "
            "Computed, not measured: rebuild with `python -m naraehon_fit.physics.rho_dt_table`."
        ),
    )
    atomic_write_bytes(path, buf.getvalue())
    return path


if __name__ == "__main__":
    jax.config.update("jax_enable_x64", True)
    print(build())
