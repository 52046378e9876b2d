"""The physics of a pigment layer: Eqs. (2)-(8) of the paper (MODEL.md) and the grain laws of section 4-3.

Everything here is pure JAX: it broadcasts, works under ``jit``, ``vmap`` and ``grad``, and keeps float32 inputs in
float32. Angles are cosines inside the optics functions and degrees in :class:`Geometry`; coefficients in mm^-1,
lengths in mm, grain sizes in µm.
"""

from naraehon_fit.physics.adding_doubling import (
    AddingDoublingResult as AddingDoublingResult,
    adding_doubling_reflectance as adding_doubling_reflectance,
)
from naraehon_fit.physics.dipole import (
    albedo_from_total as albedo_from_total,
    diffuse_fresnel_reflectance as diffuse_fresnel_reflectance,
    dipole_disk as dipole_disk,
    dipole_profile as dipole_profile,
    dipole_total as dipole_total,
    total_from_albedo as total_from_albedo,
)
from naraehon_fit.physics.fresnel import fresnel_dielectric as fresnel_dielectric
from naraehon_fit.physics.geometry import Geometry as Geometry
from naraehon_fit.physics.microfacet import (
    beckmann as beckmann,
    torrance_sparrow as torrance_sparrow,
    vcavity_shadowing as vcavity_shadowing,
)
from naraehon_fit.physics.pigment import (
    PigmentParameters as PigmentParameters,
    law_coefficients as law_coefficients,
    law_terms as law_terms,
    predict_spectrum as predict_spectrum,
    resolve_rho_dt_method as resolve_rho_dt_method,
)
from naraehon_fit.physics.reflectance import (
    reflectance_components as reflectance_components,
    reflectance_factor as reflectance_factor,
)
from naraehon_fit.physics.rho_dt import rho_dt as rho_dt, rho_dt_hemispherical_average as rho_dt_hemispherical_average
from naraehon_fit.physics.rho_dt_average_table import rho_dt_average_table as rho_dt_average_table
from naraehon_fit.physics.rho_dt_table import rho_dt_table as rho_dt_table, table_domain as rho_dt_table_domain

__all__ = [
    "AddingDoublingResult",
    "Geometry",
    "PigmentParameters",
    "adding_doubling_reflectance",
    "albedo_from_total",
    "beckmann",
    "diffuse_fresnel_reflectance",
    "dipole_disk",
    "dipole_profile",
    "dipole_total",
    "fresnel_dielectric",
    "law_coefficients",
    "law_terms",
    "predict_spectrum",
    "reflectance_components",
    "reflectance_factor",
    "resolve_rho_dt_method",
    "rho_dt",
    "rho_dt_average_table",
    "rho_dt_hemispherical_average",
    "rho_dt_table",
    "rho_dt_table_domain",
    "torrance_sparrow",
    "total_from_albedo",
    "vcavity_shadowing",
]
