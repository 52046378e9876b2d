# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""The public entry points of the adding-doubling solver: totals (:func:`adding_doubling_reflectance`) and the
reflectance factor of a measurement geometry (:func:`adding_doubling_brf`).

The slab (albedo a, optical thickness tau, Henyey-Greenstein g, relative index eta) has the outside medium
(index 1) above and below it, behind smooth Fresnel surfaces (:mod:`.boundary`) or the rough
Torrance--Sparrow/Beckmann boundary of Eqs. (5)-(8) (:mod:`.rough`); under it lie a Lambertian substrate
of reflectance r_s (0: none) or a scattering substrate layer in optical contact (:mod:`.stack`). The method is
that of Prahl (1995), "The adding-doubling method", in Optical-Thermal Response of Laser-Irradiated Tissue
(Welch, van Gemert, eds.), ch. 5, after van de Hulst (1980), Multiple Light Scattering, vol. 1.

A semi-infinite slab is doubled until its transmission is below sqrt(eps) of the dtype. Accuracy with the default
``n_quad`` (tests/physics/test_adding_doubling*.py): within 4e-5 of iadpython (same delta-M order) over albedo
0-0.999, optical thickness 0.01-inf, g -0.5-0.9, eta 1-2 at normal incidence, and within 1e-8 of Chandrasekhar's
H function (semi-infinite, isotropic, eta = 1). float32 agrees with float64 to about 1e-5, except for a
semi-infinite slab without absorption (albedo 1), whose reflectance comes out short of 1 by up to 5e-3: rounding
acts there as an absorption, which a conservative medium amplifies (as its square root).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.adding_doubling.core import solve
from naraehon_fit.physics.adding_doubling.rough import BoundaryModel
from naraehon_fit.physics.adding_doubling.stack import SubstrateLayer
from naraehon_fit.physics.domain import check_range

__all__ = ["DEFAULT_N_QUAD", "AddingDoublingResult", "adding_doubling_reflectance", "check_common", "problem_of"]

DEFAULT_N_QUAD = 16


class AddingDoublingResult(NamedTuple):
    """Total reflectance and transmittance of the slab (dimensionless fractions of the incident flux).

    Attributes:
        r_total: reflectance for collimated incidence at cosine mu_i, the specular reflection of the top surface
            included (iadpython's UR1): the directional-hemispherical reflectance.
        t_total: transmittance for the same incidence, the unscattered part included (UT1); with a substrate, the
            flux it absorbs.
        r_diffuse: reflectance for uniform diffuse incidence (URU), the total diffuse reflectance.
        t_diffuse: transmittance for uniform diffuse incidence (UTU).
    """

    r_total: Float[Array, "..."]
    t_total: Float[Array, "..."]
    r_diffuse: Float[Array, "..."]
    t_diffuse: Float[Array, "..."]


def check_common(
    albedo: ArrayLike,
    optical_thickness: ArrayLike,
    g: ArrayLike,
    eta: ArrayLike,
    m: ArrayLike | None,
    substrate: ArrayLike | SubstrateLayer,
    n_quad: int,
) -> None:
    """ValueError for what the solver does not take (concrete values only)."""
    is_int = isinstance(n_quad, int)  # pyright: ignore[reportUnnecessaryIsInstance] (untyped callers)
    if not is_int or isinstance(n_quad, bool) or n_quad < 4 or n_quad % 2:
        raise ValueError(f"n_quad={n_quad!r}: expected an even integer >= 4")
    check_range("albedo", albedo, 0.0, 1.0)
    check_range("optical_thickness", optical_thickness, 0.0, math.inf)
    check_range("g", g, -1.0, 1.0, lo_open=True, hi_open=True)
    check_range("eta", eta, 1.0, math.inf, hi_open=True)
    check_range("m", m, 0.0, math.inf, lo_open=True, hi_open=True)
    if isinstance(substrate, SubstrateLayer):
        check_range("substrate.albedo", substrate.albedo, 0.0, 1.0)
        check_range("substrate.optical_thickness", substrate.optical_thickness, 0.0, math.inf)
        check_range("substrate.g", substrate.g, -1.0, 1.0, lo_open=True, hi_open=True)
        check_range("substrate.reflectance", substrate.reflectance, 0.0, 1.0)
    else:
        check_range("substrate_reflectance", substrate, 0.0, 1.0)


def problem_of(
    albedo: ArrayLike,
    optical_thickness: ArrayLike,
    g: ArrayLike,
    eta: ArrayLike,
    m: ArrayLike | None,
    mu_i: ArrayLike,
    mu_v: ArrayLike,
    substrate: ArrayLike | SubstrateLayer,
) -> dict[str, ArrayLike]:
    """The fields of :class:`.core.Problem` (m = 0 for a smooth boundary; an empty substrate layer without one)."""
    layer = substrate if isinstance(substrate, SubstrateLayer) else SubstrateLayer(0.0, 0.0, 0.0, substrate)
    return {
        "albedo": albedo,
        "tau": optical_thickness,
        "g": g,
        "eta": eta,
        "m": 0.0 if m is None else m,
        "mu_i": mu_i,
        "mu_v": mu_v,
        "backing": layer.reflectance,
        "sub_albedo": layer.albedo,
        "sub_tau": layer.optical_thickness,
        "sub_g": layer.g,
    }


