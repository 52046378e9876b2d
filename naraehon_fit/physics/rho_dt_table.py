# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
r"""Tabulated directional transmittance rho_dt(cos theta, m, eta) of Eq. (3): a piecewise Chebyshev interpolant
of the kink-split quadrature of :mod:`naraehon_fit.physics.rho_dt`.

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

Accuracy and cost against the quadrature: BENCHMARKS.md ("rho_dt"); ``tests/physics/test_rho_dt_table.py`` checks it
at random points of the domain, gradients included. The table is data shipped with the package
(``naraehon_fit/data/rho_dt_table.npz``); this module only evaluates it (the patch edges and coefficients are read
from the file). It is built by ``python tools/build_rho_dt_table.py``.
"""

from __future__ import annotations

import functools
import importlib.resources
from typing import cast

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.domain import check_range

__all__ = ["clenshaw", "in_table_domain", "locate", "read_table", "rho_dt_table", "table_domain"]

TABLE_FILE = "rho_dt_table.npz"

# Above this many points the general (traced cos theta) evaluation runs in batches, to bound the memory of the
# gathered coefficient blocks (N^3 per point).
_BATCH = 2048


@functools.cache
def read_table(name: str) -> dict[str, np.ndarray]:
    """The arrays of a table shipped in ``naraehon_fit/data`` (an npz file), read once per process."""
    ref = importlib.resources.files("naraehon_fit") / "data" / name
    with ref.open("rb") as fh, np.load(fh) as z:
        return {k: np.asarray(z[k]) for k in z.files}


def _table() -> dict[str, np.ndarray]:
    return read_table(TABLE_FILE)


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


def clenshaw(a: Array, x: Array) -> Array:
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


def locate(v: Array, edges: np.ndarray) -> tuple[Array, Array]:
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


def _concrete_scalar(x: ArrayLike) -> float | None:
    try:
        a = np.asarray(x)
    except (TypeError, jax.errors.TracerArrayConversionError):
        return None
    return float(a) if a.ndim == 0 else None


def _at_fixed_cos(cos_theta: float, lnm: Array, e: Array, dtype: jnp.dtype) -> Array:
    """The table at one concrete cos(theta), its c axis contracted in NumPy (:func:`_contract_cos`)."""
    t = _table()
    coefs = jnp.asarray(_contract_cos(cos_theta), dtype)  # (P_m, P_eta, n, n)
    lnm, e = jnp.broadcast_arrays(lnm, e)
    im, xm = locate(lnm, t["lnm_edges"])
    ie, xe = locate(e, t["eta_edges"])
    block = coefs[im, ie]
    return clenshaw(clenshaw(block, xe[..., None]), xm)  # block[..., j, k]: j over ln m, k over eta


def _at_traced_cos(c: Array, lnm: Array, e: Array, dtype: jnp.dtype) -> Array:
    """The table at traced (or array) cos(theta): the three axes evaluated per point, in batches beyond _BATCH."""
    t = _table()
    c, lnm, e = jnp.broadcast_arrays(c, lnm, e)
    coefs = jnp.asarray(t["coefs"], dtype)  # (P_c, P_m, P_eta, n, n, n)

    def one(args: tuple[Array, Array, Array]) -> Array:
        cc, ll, ee = args
        ic, xc = locate(cc, t["c_edges"])
        im, xm = locate(ll, t["lnm_edges"])
        ie, xe = locate(ee, t["eta_edges"])
        block = coefs[ic, im, ie]
        # block[..., i, j, k]: i over cos, j over ln m, k over eta
        return clenshaw(clenshaw(clenshaw(block, xe[..., None, None]), xm[..., None]), xc)

    shape = c.shape
    flat = (jnp.ravel(c), jnp.ravel(lnm), jnp.ravel(e))
    if flat[0].size > _BATCH:
        mapped = cast(Array, jax.lax.map(one, flat, batch_size=_BATCH))  # (lax.map is untyped)
        return mapped.reshape(shape)
    return one(flat).reshape(shape)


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
    cos_theta, roughness, eta = (
        np.asarray(a) if isinstance(a, (list, tuple)) else a for a in (cos_theta, roughness, eta)
    )
    check_range("cos_theta", cos_theta, *d["cos_theta"])
    check_range("roughness", roughness, 0.0, float("inf"), lo_open=True, hi_open=True)
    check_range("eta", eta, *d["eta"])
    dtype = jnp.result_type(cos_theta, roughness, eta, float)
    m = jnp.asarray(roughness, dtype)
    e = jnp.asarray(eta, dtype)
    lnm_edges = t["lnm_edges"]
    m_lo, m_hi = float(np.exp(lnm_edges[0])), float(np.exp(lnm_edges[-1]))
    # Double where: the table's argument stays in range, and so do the gradients of log and of the tail factor.
    inside_lo = m > m_lo
    above = m > m_hi
    m_tab = jnp.where(inside_lo, jnp.where(above, m_hi, m), m_lo)
    lnm = jnp.log(m_tab)
    tail = jnp.where(above, (m_hi / jnp.where(above, m, m_hi)) ** 2, 1.0)

    c_static = _concrete_scalar(cos_theta)
    if c_static is not None:
        val = _at_fixed_cos(c_static, lnm, e, dtype)
    else:
        val = _at_traced_cos(jnp.asarray(cos_theta, dtype), lnm, e, dtype)
    return 1.0 - (1.0 - val) * tail
