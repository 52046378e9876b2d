"""Renderer formats of the library (issue 6, part 2): pbrt-v4, Mitsuba 3 and Blender Cycles.

Every writer takes a library document (:mod:`naraehon_fit.outputs.library`) and a colour mode (``spectral`` or
``rgb``), writes one folder atomically file by file, and states units and approximations inside each file.
All of them describe the library's *render* medium: an isotropic (g = 0) homogeneous medium whose albedo
folds in the grain law's darkening, under a rough dielectric boundary of index eta and Beckmann roughness m.

Approximations, per renderer (also written into the files):

* pbrt-v4 ``subsurface``: its boundary is a Trowbridge--Reitz (GGX) rough dielectric, not Beckmann: alpha = m
  (same width parameter, heavier tails); pbrt tabulates photon-beam diffusion rather than the dipole.
* Mitsuba 3 medium: ``roughdielectric`` with the Beckmann distribution, alpha = m (Mitsuba's Beckmann alpha is
  the RMS slope, as m here) but Smith masking, not the V-cavity of Eq. (6); the path tracer solves the full
  transport that the dipole approximates (BENCHMARKS.md, "export", gives the difference across albedo).
* Mitsuba 3 ``roughplastic``: a surface model, diffuse_reflectance = R t̄ with R the (darkened) total diffuse
  reflectance and t̄ = 2∫rho_dt(µ)µdµ. Mitsuba's diffuse lobe (nonlinear = false) is
  t_i t_o diffuse / (η²(1 - F_int)), which equals the model's rho_dt(i) rho_dt(o) R when 1 - F_int = t̄/η²
  (exact for a smooth interface). Mitsuba uses its own Smith-masked rough transmittances and F_int: rendered,
  it is below the model by 4-9 % for m <= 0.2 and by up to ~29 % at m = 0.5 (BENCHMARKS.md, "export", the
  roughplastic table). No lateral transport.
* Blender Cycles Principled BSDF (random walk): Base Color is Cycles' multiple-scattering albedo A, from which
  Cycles derives the single-scattering albedo with a fitted map; the export inverts that map (at anisotropy
  0) so that Cycles' medium has the library's albedo, and Subsurface Radius is the mean free path 1/sigma_t.
  Cycles' boundary is GGX: Roughness = sqrt(m) (Cycles squares it to alpha).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterator

import numpy as np

from naraehon_fit.spectra.measurement import write_text_atomic

__all__ = ["write_pbrt", "write_mitsuba", "write_blender", "cycles_single_scatter_albedo", "cycles_base_color"]


def _atomic_text(path: str, text: str) -> str:
    write_text_atomic(path, text)
    return path


def material_id(pigment: str, grain: dict) -> str:
    """A renderer-safe identifier: pigment name + grain number (or size)."""
    base = re.sub(r"[^A-Za-z0-9_]+", "_", pigment).strip("_") or "pigment"
    if grain.get("grain") is not None:
        return f"{base}_g{int(grain['grain']):02d}"
    return f"{base}_{grain['grain_size_um']:g}um".replace(".", "p")


def _materials(doc: dict) -> Iterator[tuple[dict, dict, str]]:
    for p in doc["pigments"]:
        for g in p["grains"]:
            yield p, g, material_id(p["name"], g)


def _check_mode(doc: dict, g: dict, colour: str) -> None:
    key = "spectral" if colour == "spectral" else "rgb"
    if key not in g:
        from naraehon_fit.errors import InputError

        raise InputError(f"the library was built without the {key!r} block (colour_mode "
                         f"{doc['colour_mode']!r}); export with colour {doc['colour_mode']!r} or rebuild",
                         key="colour")


def _header_lines(doc: dict, colour: str) -> list[str]:
    return [
        f"Exported by naraehon_fit {doc['generator']['version']} from library schema "
        f"{doc['schema']} v{doc['schema_version']} ({doc['generator']['created_utc']}), colour mode {colour}.",
        "Units: scene length unit = 1 mm (coefficients in mm^-1); for a scene in metres set the scale to 1000.",
        "Wavelengths in nm. Medium: isotropic phase function (g = 0), sigma_s = reduced sigma_s'; the grain law's "
        "darkening is folded into the albedo.",
    ]


# --- pbrt-v4 -----------------------------------------------------------------------------------------------


#: the wavelength range spectral renderers sample (pbrt-v4 and Mitsuba 3: 360-830 nm), nm
RENDER_RANGE_NM = (360.0, 830.0)


def _held_ends(wl, v) -> tuple[list[float], list[float]]:
    """The spectrum (wl, v) extended to RENDER_RANGE_NM by holding its end values: pbrt-v4's piecewise-linear
    and Mitsuba's irregular spectra are 0 outside their points, which would remove the medium there."""
    wl, v = [float(x) for x in wl], [float(x) for x in v]
    if wl[0] > RENDER_RANGE_NM[0]:
        wl, v = [RENDER_RANGE_NM[0]] + wl, [v[0]] + v
    if wl[-1] < RENDER_RANGE_NM[1]:
        wl, v = wl + [RENDER_RANGE_NM[1]], v + [v[-1]]
    return wl, v


