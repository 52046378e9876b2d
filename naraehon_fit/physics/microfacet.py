# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""Microfacet terms: Beckmann distribution (Eq. 8), V-cavity shadowing (Eq. 6), Torrance--Sparrow BRDF (Eq. 5)."""

from __future__ import annotations

import math
import warnings
from typing import Literal

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.domain import check_range
from naraehon_fit.physics.fresnel import fresnel_unchecked

__all__ = ["Normalization", "beckmann", "check_normalization", "torrance_sparrow", "vcavity_shadowing"]

Normalization = Literal["unit", "paper"]

_PAPER_WARNING = (
    "normalization='paper' uses Eq. (8) exactly as printed, without the 1/pi factor: the surface then reflects "
    "pi times too much and rho_dt becomes negative near grazing angles (MODEL.md, misprint 3). Use 'unit' "
    "unless you are reproducing the paper."
)


def check_normalization(normalization: str) -> float:
    """The constant factor k of Eq. (8) for a normalization name: 1/pi for ``"unit"``, 1 for ``"paper"``.

    Args:
        normalization: ``"unit"`` or ``"paper"`` (Eq. 8 as printed: warns with a ``UserWarning``).

    Returns:
        k, in sr^-1 units of the density.
    """
    if normalization == "unit":
        return 1.0 / math.pi
    if normalization == "paper":
        warnings.warn(_PAPER_WARNING, UserWarning, stacklevel=3)
        return 1.0
    raise ValueError(f"normalization={normalization!r}: valid values are 'unit' and 'paper'")


# Beyond tan^2(delta)/m^2 = _D_ZERO the Beckmann density is exactly 0 in float64 and float32 for every m in
# [1e-100, 1e100] (exp(-2000) underflows, and the prefactor (1 + tan^2)^2/m^2 < e^480 cannot make up for it); there
# D is set to 0 before
# the exponent is formed, so that neither its value nor its gradient sees an overflowing tan^2 (double where).
_D_ZERO = 2000.0


def _beckmann_tan2(tan2: Array, m: ArrayLike, factor: float) -> Array:
    """Beckmann D from t = tan^2(delta) >= 0 (finite): D = k (1 + t)^2 exp(-t/m^2) / m^2, since
    1/cos^4 = (1 + t)^2, evaluated in log space (no overflow of (1 + t)^2 or 1/m^2)."""
    log_d = -tan2 / (m * m) - 2.0 * jnp.log(m) + 2.0 * jnp.log1p(tan2)
    return factor * jnp.exp(log_d)


def _beckmann_unchecked(c: ArrayLike, m: ArrayLike, factor: float) -> Array:
    """Beckmann D for c = cos(delta) = n.h and roughness m; 0 for c <= 0 and where it underflows.

    tan^2(delta)/m^2 > _D_ZERO  <=>  c^2 (1 + _D_ZERO m^2) < 1, tested on c so that tan^2 is never formed there."""
    c = jnp.asarray(c)
    m = jnp.asarray(m)
    live = (c > 0) & (c * c * (1.0 + _D_ZERO * m * m) >= 1.0)
    cs = jnp.where(live, c, 1.0)
    tan2 = jnp.maximum((1.0 - cs) * (1.0 + cs), 0.0) / (cs * cs)
    return jnp.where(live, _beckmann_tan2(tan2, m, factor), 0.0)


