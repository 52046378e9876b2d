# pyright: reportUnknownMemberType=false
"""The per-pixel fit: which pigment, what grain size, what exposure, against the page's tables.

A pixel's data y (its L·B calibrated reflectance factors) are modelled as y ≈ s · R_p(u) for pigment p, grain
size d = e^u µm and exposure scale s ≥ 0 (the local irradiance and the tilt of the paper, common to all
lights). For fixed p and u the best s is linear, s = (y·R)₊/(R·R), leaving the profile cost

    c_p(u) = |y|² − (y·R_p(u))₊² / |R_p(u)|²,

one variable per pigment. Steps, all batched over the pixels of a tile (one compiled program, ``vmap``):

1. c_p on the table's grid (one matrix product per tile) and its best grid point per pigment;
2. a damped Newton refinement of u inside the bracket of that point's two neighbours, the bracket held by
   reparametrisation (u = lo + (hi − lo)·sigmoid(z)), on the Hermite interpolant (:func:`tables.hermite`);
3. the pigment of least refined cost, the runner-up and its cost; 1σ of u from the profile cost's curvature,
   σ_u² = 2σ²/c''(u), where σ is the noise (given, or c/(n − 2) from the fit itself); σ_d = d σ_u.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from naraehon_fit.page.tables import hermite

__all__ = ["PixelFit", "fit_pixels"]


class PixelFit(NamedTuple):
    """Per pixel (N): the chosen pigment's index, runner-up's, their costs (sum of squared residuals), u = ln d,
    its 1σ, the exposure scale, the grid-edge flag (the best size at an end of the search range)."""

    pigment: jax.Array
    runner_up: jax.Array
    cost: jax.Array
    runner_up_cost: jax.Array
    log_d: jax.Array
    log_d_sigma: jax.Array
    scale: jax.Array
    at_range_edge: jax.Array


def _profile_cost(y: jax.Array, r: jax.Array) -> jax.Array:
    """c = |y − s r|² with s = (y·r)₊/|r|² (the exposure scale eliminated), |r|² > 0; as the residual's square,
    not |y|² − (y·r)²/|r|², which cancels catastrophically in float32 near a good fit."""
    s = jnp.maximum(jnp.dot(y, r), 0.0) / jnp.dot(r, r)
    res = y - s * r
    return jnp.dot(res, res)


def _refine_one(y, values, slopes, log_d, k, steps):
    """Refined (u, c, c'') of one pixel and one pigment, from the grid point ``k``."""
    kk = log_d.shape[0]
    lo = log_d[jnp.maximum(k - 1, 0)]
    hi = log_d[jnp.minimum(k + 1, kk - 1)]

    def u_of(z):
        return lo + (hi - lo) * jax.nn.sigmoid(z)

    def cost_z(z):
        return _profile_cost(y, hermite(values, slopes, log_d, u_of(z)))

    # start where the grid point is: z with u_of(z) = log_d[k] (0 inside, +-2.2 at the range's ends)
    frac = (log_d[k] - lo) / (hi - lo)
    z0 = jnp.log(jnp.clip(frac, 0.1, 0.9) / (1.0 - jnp.clip(frac, 0.1, 0.9)))
    grad = jax.grad(cost_z)
    hess = jax.grad(grad)

    def step(_, carry):
        z, c, lam = carry
        g, h = grad(z), hess(z)
        z_new = z - g / (jnp.abs(h) + lam + 1e-300)
        c_new = cost_z(z_new)
        better = c_new < c
        return (jnp.where(better, z_new, z), jnp.where(better, c_new, c), jnp.where(better, lam * 0.3, lam * 10.0))

    scale0 = jnp.abs(hess(z0)) * 1e-3 + 1e-12
    z, c, _ = jax.lax.fori_loop(0, steps, step, (z0, cost_z(z0), scale0))
    u = u_of(z)

    def cost_u(uu):
        return _profile_cost(y, hermite(values, slopes, log_d, uu))

    curvature = jax.grad(jax.grad(cost_u))(u)
    return u, c, curvature


@functools.partial(jax.jit, static_argnames=("steps",))
def fit_pixels(
    y: jax.Array, values: jax.Array, slopes: jax.Array, log_d: jax.Array, noise_std: jax.Array, steps: int = 6
) -> PixelFit:
    """Fit every pixel of ``y`` (N, J) against the tables ``values``/``slopes`` (P, K, J) on the grid ``log_d`` (K).

    ``noise_std`` is the reflectance noise (1σ); a value ≤ 0 estimates it per pixel as sqrt(c/(J − 2)).
    """
    n_p, kk, j = values.shape
    yy = jnp.sum(y * y, axis=1)
    flat = values.reshape(n_p * kk, j)
    g = jnp.maximum(y @ flat.T, 0.0).reshape(-1, n_p, kk)
    grid_cost = yy[:, None, None] - g * g / jnp.sum(flat * flat, axis=1).reshape(n_p, kk)
    k_best = jnp.argmin(grid_cost, axis=2)  # (N, P)

    refine = jax.vmap(  # over pixels
        jax.vmap(_refine_one, in_axes=(None, 0, 0, None, 0, None)),  # over pigments
        in_axes=(0, None, None, None, 0, None),
    )
    u, c, curv = refine(y, values, slopes, log_d, k_best, steps)  # (N, P) each
    order = jnp.argsort(c, axis=1)
    best, second = order[:, 0], order[:, 1 % n_p]
    rows = jnp.arange(y.shape[0])
    u_best, c_best, curv_best = u[rows, best], c[rows, best], curv[rows, best]
    r = jax.vmap(hermite, in_axes=(0, 0, None, 0))(values[best], slopes[best], log_d, u_best)
    scale = jnp.maximum(jnp.sum(y * r, axis=1), 0.0) / jnp.sum(r * r, axis=1)
    var = jnp.where(noise_std > 0, noise_std**2, jnp.maximum(c_best, 0.0) / max(j - 2, 1))
    ok = curv_best > 0
    sigma_u = jnp.where(ok, jnp.sqrt(2.0 * var / jnp.where(ok, curv_best, 1.0)), jnp.inf)
    kb = k_best[rows, best]
    return PixelFit(
        pigment=best.astype(jnp.int32),
        runner_up=second.astype(jnp.int32),
        cost=c_best,
        runner_up_cost=c[rows, second],
        log_d=u_best,
        log_d_sigma=sigma_u,
        scale=scale,
        at_range_edge=(kb == 0) | (kb == kk - 1),
    )