def _pbrt_spectrum(wl, v) -> str:
    wl, v = _held_ends(wl, v)
    return "[ " + " ".join(f"{a:g} {b:.9g}" for a, b in zip(wl, v)) + " ]"


def write_pbrt(doc: dict, out_dir: str, colour: str = "spectral") -> list[str]:
    """One ``materials.pbrt`` with a named ``subsurface`` material per pigment and grain."""
    lines = ["# " + s for s in _header_lines(doc, colour)]
    lines += [
        "# pbrt-v4 'subsurface': boundary is Trowbridge-Reitz (GGX), NOT Beckmann: roughness = Beckmann m of the",
        "# fit (approximation: same width parameter, heavier tails); remaproughness false so m is used as alpha.",
        "# pbrt tabulates photon-beam diffusion, not the Jensen dipole of the fit: expect differences at low albedo.",
        "# Spectra are (wavelength nm, value) pairs, held constant from the fit grid's ends to 360 and 830 nm",
        "# (pbrt's sampled range; its piecewise-linear spectra are 0 outside their points).",
        "",
    ]
    for p, g, mid in _materials(doc):
        _check_mode(doc, g, colour)
        eta = g["rgb"]["eta"] if colour == "rgb" else g["eta"]
        if isinstance(eta, list):
            eta = float(np.mean(eta))
            note = "  # eta(λ) averaged: pbrt-v4 subsurface takes a scalar eta"
        else:
            note = ""
        lines.append(f"# {p['name']} grain {g['grain']} ({g['grain_size_um']:g} µm), Beckmann m = {g['roughness_m']:.6g}")
        lines.append(f'MakeNamedMaterial "{mid}"')
        lines.append('    "string type" "subsurface"')
        if colour == "spectral":
            wl = p["wavelength_nm"]
            r = g["spectral"]["render"]
            lines.append(f'    "spectrum sigma_a" {_pbrt_spectrum(wl, r["sigma_a_mm"])}')
            lines.append(f'    "spectrum sigma_s" {_pbrt_spectrum(wl, r["sigma_s_mm"])}')
        else:
            r = g["rgb"]
            lines.append('    "rgb sigma_a" [ ' + " ".join(f"{v:.9g}" for v in r["sigma_a_mm"]) + " ]")
            lines.append('    "rgb sigma_s" [ ' + " ".join(f"{v:.9g}" for v in r["sigma_s_mm"]) + " ]")
        lines.append('    "float scale" [ 1 ]')
        lines.append('    "float g" [ 0 ]')
        lines.append(f'    "float eta" [ {float(eta):.9g} ]{note}')
        lines.append(f'    "float roughness" [ {g["roughness_m"]:.9g} ]')
        lines.append('    "bool remaproughness" false')
        lines.append("")
    return [_atomic_text(os.path.join(out_dir, "materials.pbrt"), "\n".join(lines))]


# --- Mitsuba 3 ---------------------------------------------------------------------------------------------


def _mi_spectrum(name: str, wl, v) -> str:
    wl, v = _held_ends(wl, v)
    return f'<spectrum name="{name}" value="' + ", ".join(f"{a:g}:{b:.9g}" for a, b in zip(wl, v)) + '"/>'


def _mi_rgb(name: str, v) -> str:
    return f'<rgb name="{name}" value="' + ", ".join(f"{b:.9g}" for b in v) + '"/>'


