# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""The public entry point of the adding-doubling solver: a slab with smooth Fresnel surfaces over a substrate.

The slab (albedo a, optical thickness tau, Henyey-Greenstein g, relative index eta) has the outside medium
(index 1) above and below it; a Lambertian substrate of reflectance r_s lies below its bottom surface (r_s = 0:
none). The stack is built from below by the adding relations (:mod:`.adding`): substrate, bottom surface,
layer (:mod:`.layer`), top surface (:mod:`.boundary`). The method is that of Prahl (1995), "The
adding-doubling method", in Optical-Thermal Response of Laser-Irradiated Tissue (Welch, van Gemert, eds.),
ch. 5, after van de Hulst (1980), Multiple Light Scattering, vol. 1.

A semi-infinite slab is doubled until its transmission is below sqrt(eps) of the dtype. Accuracy with the default
``n_quad`` (tests/physics/test_adding_doubling.py): within 4e-5 of iadpython (same delta-M order) over albedo
0-0.999, optical thickness 0.01-inf, g -0.5-0.9, eta 1-2 at normal incidence, and within 1e-8 of Chandrasekhar's
H function (semi-infinite, isotropic, eta = 1). float32 agrees with float64 to about 1e-5, except for a
semi-infinite slab without absorption (albedo 1), whose reflectance comes out short of 1 by up to 5e-3: rounding
acts there as an absorption, which a conservative medium amplifies (as its square root).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.adding_doubling.adding import add_on_top, layer_as_interface
from naraehon_fit.physics.adding_doubling.boundary import diffuse_distribution, fresnel_interface, lambertian_substrate
from naraehon_fit.physics.adding_doubling.layer import layer_operators
from naraehon_fit.physics.adding_doubling.quadrature import slab_quadrature
from naraehon_fit.physics.adding_doubling.redistribution import delta_m_fraction, delta_m_scaling, redistribution
from naraehon_fit.physics.domain import check_range

__all__ = ["DEFAULT_N_QUAD", "THIN_LAYER_FRACTION", "AddingDoublingResult", "adding_doubling_reflectance"]

DEFAULT_N_QUAD = 16
# The thin layer that doubling starts from is at most this fraction of the smallest quadrature cosine.
THIN_LAYER_FRACTION = 0.125


class AddingDoublingResult(NamedTuple):
    """Total reflectance and transmittance of the slab (dimensionless fractions of the incident flux).

    Attributes:
        r_total: reflectance for collimated incidence at cosine mu_i, the specular reflection of the top surface
            included (iadpython's UR1).
        t_total: transmittance for the same incidence, the unscattered part included (UT1); with a substrate, the
            flux it absorbs.
        r_diffuse: reflectance for uniform diffuse incidence (URU).
        t_diffuse: transmittance for uniform diffuse incidence (UTU).
    """

    r_total: Float[Array, "..."]
    t_total: Float[Array, "..."]
    r_diffuse: Float[Array, "..."]
    t_diffuse: Float[Array, "..."]


def _solve_one(
    albedo: Float[Array, ""],
    tau: Float[Array, ""],
    g: Float[Array, ""],
    eta: Float[Array, ""],
    mu_i: Float[Array, ""],
    r_s: Float[Array, ""],
    n_quad: int,
    delta_m: bool,
) -> tuple[Float[Array, ""], Float[Array, ""], Float[Array, ""], Float[Array, ""]]:
    """One slab, scalar inputs (the arguments of :func:`adding_doubling_reflectance`)."""
    quad = slab_quadrature(n_quad, eta, mu_i)
    f = delta_m_fraction(g, n_quad, delta_m)
    a_star, tau_star = delta_m_scaling(albedo, tau, f)
    h_plus, h_minus = redistribution(quad.mu, g, n_quad, f)
    d_max = THIN_LAYER_FRACTION * jnp.min(quad.mu)
    layer = layer_operators(quad.mu, quad.w, a_star, h_plus, h_minus, tau_star, d_max)
    r_sub, t_sub = lambertian_substrate(quad, eta, r_s)
    r, t = add_on_top(fresnel_interface(quad, eta, slab_below=False), r_sub, t_sub)
    r, t = add_on_top(layer_as_interface(layer), r, t)
    r, t = add_on_top(fresnel_interface(quad, eta, slab_below=True), r, t)
    r_col = jnp.sum(r, axis=0)
    # A semi-infinite layer is doubled only until its transmission is below the tolerance: it transmits nothing.
    t_col = jnp.where(jnp.isinf(tau), 0.0, jnp.sum(t, axis=0))
    diffuse = diffuse_distribution(quad, eta)
    return r_col[-1], t_col[-1], r_col @ diffuse, t_col @ diffuse


