# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""The response of a slab (smooth or rough surfaces) over a substrate: totals and the reflectance factor.

The stack is built from below by the adding relations (:mod:`.adding`): what lies under the layer
(:mod:`.substrate`: a Lambertian substrate under the bottom surface, or a second layer in optical contact), the layer (:mod:`.layer`); the top surface is added by hand so that the upward flux u just below it is kept:
for the beam (the probe's column), u = (I - R_b R'_top)^-1 R_b T_top e_probe.

Reflectance factor (pi x BRDF) of the light that entered the medium, in the view direction (outside cosine
mu_v, refracted cosine mu_v'): with the radiance per node L_j = u_j / (2 eta^2 w_j mu_j) (the eta^2: radiance
leaving the denser medium; a uniform radiance L inside gives u_j = 2 w_j mu_j pi L),

    RF_sub = sum_j T_down[j, v] L_j,

the reciprocal of the view direction's transmission column T_down[:, v]: its part resolved on the bins, plus
the rest (for a smooth surface: all of it, 1 - F(mu_v)) times L interpolated at mu_v' by the Lagrange
polynomial through the nodes of the quadrature piece that holds mu_v' (the radiance is smooth on each piece).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, Float

from naraehon_fit.physics.adding_doubling.adding import add_on_top, layer_as_interface
from naraehon_fit.physics.adding_doubling.boundary import Interface, diffuse_distribution, fresnel_interface
from naraehon_fit.physics.adding_doubling.layer import Layer
from naraehon_fit.physics.adding_doubling.linalg import solve
from naraehon_fit.physics.adding_doubling.quadrature import SlabQuadrature, refracted_cosine
from naraehon_fit.physics.adding_doubling.rough import RoughBoundary
from naraehon_fit.physics.fresnel import fresnel_unchecked

__all__ = ["SlabResponse", "Surfaces", "slab_response", "smooth_surfaces"]


class Surfaces(NamedTuple):
    """The surfaces of a slab and its view column (:class:`~.rough.RoughBoundary`'s fields; for a smooth
    boundary ``view_bins`` is 0 and ``view_direct`` is 1 - F(mu_v))."""

    top: Interface
    bottom: Interface
    view_bins: Float[Array, " k"]
    view_direct: Float[Array, ""]


class SlabResponse(NamedTuple):
    """Totals (fractions of the incident flux) and the subsurface reflectance factor of one slab."""

    r_total: Float[Array, ""]
    t_total: Float[Array, ""]
    r_diffuse: Float[Array, ""]
    t_diffuse: Float[Array, ""]
    rf_subsurface: Float[Array, ""]


def smooth_surfaces(quad: SlabQuadrature, eta: Float[Array, ""], mu_view: Float[Array, ""]) -> Surfaces:
    """The smooth Fresnel surfaces (:func:`~.boundary.fresnel_interface`) as :class:`Surfaces`."""
    k = quad.mu.shape[0]
    return Surfaces(
        top=fresnel_interface(quad, eta, slab_below=True),
        bottom=fresnel_interface(quad, eta, slab_below=False),
        view_bins=jnp.zeros((k,), quad.mu.dtype),
        view_direct=1.0 - fresnel_unchecked(mu_view, eta),
    )


def as_surfaces(boundary: RoughBoundary) -> Surfaces:
    """A :class:`~.rough.RoughBoundary` as :class:`Surfaces`."""
    return Surfaces(*boundary)


def _lagrange(x: Float[Array, " p"], f: Float[Array, " p"], at: Float[Array, ""]) -> Float[Array, ""]:
    """The polynomial through (x_k, f_k) at ``at`` (product form: no division by at - x_k)."""
    diff = at - x
    den = x[:, None] - x[None, :]
    eye = jnp.eye(x.shape[0], dtype=bool)
    basis = jnp.prod(jnp.where(eye, 1.0, diff[None, :] / jnp.where(eye, 1.0, den)), axis=1)
    return jnp.sum(basis * f)


def _radiance_at(quad: SlabQuadrature, radiance: Float[Array, " k"], mu: Float[Array, ""]) -> Float[Array, ""]:
    """The per-node radiance interpolated at the inside cosine ``mu`` on the piece that holds it."""
    n = quad.mu.shape[0] - 1
    half = n // 2
    split = jnp.sum(quad.w[:half])
    lower = _lagrange(quad.mu[:half], radiance[:half], mu)
    upper = _lagrange(quad.mu[half:n], radiance[half:n], mu)
    return jnp.where(mu < split, lower, upper)


def slab_response(
    quad: SlabQuadrature,
    eta: Float[Array, ""],
    mu_view: Float[Array, ""],
    layer: Layer,
    surfaces: Surfaces,
    below: tuple[Float[Array, "k k"], Float[Array, "k k"]],
) -> SlabResponse:
    """The :class:`SlabResponse` of ``layer`` under the top surface of ``surfaces``, over ``below`` (the (R, T)
    of everything under the layer, bottom surface included: :func:`.substrate.below_layer`) on ``quad``, viewed
    at the outside cosine ``mu_view`` (module docstring)."""
    r_b, t_b = add_on_top(layer_as_interface(layer), *below)
    top = surfaces.top
    eye = jnp.eye(r_b.shape[0], dtype=r_b.dtype)
    x = solve(eye - r_b @ top.r_up, r_b @ top.t_down)
    r_all = top.r_down + top.t_up @ x
    t_all = t_b @ solve(eye - top.r_up @ r_b, top.t_down)
    r_col = jnp.sum(r_all, axis=0)
    t_col = jnp.sum(t_all, axis=0)
    diffuse = diffuse_distribution(quad, eta)
    u = x[:, -1]
    wmu = quad.w * quad.mu
    regular = quad.w > 0
    radiance = jnp.where(regular, u / (2.0 * eta * eta * jnp.where(regular, wmu, 1.0)), 0.0)
    l_view = _radiance_at(quad, radiance, refracted_cosine(mu_view, eta))
    rf = jnp.sum(surfaces.view_bins * radiance) + surfaces.view_direct * l_view
    return SlabResponse(
        r_total=r_col[-1], t_total=t_col[-1], r_diffuse=r_col @ diffuse, t_diffuse=t_col @ diffuse, rf_subsurface=rf
    )
