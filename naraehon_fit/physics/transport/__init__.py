"""Light transport below the boundary: the subsurface part of Eq. (2) (MODEL.md), one model per module.

* :mod:`.base`: the :class:`Transport` interface (the subsurface term for a geometry, the albedo inversion an
  export needs).
* :mod:`.registry`: :func:`register`, :func:`get_transport`, :func:`transport_names`.
* one module per transport: ``dipole`` (the paper's, the default) and ``adding_doubling`` (the radiative
  transfer a volumetric path tracer solves; wide illumination only).
* :mod:`.difference`: the shipped table of how far the dipole's subsurface term lies from adding-doubling's.

Adding a transport: one new module here with a registered :class:`Transport` subclass (and its test).
"""

import importlib as _importlib
import pkgutil as _pkgutil

from naraehon_fit.physics.transport.base import Transport as Transport
from naraehon_fit.physics.transport.registry import (
    get_transport as get_transport,
    register as register,
    transport_names as transport_names,
)

# Import every module of this package, so that each transport's @register runs (a new file needs no edit here).
for _module in _pkgutil.iter_modules(__path__):
    _importlib.import_module(f"{__name__}.{_module.name}")

__all__ = ["Transport", "get_transport", "register", "transport_names"]