def write_mitsuba(doc: dict, out_dir: str, colour: str = "spectral") -> list[str]:
    """``materials.xml``: per pigment and grain a homogeneous medium ``<id>_medium``, its rough dielectric
    boundary ``<id>_boundary`` (attach both to a shape: ``bsdf`` + ``interior``) and the surface approximation
    ``<id>_plastic`` (roughplastic). Load with ``<include filename="materials.xml"/>`` in a scene."""
    out = ['<?xml version="1.0" encoding="utf-8"?>', "<!--"]
    out += ["  " + s.replace("--", "-") for s in _header_lines(doc, colour)]
    out += [
        "  Use: a shape with <ref id=\"ID_boundary\"/> and <ref name=\"interior\" id=\"ID_medium\"/> (volumetric,",
        "  path traced by volpath), or <ref id=\"ID_plastic\"/> (surface approximation, no lateral transport).",
        "  Approximations: roughdielectric uses Smith masking, not the V-cavity G of the fit; Beckmann alpha = m.",
        "  The path tracer solves the transport that the fit's dipole approximates: see BENCHMARKS.md ('export').",
        "  roughplastic: diffuse_reflectance = R * tbar (R the total diffuse reflectance of the medium,",
        "  tbar = 2 int rho_dt(mu) mu dmu), nonlinear=false, so that its diffuse lobe is about rho_dt(i) rho_dt(o) R;",
        "  with Mitsuba's own rough transmittances it renders 4-9 % below the model for m <= 0.2, up to ~29 % at",
        "  m = 0.5 (BENCHMARKS.md, 'export'): prefer the medium for rough, bright grains.",
        "  Spectra are held constant from the fit grid's ends to 360 and 830 nm (Mitsuba's sampled range).",
        "-->",
        '<scene version="3.0.0">',
    ]
    for p, g, mid in _materials(doc):
        _check_mode(doc, g, colour)
        if colour == "spectral":
            wl = p["wavelength_nm"]
            r = g["spectral"]["render"]
            albedo = _mi_spectrum("albedo", wl, r["albedo"])
            smax = float(np.max(r["sigma_t_mm"]))
            sigma_t = _mi_spectrum("sigma_t", wl, np.asarray(r["sigma_t_mm"]) / smax)
            eta = g["eta"]
            eta_note = ""
            if isinstance(eta, list):
                eta = float(np.mean(eta))
                eta_note = " (eta(λ) averaged: Mitsuba's int_ior is a scalar)"
            tbar = g["hemispherical_transmittance"]
            diffuse = _mi_spectrum("diffuse_reflectance", wl, np.asarray(r["total_diffuse_reflectance"]) * tbar)
        else:
            r = g["rgb"]
            albedo = _mi_rgb("albedo", r["albedo"])
            smax = float(np.max(r["sigma_t_mm"]))
            sigma_t = _mi_rgb("sigma_t", np.asarray(r["sigma_t_mm"]) / smax)
            eta = r["eta"]
            eta_note = ""
            tbar = g["hemispherical_transmittance"]
            diffuse = _mi_rgb("diffuse_reflectance", np.asarray(r["total_diffuse_reflectance"]) * tbar)
        m = g["roughness_m"]
        out += [
            f"    <!-- {p['name']} grain {g['grain']} ({g['grain_size_um']:g} um): sigma_t = scale x (values in [0, 1]) "
            f"in mm^-1, "
            f"Beckmann m = {m:.6g}, eta = {float(eta):.6g}{eta_note} -->",
            f'    <medium type="homogeneous" id="{mid}_medium">',
            f"        {albedo}",
            f"        {sigma_t}",
            f'        <float name="scale" value="{smax:.9g}"/>',
            '        <phase type="isotropic"/>',
            "    </medium>",
            f'    <bsdf type="roughdielectric" id="{mid}_boundary">',
            '        <string name="distribution" value="beckmann"/>',
            f'        <float name="alpha" value="{m:.9g}"/>',
            f'        <float name="int_ior" value="{float(eta):.9g}"/>',
            '        <float name="ext_ior" value="1"/>',
            "    </bsdf>",
            f'    <bsdf type="roughplastic" id="{mid}_plastic">',
            '        <string name="distribution" value="beckmann"/>',
            f'        <float name="alpha" value="{m:.9g}"/>',
            f'        <float name="int_ior" value="{float(eta):.9g}"/>',
            '        <float name="ext_ior" value="1"/>',
            '        <boolean name="nonlinear" value="false"/>',
            f"        {diffuse}",
            "    </bsdf>",
        ]
    out.append("</scene>")
    return [_atomic_text(os.path.join(out_dir, "materials.xml"), "\n".join(out) + "\n")]


# --- Blender Cycles ----------------------------------------------------------------------------------------

# Cycles' random-walk map from the Base Color A (multiple-scattering albedo) to the single-scattering albedo,
# at Subsurface Anisotropy g = 0: a fit with these constants (Cycles >= 3.0, after Chiang et al. 2016 and
# Wrenninge et al. 2017; the g-polynomials evaluated at g = 0). Exported values invert it.
_CY = (1.8260523782, 4.98511194385 + 0.127355959438, 1.09686102424,
       0.496310210422, 4.23190299701 + 0.00310603949088, 2.40602999408)


