"""Mitsuba 3: ``materials.xml`` with a homogeneous medium, its rough dielectric boundary and a roughplastic
surface approximation per pigment and grain.

Approximations (also written into the file):

* medium: ``roughdielectric`` with the Beckmann distribution, alpha = m (Mitsuba's Beckmann alpha is the RMS
  slope, as m here) but Smith masking, not the V-cavity of Eq. (6); the path tracer solves the full transport
  that the dipole approximates (BENCHMARKS.md, "export", gives the difference across albedo): each material of a
  dipole fit says by how much (:func:`~naraehon_fit.outputs.renderers.common.transport_note`); a fit made with
  ``model.transport: adding_doubling`` (or exported with ``remap``) has the path tracer's transport.
* ``roughplastic``: a surface model, diffuse_reflectance = R t̄ with R the (darkened) total diffuse reflectance and
  t̄ = 2∫rho_dt(µ)µdµ. Mitsuba's diffuse lobe (nonlinear = false) is t_i t_o diffuse / (η²(1 - F_int)), which
  equals the model's rho_dt(i) rho_dt(o) R when 1 - F_int = t̄/η² (exact for a smooth interface). Mitsuba uses
  its own Smith-masked rough transmittances and F_int: BENCHMARKS.md, "export", the roughplastic table, gives
  the difference. No lateral transport.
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

__all__ = ["write_mitsuba"]


def _write(out_dir: str, name: str, text: str) -> str:
    path = os.path.join(out_dir, name)
    write_text_atomic(path, text)
    return path


def _mi_spectrum(name: str, wl, v) -> str:
    wl, v = held_ends(wl, v)
    return f'<spectrum name="{name}" value="' + ", ".join(f"{a:g}:{b:.9g}" for a, b in zip(wl, v)) + '"/>'


def _mi_rgb(name: str, v) -> str:
    return f'<rgb name="{name}" value="' + ", ".join(f"{b:.9g}" for b in v) + '"/>'


def _xml_comment_text(text: str) -> str:
    """``text`` made legal inside an XML comment: no ``--`` (even after the replacement: ``---``) and no ``-`` at
    its end."""
    while "--" in text:
        text = text.replace("--", "-")
    return text[:-1] + "_" if text.endswith("-") else text


_USAGE = [
    '  Use: a shape with <ref id="ID_boundary"/> and <ref name="interior" id="ID_medium"/> (volumetric,',
    '  path traced by volpath), or <ref id="ID_plastic"/> (surface approximation, no lateral transport).',
    "  Approximations: roughdielectric uses Smith masking, not the V-cavity G of the fit; Beckmann alpha = m.",
    "  A fit made with the dipole: the path tracer solves the transport that the dipole approximates (each",
    "  material's note gives the difference; BENCHMARKS.md 'export'); one made with adding_doubling (or",
    "  exported with the remap option of fit-pigment export) has the path tracer's transport.",
    "  roughplastic: diffuse_reflectance = R * tbar (R the total diffuse reflectance of the medium,",
    "  tbar = 2 int rho_dt(mu) mu dmu), nonlinear=false, so that its diffuse lobe is about rho_dt(i) rho_dt(o) R;",
    "  with Mitsuba's own rough transmittances it renders 4-9 % below the model for m <= 0.2, up to ~29 % at",
    "  m = 0.5 (BENCHMARKS.md, 'export'): prefer the medium for rough, bright grains.",
    "  Spectra are held constant from the fit grid's ends to 360 and 830 nm (Mitsuba's sampled range).",
]


def _medium_values(p, g, colour: str) -> tuple[str, str, float, float, str, str]:
    """(albedo, sigma_t / scale, scale, eta, eta note, roughplastic diffuse reflectance) elements of a grain."""
    tbar = g["hemispherical_transmittance"]
    if colour == "spectral":
        wl = p["wavelength_nm"]
        r = g["spectral"]["render"]
        smax = float(np.max(r["sigma_t_mm"]))
        eta, eta_note = g["eta"], ""
        if isinstance(eta, list):
            eta = float(np.mean(eta))
            eta_note = " (eta(λ) averaged: Mitsuba's int_ior is a scalar)"
        return (
            _mi_spectrum("albedo", wl, r["albedo"]),
            _mi_spectrum("sigma_t", wl, np.asarray(r["sigma_t_mm"]) / smax),
            smax,
            float(eta),
            eta_note,
            _mi_spectrum("diffuse_reflectance", wl, np.asarray(r["total_diffuse_reflectance"]) * tbar),
        )
    r = g["rgb"]
    smax = float(np.max(r["sigma_t_mm"]))
    return (
        _mi_rgb("albedo", r["albedo"]),
        _mi_rgb("sigma_t", np.asarray(r["sigma_t_mm"]) / smax),
        smax,
        float(r["eta"]),
        "",
        _mi_rgb("diffuse_reflectance", np.asarray(r["total_diffuse_reflectance"]) * tbar),
    )


def _material_lines(p, g, mid: str, colour: str) -> list[str]:
    albedo, sigma_t, smax, eta, eta_note, diffuse = _medium_values(p, g, colour)
    m = g["roughness_m"]
    return [
        "    <!-- "
        + _xml_comment_text(
            f"{p['name']} grain {g['grain']} ({g['grain_size_um']:g} um): sigma_t = scale x (values in "
            f"[0, 1]) in mm^-1, Beckmann m = {m:.6g}, eta = {eta:.6g}{eta_note}"
        )
        + " -->",
        f"    <!-- {_xml_comment_text(transport_note(p, g, colour))} -->",
        f'    <medium type="homogeneous" id="{mid}_medium">',
        f"        {albedo}",
        f"        {sigma_t}",
        f'        <float name="scale" value="{smax:.9g}"/>',
        '        <phase type="isotropic"/>',
        "    </medium>",
        f'    <bsdf type="roughdielectric" id="{mid}_boundary">',
        '        <string name="distribution" value="beckmann"/>',
        f'        <float name="alpha" value="{m:.9g}"/>',
        f'        <float name="int_ior" value="{eta:.9g}"/>',
        '        <float name="ext_ior" value="1"/>',
        "    </bsdf>",
        f'    <bsdf type="roughplastic" id="{mid}_plastic">',
        '        <string name="distribution" value="beckmann"/>',
        f'        <float name="alpha" value="{m:.9g}"/>',
        f'        <float name="int_ior" value="{eta:.9g}"/>',
        '        <float name="ext_ior" value="1"/>',
        '        <boolean name="nonlinear" value="false"/>',
        f"        {diffuse}",
        "    </bsdf>",
    ]


def write_mitsuba(doc: LibraryLike, out_dir: str, colour: str = "spectral") -> list[str]:
    """``materials.xml``: per pigment and grain a homogeneous medium ``<id>_medium``, its rough dielectric
    boundary ``<id>_boundary`` (attach both to a shape: ``bsdf`` + ``interior``) and the surface approximation
    ``<id>_plastic`` (roughplastic). Load with ``<include filename="materials.xml"/>`` in a scene.

    **Arguments:** ``doc`` the library, ``out_dir`` the folder, ``colour`` ``spectral`` or ``rgb``.

    **Returns:** the file written.
    """
    doc = as_json(doc)
    out = ['<?xml version="1.0" encoding="utf-8"?>', "<!--"]
    out += ["  " + _xml_comment_text(s) for s in header_lines(doc, colour)]
    out += [*(_xml_comment_text(s) for s in _USAGE), "-->", '<scene version="3.0.0">']
    for p, g, mid in materials(doc):
        check_mode(doc, g, colour)
        out += _material_lines(p, g, mid, colour)
    out.append("</scene>")
    return [_write(out_dir, "materials.xml", "\n".join(out) + "\n")]
