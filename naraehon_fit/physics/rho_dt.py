# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
r"""Directional transmittance of the rough dielectric boundary, Eq. (3), by kink-split quadrature in slope space.

Eq. (3) is :math:`\rho_{dt}(\omega_o) = 1 - \int f_r(\omega_o, \omega_i)\cos\theta_i\,d\omega_i` with the
Torrance--Sparrow f_r of Eq. (5): Beckmann D (Eq. 8), V-cavity G (Eq. 6) and Fresnel F (Eq. 7).

Change of variables (half vector h at polar angle alpha, azimuth phi from the plane of omega_o): with the unit
Beckmann distribution and tau = (tan(alpha)/m)^2, :math:`D\cos\alpha\,d\omega_h = e^{-\tau}d\tau\,d\phi/(2\pi)`,
and :math:`d\omega_i = 4(o\cdot h)\,d\omega_h`, so that

.. math:: \int f_r\cos\theta_i\,d\omega_i = \frac{1}{\pi}\int_0^\infty e^{-\tau}\int_0^\pi F(o\cdot h)\,
          \max\!\Big(0, \min\Big(\frac{o\cdot h}{c\cos\alpha}, 2, \frac{2\cos\theta_i}{c}\Big)\Big)\,d\phi\,d\tau,

c = cos(theta_o), :math:`o\cdot h = \sin\theta_o\sin\alpha\cos\phi + c\cos\alpha` and
:math:`\cos\theta_i = 2(o\cdot h)\cos\alpha - c`. The three terms of the min are G (o.h)/(c cos alpha) for the
three branches of Eq. (6); max(0, .) is the visibility cut-off cos(theta_i) > 0.

For fixed alpha the integrand is a function of x = o.h alone, which is linear in cos(phi), and it has kinks at
closed-form x: the cut-off x_0 = c/(2 cos alpha), and the corners of the min,
x = 2c cos(alpha)/(4cos^2 alpha - 1) and x = 2c cos(alpha) when cos^2 alpha > 1/2, else x = c/cos(alpha).
Gauss--Legendre on the (at most three) phi pieces between them converges exponentially (with a single
corner, the spare piece halves the first one).

The remaining integral over tau has (tau - tau*)^{3/2} singularities where a kink enters [0, pi] at phi = 0 or
pi. Those alpha are also closed form: (90 deg -+ theta_o)/3, (90 deg - theta_o)/2, 90 deg - theta_o,
45 deg, theta_o, and the upper end (90 deg + theta_o)/2, beyond which every reflected direction is below the
horizon (the kinks at 90 deg - theta_o, 45 deg and theta_o only exist for theta_o > 45 deg). The tau axis is
split there, truncated at TAU_CUT where e^{-tau} is negligible, and the widest remaining gaps (in
log(tau) + tau/k: near grazing the integrand varies on the scale of the small critical tau) are split further,
using the slots of the critical points a geometry lacks plus ``n_fill`` more. Each piece [a, b] is integrated
with Gauss--Legendre in t after tau = a (b/a)^s (a > 0; tau = b s on the first piece),
s = (1 - cos(pi t))/2, which makes the half-integer-power end singularities smooth.

Accuracy and cost of the settings: ``benchmarks/bench_rho_dt.py`` and BENCHMARKS.md ("rho_dt").
"""

from __future__ import annotations

import functools
import itertools
import math
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.domain import check_range
from naraehon_fit.physics.fresnel import fresnel_unchecked
from naraehon_fit.physics.microfacet import Normalization, check_normalization
from naraehon_fit.physics.rho_dt_average_table import N_MU, average_table_domain, rho_dt_average_table
from naraehon_fit.physics.rho_dt_table import rho_dt_table, table_domain

Method = Literal["quadrature", "table", "auto"]

__all__ = ["rho_dt", "rho_dt_hemispherical_average"]

# Default quadrature orders: Gauss--Legendre nodes per tau piece and per phi piece. The fastest setting that meets
# |error| <= 1e-8 over theta in [0, 89.5] deg, m in [0.01, 1], eta in [1.05, 3] (BENCHMARKS.md, "rho_dt").
N_TAU = 14
N_PHI = 10
# e^{-tau} is dropped beyond tau = TAU_CUT: the neglected part of the reflected fraction is below 2 e^{-TAU_CUT}.
TAU_CUT = 24.0
# Extra split points above the critical ones (see _tau_breakpoints).
N_FILL = 2
# Weight of tau against log(tau) in the gap measure w = log(tau) + _W_LIN tau of _tau_breakpoints.
_W_LIN = 0.15
# Below this tau the gap measure does not resolve (no critical tau is that small for theta <= 89.5 deg).
_TAU_FLOOR = 1e-8
_F32_COS_FLOOR = 1e-4
_F64_COS_FLOOR = 1e-10


