# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""The pigment model: one parameter set per pigment, a spectrum per grain size (section 4-3 of the paper).

A grain law (:mod:`naraehon_fit.physics.grains`) turns the parameters at the reference size into those of a grain
size; :func:`predict_spectrum` then evaluates Eq. (2). The synthetic-data generator and the fitter both call it,
so that what is generated is exactly what is fitted.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Literal

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.errors import InputError
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.grains import GrainLaw, get_law, roughness_from_grain
from naraehon_fit.physics.reflectance import reflectance_factor
from naraehon_fit.physics.rho_dt_table import in_table_domain, table_domain
from naraehon_fit.physics.transport import Transport

__all__ = ["PigmentParameters", "law_coefficients", "law_terms", "predict_spectrum", "resolve_rho_dt_method"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True, eq=False)
class PigmentParameters:
    """Physical parameters of one pigment, shared by all grains of a series (physical units): a frozen
    dataclass registered as a JAX pytree (``d_ref_um`` static), so that it passes through jit, vmap and grad.
    (Not an ``equinox.Module``: importing equinox costs a warm command-line fit ~0.15 s it does not need.)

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
    d_ref_um: float = dataclasses.field(metadata={"static": True})


def law_terms(
    params: PigmentParameters, law: str | GrainLaw, grain_size_um: ArrayLike
) -> tuple[Float[Array, "..."] | float, Float[Array, "..."] | float]:
    """(sigma_s' multiplier, darkening factor) of ``law`` at ``grain_size_um`` (µm), with the law's exponent taken
    from ``params`` (see :meth:`naraehon_fit.physics.grains.GrainLaw.terms`).

    Arguments:
        params: the pigment's parameters (their exponents ``k`` and ``gamma``, and ``d_ref_um``).
        law: a registered grain law or its name.
        grain_size_um: the grain size d, µm (> 0).

    Returns:
        (sigma_s' multiplier, darkening factor), dimensionless.

    Raises:
        NotImplementedError: for a law that changes sigma_a with the size (it overrides
            :meth:`~naraehon_fit.physics.grains.GrainLaw.coefficients`, e.g. ``hapke``): use
            :func:`law_coefficients`.
    """
    g = get_law(law)
    if type(g).coefficients is not GrainLaw.coefficients:
        raise NotImplementedError(
            f"grain law {g.name!r} changes sigma_a with the grain size: its map is law_coefficients, not law_terms"
        )
    exponent = None if g.exponent is None else getattr(params, g.exponent)
    return g.terms(grain_size_um, params.d_ref_um, exponent)


def law_coefficients(
    params: PigmentParameters, law: str | GrainLaw, grain_size_um: ArrayLike
) -> tuple[Float[Array, "..."] | ArrayLike, Float[Array, "..."] | ArrayLike, Float[Array, "..."] | float]:
    """(sigma_a(d), sigma_s'(d), darkening factor) of ``law`` at ``grain_size_um`` (µm), from the parameters at
    d_ref (see :meth:`naraehon_fit.physics.grains.GrainLaw.coefficients`).

    Arguments:
        params: the pigment's parameters (sigma_a, sigma_s' at d_ref, eta, the exponents, ``d_ref_um``).
        law: a registered grain law or its name.
        grain_size_um: the grain size d, µm (> 0), broadcasting against the spectra (e.g. a column).

    Returns:
        (sigma_a(d) in mm^-1, sigma_s'(d) in mm^-1, darkening factor, dimensionless). For the laws defined by
        :meth:`~naraehon_fit.physics.grains.GrainLaw.terms` alone sigma_a(d) is ``params.sigma_a`` itself.
    """
    g = get_law(law)
    exponent = None if g.exponent is None else getattr(params, g.exponent)
    return g.coefficients(grain_size_um, params.d_ref_um, params.sigma_a, params.sigma_s_prime, params.eta, exponent)


def predict_spectrum(
    params: PigmentParameters,
    geometry: Geometry,
    grain_size_um: ArrayLike,
    law: str | GrainLaw = "paper",
    normalization: Literal["unit", "paper"] = "unit",
    rho_dt_method: Literal["quadrature", "table", "auto"] = "quadrature",
    transport: str | Transport = "dipole",
) -> Float[Array, " n_wl"]:
    """Reflectance factor spectrum of a swatch of grain size ``grain_size_um`` (µm) under ``geometry``.

    Arguments:
        params: the pigment's parameters at the reference size ``params.d_ref_um``.
        geometry: the measurement geometry.
        grain_size_um: the grain size d, µm.
        law: a registered grain law or its name (``paper``, ``power``, ``scattering``, ``hapke``, ...): it gives
            sigma_a(d), sigma_s'(d) and the darkening of the subsurface term (:func:`law_coefficients`).
        normalization: of the Beckmann distribution (Eq. 8): ``unit`` or ``paper``.
        rho_dt_method: how rho_dt is evaluated (:func:`naraehon_fit.optics.rho_dt`); :func:`resolve_rho_dt_method`
            picks it for a fit.
        transport: the subsurface transport (:mod:`naraehon_fit.physics.transport`): ``dipole`` (default, the
            paper's) or ``adding_doubling`` (wide illumination only), or a transport object.

    Returns:
        The reflectance factor (pi x BRDF) on the parameters' wavelength grid. The roughness follows
        m = m_ref (d/d_ref)^beta under every law.
    """
    d = jnp.asarray(grain_size_um)
    m = roughness_from_grain(d, params.m_ref, params.d_ref_um, params.beta)
    sigma_a, sigma_s, dark = law_coefficients(params, law, d)
    return reflectance_factor(
        geometry,
        sigma_a,
        sigma_s,
        params.eta,
        m,
        normalization,
        darkening=dark,
        rho_dt_method=rho_dt_method,
        transport=transport,
    )


def resolve_rho_dt_method(
    option: Literal["auto", "table", "quadrature"],
    geometries: Sequence[Geometry],
    eta_interval: tuple[float, float],
) -> Literal["table", "quadrature"]:
    """The rho_dt evaluation for a fit over ``geometries`` with eta confined to ``eta_interval``.

    ``auto`` takes the table (:func:`naraehon_fit.optics.rho_dt_table`) when every direction whose rho_dt is
    needed (incidence, and view for bidirectional geometries) and the whole eta interval lie inside its domain,
    else the quadrature; ``table`` demands it and raises :class:`InputError` naming what lies outside.

    Arguments:
        option: the config's ``model.rho_dt``.
        geometries: the geometries of the fit's measurements.
        eta_interval: the bounds of the fitted refractive index.

    Returns:
        ``"table"`` or ``"quadrature"``.
    """
    if option == "quadrature":
        return "quadrature"
    outside: list[str] = []
    for g in geometries:
        angles = [g.incidence_deg] + ([g.view_deg] if g.kind == "bidirectional" else [])
        for a in angles:
            if not in_table_domain(math.cos(math.radians(a)), *eta_interval):
                outside.append(f"{a} deg")
    if not outside:
        return "table"
    if option == "table":
        d = table_domain()
        theta_max = math.degrees(math.acos(d["cos_theta"][0]))
        raise InputError(
            f"model.rho_dt: table needs every angle <= {theta_max:.0f} deg and eta bounds within "
            f"[{d['eta'][0]}, {d['eta'][1]}]; outside: {', '.join(sorted(set(outside)))} with eta in "
            f"{list(eta_interval)} (use rho_dt: auto or quadrature)",
            key="model.rho_dt",
        )
    return "quadrature"