def beckmann(
    cos_theta_h: ArrayLike, roughness: ArrayLike, normalization: Normalization = "unit"
) -> Float[Array, "..."]:
    r"""Beckmann microfacet distribution, Eq. (8), with cos(delta) = n.h (MODEL.md, misprint 2).

    .. math:: D = \frac{k}{m^2 \cos^4\delta} \exp\!\big(-\tan^2\delta / m^2\big)

    with k = 1/pi for ``"unit"`` (so that the projected area integrates to one,
    :math:`\int D \cos\delta\,d\omega_h = 1`) and k = 1 for ``"paper"`` (Eq. 8 as printed).

    Args:
        cos_theta_h: n.h, cosine of the angle between the normal and the half vector, in [-1, 1]; D = 0 for n.h <= 0.
        roughness: Beckmann m (RMS slope), > 0. Dimensionless.
        normalization: ``"unit"`` (default) or ``"paper"``.

    Returns:
        D in sr^-1.
    """
    factor = check_normalization(normalization)
    check_range("cos_theta_h", cos_theta_h, -1.0, 1.0)
    check_range("roughness", roughness, 0.0, float("inf"), lo_open=True, hi_open=True)
    return _beckmann_unchecked(cos_theta_h, roughness, factor)


def vcavity_shadowing(
    n_dot_h: ArrayLike, n_dot_o: ArrayLike, n_dot_i: ArrayLike, o_dot_h: ArrayLike
) -> Float[Array, "..."]:
    r"""V-cavity masking--shadowing G, Eq. (6).

    .. math:: G = \min\Big\{1, \frac{2(n\cdot h)(n\cdot\omega_o)}{\omega_o\cdot h},
                  \frac{2(n\cdot h)(n\cdot\omega_i)}{\omega_o\cdot h}\Big\}

    (omega_o.h = omega_i.h for the half vector, MODEL.md note 5). Clamped below at 0: a direction below the
    horizon is fully shadowed.

    Args:
        n_dot_h: cosine between the normal and the half vector, in [-1, 1].
        n_dot_o: cosine between the normal and the viewing direction, in [-1, 1].
        n_dot_i: cosine between the normal and the light direction, in [-1, 1].
        o_dot_h: cosine between the viewing direction and the half vector, in [-1, 1].

    Returns:
        G in [0, 1], dimensionless; 0 where o.h <= 0.
    """
    for name, v in (("n_dot_h", n_dot_h), ("n_dot_o", n_dot_o), ("n_dot_i", n_dot_i), ("o_dot_h", o_dot_h)):
        check_range(name, v, -1.0, 1.0)
    return _vcavity_unchecked(n_dot_h, n_dot_o, n_dot_i, o_dot_h)


def _vcavity_unchecked(n_dot_h: ArrayLike, n_dot_o: ArrayLike, n_dot_i: ArrayLike, o_dot_h: ArrayLike) -> Array:
    """Eq. (6) as min(1, q/(o.h)), clamped at 0, with q = min(2 (n.h)(n.o), 2 (n.h)(n.i)): the ratio is formed
    only where it is selected (0 < q < o.h), so neither the value nor the gradient divides by a tiny o.h that
    min() discards."""
    n_dot_h, n_dot_o, n_dot_i, o_dot_h = jnp.broadcast_arrays(
        jnp.asarray(n_dot_h), jnp.asarray(n_dot_o), jnp.asarray(n_dot_i), jnp.asarray(o_dot_h)
    )
    q = 2.0 * jnp.minimum(n_dot_h * n_dot_o, n_dot_h * n_dot_i)
    ok = o_dot_h > 0
    ratio = ok & (q > 0) & (q < o_dot_h)
    g_ratio = jnp.where(ratio, q, 0.0) / jnp.where(ratio, o_dot_h, 1.0)
    return jnp.where(ratio, g_ratio, jnp.where(ok & (q >= o_dot_h), 1.0, 0.0))


def _half_vector(wi: Array, wo: Array) -> Array:
    s = wi + wo
    n2 = jnp.sum(s * s, axis=-1, keepdims=True)
    ok = n2 > 0
    inv = 1.0 / jnp.sqrt(jnp.where(ok, n2, 1.0))
    h = jnp.where(ok, s * inv, jnp.zeros_like(s).at[..., 2].set(1.0))
    return h


