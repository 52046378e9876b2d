# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""The dipole diffusion profile of Jensen et al. 2001 (Eq. 4), its disk integral and its total, and the inverse
of the total in the reduced albedo."""

from __future__ import annotations

import math
from typing import cast

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.domain import check_range

__all__ = [
    "albedo_from_total",
    "diffuse_fresnel_reflectance",
    "dipole_disk",
    "dipole_profile",
    "dipole_total",
    "total_from_albedo",
]


# Above this index Jensen's polynomial fit of F_dr is replaced by the exact value: the two agree here (to 1e-16;
# their slopes differ by 1.4 %), and the fit grows past 1 at eta ~ 3.848, which would make A negative.
_ETA_FDR_SWITCH = 1.986050961701865672


def _fdr_fit(eta: Array) -> Array:
    """Jensen et al. 2001's fit F_dr = -1.440/eta^2 + 0.710/eta + 0.668 + 0.0636 eta (MODEL.md, Eq. 4)."""
    return -1.440 / (eta * eta) + 0.710 / eta + 0.668 + 0.0636 * eta


def _fdr_exact(eta: Array) -> Array:
    r"""Exact internal diffuse Fresnel reflectance of a smooth interface of relative index eta > 1:
    :math:`F_{dr} = 1 - (1 - \bar F)/\eta^2`, with :math:`\bar F = 2\int_0^1 F(\mu,\eta)\,\mu\,d\mu` the external
    hemispherical average of Eq. (7) in its classical closed form (Walsh; Stern 1964). Cancels near eta = 1:
    used only for eta > _ETA_FDR_SWITCH."""
    n = eta
    n2 = n * n
    n4m1 = (n2 - 1.0) * (n2 + 1.0)
    fbar = (
        0.5
        + (n - 1.0) * (3.0 * n + 1.0) / (6.0 * (n + 1.0) ** 2)
        + n2 * (n2 - 1.0) ** 2 / (n2 + 1.0) ** 3 * jnp.log((n - 1.0) / (n + 1.0))
        - 2.0 * n * n2 * (n2 + 2.0 * n - 1.0) / ((n2 + 1.0) * n4m1)
        + 8.0 * n2 * n2 * (n2 * n2 + 1.0) / ((n2 + 1.0) * n4m1 * n4m1) * jnp.log(n)
    )
    return 1.0 - (1.0 - fbar) / n2


def diffuse_fresnel_reflectance(eta: ArrayLike) -> Float[Array, "..."]:
    """Internal diffuse Fresnel reflectance F_dr(eta) of the dipole's boundary condition (Eq. 4), dimensionless.

    For eta <= 1.98605 (every material of Jensen 2001 and the pigments here) it is the fit used with Eq. (4),
    F_dr = -1.440/eta^2 + 0.710/eta + 0.668 + 0.0636 eta. Above, where that fit drifts from the exact value (by
    0.016 at eta = 3) and then exceeds 1 (eta > 3.848, A < 0: the dipole breaks down), the exact hemispherical
    average of the Fresnel reflectance is used; the switch is at the index where the two agree, so F_dr is
    continuous (its slope changes by 1.4 %).

    Args:
        eta: relative refractive index (>= 1).

    Returns:
        F_dr, dimensionless, in the dtype of ``eta``.
    """
    eta = jnp.asarray(eta)
    high = eta > _ETA_FDR_SWITCH
    # Double where: the exact form has log(0) at eta = 1, which must not reach the gradient of the fit branch.
    eta_high = jnp.where(high, eta, 2.0)
    return jnp.where(high, _fdr_exact(eta_high), _fdr_fit(eta))


def _boundary_a(eta: ArrayLike) -> Array:
    """A = (1 + F_dr)/(1 - F_dr), the boundary mismatch term of the dipole."""
    fdr = diffuse_fresnel_reflectance(eta)
    return (1.0 + fdr) / (1.0 - fdr)


@jax.custom_jvp
def _safe_sqrt(x: Array) -> Array:
    """sqrt(x) for x >= 0 whose derivative at exactly 0 is taken as 0 instead of +inf (a convention, as
    relu'(0) = 0): it keeps gradients finite at sigma_a = 0, the edge of the domain."""
    return jnp.sqrt(x)


