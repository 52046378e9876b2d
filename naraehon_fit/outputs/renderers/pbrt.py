"""pbrt-v4: one ``materials.pbrt`` with a named ``subsurface`` material per pigment and grain.

Approximations (also written into the file): pbrt-v4's ``subsurface`` boundary is a Trowbridge--Reitz (GGX)
rough dielectric, not Beckmann: alpha = m (same width parameter, heavier tails); pbrt tabulates photon-beam
diffusion rather than the dipole. Each material says which transport its parameters come from
(:func:`~naraehon_fit.outputs.renderers.common.transport_note`).
"""

from __future__ import annotations

import os

import numpy as np

from naraehon_fit.files import write_text_atomic
from naraehon_fit.outputs.renderers.common import (
    LibraryLike,
    as_json,
    check_mode,
    header_lines,
    held_ends,
    materials,
    transport_note,
)

__all__ = ["write_pbrt"]


def _write(out_dir: str, name: str, text: str) -> str:
    path = os.path.join(out_dir, name)
    write_text_atomic(path, text)
    return path


def _pbrt_spectrum(wl, v) -> str:
    wl, v = held_ends(wl, v)
    return "[ " + " ".join(f"{a:g} {b:.9g}" for a, b in zip(wl, v)) + " ]"


_NOTES = [
    "# pbrt-v4 'subsurface': boundary is Trowbridge-Reitz (GGX), NOT Beckmann: roughness = Beckmann m of the",
    "# fit (approximation: same width parameter, heavier tails); remaproughness false so m is used as alpha.",
    "# pbrt tabulates photon-beam diffusion, not the Jensen dipole of the fit: expect differences at low albedo",
    "# (each material's note says which transport its parameters come from).",
    "# Spectra are (wavelength nm, value) pairs, held constant from the fit grid's ends to 360 and 830 nm",
    "# (pbrt's sampled range; its piecewise-linear spectra are 0 outside their points).",
    "",
]


def _material_lines(p, g, mid: str, colour: str) -> list[str]:
    eta = g["rgb"]["eta"] if colour == "rgb" else g["eta"]
    if isinstance(eta, list):
        eta = float(np.mean(eta))
        note = "  # eta(λ) averaged: pbrt-v4 subsurface takes a scalar eta"
    else:
        note = ""
    lines = [
        f"# {p['name']} grain {g['grain']} ({g['grain_size_um']:g} µm), Beckmann m = {g['roughness_m']:.6g}",
        f"# {transport_note(p, g, colour)}",
        f'MakeNamedMaterial "{mid}"',
        '    "string type" "subsurface"',
    ]
    if colour == "spectral":
        wl = p["wavelength_nm"]
        r = g["spectral"]["render"]
        lines.append(f'    "spectrum sigma_a" {_pbrt_spectrum(wl, r["sigma_a_mm"])}')
        lines.append(f'    "spectrum sigma_s" {_pbrt_spectrum(wl, r["sigma_s_mm"])}')
    else:
        r = g["rgb"]
        lines.append('    "rgb sigma_a" [ ' + " ".join(f"{v:.9g}" for v in r["sigma_a_mm"]) + " ]")
        lines.append('    "rgb sigma_s" [ ' + " ".join(f"{v:.9g}" for v in r["sigma_s_mm"]) + " ]")
    return lines + [
        '    "float scale" [ 1 ]',
        '    "float g" [ 0 ]',
        f'    "float eta" [ {float(eta):.9g} ]{note}',
        f'    "float roughness" [ {g["roughness_m"]:.9g} ]',
        '    "bool remaproughness" false',
        "",
    ]


def write_pbrt(doc: LibraryLike, out_dir: str, colour: str = "spectral") -> list[str]:
    """One ``materials.pbrt`` with a named ``subsurface`` material per pigment and grain.

    **Arguments:** ``doc`` the library, ``out_dir`` the folder, ``colour`` ``spectral`` or ``rgb``.

    **Returns:** the file written.
    """
    doc = as_json(doc)
    lines = ["# " + s for s in header_lines(doc, colour)] + _NOTES
    for p, g, mid in materials(doc):
        check_mode(doc, g, colour)
        lines += _material_lines(p, g, mid, colour)
    return [_write(out_dir, "materials.pbrt", "\n".join(lines))]