def _check_inputs(
    albedo: ArrayLike,
    optical_thickness: ArrayLike,
    g: ArrayLike,
    eta: ArrayLike,
    m: object,
    mu_i: ArrayLike,
    substrate_reflectance: ArrayLike,
    n_quad: int,
) -> None:
    """ValueError/NotImplementedError for what the solver does not take (concrete values only)."""
    if m is not None:
        raise NotImplementedError(
            "adding_doubling_reflectance: m (the roughness of a rough boundary) is planned (issue 15) but not "
            "implemented yet; pass m=None for a smooth boundary"
        )
    is_int = isinstance(n_quad, int)  # pyright: ignore[reportUnnecessaryIsInstance] (untyped callers)
    if not is_int or isinstance(n_quad, bool) or n_quad < 4 or n_quad % 2:
        raise ValueError(f"n_quad={n_quad!r}: expected an even integer >= 4")
    check_range("albedo", albedo, 0.0, 1.0)
    check_range("optical_thickness", optical_thickness, 0.0, math.inf)
    check_range("g", g, -1.0, 1.0, lo_open=True, hi_open=True)
    check_range("eta", eta, 1.0, math.inf, hi_open=True)
    check_range("mu_i", mu_i, 0.0, 1.0, lo_open=True)
    check_range("substrate_reflectance", substrate_reflectance, 0.0, 1.0)


def adding_doubling_reflectance(
    albedo: ArrayLike,
    optical_thickness: ArrayLike,
    g: ArrayLike = 0.0,
    eta: ArrayLike = 1.0,
    m: None = None,
    mu_i: ArrayLike = 1.0,
    *,
    substrate_reflectance: ArrayLike = 0.0,
    n_quad: int = DEFAULT_N_QUAD,
    delta_m: bool = True,
) -> AddingDoublingResult:
    r"""Reflectance and transmittance of a plane-parallel scattering slab by the adding-doubling method.

    The radiative transfer equation of the azimuthally averaged radiance,
    :math:`\mu\, \partial L/\partial\tau = -L + \tfrac{a}{2}\int_{-1}^{1} h(\mu,\mu') L(\mu')\, d\mu'`, is discretised
    on ``n_quad`` Gauss nodes split at the critical angle (:mod:`.quadrature`); a thin layer is initialised by
    the diamond rule and doubled, :math:`R_{2} = R + T (I - R R)^{-1} R T`, :math:`T_{2} = T (I - R R)^{-1} T`
    (:mod:`.layer`); the Fresnel surfaces and the substrate are added by
    :math:`R = R_a + T'_a (I - R_b R'_a)^{-1} R_b T_a` (:mod:`.adding`). Prahl (1995), "The adding-doubling
    method"; van de Hulst (1980), Multiple Light Scattering. Henyey-Greenstein scattering uses the delta-M
    method with ``n_quad`` Legendre terms (:mod:`.redistribution`).

    Every array argument broadcasts against the others; differentiable (``grad``, ``jit``, ``vmap``) in all of
    them; computed in the dtype of the inputs (float32 stays float32).

    Arguments:
        albedo: single-scattering albedo sigma_s / (sigma_s + sigma_a), in [0, 1] (dimensionless).
        optical_thickness: (sigma_s + sigma_a) times the thickness, in [0, inf]; ``jnp.inf`` is semi-infinite.
        g: Henyey-Greenstein asymmetry parameter, in (-1, 1); 0 is isotropic.
        eta: relative refractive index of the slab over the outside medium (above and below), >= 1.
        m: roughness of a rough boundary. Planned, not implemented: only ``None`` (smooth) is accepted.
        mu_i: cosine of the angle of the collimated incidence, outside, in (0, 1].
        substrate_reflectance: reflectance of a Lambertian substrate below the slab's bottom surface, in [0, 1].
        n_quad: number of quadrature nodes on the hemisphere (static, even; also the number of Legendre terms).
        delta_m: use the delta-M method for the phase function (static).

    Returns:
        An :class:`AddingDoublingResult` (fractions of the incident flux, shape of the broadcast inputs):
        ``r_total`` and ``t_total`` for collimated incidence (specular and unscattered light included; with a
        substrate, ``t_total`` is the flux it absorbs), ``r_diffuse`` and ``t_diffuse`` for diffuse incidence.
        A semi-infinite slab transmits 0. Accuracy: see the module docstring.

    Raises:
        NotImplementedError: ``m`` is not None.
        ValueError: a concrete input is outside its range, or ``n_quad`` is not an even integer >= 4.
    """
    _check_inputs(albedo, optical_thickness, g, eta, m, mu_i, substrate_reflectance, n_quad)
    dtype = jnp.result_type(albedo, optical_thickness, g, eta, mu_i, substrate_reflectance, float)
    args = jnp.broadcast_arrays(
        *(jnp.asarray(x, dtype=dtype) for x in (albedo, optical_thickness, g, eta, mu_i, substrate_reflectance))
    )
    shape = args[0].shape
    flat = [x.reshape(-1) for x in args]

    out = _solve_batch(*flat, n_quad=n_quad, delta_m=delta_m)
    return AddingDoublingResult(*(x.reshape(shape) for x in out))


def _solve_batch(
    albedo: Float[Array, " b"],
    tau: Float[Array, " b"],
    g: Float[Array, " b"],
    eta: Float[Array, " b"],
    mu_i: Float[Array, " b"],
    r_s: Float[Array, " b"],
    *,
    n_quad: int,
    delta_m: bool,
) -> tuple[Float[Array, " b"], Float[Array, " b"], Float[Array, " b"], Float[Array, " b"]]:
    """:func:`_solve_one` over a batch."""

    def one(a: Array, t: Array, gg: Array, e: Array, mu: Array, rs: Array) -> tuple[Array, Array, Array, Array]:
        return _solve_one(a, t, gg, e, mu, rs, n_quad, delta_m)

    return jax.vmap(one)(albedo, tau, g, eta, mu_i, r_s)
