# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""Unpolarised Fresnel reflectance of a smooth dielectric interface, Eq. (7) of the paper (corrected)."""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.domain import check_range

__all__ = ["fresnel_dielectric", "fresnel_unchecked"]


def fresnel_unchecked(c: ArrayLike, eta: ArrayLike) -> Float[Array, "..."]:
    """Eq. (7) for c = cos of the angle of incidence in [-1, 1] and relative index eta >= 1, without the domain
    check of :func:`fresnel_dielectric` (for the other terms of the model, which evaluate it inside traced code).

    A negative ``c`` means incidence from the optically dense side, where the relative index is 1/eta
    (the convention of pbrt's ``FrDielectric``); total internal reflection then gives F = 1.
    """
    c = jnp.asarray(c)
    eta = jnp.asarray(eta)
    c, eta = jnp.broadcast_arrays(c, eta)
    inside = c < 0
    ca = jnp.where(inside, -c, c)
    e = jnp.where(inside, 1.0 / eta, eta)
    # g^2 = eta^2 + c^2 - 1, written so that it keeps its digits for eta close to 1.
    em1 = (e - 1.0) * (e + 1.0)
    g2 = em1 + ca * ca
    tir = g2 <= 0
    g = jnp.sqrt(jnp.where(tir, 1.0, g2))
    gpc = g + ca
    ok = (~tir) & (gpc > 0)
    gpc_safe = jnp.where(ok, gpc, 1.0)
    # g - c = (eta^2 - 1) / (g + c): no cancellation when eta -> 1.
    gmc = em1 / gpc_safe
    a = gmc / gpc_safe
    num = ca * gpc_safe - 1.0
    den = ca * gmc + 1.0
    den_safe = jnp.where(ok & (den != 0), den, 1.0)
    b = num / den_safe
    f = 0.5 * a * a * (1.0 + b * b)
    # g + c = 0 only at grazing incidence on eta = 1 (or at the critical angle): the grazing limit is F = 1.
    return jnp.where(ok, f, 1.0)


def fresnel_dielectric(cos_theta: ArrayLike, eta: ArrayLike) -> Float[Array, "..."]:
    r"""Unpolarised Fresnel reflectance F, Eq. (7) with the Cook--Torrance ``g``.

    .. math:: F = \tfrac12 \frac{(g-c)^2}{(g+c)^2}\Big[1 + \frac{(c(g+c)-1)^2}{(c(g-c)+1)^2}\Big],
              \quad g = \sqrt{\eta^2 + c^2 - 1}.

    The paper prints ``g = sqrt(eta^2 + c^2) - 1`` (MODEL.md, misprint 1); this is the corrected form.

    Args:
        cos_theta: cosine of the angle between the incident direction and the (micro)normal, in [-1, 1].
            Negative values mean incidence from inside the denser medium (relative index 1/eta).
        eta: relative refractive index (inside over outside), >= 1.

    Returns:
        F in [0, 1], broadcast over the inputs; F = 1 under total internal reflection.
    """
    check_range("cos_theta", cos_theta, -1.0, 1.0)
    check_range("eta", eta, 1.0, float("inf"), hi_open=True)
    return fresnel_unchecked(cos_theta, eta)
