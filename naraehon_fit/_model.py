"""The pigment model: one parameter set per pigment, a spectrum per grain size (section 4-3 of the paper).

This is the single place where the grain laws are turned into a prediction; the synthetic-data generator and
the fitter both call :func:`predict_spectrum`, so that what is generated is exactly what is fitted.
"""

from __future__ import annotations

from typing import Literal

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from ._geometry import Geometry
from ._grain import darkening_factor, roughness_from_grain
from ._reflectance import reflectance_factor

__all__ = ["PigmentParameters", "GrainLaw", "predict_spectrum"]

GrainLaw = Literal["paper", "power", "scattering"]


class PigmentParameters(eqx.Module):
    """Physical parameters of one pigment, shared by all grains of a series (physical units).

    Attributes:
        sigma_a: absorption coefficient on the wavelength grid, mm^-1, shape (n_wl,).
        sigma_s_prime: reduced scattering coefficient at the reference grain size, mm^-1, shape (n_wl,).
        eta: relative refractive index (scalar).
        m_ref: Beckmann roughness at the reference grain size.
        beta: roughness exponent, m = m_ref (d/d_ref)^beta.
        k: darkening exponent of the ``paper``/``power`` laws, R_d (d_ref/d)^k (k = 1 for ``paper``).
        gamma: scattering exponent of the ``scattering`` law, sigma_s'(d) = sigma_s'_ref (d_ref/d)^gamma.
        d_ref_um: reference grain size, µm (a fixed choice, not fitted).
    """

    sigma_a: Float[Array, " n_wl"]
    sigma_s_prime: Float[Array, " n_wl"]
    eta: Float[Array, ""]
    m_ref: Float[Array, ""]
    beta: Float[Array, ""]
    k: Float[Array, ""]
    gamma: Float[Array, ""]
    d_ref_um: float = eqx.field(static=True)


def predict_spectrum(
    params: PigmentParameters,
    geometry: Geometry,
    grain_size_um: float,
    law: GrainLaw = "paper",
    normalization: Literal["unit", "paper"] = "unit",
) -> Float[Array, " n_wl"]:
    """Reflectance factor spectrum of a swatch of grain size ``grain_size_um`` (µm) under ``geometry``.

    * ``paper``: subsurface term times (d_ref/d)^1 (the paper's R_d / sigma_p);
    * ``power``: subsurface term times (d_ref/d)^k;
    * ``scattering``: sigma_s'(d) = sigma_s'_ref (d_ref/d)^gamma, no darkening factor.

    The roughness follows m = m_ref (d/d_ref)^beta under every law.
    """
    d = jnp.asarray(grain_size_um)
    m = roughness_from_grain(d, params.m_ref, params.d_ref_um, params.beta)
    if law == "paper":
        dark = darkening_factor(d, params.d_ref_um, 1.0)
        s = params.sigma_s_prime
    elif law == "power":
        dark = darkening_factor(d, params.d_ref_um, params.k)
        s = params.sigma_s_prime
    elif law == "scattering":
        dark = 1.0
        s = params.sigma_s_prime * darkening_factor(d, params.d_ref_um, params.gamma)
    else:
        raise ValueError(f"grain law {law!r}: valid values are 'paper', 'power' and 'scattering'")
    return reflectance_factor(geometry, params.sigma_a, s, params.eta, m, normalization, darkening=dark)