@_safe_sqrt.defjvp
def _safe_sqrt_jvp(primals: tuple[Array], tangents: tuple[Array]) -> tuple[Array, Array]:
    (x,), (t,) = primals, tangents
    y = jnp.sqrt(x)
    pos = x > 0
    return y, jnp.where(pos, t / (2.0 * jnp.where(pos, y, 1.0)), 0.0)


@jax.custom_jvp
def _one_plus_sqrt_exp(s: Array) -> Array:
    """(1 + sqrt(s)) exp(-sqrt(s)) for s >= 0, with the exact derivative -exp(-sqrt(s))/2 (finite at s = 0)."""
    q = jnp.sqrt(s)
    return (1.0 + q) * jnp.exp(-q)


@_one_plus_sqrt_exp.defjvp
def _one_plus_sqrt_exp_jvp(primals: tuple[Array], tangents: tuple[Array]) -> tuple[Array, Array]:
    (s,), (t,) = primals, tangents
    q = jnp.sqrt(s)
    e = jnp.exp(-q)
    return (1.0 + q) * e, -0.5 * e * t


def _dipole_geometry(sigma_a: ArrayLike, sigma_s_prime: ArrayLike, eta: ArrayLike) -> tuple[Array, Array, Array, Array]:
    """alpha', sigma_tr^2, z_r, z_v of Eq. (4) (lengths in mm, coefficients in mm^-1)."""
    sigma_a = jnp.asarray(sigma_a)
    sigma_s_prime = jnp.asarray(sigma_s_prime)
    sigma_t = sigma_a + sigma_s_prime
    alpha = sigma_s_prime / sigma_t
    sigma_tr2 = 3.0 * sigma_a * sigma_t
    z_r = 1.0 / sigma_t
    z_v = z_r * (1.0 + (4.0 / 3.0) * _boundary_a(eta))
    return alpha, sigma_tr2, z_r, z_v


def _check_coefficients(sigma_a: ArrayLike, sigma_s_prime: ArrayLike, eta: ArrayLike) -> None:
    check_range("sigma_a", sigma_a, 0.0, float("inf"), hi_open=True, unit="mm^-1")
    check_range("sigma_s_prime", sigma_s_prime, 0.0, float("inf"), lo_open=True, hi_open=True, unit="mm^-1")
    check_range("eta", eta, 1.0, float("inf"), hi_open=True)


def dipole_profile(r: ArrayLike, sigma_a: ArrayLike, sigma_s_prime: ArrayLike, eta: ArrayLike) -> Float[Array, "..."]:
    r"""Diffuse reflectance profile R_d(r) of the dipole, Eq. (4), in mm^-2.

    .. math:: R_d(r) = \frac{\alpha'}{4\pi}\Big[z_r(1+\sigma_{tr}d_r)\frac{e^{-\sigma_{tr}d_r}}{d_r^3}
              + z_v(1+\sigma_{tr}d_v)\frac{e^{-\sigma_{tr}d_v}}{d_v^3}\Big]

    Args:
        r: distance between entry and exit points, mm (>= 0).
        sigma_a: absorption coefficient, mm^-1 (>= 0).
        sigma_s_prime: reduced scattering coefficient, mm^-1 (> 0).
        eta: relative refractive index (>= 1).

    Returns:
        R_d(r) in mm^-2, broadcast over the inputs.
    """
    check_range("r", r, 0.0, float("inf"), hi_open=True, unit="mm")
    _check_coefficients(sigma_a, sigma_s_prime, eta)
    r = jnp.asarray(r)
    alpha, sigma_tr2, z_r, z_v = _dipole_geometry(sigma_a, sigma_s_prime, eta)

    def pole(z: Array) -> Array:
        d2 = r * r + z * z
        d = jnp.sqrt(d2)
        return z * _one_plus_sqrt_exp(sigma_tr2 * d2) / (d2 * d)

    return alpha / (4.0 * math.pi) * (pole(z_r) + pole(z_v))


def _expm1_ratio(x: Array) -> Array:
    """(1 - e^{-x})/x for x >= 0, equal to 1 at x = 0 (double where)."""
    small = x == 0
    xs = jnp.where(small, 1.0, x)
    return jnp.where(small, 1.0, -jnp.expm1(-xs) / xs)


