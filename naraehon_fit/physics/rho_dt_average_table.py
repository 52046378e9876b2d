# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
r"""Tabulated hemispherical average of the boundary's transmittance, :math:`\bar\rho(m, \eta) = 2\int_0^1
\rho_{dt}(\mu)\,\mu\,d\mu` (Eq. 3): a piecewise Chebyshev interpolant of
:func:`naraehon_fit.physics.rho_dt.rho_dt_hemispherical_average`.

Why: a directional--hemispherical (integrating-sphere) measurement multiplies the subsurface term by this
average, and the quadrature evaluates 32 directions of the kink-split rho_dt (about 120,000 integrand points)
for each roughness and refractive index. In a fit of a grain series, where every fraction has its own roughness,
that was nearly all the cost of a residual evaluation (hematite GDS69, 7 fractions x 16 wavelengths: 29 ms for
the residuals and 144 ms for their Jacobian; 0.058 and 0.28 ms with the table; BENCHMARKS.md "real grain
series"). The table is a tensor-product Chebyshev polynomial of degree 15 per axis on each patch of
the rho_dt table's grid in ln m on [ln 1e-4, ln 1000] (:mod:`naraehon_fit.physics.rho_dt_table`, whose
docstring gives the reasons for the splits) and of a grid in eta on [1, 3] refined geometrically towards eta = 1
(:mod:`tools.build_rho_dt_average_table`). Outside the ln m
range the limits are used, as there: below m = 1e-4 the value at 1e-4 (the smooth-boundary limit, within
O(m^2)), above m = 1000 the tail 1 - rho_bar ~ 1/m^2 scaled from there.

Accuracy against the quadrature, gradients included: ``tests/physics/test_rho_dt_average_table.py``. The
coefficients are data shipped with the package (``naraehon_fit/data/rho_dt_average_table.npz``), built by
``python -m tools.build_rho_dt_average_table``.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.domain import check_range
from naraehon_fit.physics.rho_dt_table import clenshaw, locate, read_table

__all__ = ["N_MU", "TABLE_FILE", "average_table_domain", "rho_dt_average_table"]

TABLE_FILE = "rho_dt_average_table.npz"
#: Gauss--Legendre nodes in mu of the quadrature the table interpolates (rho_dt_hemispherical_average's default)
N_MU = 32


def _table() -> dict[str, np.ndarray]:
    return read_table(TABLE_FILE)


def average_table_domain() -> dict[str, tuple[float, float]]:
    """The table's domain: the ``eta`` interval (closed) and the ``m`` interval tabulated (any m > 0 is accepted;
    outside it the limits are used, see the module docstring)."""
    t = _table()
    return {
        "eta": (float(t["eta_edges"][0]), float(t["eta_edges"][-1])),
        "m": (float(np.exp(t["lnm_edges"][0])), float(np.exp(t["lnm_edges"][-1]))),
    }


def rho_dt_average_table(roughness: ArrayLike, eta: ArrayLike) -> Float[Array, "..."]:
    r""":math:`2\int_0^1\rho_{dt}(\mu)\mu\,d\mu` (unit Beckmann normalisation) from the shipped table.

    Args:
        roughness: Beckmann m (> 0), dimensionless.
        eta: relative refractive index, in [1, 3] (``average_table_domain()``).

    Returns:
        The average, dimensionless, broadcast over the inputs, in their float dtype.
    """
    t = _table()
    d = average_table_domain()
    roughness, eta = (np.asarray(a) if isinstance(a, (list, tuple)) else a for a in (roughness, eta))
    check_range("roughness", roughness, 0.0, float("inf"), lo_open=True, hi_open=True)
    check_range("eta", eta, *d["eta"])
    dtype = jnp.result_type(roughness, eta, float)
    m, e = jnp.broadcast_arrays(jnp.asarray(roughness, dtype), jnp.asarray(eta, dtype))
    m_lo, m_hi = d["m"]
    # Double where: the table's argument stays in range, and so do the gradients of log and of the tail factor.
    inside_lo = m > m_lo
    above = m > m_hi
    lnm = jnp.log(jnp.where(inside_lo, jnp.where(above, m_hi, m), m_lo))
    tail = jnp.where(above, (m_hi / jnp.where(above, m, m_hi)) ** 2, 1.0)
    im, xm = locate(lnm, t["lnm_edges"])
    ie, xe = locate(e, t["eta_edges"])
    block = jnp.asarray(t["coefs"], dtype)[im, ie]  # (..., n_m, n_eta)
    val = clenshaw(clenshaw(block, xe[..., None]), xm)
    return 1.0 - (1.0 - val) * tail