def adding_doubling_reflectance(
    albedo: ArrayLike,
    optical_thickness: ArrayLike,
    g: ArrayLike = 0.0,
    eta: ArrayLike = 1.0,
    m: ArrayLike | None = None,
    mu_i: ArrayLike = 1.0,
    *,
    substrate_reflectance: ArrayLike | SubstrateLayer = 0.0,
    n_quad: int = DEFAULT_N_QUAD,
    delta_m: bool = True,
    boundary: BoundaryModel = "eq3",
) -> AddingDoublingResult:
    r"""Reflectance and transmittance of a plane-parallel scattering slab by the adding-doubling method.

    The radiative transfer equation of the azimuthally averaged radiance,
    :math:`\mu\, \partial L/\partial\tau = -L + \tfrac{a}{2}\int_{-1}^{1} h(\mu,\mu') L(\mu')\, d\mu'`, is discretised
    on ``n_quad`` Gauss nodes split at the critical angle (:mod:`.quadrature`); a thin layer is initialised by
    the diamond rule and doubled, :math:`R_{2} = R + T (I - R R)^{-1} R T`, :math:`T_{2} = T (I - R R)^{-1} T`
    (:mod:`.layer`); the surfaces and the substrate are added by
    :math:`R = R_a + T'_a (I - R_b R'_a)^{-1} R_b T_a` (:mod:`.adding`). Prahl (1995), "The adding-doubling
    method"; van de Hulst (1980), Multiple Light Scattering. Henyey-Greenstein scattering uses the delta-M
    method with ``n_quad`` Legendre terms (:mod:`.redistribution`).

    Every array argument broadcasts against the others; differentiable (``grad``, ``jit``, ``vmap``) in all of
    them; computed in the dtype of the inputs (float32 stays float32).

    Arguments:
        albedo: single-scattering albedo sigma_s / (sigma_s + sigma_a), in [0, 1] (dimensionless).
        optical_thickness: (sigma_s + sigma_a) times the thickness in mm, in [0, inf]; ``jnp.inf`` is semi-infinite.
        g: Henyey-Greenstein asymmetry parameter, in (-1, 1); 0 is isotropic.
        eta: relative refractive index of the slab over the outside medium (above and below), >= 1.
        m: Beckmann roughness (> 0) of the rough boundary of Eqs. (5)-(8) (unit normalisation) on both surfaces,
            or None for smooth Fresnel surfaces.
        mu_i: cosine of the angle of the collimated incidence, outside, in (0, 1].
        substrate_reflectance: reflectance of a Lambertian substrate below the slab's bottom surface, in [0, 1],
            or a :class:`~.stack.SubstrateLayer` (a scattering layer in optical contact under the slab).
        n_quad: number of quadrature nodes on the hemisphere (static, even; also the number of Legendre terms).
        delta_m: use the delta-M method for the phase function (static).
        boundary: the rough boundary's variant (static; ignored for m=None): ``"eq3"`` (default: the V-cavity
            of Eq. 6 with the energy budget of Eq. 3, shadowed light transmitted, as in the dipole model),
            ``"vcavity"`` (shadowed light lost) or ``"smith"`` (Smith's shadowing, light lost: Mitsuba's
            ``roughdielectric``, for parameters that a path tracer reproduces); :mod:`.rough`.

    Returns:
        An :class:`AddingDoublingResult` (fractions of the incident flux, shape of the broadcast inputs):
        ``r_total`` and ``t_total`` for collimated incidence (specular and unscattered light included; with a
        substrate, ``t_total`` is the flux it absorbs), ``r_diffuse`` and ``t_diffuse`` for diffuse incidence.
        A semi-infinite slab transmits 0. Accuracy: see the module docstring.

    Raises:
        ValueError: a concrete input is outside its range, or ``n_quad`` is not an even integer >= 4.
    """
    check_common(albedo, optical_thickness, g, eta, m, substrate_reflectance, n_quad)
    check_range("mu_i", mu_i, 0.0, 1.0, lo_open=True)
    problem = problem_of(albedo, optical_thickness, g, eta, m, mu_i, 1.0, substrate_reflectance)
    layered = isinstance(substrate_reflectance, SubstrateLayer)
    out = solve(problem, n_quad=n_quad, delta_m=delta_m, rough=m is not None, layered=layered, boundary=boundary)
    return AddingDoublingResult(out.r_total, out.t_total, out.r_diffuse, out.t_diffuse)