@jax.custom_jvp
def _disk_pole(a: Array, z: Array, s: Array) -> Array:
    r"""One pole's share of the disk integral, :math:`P = e^{-\sigma z} - z e^{-\sigma d}/d`, with
    :math:`\sigma = \sqrt{s}` (s = sigma_tr^2) and d = sqrt(a^2 + z^2).

    Written without cancellation at small a: with :math:`\Delta = d - z = a^2/(d + z)`,
    :math:`P = e^{-\sigma z}\,[\Delta/d - (z/d)\,\mathrm{expm1}(-\sigma\Delta)]`.

    P is analytic in s (the terms odd in sigma cancel between its two exponentials), so its derivative is
    given in closed form (below) rather than through sqrt(s), whose derivative is infinite at s = 0
    (sigma_a = 0); this keeps d/d sigma_a of the disk exact and finite there.
    """
    sigma = jnp.sqrt(s)
    d = jnp.sqrt(a * a + z * z)
    dmz = (a * a) / (d + z)
    e = jnp.exp(-sigma * z)
    return e * (dmz / d) - (z / d) * e * jnp.expm1(-sigma * dmz)


@_disk_pole.defjvp
def _disk_pole_jvp(primals: tuple[Array, Array, Array], tangents: tuple[Array, Array, Array]) -> tuple[Array, Array]:
    r"""Partial derivatives of P, each written as a sum of terms of one sign:

    * dP/da = z a (1 + sigma d) e^{-sigma d} / d^3 (= 2 pi a times this pole's share of R_d, as it must);
    * dP/dz = -e^{-sigma z} [sigma (1 - e^{-sigma Delta}) + e^{-sigma Delta} a^2 (sigma/d^2 + 1/d^3)];
    * dP/ds = (1/(2 sigma)) dP/dsigma = -(z Delta / 2) e^{-sigma z} (1 - e^{-sigma Delta})/(sigma Delta).
    """
    a, z, s = primals
    ta, tz, ts = tangents
    sigma = jnp.sqrt(s)
    d2 = a * a + z * z
    d = jnp.sqrt(d2)
    dmz = (a * a) / (d + z)
    e = jnp.exp(-sigma * z)
    edelta = jnp.exp(-sigma * dmz)
    em1 = jnp.expm1(-sigma * dmz)
    p = e * (dmz / d) - (z / d) * e * em1
    ed = e * edelta  # e^{-sigma d}
    dp_da = z * a * (1.0 + sigma * d) * ed / (d2 * d)
    dp_dz = -e * (sigma * (-em1) + edelta * (a * a) * (sigma / d2 + 1.0 / (d2 * d)))
    dp_ds = -0.5 * z * dmz * e * _expm1_ratio(sigma * dmz)
    return p, dp_da * ta + dp_dz * tz + dp_ds * ts


def dipole_disk(radius: ArrayLike, sigma_a: ArrayLike, sigma_s_prime: ArrayLike, eta: ArrayLike) -> Float[Array, "..."]:
    r"""Diffuse reflectance of a centred disk, :math:`\int_0^a R_d(r)\,2\pi r\,dr`, in closed form (dimensionless).

    .. math:: \frac{\alpha'}{2}\sum_{z\in\{z_r,z_v\}}\Big[e^{-\sigma_{tr}z}
              - \frac{z\,e^{-\sigma_{tr}\sqrt{a^2+z^2}}}{\sqrt{a^2+z^2}}\Big]   \quad\text{(MODEL.md)}

    evaluated in a form that keeps its digits at small radius (the textbook form cancels there).
    ``radius = inf`` gives :func:`dipole_total`.

    Args:
        radius: disk radius a, mm (> 0, may be ``inf``).
        sigma_a: absorption coefficient, mm^-1 (>= 0).
        sigma_s_prime: reduced scattering coefficient, mm^-1 (> 0).
        eta: relative refractive index (>= 1).

    Returns:
        The disk's diffuse reflectance, dimensionless, broadcast over the inputs.
    """
    check_range("radius", radius, 0.0, float("inf"), unit="mm")
    _check_coefficients(sigma_a, sigma_s_prime, eta)
    a = jnp.asarray(radius)
    alpha, sigma_tr2, z_r, z_v = _dipole_geometry(sigma_a, sigma_s_prime, eta)
    sigma_tr = _safe_sqrt(sigma_tr2)
    finite = jnp.isfinite(a)
    a_safe = jnp.where(finite, a, 1.0)
    a_safe, z_r, z_v, sigma_tr2 = jnp.broadcast_arrays(a_safe, z_r, z_v, sigma_tr2)
    part = _disk_pole(a_safe, z_r, sigma_tr2) + _disk_pole(a_safe, z_v, sigma_tr2)
    total = jnp.exp(-sigma_tr * z_r) + jnp.exp(-sigma_tr * z_v)
    return 0.5 * alpha * jnp.where(finite, part, total)


