# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""The reflectance factor (pi x BRDF) of a slab for a measurement geometry, by adding-doubling.

Subsurface part: the azimuthally averaged (m = 0 Fourier component) radiance that leaves the slab in the view
direction, from the solver's radiance just below the top surface (:mod:`.response`: the rough boundary's
transmission column of the view direction applied to it, the unresolved rest of it through the radiance
interpolated at the refracted view direction). The view direction is not added to the quadrature: a node of
zero weight receives no scattered flux (its row of every operator is 0), whereas a column (a beam) is what a
zero-weight node carries; reciprocity turns the view direction into such a column.

Surface part: the first-surface reflection pi f_r(omega_i, omega_o) of Eq. (5)
(:func:`~naraehon_fit.physics.microfacet.torrance_sparrow`), which depends on the relative azimuth; for a smooth
boundary it is a delta in the mirror direction and is left out.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.adding_doubling.core import solve
from naraehon_fit.physics.adding_doubling.kernels import Shadowing, smith_g1
from naraehon_fit.physics.adding_doubling.rough import BoundaryModel
from naraehon_fit.physics.adding_doubling.solve import DEFAULT_N_QUAD, check_common, problem_of
from naraehon_fit.physics.adding_doubling.stack import SubstrateLayer
from naraehon_fit.physics.domain import check_range
from naraehon_fit.physics.fresnel import fresnel_unchecked
from naraehon_fit.physics.microfacet import beckmann, torrance_sparrow

__all__ = ["adding_doubling_brf", "surface_reflectance_factor"]


def _directions(incidence_deg: Array, view_deg: Array, azimuth_deg: Array) -> tuple[Array, Array]:
    """Unit vectors (light, view), normal +z, the light in the xz-plane (as :meth:`Geometry.directions`)."""
    ti = jnp.deg2rad(incidence_deg)
    to = jnp.deg2rad(view_deg)
    ph = jnp.deg2rad(azimuth_deg)
    ti, to, ph = jnp.broadcast_arrays(ti, to, ph)
    wi = jnp.stack([jnp.sin(ti), jnp.zeros_like(ti), jnp.cos(ti)], axis=-1)
    wo = jnp.stack([jnp.sin(to) * jnp.cos(ph), jnp.sin(to) * jnp.sin(ph), jnp.cos(to)], axis=-1)
    return wi, wo


def surface_reflectance_factor(
    eta: ArrayLike,
    m: ArrayLike,
    incidence_deg: ArrayLike,
    view_deg: ArrayLike,
    azimuth_deg: ArrayLike = 180.0,
    *,
    shadowing: Shadowing = "vcavity",
) -> Float[Array, "..."]:
    """pi f_r(omega_i, omega_o) of Eq. (5) (unit Beckmann normalisation) for angles in degrees: the first-surface
    part of :func:`adding_doubling_brf` (dimensionless, broadcast); with the V-cavity G of Eq. (6)
    (:func:`~naraehon_fit.physics.microfacet.torrance_sparrow`) or Smith's G1 G1 (:func:`.kernels.smith_g1`)."""
    dtype = jnp.result_type(eta, m, incidence_deg, view_deg, azimuth_deg, float)
    wi, wo = _directions(*(jnp.asarray(x, dtype) for x in (incidence_deg, view_deg, azimuth_deg)))
    m = jnp.asarray(m, dtype)
    eta = jnp.asarray(eta, dtype)
    f_r = torrance_sparrow(wi, wo, m, eta)
    if shadowing == "smith":
        # Eq. (5) with G replaced: divide the V-cavity G out by recomputing D F / (4 mu_i mu_o) directly
        s = wi + wo
        h = s / jnp.sqrt(jnp.sum(s * s, axis=-1, keepdims=True))
        mu_i, mu_o = wi[..., 2], wo[..., 2]
        c = jnp.sum(wi * h, axis=-1)
        d = beckmann(h[..., 2], m)
        f_r = d * fresnel_unchecked(c, eta) * smith_g1(mu_i, m) * smith_g1(mu_o, m) / (4.0 * mu_i * mu_o)
    return math.pi * f_r


def _cosines(incidence_deg: ArrayLike, view_deg: ArrayLike, azimuth_deg: ArrayLike) -> tuple[Array, Array]:
    """The cosines of the incidence and view angles (degrees, checked when concrete); Python floats stay weakly
    typed, so that float32 inputs elsewhere keep the result in float32."""
    check_range("incidence_deg", incidence_deg, 0.0, 90.0, hi_open=True, unit="degrees")
    check_range("view_deg", view_deg, 0.0, 90.0, hi_open=True, unit="degrees")
    check_range("azimuth_deg", azimuth_deg, -360.0, 360.0, unit="degrees")
    return jnp.cos(jnp.deg2rad(jnp.asarray(incidence_deg))), jnp.cos(jnp.deg2rad(jnp.asarray(view_deg)))


