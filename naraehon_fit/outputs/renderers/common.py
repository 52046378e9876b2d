"""What every renderer writer shares: material identifiers, the header of each file, the spectra's range.

A writer takes the library document (:class:`~naraehon_fit.outputs.library.LibraryDocument`, or its JSON form)
and a colour mode (``spectral`` or ``rgb``), writes its files atomically and states units and approximations
inside each file. All of them describe the library's *render* medium: an isotropic (g = 0) homogeneous medium
whose albedo folds in the grain law's darkening, under a rough dielectric boundary of index eta and Beckmann
roughness m.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping
from typing import Any

from naraehon_fit.errors import InputError
from naraehon_fit.outputs.library import LibraryDocument

__all__ = [
    "RENDER_RANGE_NM",
    "LibraryLike",
    "as_json",
    "check_mode",
    "header_lines",
    "held_ends",
    "material_id",
    "materials",
]

#: a library document, typed or as its JSON values
LibraryLike = LibraryDocument | Mapping[str, Any]

#: the wavelength range spectral renderers sample (pbrt-v4 and Mitsuba 3: 360-830 nm), nm
RENDER_RANGE_NM = (360.0, 830.0)


def as_json(doc: LibraryLike) -> Mapping[str, Any]:
    """The JSON values of a library document (what the writers format)."""
    return doc.to_json() if isinstance(doc, LibraryDocument) else doc


def material_id(pigment: str, grain: Mapping[str, Any]) -> str:
    """A renderer-safe identifier: pigment name + grain number (or size), e.g. ``gunjo_g09`` or ``gunjo_40um``."""
    base = re.sub(r"[^A-Za-z0-9_]+", "_", pigment).strip("_") or "pigment"
    if grain.get("grain") is not None:
        return f"{base}_g{int(grain['grain']):02d}"
    return f"{base}_{grain['grain_size_um']:g}um".replace(".", "p")


def materials(doc: Mapping[str, Any]) -> Iterator[tuple[Mapping[str, Any], Mapping[str, Any], str]]:
    """(pigment, grain, material id) of every grain of every pigment, in the library's order."""
    for p in doc["pigments"]:
        for g in p["grains"]:
            yield p, g, material_id(p["name"], g)


def check_mode(doc: Mapping[str, Any], g: Mapping[str, Any], colour: str) -> None:
    """Raise :class:`~naraehon_fit.InputError` if grain ``g`` lacks the block colour mode ``colour`` needs."""
    key = "spectral" if colour == "spectral" else "rgb"
    if key not in g:
        raise InputError(
            f"the library was built without the {key!r} block (colour_mode "
            f"{doc['colour_mode']!r}); export with colour {doc['colour_mode']!r} or rebuild",
            key="colour",
        )


def header_lines(doc: Mapping[str, Any], colour: str) -> list[str]:
    """The opening lines of every renderer file: provenance, units, the medium's conventions."""
    return [
        (
            f"Exported by naraehon_fit {doc['generator']['version']} from library schema "
            f"{doc['schema']} v{doc['schema_version']} ({doc['generator']['created_utc']}), colour mode {colour}."
        ),
        "Units: scene length unit = 1 mm (coefficients in mm^-1); for a scene in metres set the scale to 1000.",
        (
            "Wavelengths in nm. Medium: isotropic phase function (g = 0), sigma_s = reduced sigma_s'; the grain "
            "law's darkening is folded into the albedo."
        ),
    ]


def held_ends(wl, v) -> tuple[list[float], list[float]]:
    """The spectrum (wl, v) extended to RENDER_RANGE_NM by holding its end values: pbrt-v4's piecewise-linear
    and Mitsuba's irregular spectra are 0 outside their points, which would remove the medium there."""
    wl, v = [float(x) for x in wl], [float(x) for x in v]
    if wl[0] > RENDER_RANGE_NM[0]:
        wl, v = [RENDER_RANGE_NM[0]] + wl, [v[0]] + v
    if wl[-1] < RENDER_RANGE_NM[1]:
        wl, v = wl + [RENDER_RANGE_NM[1]], v + [v[-1]]
    return wl, v
