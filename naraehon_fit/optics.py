"""The forward model of the pigment layer, Eqs. (3)-(8) of the paper (MODEL.md), and the adding-doubling solver
(issue 15): the public name of the optics functions of :mod:`naraehon_fit.physics`.

Angles are given as cosines here; coefficients in mm^-1, lengths in mm. Every function broadcasts, works
under ``jit``, ``vmap`` and ``grad``, and keeps float32 inputs in float32.
"""

from naraehon_fit.physics import (
    AddingDoublingResult,
    adding_doubling_reflectance,
    albedo_from_total,
    beckmann,
    diffuse_fresnel_reflectance,
    dipole_disk,
    dipole_profile,
    dipole_total,
    fresnel_dielectric,
    rho_dt,
    rho_dt_average_table,
    rho_dt_hemispherical_average,
    rho_dt_table,
    rho_dt_table_domain,
    torrance_sparrow,
    total_from_albedo,
    vcavity_shadowing,
)
from naraehon_fit.physics.adding_doubling import SubstrateLayer, adding_doubling_brf

__all__ = [
    "AddingDoublingResult",
    "SubstrateLayer",
    "adding_doubling_brf",
    "adding_doubling_reflectance",
    "albedo_from_total",
    "beckmann",
    "diffuse_fresnel_reflectance",
    "dipole_disk",
    "dipole_profile",
    "dipole_total",
    "fresnel_dielectric",
    "rho_dt",
    "rho_dt_average_table",
    "rho_dt_hemispherical_average",
    "rho_dt_table",
    "rho_dt_table_domain",
    "torrance_sparrow",
    "total_from_albedo",
    "vcavity_shadowing",
]
