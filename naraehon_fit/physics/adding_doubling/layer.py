# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""One homogeneous layer: the thin-layer start by diamond initialisation, and doubling to any optical thickness.

Operators act on *fluxes* per node, f_i = 2 w_i mu_i L_i (L the azimuthally averaged radiance): a column j is
the response to unit flux in direction j, so the adding relations are plain matrix products and a
non-absorbing layer has columns of R + T summing to 1. The transmission is kept as its unscattered part, the
vector t (a diagonal), plus the scattered part Td, so that neither loses digits to cancellation (float32).

Thin layer (Wiscombe 1976, Prahl 1995 eq. 2.36ff): the discrete-ordinate equations of a layer,
d f+/dtau = -alpha f+ + beta f-, d f-/dtau = -beta f+ + alpha f-, with

    alpha = M^-1 - (a/2) W H+ M^-1,   beta = (a/2) W H- M^-1    (M = diag(mu), W = diag(w)),

are integrated over a thickness d by the diamond (trapezoid) rule. With A = (d/2) alpha, B = (d/2) beta,
E = (I + A)^-1 B and G = I + A - B E:

    R = 2 E G^-1,   T = 2 G^-1 - I,

whose unscattered part is t = (1 - d / 2mu) / (1 + d / 2mu), and Td = 2 G^-1 (P0 - G) P0^-1 with
P0 = I + (d/2) M^-1.

Doubling (van de Hulst 1980, Prahl 1995 eq. 2.50): two identical layers (R, T) make

    R2 = R + T (I - R R)^-1 R T,   T2 = T (I - R R)^-1 T.

A finite layer starts at d0 = tau / 2^k, the smallest k with d0 <= d_max, and doubles k times; a
semi-infinite one starts at d_max and doubles until its transmission is below a tolerance of the dtype. The
number of doublings is a traced value: every call runs a fixed number of steps, and those past the last
double nothing (their input is replaced by an empty layer, so that they produce no NaN in the gradient).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from naraehon_fit.physics.adding_doubling.linalg import inv, solve

__all__ = [
    "MAX_DOUBLINGS",
    "Layer",
    "diamond_start",
    "double",
    "layer_operators",
    "semi_infinite_tolerance",
    "thickness_floor",
    "unscattered",
]

# Enough doublings for optical thickness up to d_max * 2^64, i.e. any float.
MAX_DOUBLINGS = 64


class Layer(NamedTuple):
    """Flux operators of a homogeneous layer, the same from above and from below.

    Attributes:
        r: diffuse reflection, (k, k).
        td: scattered transmission, (k, k).
        log_t: the logarithm of the unscattered transmission per node, (k,): doubling doubles it exactly, so
            that the unscattered transmission keeps its digits however often it is squared.
    """

    r: Float[Array, "k k"]
    td: Float[Array, "k k"]
    log_t: Float[Array, " k"]


def unscattered(layer: Layer) -> Float[Array, " k"]:
    """The unscattered transmission per node, exp(log_t)."""
    return jnp.exp(layer.log_t)


def diamond_start(
    mu: Float[Array, " k"],
    w: Float[Array, " k"],
    albedo: Float[Array, ""],
    h_plus: Float[Array, "k k"],
    h_minus: Float[Array, "k k"],
    d: Float[Array, ""],
) -> Layer:
    """The thin layer of optical thickness ``d`` by diamond initialisation (module docstring).

    Arguments:
        mu: the quadrature nodes (cosines).
        w: the quadrature weights.
        albedo: single-scattering albedo (after delta-M scaling), in [0, 1].
        h_plus: the redistribution matrix within a hemisphere.
        h_minus: the redistribution matrix between the hemispheres.
        d: the optical thickness of the thin layer, >= 0 (well below the smallest mu for accuracy).

    Returns:
        The thin :class:`Layer`.
    """
    inv_mu = 1.0 / mu
    half_d = 0.5 * d
    scat_plus = (0.5 * albedo * half_d) * (w[:, None] * h_plus * inv_mu[None, :])
    b = (0.5 * albedo * half_d) * (w[:, None] * h_minus * inv_mu[None, :])
    p0_diag = 1.0 + half_d * inv_mu
    one_plus_a = jnp.diag(p0_diag) - scat_plus
    e = solve(one_plus_a, b)
    g = one_plus_a - b @ e
    g_inv = inv(g)
    r = 2.0 * e @ g_inv
    td = 2.0 * g_inv @ ((scat_plus + b @ e) / p0_diag[None, :])
    # The diamond rule's unscattered transmission (1 - x/2) / (1 + x/2), x = d / mu, as a logarithm.
    log_t = jnp.log1p(-half_d * inv_mu) - jnp.log1p(half_d * inv_mu)
    return Layer(r=r, td=td, log_t=log_t)


