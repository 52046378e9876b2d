# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
r"""The ``hapke`` grain law: a grain's size acts through its intrinsic absorption (docs/model.md, "Grains").

Each grain is Hapke's equivalent slab (Hapke 2012, *Theory of Reflectance and Emittance Spectroscopy*, 2nd ed.,
ch. 6; Hapke 1981, JGR 86, 3039): light meeting a grain is reflected by its first surface with probability S_e;
the rest enters, crosses the grain along a path of mean length <D> proportional to d, survives with the internal
transmission factor Theta = exp(-alpha_int <D>), and at each internal encounter of the surface leaves with
probability 1 - S_i. Summing the internal reflections gives the single-scattering albedo

.. math:: w = S_e + (1 - S_e)\,\frac{(1 - S_i)\,\Theta}{1 - S_i\Theta}, \qquad
          1 - w = (1 - S_e)\,\frac{1 - \Theta}{1 - S_i\Theta}.

* S_i = F_dr(eta), the internal diffuse Fresnel reflectance of the dipole's boundary
  (:func:`~naraehon_fit.physics.dipole.diffuse_fresnel_reflectance`); S_e = 1 - eta^2 (1 - S_i), the external
  diffuse Fresnel reflectance, by reciprocity of a smooth interface under diffuse light. One eta for the grain
  and the layer's boundary (an assumption: the grains' index relative to the air between them).
* <D> = (2/3) [eta^2 - (eta^2 - 1)^{3/2} / eta] d, the mean refracted chord of a sphere of diameter d under
  uniform illumination (:func:`mean_path_factor`); the law needs only its ratio between sizes, d / d_ref.
* Extinction per unit length proportional to 1/d (cross-section per volume 3 phi / (2 d), the filling factor phi
  absorbed by the reference): sigma_t(d) = sigma_t(d_ref) d_ref / d.
* The optical size scales as the stated size to a power gamma (fitted; 1 = the stated size): a sieve fraction's
  chord and interface spacing need not follow its nominal size (aggregates, clumping, wide size distributions),
  so d/d_ref enters every relation as r = (d/d_ref)^gamma.
* Isotropic grains (g = 0; in the similarity relation sigma_s' = sigma_s (1 - g) a constant g is a fixed map of
  w, not a free parameter): alpha' = w, sigma_t' = sigma_t, so sigma_a(d) = sigma_t(d) (1 - w(d)) and
  sigma_s'(d) = sigma_t(d) w(d).

The fit keeps its blocks alpha'(lambda), sigma_s'(lambda) at d_ref: :meth:`HapkeLaw.coefficients` inverts the slab
at d_ref (z = (1 - w_ref)/(1 - S_e), Theta_ref = (1 - z)/(1 - S_i z), alpha_int <D_ref> = -ln Theta_ref) and maps
to any d: alpha_int <D> = alpha_int <D_ref> r, sigma_t = sigma_t(d_ref) / r. Weak absorption (alpha_int d -> 0)
makes it the ``scattering`` law with the same gamma (sigma_a fixed, sigma_s' ~ (d_ref/d)^gamma); strong absorption
(alpha_int d >> 1) makes w -> S_e for every size. For gamma > 0 finer is never darker in the volume: where a
series is darker when finer (hematite in the visible), only the boundary's roughness law m(d) of Eq. (2) can say so.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.dipole import diffuse_fresnel_reflectance
from naraehon_fit.physics.grains.base import GrainLaw, darkening_factor
from naraehon_fit.physics.grains.registry import register

__all__ = [
    "HapkeLaw",
    "mean_path_factor",
    "optical_depth_from_albedo",
    "slab_albedo",
    "surface_reflection",
]

#: Width of the smooth ceiling of z = (1 - w)/(1 - S_e) and its distance below 1, dimensionless (_below_one).
_Z_FLOOR = 1e-5
_Z_CEILING = 1e-6


def surface_reflection(eta: ArrayLike) -> tuple[Float[Array, "..."], Float[Array, "..."]]:
    """(S_e, S_i): a grain surface's external and internal diffuse reflectances for relative index eta (>= 1).

    S_i = F_dr(eta) (the dipole's internal diffuse Fresnel reflectance), S_e = 1 - eta^2 (1 - S_i): under
    diffuse light, the transmittance from inside is that from outside divided by eta^2 (reciprocity of a smooth
    interface). S_e runs from 0.0016 at eta = 1 (Jensen's fit of F_dr) to 0.276 at eta = 3; dimensionless.
    """
    s_i = diffuse_fresnel_reflectance(eta)
    eta = jnp.asarray(eta)
    return 1.0 - eta * eta * (1.0 - s_i), s_i


def mean_path_factor(eta: ArrayLike) -> Float[Array, "..."]:
    r"""<D>/d = (2/3) [eta^2 - (eta^2 - 1)^{3/2}/eta]: the mean chord of a sphere of diameter d after refraction.

    Uniform illumination puts sin^2 of the angle of incidence uniformly on [0, 1]; refraction maps it onto
    s = sin^2 theta_t uniform on [0, 1/eta^2], and the chord is l = d sqrt(1 - s). 2/3 at eta = 1 (Cauchy's
    4V/S), 0.898 at eta = 1.5, 1 as eta -> infinity. Dimensionless; eta >= 1.
    """
    eta = jnp.asarray(eta)
    x = jnp.maximum(eta * eta - 1.0, 0.0)
    return (2.0 / 3.0) * (eta * eta - jnp.power(x, 1.5) / eta)  # x^1.5: its derivative 1.5 x^0.5 is 0 at eta = 1


def slab_albedo(optical_depth: ArrayLike, s_e: ArrayLike, s_i: ArrayLike) -> tuple[Array, Array]:
    r"""(w, 1 - w) of Hapke's equivalent slab with internal transmission Theta = exp(-optical_depth).

    :math:`w = S_e + (1 - S_e)(1 - S_i)\Theta/(1 - S_i\Theta)` and
    :math:`1 - w = (1 - S_e)(1 - \Theta)/(1 - S_i\Theta)`, each from its own form (no cancellation: w near S_e
    for a black grain, 1 - w with expm1 for an optical depth alpha_int <D> -> 0, where
    1 - w ~ (1 - S_e) alpha_int <D> / (1 - S_i)). Dimensionless.
    """
    tau = jnp.asarray(optical_depth)
    s_e, s_i = jnp.asarray(s_e), jnp.asarray(s_i)
    theta = jnp.exp(-tau)
    denominator = 1.0 - s_i * theta
    w = s_e + (1.0 - s_e) * (1.0 - s_i) * theta / denominator
    one_minus_w = (1.0 - s_e) * (-jnp.expm1(-tau)) / denominator
    return w, one_minus_w


def _below_one(z: Array) -> Array:
    """z, smoothly kept below c = 1 - 1e-6: c - eps softplus((c - z)/eps), eps = 1e-5.

    Equal to z to within eps e^{-(c - z)/eps} (to rounding for z < 1 - 4e-4); tends to c from below as z grows,
    so the optical depth -ln(1 - z) stays below ~14. Both branches of the softplus are evaluated on safe
    arguments (double where), so values and gradients stay finite."""
    c = 1.0 - _Z_CEILING
    u = (c - z) / _Z_FLOOR
    below = u >= 0.0
    u_pos = jnp.where(below, u, 0.0)
    u_neg = jnp.where(below, 0.0, u)
    return jnp.where(below, z - _Z_FLOOR * jnp.log1p(jnp.exp(-u_pos)), c - _Z_FLOOR * jnp.log1p(jnp.exp(u_neg)))


def optical_depth_from_albedo(one_minus_w: ArrayLike, s_e: ArrayLike, s_i: ArrayLike) -> Float[Array, "..."]:
    r"""alpha_int <D> from 1 - w: the slab relation inverted in closed form (:func:`slab_albedo`'s inverse).

    With z = (1 - w)/(1 - S_e): Theta = (1 - z)/(1 - S_i z), so alpha_int <D> = -ln Theta =
    -log1p(-z) + log1p(-S_i z) (exact for small z). w below S_e (z >= 1) has no solution with alpha_int >= 0:
    z is kept below 1 - 1e-6 by a smooth ceiling of width 1e-5 (``_below_one``), so such an albedo maps to an
    optical depth of at most ~14 (w within 1e-6 of S_e), finitely; it is exact for z < 1 - 4e-4.
    Dimensionless.
    """
    z = _below_one(jnp.asarray(one_minus_w) / (1.0 - jnp.asarray(s_e)))
    return -jnp.log1p(-z) + jnp.log1p(-jnp.asarray(s_i) * z)


@register
class HapkeLaw(GrainLaw):
    r"""Hapke's equivalent-slab grain: one intrinsic absorption alpha_int(lambda) and eta for every grain size.

    w(d) = S_e + (1 - S_e)(1 - S_i) Theta / (1 - S_i Theta), Theta = exp(-alpha_int <D>), <D> proportional to the
    optical size d_ref (d/d_ref)^gamma; sigma_t(d) = sigma_t(d_ref) (d_ref/d)^gamma; isotropic grains (alpha' = w):
    sigma_a(d) = sigma_t(d)(1 - w(d)),
    sigma_s'(d) = sigma_t(d) w(d), no darkening factor. Units: d in µm, coefficients in mm^-1. See the module
    docstring and docs/model.md, "Grains".
    """

    name: ClassVar[str] = "hapke"
    summary: ClassVar[str] = "Hapke's equivalent slab: w(d) from alpha_int(lambda) and eta, optical size ~ d^gamma"
    exponent: ClassVar[Literal["k", "gamma"] | None] = "gamma"
    acts_on: ClassVar[Literal["scattering", "darkening"]] = "scattering"

    def terms(
        self, d_um: ArrayLike, d_ref_um: ArrayLike, exponent: ArrayLike | None
    ) -> tuple[Float[Array, "..."] | float, Float[Array, "..."] | float]:
        """The law's weak-absorption limit (alpha_int d -> 0): sigma_s' times (d_ref/d)^gamma, sigma_a unchanged,
        no darkening, i.e. the ``scattering`` law with the same gamma. The exact map is :meth:`coefficients`."""
        return darkening_factor(d_um, d_ref_um, 1.0 if exponent is None else exponent), 1.0

    def coefficients(
        self,
        d_um: ArrayLike,
        d_ref_um: ArrayLike,
        sigma_a_ref: ArrayLike,
        sigma_s_ref: ArrayLike,
        eta: ArrayLike,
        exponent: ArrayLike | None,
    ) -> tuple[Float[Array, "..."], Float[Array, "..."], float]:
        """(sigma_a(d), sigma_s'(d), 1): the slab inverted at d_ref, then evaluated at the optical size ratio
        (d/d_ref)^gamma (mm^-1; d in µm; gamma = ``exponent``, 1 if None)."""
        sigma_a_ref = jnp.asarray(sigma_a_ref)
        sigma_t_ref = sigma_a_ref + jnp.asarray(sigma_s_ref)
        s_e, s_i = surface_reflection(eta)
        tau_ref = optical_depth_from_albedo(sigma_a_ref / sigma_t_ref, s_e, s_i)
        ratio = 1.0 / darkening_factor(d_um, d_ref_um, 1.0 if exponent is None else exponent)  # (d/d_ref)^gamma
        w, one_minus_w = slab_albedo(tau_ref * ratio, s_e, s_i)
        sigma_t = sigma_t_ref / ratio
        return sigma_t * one_minus_w, sigma_t * w, 1.0

    def intrinsic_absorption(
        self, sigma_a_ref: ArrayLike, sigma_s_ref: ArrayLike, eta: ArrayLike, d_ref_um: ArrayLike
    ) -> Float[Array, "..."]:
        """alpha_int(lambda), mm^-1: the grain's intrinsic absorption coefficient from the values at d_ref
        (alpha_int <D_ref> over the mean chord <D_ref> = mean_path_factor(eta) d_ref)."""
        sigma_a_ref = jnp.asarray(sigma_a_ref)
        s_e, s_i = surface_reflection(eta)
        tau_ref = optical_depth_from_albedo(sigma_a_ref / (sigma_a_ref + jnp.asarray(sigma_s_ref)), s_e, s_i)
        return tau_ref / (mean_path_factor(eta) * jnp.asarray(d_ref_um) * 1e-3)

    def reference_albedo(
        self, albedo: Float[Array, "n_meas n_wl"], d_um: ArrayLike, d_ref_um: float, eta: ArrayLike,
        exponent: ArrayLike | None = None,
    ) -> tuple[Float[Array, " n_wl"], Float[Array, ""]]:  # fmt: skip
        """The start's (alpha'(d_ref), gamma): each grain's albedo inverted to tau_j = alpha_int <D_j>; gamma the
        pooled slope of log tau_j against log(d_j/d_ref) over the wavelengths where every tau_j lies in
        [1e-6, 10] (1 for a single size or none such; ``exponent`` when given), tau at d_ref their geometric mean
        scaled by (d_ref/d_j)^gamma, mapped back to w (above S_e: see :func:`optical_depth_from_albedo`)."""
        s_e, s_i = surface_reflection(eta)
        log_tau = jnp.log(jnp.maximum(optical_depth_from_albedo(1.0 - albedo, s_e, s_i), 1e-30))
        x = -jnp.log(darkening_factor(jnp.asarray(d_um), d_ref_um, 1.0))[:, None]  # log(d/d_ref)
        if exponent is None:
            xc = x - jnp.mean(x)
            sxx = jnp.sum(xc * xc)
            use = jnp.all((log_tau > math.log(1e-6)) & (log_tau < math.log(10.0)), axis=0)
            slopes = jnp.sum(xc * (log_tau - jnp.mean(log_tau, axis=0)), axis=0) / jnp.where(sxx > 0, sxx, 1.0)
            n_use = jnp.sum(use)
            pooled = jnp.sum(jnp.where(use, slopes, 0.0)) / jnp.maximum(n_use, 1)
            exponent = jnp.where((sxx > 0) & (n_use > 0), pooled, 1.0)
        gamma = jnp.asarray(exponent)
        w, _ = slab_albedo(jnp.exp(jnp.mean(log_tau - gamma * x, axis=0)), s_e, s_i)
        return w, gamma
