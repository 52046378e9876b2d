# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""The azimuthally averaged Henyey-Greenstein redistribution function on the quadrature, with delta-M.

The phase function p(cos Theta), normalised as (1/4 pi) int p dOmega = 1, averaged over the azimuth, is

    h(mu, mu') = sum_l (2l + 1) chi_l P_l(mu) P_l(mu'),   chi_l = g^l (Henyey-Greenstein),

so that (1/2) int_{-1}^{1} h(mu, mu') dmu' = 1 (isotropic scattering: h = 1). The series is cut after L terms
by the delta-M method (Wiscombe 1977, J. Atmos. Sci. 34, 1408): the fraction f = g^L of the scattering is
a forward delta peak, counted as unscattered, and the rest has the moments chi*_l = (g^l - f) / (1 - f). The
medium then has the reduced albedo and optical thickness

    a* = a (1 - f) / (1 - a f),   tau* = tau (1 - a f).

Without delta-M, f = 0 (the series merely truncated).
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float

__all__ = ["delta_m_fraction", "delta_m_scaling", "redistribution"]


def _powers(g: Float[Array, ""], n: int) -> Float[Array, " n"]:
    """g^0 .. g^(n-1), by products (differentiable at g = 0, where a power with exponent 0 is not)."""
    out = [jnp.ones_like(g)]
    for _ in range(1, n):
        out.append(out[-1] * g)
    return jnp.stack(out)


def delta_m_fraction(g: Float[Array, ""], n_terms: int, delta_m: bool) -> Float[Array, ""]:
    """The delta-M forward fraction f = g^n_terms (0 without delta-M)."""
    if not delta_m:
        return jnp.zeros_like(g)
    return _powers(g, n_terms + 1)[-1]


def delta_m_scaling(
    albedo: Float[Array, ""], tau: Float[Array, ""], f: Float[Array, ""]
) -> tuple[Float[Array, ""], Float[Array, ""]]:
    """(a*, tau*) = (a (1 - f) / (1 - a f), tau (1 - a f)); 1 - a f > 0 for |g| < 1. tau = inf stays inf, with a
    zero (not NaN) derivative of tau* in a and f."""
    one_m_af = 1.0 - albedo * f
    finite = jnp.isfinite(tau)
    tau_star = jnp.where(finite, jnp.where(finite, tau, 0.0) * one_m_af, tau)
    return albedo * (1.0 - f) / one_m_af, tau_star


def _legendre(x: Float[Array, " k"], n: int) -> Float[Array, "n k"]:
    """P_0(x) .. P_{n-1}(x) by the three-term recurrence (l + 1) P_{l+1} = (2l + 1) x P_l - l P_{l-1}."""
    rows = [jnp.ones_like(x), x]
    for ell in range(1, n - 1):
        rows.append(((2 * ell + 1) * x * rows[-1] - ell * rows[-2]) / (ell + 1))
    return jnp.stack(rows[:n])


def redistribution(
    mu: Float[Array, " k"], g: Float[Array, ""], n_terms: int, f: Float[Array, ""]
) -> tuple[Float[Array, "k k"], Float[Array, "k k"]]:
    """(h+, h-): h+_ij = h(mu_i, mu_j) (same hemisphere), h-_ij = h(mu_i, -mu_j) (opposite hemispheres).

    Arguments:
        mu: the nodes, cosines in (0, 1].
        g: the Henyey-Greenstein asymmetry parameter, in (-1, 1).
        n_terms: the number L of Legendre terms (static, >= 2).
        f: the delta-M fraction (:func:`delta_m_fraction`).

    Returns:
        The two symmetric matrices, dimensionless.
    """
    p = _legendre(mu, n_terms)
    ell = jnp.arange(n_terms)
    chi = (_powers(g, n_terms) - f) / (1.0 - f)
    coef = (2 * ell + 1).astype(mu.dtype) * chi
    sign = jnp.where(ell % 2 == 0, 1.0, -1.0).astype(mu.dtype)
    h_plus = jnp.einsum("l,li,lj->ij", coef, p, p)
    h_minus = jnp.einsum("l,li,lj->ij", coef * sign, p, p)
    return h_plus, h_minus
