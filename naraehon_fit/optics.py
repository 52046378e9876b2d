"""The forward model of the pigment layer: Eqs. (2)--(8) of the paper (see MODEL.md).

Angles are given as cosines here; coefficients in mm^-1, lengths in mm. Every function broadcasts, works
under ``jit``, ``vmap`` and ``grad``, and keeps float32 inputs in float32.
"""

from naraehon_fit.physics.dipole import (
    albedo_from_total as albedo_from_total,
    diffuse_fresnel_reflectance as diffuse_fresnel_reflectance,
    dipole_disk as dipole_disk,
    dipole_profile as dipole_profile,
    dipole_total as dipole_total,
    total_from_albedo as total_from_albedo,
)
from naraehon_fit.physics.fresnel import fresnel_dielectric as fresnel_dielectric
from naraehon_fit.physics.microfacet import (
    beckmann as beckmann,
    torrance_sparrow as torrance_sparrow,
    vcavity_shadowing as vcavity_shadowing,
)
from naraehon_fit.physics.rho_dt import rho_dt as rho_dt, rho_dt_hemispherical_average as rho_dt_hemispherical_average
from naraehon_fit.physics.rho_dt_table import rho_dt_table as rho_dt_table, table_domain as rho_dt_table_domain
