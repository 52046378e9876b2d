# pyright: reportUnknownMemberType=false
"""The per-pixel fit: which pigment, what grain size, what exposure, against the page's tables.

A pixel's data y (its L·B calibrated reflectance factors) are modelled as y ≈ s · R_p(u) for pigment p, grain
size d = e^u µm and exposure scale s ≥ 0 (the local irradiance and the tilt of the paper, common to all
lights). For fixed p and u the best s is linear, s = (y·R)₊/(R·R), leaving the profile cost

    c_p(u) = |y|² − (y·R_p(u))₊² / |R_p(u)|²,

one variable per pigment. Steps, all batched over the pixels of a tile (one compiled program, ``vmap``):

1. c_p on the table's grid (one matrix product per tile) and its best grid point per pigment;
2. for the best few pigments on the grid (``candidates``), a damped Gauss–Newton refinement of u inside the
   bracket of that point's two neighbours, the bracket held by reparametrisation (u = lo + (hi − lo)·sigmoid(z)),
   on the Hermite interpolant (:func:`tables.hermite`) and its exact derivative;
3. the pigment of least refined cost, the runner-up and its cost; 1σ of u from the Gauss–Newton curvature of
   the profile cost, σ_u² = 2σ²/c''(u), where σ is the noise (given, or c/(n − 2) from the fit itself);
   σ_d = d σ_u.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

__all__ = ["PixelFit", "fit_pixels", "pigment_rows"]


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


def _hermite_with_slope(values, slopes, log_d, p, u):
    """(r(u), dr/du) of pigment ``p``'s cubic Hermite interpolant (:func:`tables.hermite`) and its exact
    derivative; ``values``/``slopes`` (P, K, J) are indexed in place (no per-pixel copy of a table)."""
    h = log_d[1] - log_d[0]
    x = (u - log_d[0]) / h
    i = jnp.clip(jnp.floor(x).astype(jnp.int32), 0, log_d.shape[0] - 2)
    t = x - i
    t2, t3 = t * t, t * t * t
    v0, v1, s0, s1 = values[p, i], values[p, i + 1], h * slopes[p, i], h * slopes[p, i + 1]
    r = (2 * t3 - 3 * t2 + 1) * v0 + (t3 - 2 * t2 + t) * s0 + (-2 * t3 + 3 * t2) * v1 + (t3 - t2) * s1
    dr = ((6 * t2 - 6 * t) * v0 + (3 * t2 - 4 * t + 1) * s0 + (-6 * t2 + 6 * t) * v1 + (3 * t2 - 2 * t) * s1) / h
    return r, dr


def pigment_rows(values: jax.Array, slopes: jax.Array, log_d: jax.Array, pigment: jax.Array, u: jax.Array) -> jax.Array:
    """The interpolated table rows (N, J) of pixels' pigments (N,) at their u (N,)."""
    return jax.vmap(lambda p, uu: _hermite_with_slope(values, slopes, log_d, p, uu)[0])(pigment, u)


def _gauss_newton(y, values, slopes, log_d, p, u):
    """(c, c', H) at u: the profile cost, its derivative (envelope theorem: ∂c/∂s = 0 at the best s) and its
    Gauss–Newton curvature 2 s² (|r'|² − (r'·r)²/|r|²): the Schur complement of the scale in JᵀJ."""
    r, dr = _hermite_with_slope(values, slopes, log_d, p, u)
    rr = jnp.dot(r, r)
    s = jnp.maximum(jnp.dot(y, r), 0.0) / rr
    e = y - s * r
    grad = -2.0 * s * jnp.dot(e, dr)
    rdr = jnp.dot(r, dr)
    curv = 2.0 * s * s * (jnp.dot(dr, dr) - rdr * rdr / rr)
    return jnp.dot(e, e), grad, curv


