"""What a fit produces: fit.json and fit.png, colour, the parameter library, renderer exports and EXR tables.

* :mod:`.colour`: spectra to XYZ / sRGB / CIELAB, CIEDE2000 (the one home of colour).
* :mod:`.fitfile`: fit.json (versioned schema, writer, reader); :mod:`.plots`: fit.png; :mod:`.save`: both.
* :mod:`.library`: the typed parameter library and how it is built; :mod:`.renderers`: pbrt, Mitsuba, Blender;
  :mod:`.exr`: OpenEXR tables; :mod:`.scene`: scene files; :mod:`.export`: ``fit-pigment export``.
* :mod:`.schemas`: the JSON Schemas shipped in ``naraehon_fit/data``, generated from the typed models.

The names below load on first use (PEP 562): the fit-pigment helper process imports :mod:`.colour` and
:mod:`.plots`, which runs this ``__init__``, and must not import JAX, which the other modules do.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from naraehon_fit.outputs.colour import delta_e2000 as delta_e2000
    from naraehon_fit.outputs.fitfile import FitFile as FitFile, read_fit as read_fit
    from naraehon_fit.outputs.save import export as export, save_fit as save_fit, write_fit as write_fit
    from naraehon_fit.outputs.scene import Scene as Scene, load_scene as load_scene

__all__ = ["FitFile", "Scene", "delta_e2000", "export", "load_scene", "read_fit", "save_fit", "write_fit"]

_HOMES = {
    "delta_e2000": "colour",
    "FitFile": "fitfile",
    "read_fit": "fitfile",
    "export": "save",
    "save_fit": "save",
    "write_fit": "save",
    "Scene": "scene",
    "load_scene": "scene",
}


def __getattr__(name: str) -> Any:
    if name in _HOMES:
        return getattr(importlib.import_module(f"{__name__}.{_HOMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
