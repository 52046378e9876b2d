"""What every renderer writer shares: material identifiers, the header of each file, the spectra's range.

A writer takes the library document (:class:`~naraehon_fit.outputs.library.LibraryDocument`, or its JSON form)
and a colour mode (``spectral`` or ``rgb``), writes its files atomically and states units and approximations
inside each file. All of them describe the library's *render* medium: an isotropic (g = 0) homogeneous medium
whose albedo folds in the grain law's darkening, under a rough dielectric boundary of index eta and Beckmann
roughness m.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from naraehon_fit.errors import InputError
from naraehon_fit.files import safe_name
from naraehon_fit.outputs.library import LibraryDocument
from naraehon_fit.physics.transport import get_transport
from naraehon_fit.physics.transport.difference import dipole_vs_path_tracer

__all__ = [
    "RENDER_RANGE_NM",
    "LibraryLike",
    "as_json",
    "check_mode",
    "header_lines",
    "held_ends",
    "material_id",
    "materials",
    "transport_note",
    "transport_warnings",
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
    base = safe_name(pigment) or "pigment"  # no separator, dot or NUL; at most 64 characters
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


def _render_albedo(g: Mapping[str, Any], colour: str) -> np.ndarray:
    if colour == "spectral" and "spectral" in g:
        return np.asarray(g["spectral"]["render"]["albedo"], dtype=np.float64)
    return np.asarray(g["rgb"]["albedo"], dtype=np.float64)


def transport_note(p: Mapping[str, Any], g: Mapping[str, Any], colour: str) -> str:
    """One sentence on the transport a grain's volumetric parameters come from, for the renderer file and the
    export's warnings.

    For a render medium made for the dipole (a fit with ``model.transport: dipole``, not re-mapped) it says that
    the parameters are the dipole's and how far a path tracer's subsurface part will lie from the fit's: the
    shipped table :func:`~naraehon_fit.physics.transport.difference.dipole_vs_path_tracer` at the grain's lowest
    and highest render albedo (the fit geometry's incidence, the grain's mean eta). Otherwise it names the
    transport the path tracer shares with the fit (adding-doubling, fitted or re-mapped)."""
    render = str(p.get("render_transport", "dipole"))
    fitted = str(p.get("transport", "dipole"))
    if get_transport(render).path_traced:
        if render == fitted:
            return (
                f"Volumetric parameters of a fit made with model.transport: {fitted} (radiative transfer of a "
                "semi-infinite layer): the transport a volumetric path tracer solves."
            )
        return (
            f"Re-mapped for a path tracer: the {fitted} fit's albedo re-fitted per wavelength (sigma_t' kept) so that "
            f"{render} (the transport a path tracer solves) reproduces the fitted subsurface level."
        )
    albedo = _render_albedo(g, colour)
    eta = float(np.mean(np.asarray(g["rgb"]["eta"] if colour == "rgb" else g["eta"], dtype=np.float64)))
    theta = float(p["measurement_geometry"]["incidence_deg"])
    q = dipole_vs_path_tracer(albedo, eta, theta)
    lo, hi = int(np.argmin(albedo)), int(np.argmax(albedo))
    return (
        f"WARNING: the volumetric parameters are the dipole's (model.transport: {fitted}): a path tracer solves the "
        f"full transport and renders the subsurface part {100 * q[lo]:+.0f} % at albedo {albedo[lo]:.3f} and "
        f"{100 * q[hi]:+.0f} % at albedo {albedo[hi]:.3f} (eta {eta:.3g}, incidence {theta:g} deg; table "
        "naraehon_fit/data/transport_difference.json). Refit with model.transport: adding_doubling, or export "
        "with --remap."
    )


def transport_warnings(doc: LibraryLike, colour: str) -> list[str]:
    """``material id: note`` for every grain whose volumetric parameters a path tracer will not reproduce
    (:func:`transport_note` of a dipole render medium)."""
    d = as_json(doc)
    out = []
    for p, g, mid in materials(d):
        if not get_transport(str(p.get("render_transport", "dipole"))).path_traced:
            out.append(f"{mid}: {transport_note(p, g, colour)}")
    return out


def held_ends(wl, v) -> tuple[list[float], list[float]]:
    """The spectrum (wl, v) extended to RENDER_RANGE_NM by holding its end values: pbrt-v4's piecewise-linear
    and Mitsuba's irregular spectra are 0 outside their points, which would remove the medium there."""
    wl, v = [float(x) for x in wl], [float(x) for x in v]
    if wl[0] > RENDER_RANGE_NM[0]:
        wl, v = [RENDER_RANGE_NM[0]] + wl, [v[0]] + v
    if wl[-1] < RENDER_RANGE_NM[1]:
        wl, v = wl + [RENDER_RANGE_NM[1]], v + [v[-1]]
    return wl, v
