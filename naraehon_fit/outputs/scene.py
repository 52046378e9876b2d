"""Scene files for the scene-driven export (issue 6, part 3): what a scene uses, so that only that is computed.

.. code-block:: yaml

    renderer: mitsuba          # json | pbrt | mitsuba | blender | exr
    colour: spectral           # spectral | rgb
    pigments:                  # default: every pigment of the fits, their measured grains
      - name: gunjo-artificial-synthetic
        grains: [9, 14]        # grain numbers (the fit's measured size, else Table 1)
        grain_sizes_um: [40]   # and/or sizes in µm (predicted by the fitted grain law)
    tables: [rho_dt_lut, profile, swatches]   # default: none (exr format: all)
    swatch_geometry: {incidence_deg: 45, view_deg: 0, azimuth_deg: 180}   # default: the fit's geometry

Read with :func:`naraehon_fit.yamlio.load_yaml` (``yaml.safe_load``, refusing duplicate keys and alias bombs); unknown keys are errors naming the file and key.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from typing import Any, NoReturn

from naraehon_fit.errors import InputError
from naraehon_fit.files import read_input
from naraehon_fit.outputs.library import COLOUR_MODES, GrainRequest
from naraehon_fit.outputs.renderers import RENDERERS
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.yamlio import load_yaml

__all__ = ["FORMATS", "TABLES", "Scene", "load_scene"]

#: the export formats: the JSON library alone, each registered renderer, the OpenEXR tables
FORMATS = ("json", *RENDERERS, "exr")
TABLES = ("rho_dt_lut", "profile", "swatches")
_TOP = {"renderer", "colour", "pigments", "tables", "swatch_geometry"}
_PIG = {"name", "grains", "grain_sizes_um"}
_GEOM = {"incidence_deg", "view_deg", "azimuth_deg"}
_SCENE_COLOURS = tuple(c for c in COLOUR_MODES if c != "both")

Bad = Callable[[str, str], NoReturn]  # bad(message, key) raises the InputError naming file, line and key


@dataclasses.dataclass(frozen=True)
class Scene:
    """What an export computes; None everywhere: everything (all pigments at their measured grains)."""

    renderer: str | None = None
    colour: str | None = None
    pigments: dict[str, tuple[GrainRequest, ...] | None] | None = None  # name -> grains (None: the measured ones)
    tables: tuple[str, ...] | None = None
    swatch_geometry: dict | None = None


def _line_of(text: str, key: str) -> int | None:
    for i, line in enumerate(text.splitlines(), 1):
        if line.strip().startswith(f"{key}:") or line.strip().startswith(f"- {key}:"):
            return i
    return None


def _read_yaml(path: str) -> tuple[str, dict[str, Any]]:
    data = read_input(path, "scene file")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError(f"not UTF-8 text ({e.reason} at byte {e.start})", file=path) from None
    raw, _ = load_yaml(text, path)
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise InputError(
            "a scene file is a mapping of keys (renderer, colour, pigments, tables, swatch_geometry)", file=path
        )
    return text, raw


def _geometry(geom: Any, bad: Bad) -> dict | None:
    if geom is None:
        return None
    if not isinstance(geom, dict):
        bad("swatch_geometry is a mapping of incidence_deg, view_deg, azimuth_deg", "swatch_geometry")
    for k in geom:
        if k not in _GEOM:
            bad(f"unknown key; valid keys are {', '.join(sorted(_GEOM))}", f"swatch_geometry.{k}")
    try:
        Geometry(**geom)
    except (TypeError, ValueError, OverflowError) as e:  # OverflowError: an integer beyond a float
        bad(str(e), "swatch_geometry")
    return geom


def _grain_requests(i: int, p: dict[str, Any], bad: Bad) -> tuple[GrainRequest, ...] | None:
    reqs = []
    for key in ("grains", "grain_sizes_um"):
        if not isinstance(p.get(key) or [], list):
            bad(f"{key} is a list", f"pigments[{i}].{key}")
    for g in p.get("grains") or []:
        if not isinstance(g, int) or isinstance(g, bool):
            bad(f"grain {g!r}: grain numbers are integers", f"pigments[{i}].grains")
        reqs.append(GrainRequest(grain=g))
    for d in p.get("grain_sizes_um") or []:
        number = isinstance(d, (int, float)) and not isinstance(d, bool)
        if not number or not 0 < d < 1e300:  # NaN, infinite or beyond a float: refused
            bad(f"grain size {d!r}: valid range is (0, inf) µm", f"pigments[{i}].grain_sizes_um")
        reqs.append(GrainRequest(grain_size_um=float(d)))
    return tuple(reqs) if reqs else None


def _pigments(plist: Any, bad: Bad) -> dict[str, tuple[GrainRequest, ...] | None] | None:
    if plist is None:
        return None
    if not isinstance(plist, list) or not plist:
        bad("pigments is a non-empty list of {name, grains, grain_sizes_um}", "pigments")
    pigments = {}
    for i, p in enumerate(plist):
        if not isinstance(p, dict) or not isinstance(p.get("name"), str):
            bad("each pigment needs a 'name' (the pigment name of its fit.json)", f"pigments[{i}].name")
        for k in p:
            if k not in _PIG:
                bad(f"unknown key; valid keys are {', '.join(sorted(_PIG))}", f"pigments[{i}].{k}")
        pigments[p["name"]] = _grain_requests(i, p, bad)
    return pigments


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Parse and check a scene YAML file.

    **Raises:** :class:`~naraehon_fit.InputError` naming the file, the line and the key of the first problem.
    """
    path = os.fspath(path)
    text, raw = _read_yaml(path)

    def bad(msg: str, key: str) -> NoReturn:
        raise InputError(msg, file=path, line=_line_of(text, key.split(".")[-1].split("[")[0]), key=key)

    for k in raw:
        if k not in _TOP:
            bad(f"unknown key; valid keys are {', '.join(sorted(_TOP))}", str(k))
    renderer = raw.get("renderer")
    if renderer is not None and renderer not in FORMATS:
        bad(f"renderer {renderer!r}: valid values are {', '.join(FORMATS)}", "renderer")
    colour = raw.get("colour")
    if colour is not None and colour not in _SCENE_COLOURS:
        bad(f"colour {colour!r}: valid values are 'spectral' and 'rgb'", "colour")
    tables = raw.get("tables")
    if tables is not None:
        if not isinstance(tables, list) or any(t not in TABLES for t in tables):
            bad(f"tables must be a list of {', '.join(TABLES)}", "tables")
        tables = tuple(tables)
    geom = _geometry(raw.get("swatch_geometry"), bad)
    return Scene(renderer, colour, _pigments(raw.get("pigments"), bad), tables, geom)