def _refine_one(y, values, slopes, log_d, p, k, steps):
    """Refined (u, c, curvature) of one pixel and pigment ``p``, from the grid point ``k``: damped Gauss–Newton in
    z, where u = lo + (hi − lo) sigmoid(z) keeps u inside the bracket of k's neighbours."""
    kk = log_d.shape[0]
    lo = log_d[jnp.maximum(k - 1, 0)]
    hi = log_d[jnp.minimum(k + 1, kk - 1)]
    width = hi - lo

    def u_of(z):
        return lo + width * jax.nn.sigmoid(z)

    # start where the grid point is (z = 0 inside the range; +-2.2 at its ends)
    frac = jnp.clip((log_d[k] - lo) / width, 0.1, 0.9)
    z0 = jnp.log(frac / (1.0 - frac))

    def step(_, carry):
        z, c, g, hz, lam = carry
        z_new = z - g / (hz * (1.0 + lam) + 1e-300)
        c_new, g_u, h_u = _gauss_newton(y, values, slopes, log_d, p, u_of(z_new))
        du = width * jax.nn.sigmoid(z_new) * (1.0 - jax.nn.sigmoid(z_new))
        better = c_new < c
        keep = lambda a, b: jnp.where(better, a, b)
        return (
            keep(z_new, z),
            keep(c_new, c),
            keep(g_u * du, g),
            keep(h_u * du * du, hz),
            jnp.where(better, lam * 0.1, lam * 10.0 + 1.0),
        )

    c0, g0, h0 = _gauss_newton(y, values, slopes, log_d, p, u_of(z0))
    du0 = width * jax.nn.sigmoid(z0) * (1.0 - jax.nn.sigmoid(z0))
    z, c, _, _, _ = jax.lax.fori_loop(0, steps, step, (z0, c0, g0 * du0, h0 * du0 * du0, jnp.asarray(1e-3, y.dtype)))
    u = u_of(z)
    _, _, curvature = _gauss_newton(y, values, slopes, log_d, p, u)
    return u, c, curvature


@functools.partial(jax.jit, static_argnames=("steps", "candidates"))
def fit_pixels(
    y: jax.Array,
    values: jax.Array,
    slopes: jax.Array,
    log_d: jax.Array,
    noise_std: jax.Array,
    steps: int = 6,
    candidates: int = 2,
) -> PixelFit:
    """Fit every pixel of ``y`` (N, J) against the tables ``values``/``slopes`` (P, K, J) on the grid ``log_d`` (K).

    ``noise_std`` is the reflectance noise (1σ); a value ≤ 0 estimates it per pixel as sqrt(c/(J − 2)).
    ``candidates``: how many pigments, best on the grid first, are refined (0 or ≥ P: all).
    """
    n_p, kk, j = values.shape
    n_c = n_p if candidates <= 0 else min(candidates, n_p)
    yy = jnp.sum(y * y, axis=1)
    flat = values.reshape(n_p * kk, j)
    g = jnp.maximum(y @ flat.T, 0.0).reshape(-1, n_p, kk)
    grid_cost = yy[:, None, None] - g * g / jnp.sum(flat * flat, axis=1).reshape(n_p, kk)
    k_best = jnp.argmin(grid_cost, axis=2)  # (N, P)
    best_grid = jnp.min(grid_cost, axis=2)
    cand = jnp.argsort(best_grid, axis=1)[:, :n_c]  # (N, C) pigment indices
    k_cand = jnp.take_along_axis(k_best, cand, axis=1)

    def per_pixel(yi, ci, ki):
        return jax.vmap(_refine_one, in_axes=(None, None, None, None, 0, 0, None))(
            yi, values, slopes, log_d, ci, ki, steps
        )

    u, c, curv = jax.vmap(per_pixel)(y, cand, k_cand)  # (N, C) each
    order = jnp.argsort(c, axis=1)
    rows = jnp.arange(y.shape[0])
    b, s2 = order[:, 0], order[:, 1 % n_c]
    best, second = cand[rows, b], cand[rows, s2]
    u_best, c_best, curv_best = u[rows, b], c[rows, b], curv[rows, b]
    r = pigment_rows(values, slopes, log_d, best, u_best)
    scale = jnp.maximum(jnp.sum(y * r, axis=1), 0.0) / jnp.sum(r * r, axis=1)
    var = jnp.where(noise_std > 0, noise_std**2, jnp.maximum(c_best, 0.0) / max(j - 2, 1))
    ok = curv_best > 0
    sigma_u = jnp.where(ok, jnp.sqrt(2.0 * var / jnp.where(ok, curv_best, 1.0)), jnp.inf)
    kb = k_best[rows, best]
    runner_cost = jnp.where(n_c > 1, c[rows, s2], best_grid[rows, second])
    return PixelFit(
        pigment=best.astype(jnp.int32),
        runner_up=second.astype(jnp.int32),
        cost=c_best,
        runner_up_cost=runner_cost,
        log_d=u_best,
        log_d_sigma=sigma_u,
        scale=scale,
        at_range_edge=(kb == 0) | (kb == kk - 1),
    )