def double(layer: Layer) -> Layer:
    """Two copies of ``layer`` on top of each other (module docstring), unscattered part kept apart:
    with Q = (I - R R)^-1 R R and T = diag(t) + Td,

        R2 = R + T (R + Q R) T,   Td2 = diag(t) Td + Td diag(t) + Td Td + T Q T,   log t2 = 2 log t.
    """
    r, td, log_t = layer
    t = unscattered(layer)
    eye = jnp.eye(t.shape[0], dtype=t.dtype)
    rr = r @ r
    q = solve(eye - rr, rr)
    full = td + jnp.diag(t)
    r2 = r + full @ (r + q @ r) @ full
    td2 = t[:, None] * td + td * t[None, :] + td @ td + full @ q @ full
    return Layer(r=r2, td=td2, log_t=2.0 * log_t)


def semi_infinite_tolerance(dtype: jnp.dtype) -> float:
    """Transmission below which doubling stops for a semi-infinite layer: sqrt(eps) of the dtype (1.5e-8 in
    float64, 3.5e-4 in float32). Beyond it, I - R R of a non-absorbing layer is too ill-conditioned."""
    return math.sqrt(float(np.finfo(dtype).eps))


def thickness_floor(dtype: jnp.dtype) -> float:
    """The optical thickness added to every layer: 10 eps of the dtype (2e-15 in float64, 1.2e-6 in float32)."""
    return 10.0 * float(np.finfo(dtype).eps)


def _doubling_count(tau: Float[Array, ""], d_max: Float[Array, ""]) -> tuple[Float[Array, ""], Array]:
    """(d0, k) for a finite ``tau``: k = ceil(log2(tau / d_max)) clipped to [0, MAX_DOUBLINGS], d0 = tau 2^-k.
    For tau = inf: (d_max, MAX_DOUBLINGS). k is not differentiated."""
    finite = jnp.isfinite(tau)
    tau_safe = jnp.where(finite, tau, 1.0)
    ratio = jax.lax.stop_gradient(tau_safe / d_max)
    k = jnp.ceil(jnp.log2(jnp.maximum(ratio, 1.0)))
    k = jnp.where(finite, jnp.clip(k, 0, MAX_DOUBLINGS), MAX_DOUBLINGS).astype(jnp.int32)
    d0 = jnp.where(finite, tau_safe * jnp.exp2(-k.astype(tau.dtype)), d_max)
    return d0, k


def layer_operators(
    mu: Float[Array, " k"],
    w: Float[Array, " k"],
    albedo: Float[Array, ""],
    h_plus: Float[Array, "k k"],
    h_minus: Float[Array, "k k"],
    tau: Float[Array, ""],
    d_max: Float[Array, ""],
) -> Layer:
    """The layer of optical thickness ``tau`` (>= 0, inf for semi-infinite), from a thin layer no thicker than
    ``d_max`` doubled as often as needed (module docstring). Arguments as :func:`diamond_start`."""
    # A floor on the thickness: with no layer at all, the totally internally reflected directions between the two
    # surfaces of a slab would be a closed loop, I - R R' singular.
    tau = tau + thickness_floor(mu.dtype)
    d0, k = _doubling_count(tau, d_max)
    start = diamond_start(mu, w, albedo, h_plus, h_minus, d0)
    semi_infinite = ~jnp.isfinite(tau)
    tol = semi_infinite_tolerance(mu.dtype)
    empty = Layer(r=jnp.zeros_like(start.r), td=jnp.zeros_like(start.td), log_t=jnp.full_like(start.log_t, -1.0))

    def step(layer: Layer, i: Array) -> tuple[Layer, None]:
        transmitted = jnp.max(jnp.sum(layer.td, axis=0) + unscattered(layer))
        active = (i < k) & ~(semi_infinite & (transmitted < tol))
        safe = Layer(*(jnp.where(active, x, z) for x, z in zip(layer, empty, strict=True)))
        doubled = double(safe)
        return Layer(*(jnp.where(active, x, y) for x, y in zip(doubled, layer, strict=True))), None

    out, _ = jax.lax.scan(step, start, jnp.arange(MAX_DOUBLINGS))
    return out