def total_from_albedo(alpha: ArrayLike, eta: ArrayLike) -> Float[Array, "..."]:
    r"""Total diffuse reflectance of the dipole as a function of the reduced albedo alpha' alone:

    .. math:: R = \frac{\alpha'}{2}\big(e^{-u} + e^{-\kappa u}\big),\quad u = \sigma_{tr}z_r = \sqrt{3(1-\alpha')},
              \quad \kappa = 1 + 4A/3.

    Args:
        alpha: reduced albedo alpha' = sigma_s'/(sigma_a + sigma_s'), in [0, 1].
        eta: relative refractive index (>= 1).

    Returns:
        R, dimensionless, broadcast over the inputs.
    """
    check_range("alpha", alpha, 0.0, 1.0)
    check_range("eta", eta, 1.0, float("inf"), hi_open=True)
    alpha = jnp.asarray(alpha)
    return _total_from_albedo_unchecked(alpha, eta)


def _total_from_albedo_unchecked(alpha: Array, eta: ArrayLike) -> Array:
    u = _safe_sqrt(3.0 * (1.0 - alpha))
    kappa = _kappa(eta)
    return 0.5 * alpha * (jnp.exp(-u) + jnp.exp(-kappa * u))


def dipole_total(sigma_a: ArrayLike, sigma_s_prime: ArrayLike, eta: ArrayLike) -> Float[Array, "..."]:
    r"""Total diffuse reflectance :math:`\int_0^\infty R_d(r)\,2\pi r\,dr = \frac{\alpha'}{2}(e^{-\sigma_{tr}z_r}
    + e^{-\sigma_{tr}z_v})` (dimensionless). Depends on sigma_a and sigma_s' only through alpha'.

    Near sigma_a = 0 the total falls as -sqrt(sigma_a): its true derivative in sigma_a is -inf at exactly 0. There
    the gradient follows the convention of :func:`_safe_sqrt` (d sqrt/dx = 0 at x = 0), leaving only the
    alpha' term, -R/sigma_s'; it is exact for every sigma_a > 0. Fitters keep sigma_a > 0 by reparametrisation.

    Args:
        sigma_a: absorption coefficient, mm^-1 (>= 0).
        sigma_s_prime: reduced scattering coefficient, mm^-1 (> 0).
        eta: relative refractive index (>= 1).

    Returns:
        The total diffuse reflectance, dimensionless, broadcast over the inputs.
    """
    _check_coefficients(sigma_a, sigma_s_prime, eta)
    alpha, sigma_tr2, z_r, z_v = _dipole_geometry(sigma_a, sigma_s_prime, eta)
    sigma_tr = _safe_sqrt(sigma_tr2)
    return 0.5 * alpha * (jnp.exp(-sigma_tr * z_r) + jnp.exp(-sigma_tr * z_v))


# --- inverse of the total in alpha' -------------------------------------------------------------------------

_SQRT3 = math.sqrt(3.0)


def _total_of_u(u: Array, kappa: Array) -> tuple[Array, Array]:
    """R(u) and dR/du with alpha' = 1 - u^2/3, u in [0, sqrt 3]."""
    alpha = 1.0 - u * u / 3.0
    e1 = jnp.exp(-u)
    e2 = jnp.exp(-kappa * u)
    s = e1 + e2
    ds = -e1 - kappa * e2
    return 0.5 * alpha * s, 0.5 * (-(2.0 / 3.0) * u * s + alpha * ds)