@functools.cache
def _gauss_legendre01(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss--Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


@functools.cache
def _tau_rule(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes s(t) = (1 - cos(pi t))/2 and weights w ds/dt of the end-smoothing map on [0, 1]."""
    t, w = _gauss_legendre01(n)
    return 0.5 * (1.0 - np.cos(np.pi * t)), w * 0.5 * np.pi * np.sin(np.pi * t)


def _safe_sqrt(x: Array) -> Array:
    """sqrt(max(x, 0)) with a finite gradient at 0 (double where)."""
    pos = x > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, x, 1.0)), 0.0)


def _phi_of(x: Array, a: Array, b: Array) -> Array:
    """Azimuth phi in [0, pi] at which o.h = a cos(phi) + b equals x (0 above the range, pi below it)."""
    live = a > 0
    u = jnp.where(live, (x - b) / jnp.where(live, a, 1.0), jnp.sign(x - b) * 2.0)
    inside = jnp.abs(u) < 1
    acos = jnp.arccos(jnp.where(inside, u, 0.0))
    return jnp.where(inside, acos, jnp.where(u >= 1, 0.0, math.pi))


def _tau_breakpoints(c: Array, s: Array, m: Array, dtype: jnp.dtype, n_fill: int) -> Array:
    """Sorted split points of [0, T] in tau, shape (..., 8 + n_fill): 0, six critical or fill points, n_fill
    fill points, T."""
    beta = jnp.arctan2(s, c)
    q = 0.5 * math.pi
    deep = beta > 0.25 * math.pi  # the kinks at 90 deg - theta_o, 45 deg and theta_o exist only beyond 45 deg
    cpos = c > 0
    cs = jnp.where(cpos, c, 1.0)
    ss = jnp.where(s > 0, s, 1.0)
    # tan of each critical alpha, written without tan() of angles near 90 deg.
    tans = [
        (jnp.tan((q - beta) / 3.0), True),
        (c / (1.0 + s), True),  # tan((90 - theta_o)/2)
        (jnp.where(s > 0, c / ss, 0.0), deep),  # tan(90 - theta_o)
        (jnp.tan((q + beta) / 3.0), True),
        (jnp.ones_like(c), deep),  # tan(45 deg)
        (s / cs, deep & cpos),  # tan(theta_o)
    ]
    m2 = m * m
    # Upper end: tan((90 + theta_o)/2) = (1 + s)/c, infinite at grazing.
    t_end = (1.0 + s) / cs
    tau_end = jnp.where(cpos, t_end * t_end / m2, jnp.inf)
    top = jnp.minimum(tau_end, jnp.asarray(TAU_CUT, dtype))
    critical: list[Array] = []
    for t, active in tans:
        tau = t * t / m2
        critical.append(jnp.where(active & (tau < top), tau, top))
    zero = jnp.zeros_like(top)[..., None]
    tops = jnp.broadcast_to(top[..., None], top.shape + (n_fill + 1,))
    pts = jnp.sort(jnp.concatenate([zero, jnp.stack(critical, axis=-1), tops], axis=-1), axis=-1)
    # The slots of critical points that this geometry does not have (sorted to the top end as copies of T)
    # and n_fill more points split the widest gaps, one at a time, measured in w = log(tau) + _W_LIN tau:
    # geometric where the integrand varies on the scale of the (small) critical tau themselves, linear where
    # e^{-tau} varies. The first piece [0, tau_1] counts as a gap of max(1, tau_1) in w.
    k = pts.shape[-1]
    for _ in range(6 + n_fill):
        spare = pts[..., k - 2] >= top  # a copy of T is free to be moved
        pos = jnp.maximum(pts, _TAU_FLOOR)  # critical points at tau ~ 0 (grazing) leave no gap to fill
        w = jnp.log(pos) + _W_LIN * pos
        w = w.at[..., 0].set(w[..., 1] - jnp.maximum(1.0, pts[..., 1]))
        gaps = w[..., 1:] - w[..., :-1]
        j = jnp.argmax(gaps, axis=-1)[..., None]
        w_mid = 0.5 * (jnp.take_along_axis(w, j, -1) + jnp.take_along_axis(w, j + 1, -1))[..., 0]
        y = jnp.where(w_mid < 1.0, w_mid - 0.5, jnp.log(jnp.maximum(w_mid / _W_LIN, 1.0)))
        for _ in range(8):  # Newton on y + k e^y = w (y = log tau): convex, converges monotonically
            ey = _W_LIN * jnp.exp(y)
            y = y - (y + ey - w_mid) / (1.0 + ey)
        new = jnp.clip(jnp.exp(y), 0.0, top)
        pts = pts.at[..., k - 2].set(jnp.where(spare, new, pts[..., k - 2]))
        pts = jnp.sort(pts, axis=-1)
    return pts


def _tau_nodes(c: Array, s: Array, m: Array, dtype: jnp.dtype, n_tau: int, n_fill: int) -> tuple[Array, Array]:
    """Nodes tau and weights w e^{-tau} of the slope axis, shape (..., P * n_tau): Gauss--Legendre on each piece
    between the split points of :func:`_tau_breakpoints`, after the end-smoothing map."""
    bp = _tau_breakpoints(c, s, m, dtype, n_fill)
    lo, hi = bp[..., :-1, None], bp[..., 1:, None]
    st, wt = _tau_rule(n_tau)
    st = jnp.asarray(st, dtype)
    wt = jnp.asarray(wt, dtype)
    # Pieces away from 0 are mapped geometrically, tau = lo (hi/lo)^s: the integrand varies on the scale of
    # the critical tau themselves (terms in cos(theta_o)/(m sqrt(tau)) near grazing angles).
    geo = lo > 0
    lo_s = jnp.where(geo, lo, 1.0)
    log_r = jnp.where(geo, jnp.log(jnp.where(geo, hi, 1.0) / lo_s), 0.0)
    tau_geo = lo_s * jnp.exp(log_r * st)
    tau_lin = lo + (hi - lo) * st
    tau = jnp.where(geo, tau_geo, tau_lin)
    jac = jnp.where(geo, tau_geo * log_r, hi - lo)
    tau = tau.reshape(*bp.shape[:-1], -1)
    wtau = (jac * wt).reshape(tau.shape) * jnp.exp(-tau)
    return tau, wtau


def _reflected_fraction(cos_o: Array, m: Array, eta: Array, n_tau: int, n_phi: int, n_fill: int) -> Array:
    r"""\int f_r(\omega_o, \omega_i) cos(theta_i) d\omega_i for the unit Beckmann distribution (module docstring)."""
    dtype = jnp.result_type(cos_o, m, eta, float)
    c = jnp.asarray(cos_o, dtype)
    m = jnp.asarray(m, dtype)
    eta = jnp.asarray(eta, dtype)
    s = _safe_sqrt((1.0 - c) * (1.0 + c))
    tau, wtau = _tau_nodes(c, s, m, dtype, n_tau, n_fill)

    # Half-vector geometry at each tau node, with a phi axis appended.
    ce = c[..., None, None]
    se = s[..., None, None]
    me = m[..., None, None]
    ee = eta[..., None, None]
    tau_e = tau[..., None]
    ch = 1.0 / jnp.sqrt(1.0 + me * me * tau_e)
    sh = me * _safe_sqrt(tau_e) * ch
    a = se * sh
    b = ce * ch
    # Below cos(theta_o) = 1e-9 (theta_o within 6e-8 deg of grazing) the two ratios are formed with 1e-9: their
    # min with 2 is then already 2, its grazing limit, and neither they nor their gradients overflow.
    cs = jnp.maximum(ce, jnp.asarray(1e-9, dtype))
    # Kinks in x = o.h (module docstring); the corners collapse onto one point when cos^2 alpha <= 1/2.
    ch2 = ch * ch
    low_slope = ch2 > 0.5
    x13 = 2.0 * ch * ce / jnp.where(low_slope, 4.0 * ch2 - 1.0, 1.0)
    x_lo = jnp.where(low_slope, x13, ce / ch)
    x_cut = ce / (2.0 * ch)
    phi_lo = _phi_of(x_lo, a, b)
    # With a single corner (cos^2 alpha <= 1/2) the spare piece halves [0, phi_lo] instead.
    phi_hi = jnp.where(low_slope, _phi_of(2.0 * ce * ch, a, b), 0.5 * phi_lo)
    phi_edges = [jnp.zeros_like(a), phi_hi, phi_lo, _phi_of(x_cut, a, b)]
    sp, wp = _gauss_legendre01(n_phi)
    sp = jnp.asarray(sp, dtype)
    wp = jnp.asarray(wp, dtype)
    inner = 0.0
    for p0, p1 in itertools.pairwise(phi_edges):
        width = p1 - p0
        phi = p0 + width * sp
        x = a * jnp.cos(phi) + b
        t1 = x / (cs * ch)
        t3 = (4.0 * ch * x - 2.0 * ce) / cs
        g_term = jnp.maximum(jnp.minimum(jnp.minimum(t1, 2.0), t3), 0.0)
        f = fresnel_unchecked(jnp.clip(x, 0.0, 1.0), ee)
        inner = inner + width[..., 0] * jnp.sum(f * g_term * wp, axis=-1)
    return jnp.sum(wtau * inner, axis=-1) / math.pi


def rho_dt(
    cos_theta: ArrayLike,
    roughness: ArrayLike,
    eta: ArrayLike,
    normalization: Normalization = "unit",
    *,
    n_tau: int = N_TAU,
    n_phi: int = N_PHI,
    n_fill: int = N_FILL,
    method: Method = "quadrature",
) -> Float[Array, "..."]:
    r"""Directional transmittance of the rough boundary, Eq. (3):
    :math:`\rho_{dt}(\omega) = 1 - \int f_r(\omega, \omega_i)\,(n\cdot\omega_i)\,d\omega_i`,
    with f_r the Torrance--Sparrow BRDF of Eqs. (5)--(8).

    Integrated over half vectors with the integrand split at its kinks in closed form (module docstring):
    within 1e-8 absolute of a reference integration for theta in [0, 89.5] deg, m in [0.01, 1],
    eta in [1.05, 3] with the default orders (BENCHMARKS.md), and finite, with finite gradients, on the
    whole domain (theta in [0, 90] deg, any m > 0, eta >= 1).

    Args:
        cos_theta: cosine of the direction's polar angle, in [0, 1].
        roughness: Beckmann m (> 0), dimensionless.
        eta: relative refractive index (>= 1).
        normalization: ``"unit"`` (default) or ``"paper"`` (Eq. 8 as printed; warns, and can give rho_dt < 0).
        n_tau: Gauss--Legendre nodes on each of the 7 + n_fill pieces of the slope axis tau = (tan(theta_h)/m)^2.
        n_phi: Gauss--Legendre nodes on each of the 3 azimuthal pieces between kinks.
        n_fill: extra split points of the slope axis, placed in its widest gaps.
        method: ``"quadrature"`` (default: the integral above), ``"table"`` (the shipped piecewise Chebyshev
            table of this quadrature, :mod:`naraehon_fit.physics.rho_dt_table`: within ~2e-8 of it for theta <= 75 deg and
            eta in [1, 3], ~10x cheaper to evaluate and far cheaper to compile and differentiate) or ``"auto"``
            (the table where cos_theta and eta are concrete and inside its domain, else the quadrature).

    Returns:
        rho_dt, dimensionless (in [0, 1] for ``"unit"``), broadcast over the inputs, in their float dtype.
    """
    factor = check_normalization(normalization)
    if method not in ("quadrature", "table", "auto"):
        raise ValueError(f"method {method!r}: valid values are 'quadrature', 'table' and 'auto'")
    if method == "auto":
        method = "table" if _table_applies(cos_theta, eta) else "quadrature"
    if method == "table":
        return 1.0 - (factor * math.pi) * (1.0 - rho_dt_table(cos_theta, roughness, eta))
    check_range("cos_theta", cos_theta, 0.0, 1.0)
    check_range("roughness", roughness, 0.0, float("inf"), lo_open=True, hi_open=True)
    check_range("eta", eta, 1.0, float("inf"), hi_open=True)
    c, m, e = jnp.broadcast_arrays(jnp.asarray(cos_theta), jnp.asarray(roughness), jnp.asarray(eta))
    # The slope-axis split points crowd at tau ~ cos^2 near grazing, which the dtype cannot resolve below a
    # floor: within ~0.006 deg (float32) or ~6e-9 deg (float64) of grazing the direction is evaluated at the
    # floor (gradient 0 in cos below it), which keeps values and gradients finite.
    floor = _F32_COS_FLOOR if jnp.result_type(c, m, e) == jnp.float32 else _F64_COS_FLOOR
    c = jnp.maximum(c, floor)  # a Python float: keeps c's (possibly weak) dtype
    return 1.0 - (factor * math.pi) * _reflected_fraction(c, m, e, n_tau, n_phi, n_fill)


def _concrete_within(x: ArrayLike, interval: tuple[float, float]) -> bool:
    """Whether ``x`` is concrete (not traced), not empty and inside the closed ``interval``."""
    try:
        v = np.asarray(x, dtype=np.float64)
    except (TypeError, jax.errors.TracerArrayConversionError):
        return False
    return bool(v.size and np.all((v >= interval[0]) & (v <= interval[1])))


def _table_applies(cos_theta: ArrayLike, eta: ArrayLike) -> bool:
    """Whether cos_theta and eta are concrete and inside the rho_dt table's domain (``method="auto"``)."""
    d = table_domain()
    return _concrete_within(cos_theta, d["cos_theta"]) and _concrete_within(eta, d["eta"])


def rho_dt_hemispherical_average(
    roughness: ArrayLike,
    eta: ArrayLike,
    normalization: Normalization = "unit",
    *,
    n_mu: int = N_MU,
    n_tau: int = N_TAU,
    n_phi: int = N_PHI,
    n_fill: int = N_FILL,
    method: Method = "quadrature",
) -> Float[Array, "..."]:
    r"""Cosine-weighted hemispherical average :math:`2\int_0^1 \rho_{dt}(\mu)\,\mu\,d\mu` (dimensionless), Eq. (3).

    It is the factor that a directional--hemispherical (integrating-sphere) measurement applies to the light
    leaving the subsurface term. Gauss--Legendre with ``n_mu`` nodes in mu = cos(theta), or the shipped table of
    that quadrature at its default orders (:mod:`naraehon_fit.physics.rho_dt_average_table`: within 2.4e-10 of it
    at random points of m in [1e-4, 1e3], eta in [1, 3], 4e-8 at eta = 1 exactly; a fit's residuals with it are
    some 500x cheaper).

    Args:
        roughness: Beckmann m (> 0).
        eta: relative refractive index (>= 1).
        normalization: of the Beckmann distribution, ``"unit"`` or ``"paper"``.
        n_mu: Gauss--Legendre nodes in mu.
        n_tau: as in :func:`rho_dt`.
        n_phi: as in :func:`rho_dt`.
        n_fill: as in :func:`rho_dt`.
        method: ``"quadrature"`` (default), ``"table"`` (eta in [1, 3]; the orders must be the defaults) or
            ``"auto"`` (the table where eta is concrete and inside its domain and the orders are the defaults).

    Returns:
        The average, dimensionless, broadcast over ``roughness`` and ``eta``.
    """
    factor = check_normalization(normalization)
    defaults = (n_mu, n_tau, n_phi, n_fill) == (N_MU, N_TAU, N_PHI, N_FILL)
    if method not in ("quadrature", "table", "auto"):
        raise ValueError(f"method {method!r}: valid values are 'quadrature', 'table' and 'auto'")
    if method == "auto":
        method = "table" if defaults and _concrete_within(eta, average_table_domain()["eta"]) else "quadrature"
    if method == "table":
        if not defaults:
            raise ValueError("method='table' tabulates the default orders; pass method='quadrature' with other orders")
        return 1.0 - (factor * math.pi) * (1.0 - rho_dt_average_table(roughness, eta))
    mu, w = _gauss_legendre01(n_mu)
    m = jnp.asarray(roughness)[..., None]
    e = jnp.asarray(eta)[..., None]
    dtype = jnp.result_type(m, e, float)
    mu = jnp.asarray(mu, dtype)
    r = rho_dt(mu, m, e, "unit", n_tau=n_tau, n_phi=n_phi, n_fill=n_fill)
    r = 1.0 - (factor * math.pi) * (1.0 - r)
    return 2.0 * jnp.sum(r * mu * jnp.asarray(w, dtype), axis=-1)
