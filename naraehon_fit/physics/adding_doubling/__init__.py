"""A plane-parallel radiative-transfer solver by the adding-doubling method (Prahl 1995; van de Hulst 1980), pure
JAX: :mod:`.quadrature` (angular nodes), :mod:`.redistribution` (Henyey-Greenstein, delta-M), :mod:`.layer`
(thin-layer start and doubling), :mod:`.boundary` (smooth Fresnel surfaces, Lambertian substrate),
:mod:`.kernels` and :mod:`.rough` (the rough Torrance-Sparrow/Beckmann boundary), :mod:`.adding` (the adding
relations), :mod:`.stack` (layers, substrate layer), :mod:`.response` and :mod:`.core` (one slab, vectorised),
and the entry points :func:`adding_doubling_reflectance` (:mod:`.solve`, totals) and :func:`adding_doubling_brf`
(:mod:`.brf`, the reflectance factor of a measurement geometry)."""

from naraehon_fit.physics.adding_doubling.brf import adding_doubling_brf as adding_doubling_brf
from naraehon_fit.physics.adding_doubling.solve import (
    AddingDoublingResult as AddingDoublingResult,
    adding_doubling_reflectance as adding_doubling_reflectance,
)
from naraehon_fit.physics.adding_doubling.stack import SubstrateLayer as SubstrateLayer

__all__ = ["AddingDoublingResult", "SubstrateLayer", "adding_doubling_brf", "adding_doubling_reflectance"]