# long: the public entry point's docstring (every argument with its unit and range) is most of it
def adding_doubling_brf(
    albedo: ArrayLike,
    optical_thickness: ArrayLike,
    g: ArrayLike,
    eta: ArrayLike,
    m: ArrayLike | None,
    incidence_deg: ArrayLike,
    view_deg: ArrayLike,
    azimuth_deg: ArrayLike = 180.0,
    *,
    include_surface: bool = True,
    substrate: ArrayLike | SubstrateLayer = 0.0,
    n_quad: int = DEFAULT_N_QUAD,
    delta_m: bool = True,
    boundary: BoundaryModel = "eq3",
) -> Float[Array, "..."]:
    r"""Reflectance factor (pi x BRDF, relative to a perfect Lambertian reflector) of a plane-parallel slab under
    wide collimated illumination, by adding-doubling (:func:`~.solve.adding_doubling_reflectance`'s solver).

    .. math:: RF = \pi f_r(\omega_i, \omega_o) + \sum_j T_\downarrow(\mu_j \leftarrow \mu_o)\,L_j

    the first term the boundary's first-surface reflection (Eq. 5), the second the light that entered the medium
    and leaves it towards the viewer (its radiance L_j per node just below the surface, times pi, through the
    boundary's transmission; module docstring), azimuthally averaged.

    Every array argument broadcasts against the others (the result has the broadcast shape); scalars among
    eta, m and the angles are shared by the whole batch (the boundary is built once). Differentiable (``grad``,
    ``jit``, ``vmap``) in all array arguments, in the dtype of the inputs (float32 stays float32).

    Arguments:
        albedo: single-scattering albedo in [0, 1]; with the dipole's reduced coefficients, a' = sigma_s' /
            (sigma_a + sigma_s') and g = 0 (similarity).
        optical_thickness: (sigma_a + sigma_s) times the layer's thickness in mm, in [0, inf]; ``inf`` is
            semi-infinite.
        g: Henyey-Greenstein asymmetry parameter, in (-1, 1).
        eta: relative refractive index of the slab over the outside, >= 1.
        m: Beckmann roughness (> 0) of the boundary (Eqs. 5-8, unit normalisation), or None for a smooth one.
        incidence_deg: polar angle of the light, degrees, in [0, 90).
        view_deg: polar angle of the viewer, degrees, in [0, 90).
        azimuth_deg: relative azimuth of light and viewer, degrees (180: the mirror plane), as
            :class:`~naraehon_fit.physics.geometry.Geometry`; only the surface part depends on it.
        include_surface: add the first-surface reflection (False: only the light that entered the medium).
        substrate: reflectance in [0, 1] of a Lambertian substrate under the slab, or a
            :class:`~.stack.SubstrateLayer` (a scattering layer in optical contact, e.g. paper).
        n_quad: number of quadrature nodes on the hemisphere (static, even).
        delta_m: use the delta-M method for the phase function (static).
        boundary: the rough boundary's variant (static; ignored for m=None): ``"eq3"`` (default: the V-cavity
            of Eq. 6 with the energy budget of Eq. 3, shadowed light transmitted, as in the dipole model),
            ``"vcavity"`` (shadowed light lost) or ``"smith"`` (Smith's shadowing, light lost: Mitsuba's
            ``roughdielectric``, for parameters that a path tracer reproduces); :mod:`.rough`.

    Returns:
        The reflectance factor, dimensionless, of the broadcast shape.

    Raises:
        ValueError: a concrete input is outside its range, or ``n_quad`` is not an even integer >= 4.
    """
    check_common(albedo, optical_thickness, g, eta, m, substrate, n_quad)
    mu_i, mu_v = _cosines(incidence_deg, view_deg, azimuth_deg)
    problem = problem_of(albedo, optical_thickness, g, eta, m, mu_i, mu_v, substrate)
    layered = isinstance(substrate, SubstrateLayer)
    out = solve(problem, n_quad=n_quad, delta_m=delta_m, rough=m is not None, layered=layered, boundary=boundary)
    rf = out.rf_subsurface
    if include_surface and m is not None:
        shadowing = "smith" if boundary == "smith" else "vcavity"
        surface = surface_reflectance_factor(eta, m, incidence_deg, view_deg, azimuth_deg, shadowing=shadowing)
        rf = rf + surface.astype(rf.dtype)
    return rf
