"""A plane-parallel radiative-transfer solver by the adding-doubling method (Prahl 1995; van de Hulst 1980), pure
JAX: :mod:`.quadrature` (angular nodes), :mod:`.redistribution` (Henyey-Greenstein, delta-M), :mod:`.layer`
(thin-layer start and doubling), :mod:`.boundary` (Fresnel surfaces, Lambertian substrate), :mod:`.adding`
(the adding relations) and :mod:`.solve` (the entry point :func:`adding_doubling_reflectance`)."""

from naraehon_fit.physics.adding_doubling.solve import (
    AddingDoublingResult as AddingDoublingResult,
    adding_doubling_reflectance as adding_doubling_reflectance,
)

__all__ = ["AddingDoublingResult", "adding_doubling_reflectance"]