def _solve_u(total: Array, kappa: Array, iterations: int = 40) -> Array:
    """Safeguarded Newton (bisection fallback) for R(u) = total on [0, sqrt 3]; R is decreasing in u."""
    lo = jnp.zeros_like(total)
    hi = jnp.full_like(total, _SQRT3)
    # Start from the small-u expansion R ~ 1 - (1 + kappa) u / 2, clamped into the bracket.
    u = jnp.clip(2.0 * (1.0 - total) / (1.0 + kappa), 0.0, _SQRT3)

    def body(_: int, state: tuple[Array, Array, Array]) -> tuple[Array, Array, Array]:
        u, lo, hi = state
        r, dr = _total_of_u(u, kappa)
        f = r - total
        # f > 0 means R(u) too large: the root lies at larger u.
        lo = jnp.where(f > 0, u, lo)
        hi = jnp.where(f > 0, hi, u)
        step = f / jnp.where(dr != 0, dr, -1.0)
        u_new = u - step
        inside = (u_new > lo) & (u_new < hi)
        u_new = jnp.where(inside, u_new, 0.5 * (lo + hi))
        u_new = jnp.where(f == 0, u, u_new)
        return u_new, lo, hi

    # (fori_loop is untyped: its result has the type of its initial state)
    u, _, _ = cast("tuple[Array, Array, Array]", jax.lax.fori_loop(0, iterations, body, (u, lo, hi)))
    return u


def _kappa(eta: ArrayLike) -> Array:
    return 1.0 + (4.0 / 3.0) * _boundary_a(eta)


def _polish_small_albedo(alpha: Array, total: Array, kappa: Array, steps: int = 5) -> Array:
    """Newton steps in alpha' itself where alpha' < 1/2: 1 - u^2/3 cancels as u -> sqrt 3 (alpha' -> 0),
    whereas R ~ alpha' there, so steps on R(alpha') restore the relative precision of a small alpha'. The start
    is off by ~eps in absolute terms, so one (quadratic) step leaves ~eps^2, which is still large next to an
    alpha' far below eps (float32, total ~ 1e-16): a few steps make it exact in relative terms."""
    small = alpha < 0.5
    a = jnp.where(small, alpha, 0.25)
    for _ in range(steps):
        u = jnp.sqrt(3.0 * (1.0 - a))
        e1 = jnp.exp(-u)
        e2 = jnp.exp(-kappa * u)
        h = 0.5 * (e1 + kappa * e2) * 1.5 / u  # du/dalpha' = -3/(2u)
        dr = 0.5 * (e1 + e2) + a * h
        # a - (R(a) - total)/R'(a) with R = a (e1 + e2)/2, rearranged to (total + a^2 h)/R': the same Newton
        # step without the cancellation between a and its correction.
        a = (total + a * a * h) / dr
    return jnp.where(small, a, alpha)


@jax.custom_jvp
def _albedo_from_total(total: Array, eta: Array) -> Array:
    kappa = _kappa(eta)
    u = _solve_u(total, kappa)
    return _polish_small_albedo(1.0 - u * u / 3.0, total, kappa)


@_albedo_from_total.defjvp
def _albedo_from_total_jvp(primals: tuple[Array, Array], tangents: tuple[Array, Array]) -> tuple[Array, Array]:
    total, eta = primals
    t_total, t_eta = tangents
    kappa, t_kappa = jax.jvp(_kappa, (eta,), (t_eta,))
    u = _solve_u(total, kappa)
    alpha = _polish_small_albedo(1.0 - u * u / 3.0, total, kappa)
    # Implicit function theorem on R(u, kappa) = total, in u where R is analytic (dR/du < 0 on [0, sqrt 3]).
    _, dr_du = _total_of_u(u, kappa)
    dr_dkappa_t = 0.5 * alpha * (-u * jnp.exp(-kappa * u)) * t_kappa
    du = (t_total - dr_dkappa_t) / dr_du
    return alpha, -(2.0 / 3.0) * u * du


def albedo_from_total(total: ArrayLike, eta: ArrayLike) -> Float[Array, "..."]:
    """Reduced albedo alpha' whose dipole total diffuse reflectance (:func:`dipole_total`) is ``total``.

    Exact inverse of :func:`total_from_albedo` (safeguarded Newton in u = sqrt(3(1 - alpha')), where R is
    analytic, to machine precision), differentiable by the implicit function theorem.

    Args:
        total: total diffuse reflectance in [0, 1).
        eta: relative refractive index (>= 1).

    Returns:
        alpha', dimensionless, in [0, 1), broadcast over the inputs.
    """
    check_range("total", total, 0.0, 1.0, hi_open=True)
    check_range("eta", eta, 1.0, float("inf"), hi_open=True)
    total, eta = jnp.broadcast_arrays(jnp.asarray(total), jnp.asarray(eta))
    dtype = jnp.result_type(total, eta, float)
    return _albedo_from_total(total.astype(dtype), eta.astype(dtype))
