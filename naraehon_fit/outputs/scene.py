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

Read with ``yaml.safe_load``; unknown keys are errors naming the file and key.
"""

from __future__ import annotations

import dataclasses
import os

from naraehon_fit.errors import InputError

__all__ = ["Scene", "load_scene", "FORMATS", "TABLES"]

FORMATS = ("json", "pbrt", "mitsuba", "blender", "exr")
TABLES = ("rho_dt_lut", "profile", "swatches")
_TOP = {"renderer", "colour", "pigments", "tables", "swatch_geometry"}
_PIG = {"name", "grains", "grain_sizes_um"}
_GEOM = {"incidence_deg", "view_deg", "azimuth_deg"}


@dataclasses.dataclass(frozen=True)
class Scene:
    renderer: str | None = None
    colour: str | None = None
    pigments: dict[str, tuple] | None = None  # name -> tuple of GrainRequest, or None for measured grains
    tables: tuple[str, ...] | None = None
    swatch_geometry: dict | None = None


def _line_of(text: str, key: str) -> int | None:
    for i, line in enumerate(text.splitlines(), 1):
        if line.strip().startswith(f"{key}:") or line.strip().startswith(f"- {key}:"):
            return i
    return None


def load_scene(path: str | os.PathLike) -> Scene:
    """Parse and check a scene YAML file."""
    import yaml

    from naraehon_fit.outputs.library import GrainRequest

    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except FileNotFoundError:
        raise InputError("scene file not found", file=path) from None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as e:
        line = getattr(getattr(e, "problem_mark", None), "line", None)
        raise InputError(f"not valid YAML ({e})", file=path, line=None if line is None else line + 1) from None
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise InputError("a scene file is a mapping of keys (renderer, colour, pigments, tables, swatch_geometry)",
                         file=path)

    def bad(msg, key):
        raise InputError(msg, file=path, line=_line_of(text, key.split(".")[-1].split("[")[0]), key=key)

    for k in raw:
        if k not in _TOP:
            bad(f"unknown key; valid keys are {', '.join(sorted(_TOP))}", str(k))
    renderer = raw.get("renderer")
    if renderer is not None and renderer not in FORMATS:
        bad(f"renderer {renderer!r}: valid values are {', '.join(FORMATS)}", "renderer")
    colour = raw.get("colour")
    if colour is not None and colour not in ("spectral", "rgb"):
        bad(f"colour {colour!r}: valid values are 'spectral' and 'rgb'", "colour")
    tables = raw.get("tables")
    if tables is not None:
        if not isinstance(tables, list) or any(t not in TABLES for t in tables):
            bad(f"tables must be a list of {', '.join(TABLES)}", "tables")
        tables = tuple(tables)
    geom = raw.get("swatch_geometry")
    if geom is not None:
        if not isinstance(geom, dict):
            bad("swatch_geometry is a mapping of incidence_deg, view_deg, azimuth_deg", "swatch_geometry")
        for k in geom:
            if k not in _GEOM:
                bad(f"unknown key; valid keys are {', '.join(sorted(_GEOM))}", f"swatch_geometry.{k}")
        from naraehon_fit.physics.geometry import Geometry

        try:
            Geometry(**geom)
        except (TypeError, ValueError) as e:
            bad(str(e), "swatch_geometry")
    pigments = None
    if raw.get("pigments") is not None:
        plist = raw["pigments"]
        if not isinstance(plist, list) or not plist:
            bad("pigments is a non-empty list of {name, grains, grain_sizes_um}", "pigments")
        pigments = {}
        for i, p in enumerate(plist):
            if not isinstance(p, dict) or not isinstance(p.get("name"), str):
                bad("each pigment needs a 'name' (the pigment name of its fit.json)", f"pigments[{i}].name")
            for k in p:
                if k not in _PIG:
                    bad(f"unknown key; valid keys are {', '.join(sorted(_PIG))}", f"pigments[{i}].{k}")
            reqs = []
            for g in p.get("grains") or []:
                if not isinstance(g, int) or isinstance(g, bool):
                    bad(f"grain {g!r}: grain numbers are integers", f"pigments[{i}].grains")
                reqs.append(GrainRequest(grain=g))
            for d in p.get("grain_sizes_um") or []:
                if not isinstance(d, (int, float)) or isinstance(d, bool) or not d > 0:
                    bad(f"grain size {d!r}: valid range is (0, inf) µm", f"pigments[{i}].grain_sizes_um")
                reqs.append(GrainRequest(grain_size_um=float(d)))
            pigments[p["name"]] = tuple(reqs) if reqs else None
    return Scene(renderer, colour, pigments, tables, geom)
