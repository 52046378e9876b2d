# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""One slab problem and its vectorised solution (the engine of :func:`.solve.adding_doubling_reflectance` and
:func:`.brf.adding_doubling_brf`).

Inputs broadcast; those that are scalars (typically eta, m and the angles of a measurement) are not batched
(``vmap`` with ``in_axes=None``), so that the boundary operators, which depend on them only, are computed once
for a whole spectrum.
"""

from __future__ import annotations

import functools
from typing import NamedTuple, cast

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.adding_doubling.quadrature import slab_quadrature
from naraehon_fit.physics.adding_doubling.response import SlabResponse, as_surfaces, slab_response, smooth_surfaces
from naraehon_fit.physics.adding_doubling.rough import BoundaryModel, rough_boundary
from naraehon_fit.physics.adding_doubling.stack import below_layer, homogeneous_layer

__all__ = ["BATCH_CHUNK", "Problem", "chunk_size", "solve", "solve_one"]

#: the most matrix elements, slabs times (n_quad + 1)^2, in one vmapped step of the solver (see :func:`_solve_jit`)
BATCH_CHUNK = 16384


def chunk_size(n_quad: int) -> int:
    """Slabs per vmapped step: BATCH_CHUNK // (n_quad + 1)^2, at least 1 (56 at the default n_quad = 16)."""
    return max(1, BATCH_CHUNK // (n_quad + 1) ** 2)


class Problem(NamedTuple):
    """The inputs of one slab (scalars; see :func:`.brf.adding_doubling_brf` for their meaning and units)."""

    albedo: Float[Array, ""]
    tau: Float[Array, ""]
    g: Float[Array, ""]
    eta: Float[Array, ""]
    m: Float[Array, ""]
    mu_i: Float[Array, ""]
    mu_v: Float[Array, ""]
    backing: Float[Array, ""]
    sub_albedo: Float[Array, ""]
    sub_tau: Float[Array, ""]
    sub_g: Float[Array, ""]


def solve_one(
    p: Problem, *, n_quad: int, delta_m: bool, rough: bool, layered: bool, boundary: BoundaryModel = "eq3"
) -> SlabResponse:
    """The :class:`~.response.SlabResponse` of one slab: rough (Beckmann ``p.m``) or smooth surfaces, a
    substrate layer under it when ``layered``."""
    quad = slab_quadrature(n_quad, p.eta, p.mu_i)
    if rough:
        surfaces = as_surfaces(rough_boundary(quad, p.eta, p.m, p.mu_v, model=boundary))
    else:
        surfaces = smooth_surfaces(quad, p.eta, p.mu_v)
    layer = homogeneous_layer(quad, p.albedo, p.tau, p.g, delta_m)
    substrate = homogeneous_layer(quad, p.sub_albedo, p.sub_tau, p.sub_g, delta_m) if layered else None
    below = below_layer(quad, p.eta, surfaces.bottom, p.backing, substrate)
    out = slab_response(quad, p.eta, p.mu_v, layer, surfaces, below)
    # A semi-infinite layer is doubled only until its transmission is below the tolerance: it transmits nothing.
    opaque = jnp.isinf(p.tau) | (layered & jnp.isinf(p.sub_tau))
    zero = jnp.zeros_like(out.t_total)
    return out._replace(t_total=jnp.where(opaque, zero, out.t_total), t_diffuse=jnp.where(opaque, zero, out.t_diffuse))


@functools.partial(jax.jit, static_argnames=("batched", "n_quad", "delta_m", "rough", "layered", "boundary"))
def _solve_jit(
    args: tuple[Array, ...],
    batched: tuple[bool, ...],
    *,
    n_quad: int,
    delta_m: bool,
    rough: bool,
    layered: bool,
    boundary: BoundaryModel,
) -> SlabResponse:
    def one(*xs: Array) -> SlabResponse:
        p = Problem(*xs)
        return solve_one(p, n_quad=n_quad, delta_m=delta_m, rough=rough, layered=layered, boundary=boundary)

    if not any(batched):
        return one(*args)
    mapped = tuple(x for x, b in zip(args, batched, strict=True) if b)

    def one_of_batched(xs: tuple[Array, ...]) -> SlabResponse:
        it = iter(xs)
        return one(*(next(it) if b else x for x, b in zip(args, batched, strict=True)))

    # Slabs in chunks (chunk_size), one chunk vmapped at a time (lax.map): with a vmapped batch of 112 slabs or more
    # at n_quad = 16 (64 at n_quad = 32), XLA's CPU runtime (jaxlib 0.10.2; its batched matrix products run as
    # YNNPACK fusions) deadlocked on the first call, every thread idle
    # (tests/physics/test_adding_doubling.py::test_large_batches_do_not_stall).
    return cast(SlabResponse, jax.lax.map(one_of_batched, mapped, batch_size=chunk_size(n_quad)))


def solve(
    problem: dict[str, ArrayLike],
    *,
    n_quad: int,
    delta_m: bool,
    rough: bool,
    layered: bool,
    boundary: BoundaryModel = "eq3",
) -> SlabResponse:
    """The responses of the broadcast ``problem`` (the fields of :class:`Problem` by name), each of the
    broadcast shape, in the inputs' float dtype."""
    values = [problem[name] for name in Problem._fields]
    dtype = jnp.result_type(*values, float)
    arrays = [jnp.asarray(v, dtype=dtype) for v in values]
    shape = jnp.broadcast_shapes(*(a.shape for a in arrays))
    batched = tuple(a.ndim > 0 for a in arrays)
    flat = tuple(jnp.broadcast_to(a, shape).reshape(-1) if b else a for a, b in zip(arrays, batched, strict=True))
    out = cast(
        SlabResponse,
        _solve_jit(flat, batched, n_quad=n_quad, delta_m=delta_m, rough=rough, layered=layered, boundary=boundary),
    )
    fields: list[Array] = list(out)
    return SlabResponse(*(jnp.reshape(x, shape) for x in fields))
