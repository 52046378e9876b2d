"""Grain size and the grain laws (section 4-3 of the paper, MODEL.md note 4).

* :mod:`.sizes`: Table 1, grain number -> mean particle size (µm), read from package data.
* :mod:`.base`: the :class:`GrainLaw` interface and the size factors it is built from.
* one module per law (``paper``, ``power``, ``scattering``), each registered by name; :func:`get_law` finds one.

Adding a law: one new module here with a registered :class:`GrainLaw` subclass (and its test).
"""

import importlib as _importlib
import pkgutil as _pkgutil

from naraehon_fit.physics.grains.base import (
    GrainLaw as GrainLaw,
    darkening_factor as darkening_factor,
    roughness_from_grain as roughness_from_grain,
)
from naraehon_fit.physics.grains.registry import get_law as get_law, law_names as law_names, register as register
from naraehon_fit.physics.grains.sizes import grain_size_table as grain_size_table, grain_size_um as grain_size_um

# Import every module of this package, so that each law's @register runs (a new law file needs no edit here).
for _module in _pkgutil.iter_modules(__path__):
    _importlib.import_module(f"{__name__}.{_module.name}")

__all__ = [
    "GrainLaw",
    "darkening_factor",
    "get_law",
    "grain_size_table",
    "grain_size_um",
    "law_names",
    "register",
    "roughness_from_grain",
]