def cycles_single_scatter_albedo(a):
    """Cycles' single-scattering albedo for Base Color ``a`` in [0, 1] (anisotropy 0), clamped at 0.999999."""
    a = np.asarray(a, dtype=np.float64)
    c1, c2, c3, c4, c5, c6 = _CY
    blend = a ** 0.25
    alpha = (1.0 - blend) * c1 * np.arctan(c2 * a) ** c3 + blend * c4 * np.arctan(c5 * a) ** c6
    return np.clip(alpha, 0.0, 0.999999)


def cycles_base_color(alpha) -> np.ndarray:
    """Inverse of :func:`cycles_single_scatter_albedo` (bisection on [0, 1]; the map increases)."""
    target = np.asarray(alpha, dtype=np.float64)
    lo = np.zeros_like(target)
    hi = np.ones_like(target)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = cycles_single_scatter_albedo(mid) < target
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return 0.5 * (lo + hi)


_BLENDER_SNIPPET = '''
import bpy


def apply_pigment(material_name, p):
    """Create or update a Principled BSDF material from one entry of PIGMENTS (Blender 4.x names)."""
    mat = bpy.data.materials.get(material_name) or bpy.data.materials.new(material_name)
    mat.use_nodes = True
    bsdf = next(n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.subsurface_method = "RANDOM_WALK"
    ins = bsdf.inputs
    ins["Base Color"].default_value = (*p["base_color"], 1.0)
    ins["Subsurface Weight"].default_value = 1.0
    ins["Subsurface Radius"].default_value = p["subsurface_radius_mm"]
    ins["Subsurface Scale"].default_value = p["subsurface_scale"]
    ins["Subsurface Anisotropy"].default_value = 0.0
    ins["IOR"].default_value = p["ior"]
    ins["Roughness"].default_value = p["roughness"]
    return mat


for _name, _p in PIGMENTS.items():
    apply_pigment(_name, _p)
'''


def write_blender(doc: dict, out_dir: str, colour: str = "rgb") -> list[str]:
    """``pigments_cycles.py``: a dict of Principled BSDF inputs per pigment and grain and the code that applies
    them (Cycles is RGB: the library's RGB set is used whatever ``colour`` says)."""
    lines = ['"""' + "\n".join(_header_lines(doc, "rgb")), "",
             "Blender Cycles Principled BSDF (Random Walk subsurface), Blender 4.x input names. Run in Blender's",
             "Python console or with `blender --python pigments_cycles.py`.",
             "- base_color: Cycles' multiple-scattering albedo A per channel, found by inverting Cycles' map",
             "  A -> single-scattering albedo (anisotropy 0) at the library's RGB albedo; NOT the albedo itself.",
             "- subsurface_radius_mm: mean free path 1/sigma_t per channel in mm; subsurface_scale 0.001 for a",
             "  scene in metres (radius x scale is in scene units).",
             "- roughness = sqrt(Beckmann m): Cycles' boundary is GGX with alpha = roughness^2 (approximation).",
             "- Cycles raises single-scattering albedos below 0.2 internally (and rescales the throughput).",
             '"""', "", "PIGMENTS = {"]
    for p, g, mid in _materials(doc):
        _check_mode(doc, g, "rgb")
        r = g["rgb"]
        base = cycles_base_color(np.asarray(r["albedo"]))
        radius = 1.0 / np.asarray(r["sigma_t_mm"], dtype=np.float64)
        lines += [
            f"    # {p['name']} grain {g['grain']} ({g['grain_size_um']:g} um); single-scattering albedo "
            + ", ".join(f"{v:.6g}" for v in r["albedo"]),
            f'    "{mid}": {{',
            '        "base_color": (' + ", ".join(f"{v:.9g}" for v in base) + "),",
            '        "subsurface_radius_mm": (' + ", ".join(f"{v:.9g}" for v in radius) + "),",
            '        "subsurface_scale": 0.001,',
            f'        "ior": {float(r["eta"]):.9g},',
            f'        "roughness": {math.sqrt(g["roughness_m"]):.9g},',
            "    },",
        ]
    lines.append("}")
    text = "\n".join(lines) + "\n" + _BLENDER_SNIPPET
    return [_atomic_text(os.path.join(out_dir, "pigments_cycles.py"), text)]