def _torrance_sparrow_unchecked(wi: ArrayLike, wo: ArrayLike, m: ArrayLike, eta: ArrayLike, factor: float) -> Array:
    wi = jnp.asarray(wi)
    wo = jnp.asarray(wo)
    wi, wo = jnp.broadcast_arrays(wi, wo)
    above = (wi[..., 2] > 0) & (wo[..., 2] > 0)
    # Nearly opposite grazing directions (|wi + wo|^2 below the dtype's epsilon, i.e. both within ~1e-8 rad
    # (float64) or ~3e-4 rad (float32) of the horizon) are treated as on the horizon, f_r = 0: normalising
    # their tiny half vector would overflow the gradient.
    s0 = wi + wo
    above = above & (jnp.sum(s0 * s0, axis=-1) > np.finfo(jnp.result_type(s0, float)).eps)
    # Below the horizon f_r = 0: compute on the normal instead (double where), so that no gradient of the
    # discarded branch (e.g. normalising wi + wo ~ 0 for opposite grazing directions) can be inf or NaN.
    normal = jnp.zeros_like(wi).at[..., 2].set(1.0)
    wi = jnp.where(above[..., None], wi, normal)
    wo = jnp.where(above[..., None], wo, normal)
    cos_i = wi[..., 2]
    cos_o = wo[..., 2]
    h = _half_vector(wi, wo)
    n_dot_h = h[..., 2]
    o_dot_h = jnp.sum(wo * h, axis=-1)
    ci = jnp.where(above, cos_i, 1.0)
    co = jnp.where(above, cos_o, 1.0)
    # tan^2(delta) from the unnormalised half vector s = wi + wo, (s_x^2 + s_y^2)/s_z^2: unlike 1/c^2 - 1 it does
    # not cancel near the mirror direction, where D is steepest for small m.
    s = wi + wo
    sxy2 = s[..., 0] ** 2 + s[..., 1] ** 2
    live = above & (sxy2 <= _D_ZERO * m * m * s[..., 2] ** 2)
    sz = jnp.where(live, s[..., 2], 1.0)
    sxy2 = jnp.where(live, sxy2, 0.0)
    d = jnp.where(live, _beckmann_tan2(sxy2 / (sz * sz), m, factor), 0.0)
    g = _vcavity_unchecked(n_dot_h, co, ci, o_dot_h)
    f = fresnel_unchecked(jnp.clip(o_dot_h, 0.0, 1.0), eta)
    fr = d * g * f / (4.0 * ci * co)
    return jnp.where(above, fr, 0.0)


def torrance_sparrow(
    wi: Float[ArrayLike, "... 3"],
    wo: Float[ArrayLike, "... 3"],
    roughness: ArrayLike,
    eta: ArrayLike,
    normalization: Normalization = "unit",
) -> Float[Array, "..."]:
    r"""Torrance--Sparrow BRDF of the rough boundary, Eq. (5).

    .. math:: f_r(\omega_i, \omega_o) = \frac{D(h)\,G\,F(\omega_i\cdot h)}{4 (n\cdot\omega_i)(n\cdot\omega_o)}

    Args:
        wi: unit direction of the light, shape (..., 3), pointing away from the surface; the normal is +z.
        wo: unit direction of the viewer, shape (..., 3), pointing away from the surface.
        roughness: Beckmann m (> 0).
        eta: relative refractive index (>= 1).
        normalization: of the Beckmann distribution, ``"unit"`` or ``"paper"``.

    Returns:
        f_r in sr^-1; 0 when either direction is on or below the horizon.
    """
    factor = check_normalization(normalization)
    check_range("roughness", roughness, 0.0, float("inf"), lo_open=True, hi_open=True)
    check_range("eta", eta, 1.0, float("inf"), hi_open=True)
    check_range("wi", wi, -1.0, 1.0)
    check_range("wo", wo, -1.0, 1.0)
    return _torrance_sparrow_unchecked(wi, wo, roughness, eta, factor)
