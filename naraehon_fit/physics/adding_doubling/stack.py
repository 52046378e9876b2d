# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""Layers and what lies under the pigment layer: a Lambertian substrate, or a scattering substrate layer.

A :class:`SubstrateLayer` (paper, washi: its own albedo, optical thickness and g) lies under the pigment layer
in optical contact with it: the same relative index, no interface between them (an index step between the two
is not implemented). Under the substrate layer are the slab's bottom surface and a Lambertian backing of
reflectance ``reflectance`` (0: none, the light leaves below). Without a substrate layer the bottom surface
lies directly under the pigment layer.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.adding_doubling.adding import add_on_top, layer_as_interface
from naraehon_fit.physics.adding_doubling.boundary import Interface, lambertian_substrate
from naraehon_fit.physics.adding_doubling.layer import Layer, layer_operators
from naraehon_fit.physics.adding_doubling.quadrature import SlabQuadrature
from naraehon_fit.physics.adding_doubling.redistribution import delta_m_fraction, delta_m_scaling, redistribution

__all__ = ["THIN_LAYER_FRACTION", "SubstrateLayer", "below_layer", "homogeneous_layer"]

# The thin layer that doubling starts from is at most this fraction of the smallest quadrature cosine.
THIN_LAYER_FRACTION = 0.125


class SubstrateLayer(NamedTuple):
    """A scattering substrate (paper, washi) under the pigment layer, in optical contact with it.

    Attributes:
        albedo: its single-scattering albedo, in [0, 1].
        optical_thickness: its optical thickness, (sigma_a + sigma_s) x thickness in mm, in [0, inf].
        g: its Henyey-Greenstein asymmetry parameter, in (-1, 1).
        reflectance: reflectance of a Lambertian backing under it (outside its bottom surface), in [0, 1].
    """

    albedo: ArrayLike
    optical_thickness: ArrayLike
    g: ArrayLike = 0.0
    reflectance: ArrayLike = 0.0


def homogeneous_layer(
    quad: SlabQuadrature, albedo: Float[Array, ""], tau: Float[Array, ""], g: Float[Array, ""], delta_m: bool
) -> Layer:
    """The :class:`~.layer.Layer` of a homogeneous medium on ``quad`` (delta-M with as many Legendre terms as
    nodes, :mod:`.redistribution`)."""
    n_terms = quad.mu.shape[0] - 1
    f = delta_m_fraction(g, n_terms, delta_m)
    a_star, tau_star = delta_m_scaling(albedo, tau, f)
    h_plus, h_minus = redistribution(quad.mu, g, n_terms, f)
    d_max = THIN_LAYER_FRACTION * jnp.min(quad.mu)
    return layer_operators(quad.mu, quad.w, a_star, h_plus, h_minus, tau_star, d_max)


def below_layer(
    quad: SlabQuadrature,
    eta: Float[Array, ""],
    bottom: Interface,
    backing: Float[Array, ""],
    substrate: Layer | None,
) -> tuple[Float[Array, "k k"], Float[Array, "k k"]]:
    """(R, T) of everything under the pigment layer, for light from above: the Lambertian ``backing`` under the
    ``bottom`` surface, and the ``substrate`` layer on top of them (when not None). T counts the flux absorbed
    by the backing and the flux that leaves below."""
    r, t = add_on_top(bottom, *lambertian_substrate(quad, eta, backing))
    if substrate is not None:
        r, t = add_on_top(layer_as_interface(substrate), r, t)
    return r, t
