"""Microfacet terms: Beckmann distribution (Eq. 8), V-cavity shadowing (Eq. 6), Torrance--Sparrow BRDF (Eq. 5)."""

from __future__ import annotations

import math
import warnings
from typing import Literal

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from .._validate import check_range
from ._fresnel import _fresnel_unchecked

__all__ = ["beckmann", "vcavity_shadowing", "torrance_sparrow", "Normalization", "check_normalization"]

Normalization = Literal["unit", "paper"]

_PAPER_WARNING = (
    "normalization='paper' uses Eq. (8) exactly as printed, without the 1/pi factor: the surface then reflects "
    "pi times too much and rho_dt becomes negative near grazing angles (MODEL.md, misprint 3). Use 'unit' "
    "unless you are reproducing the paper."
)


def check_normalization(normalization: str) -> float:
    """Return the constant factor of Eq. (8) for a normalization name (warns for ``"paper"``)."""
    if normalization == "unit":
        return 1.0 / math.pi
    if normalization == "paper":
        warnings.warn(_PAPER_WARNING, UserWarning, stacklevel=3)
        return 1.0
    raise ValueError(f"normalization={normalization!r}: valid values are 'unit' and 'paper'")


def _beckmann_tan2(tan2, m, factor):
    """Beckmann D from t = tan^2(delta) >= 0: D = k (1 + t)^2 exp(-t/m^2) / m^2, since 1/cos^4 = (1 + t)^2.

    Evaluated in log space (no overflow of (1 + t)^2 or 1/m^2 before the exponential decays); t is capped at
    1e30 inside the logarithm only, where exp(-t/m^2) is already 0 for any m <= 1e13, so that t = inf gives 0."""
    log_d = -tan2 / (m * m) - 2.0 * jnp.log(m) + 2.0 * jnp.log1p(jnp.minimum(tan2, 1e30))
    return factor * jnp.exp(log_d)


def _beckmann_unchecked(c, m, factor):
    """Beckmann D for c = cos(delta) = n.h and roughness m, evaluated in log space (no overflow of 1/c^4);
    0 for c <= 0."""
    c = jnp.asarray(c)
    m = jnp.asarray(m)
    pos = c > 0
    cs = jnp.where(pos, c, 1.0)
    one_minus_c2 = jnp.maximum((1.0 - cs) * (1.0 + cs), 0.0)
    tan2 = one_minus_c2 / (cs * cs)
    log_d = -tan2 / (m * m) - 2.0 * jnp.log(m) - 4.0 * jnp.log(cs)
    return jnp.where(pos, factor * jnp.exp(log_d), 0.0)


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
    horizon is fully shadowed. Returns 0 where o.h <= 0.
    """
    for name, v in (("n_dot_h", n_dot_h), ("n_dot_o", n_dot_o), ("n_dot_i", n_dot_i), ("o_dot_h", o_dot_h)):
        check_range(name, v, -1.0, 1.0)
    return _vcavity_unchecked(n_dot_h, n_dot_o, n_dot_i, o_dot_h)


def _vcavity_unchecked(n_dot_h, n_dot_o, n_dot_i, o_dot_h):
    n_dot_h, n_dot_o, n_dot_i, o_dot_h = jnp.broadcast_arrays(
        jnp.asarray(n_dot_h), jnp.asarray(n_dot_o), jnp.asarray(n_dot_i), jnp.asarray(o_dot_h)
    )
    ok = o_dot_h > 0
    inv = 1.0 / jnp.where(ok, o_dot_h, 1.0)
    g = jnp.minimum(1.0, jnp.minimum(2.0 * n_dot_h * n_dot_o * inv, 2.0 * n_dot_h * n_dot_i * inv))
    return jnp.where(ok, jnp.maximum(g, 0.0), 0.0)


def _half_vector(wi, wo):
    s = wi + wo
    n2 = jnp.sum(s * s, axis=-1, keepdims=True)
    ok = n2 > 0
    inv = 1.0 / jnp.sqrt(jnp.where(ok, n2, 1.0))
    h = jnp.where(ok, s * inv, jnp.zeros_like(s).at[..., 2].set(1.0))
    return h


def _torrance_sparrow_unchecked(wi, wo, m, eta, factor):
    wi = jnp.asarray(wi)
    wo = jnp.asarray(wo)
    cos_i = wi[..., 2]
    cos_o = wo[..., 2]
    h = _half_vector(wi, wo)
    n_dot_h = h[..., 2]
    o_dot_h = jnp.sum(wo * h, axis=-1)
    above = (cos_i > 0) & (cos_o > 0)
    ci = jnp.where(above, cos_i, 1.0)
    co = jnp.where(above, cos_o, 1.0)
    # tan^2(delta) from the unnormalised half vector s = wi + wo, (s_x^2 + s_y^2)/s_z^2: unlike 1/c^2 - 1 it does
    # not cancel near the mirror direction, where D is steepest for small m.
    s = wi + wo
    sz = jnp.where(above, s[..., 2], 1.0)
    tan2 = (s[..., 0] ** 2 + s[..., 1] ** 2) / (sz * sz)
    d = _beckmann_tan2(tan2, m, factor)
    g = _vcavity_unchecked(n_dot_h, co, ci, o_dot_h)
    f = _fresnel_unchecked(jnp.clip(o_dot_h, 0.0, 1.0), eta)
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
        wi, wo: unit direction vectors of shape (..., 3), pointing away from the surface; the normal is +z.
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
