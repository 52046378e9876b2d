"""Blender Cycles: ``pigments_cycles.py``, Principled BSDF (random walk subsurface) inputs per pigment and grain.

Approximations (also written into the file): Base Color is Cycles' multiple-scattering albedo A, from which
Cycles derives the single-scattering albedo with a fitted map; the export inverts that map (at anisotropy 0) so
that Cycles' medium has the library's albedo, and Subsurface Radius is the mean free path 1/sigma_t. Cycles'
boundary is GGX: Roughness = sqrt(m) (Cycles squares it to alpha).
"""

from __future__ import annotations

import math
import os

import numpy as np

from naraehon_fit.files import write_text_atomic
from naraehon_fit.outputs.renderers.common import LibraryLike, as_json, check_mode, header_lines, materials

__all__ = ["cycles_base_color", "cycles_single_scatter_albedo", "write_blender"]


def _write(out_dir: str, name: str, text: str) -> str:
    path = os.path.join(out_dir, name)
    write_text_atomic(path, text)
    return path


# Cycles' random-walk map from the Base Color A (multiple-scattering albedo) to the single-scattering albedo,
# at Subsurface Anisotropy g = 0: a fit with these constants (Cycles >= 3.0, after Chiang et al. 2016 and
# Wrenninge et al. 2017; the g-polynomials evaluated at g = 0). Exported values invert it.
_CY = (
    1.8260523782,
    4.98511194385 + 0.127355959438,
    1.09686102424,
    0.496310210422,
    4.23190299701 + 0.00310603949088,
    2.40602999408,
)


def cycles_single_scatter_albedo(a):
    """Cycles' single-scattering albedo for Base Color ``a`` in [0, 1] (anisotropy 0), clamped at 0.999999."""
    a = np.asarray(a, dtype=np.float64)
    c1, c2, c3, c4, c5, c6 = _CY
    blend = a**0.25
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


def write_blender(doc: LibraryLike, out_dir: str, colour: str = "rgb") -> list[str]:
    """``pigments_cycles.py``: a dict of Principled BSDF inputs per pigment and grain and the code that applies
    them (Cycles is RGB: the library's RGB set is used whatever ``colour`` says).

    **Returns:** the file written.
    """
    doc = as_json(doc)
    lines = [
        '"""' + "\n".join(header_lines(doc, "rgb")),
        "",
        "Blender Cycles Principled BSDF (Random Walk subsurface), Blender 4.x input names. Run in Blender's",
        "Python console or with `blender --python pigments_cycles.py`.",
        "- base_color: Cycles' multiple-scattering albedo A per channel, found by inverting Cycles' map",
        "  A -> single-scattering albedo (anisotropy 0) at the library's RGB albedo; NOT the albedo itself.",
        "- subsurface_radius_mm: mean free path 1/sigma_t per channel in mm; subsurface_scale 0.001 for a",
        "  scene in metres (radius x scale is in scene units).",
        "- roughness = sqrt(Beckmann m): Cycles' boundary is GGX with alpha = roughness^2 (approximation).",
        "- Cycles raises single-scattering albedos below 0.2 internally (and rescales the throughput).",
        '"""',
        "",
        "PIGMENTS = {",
    ]
    for p, g, mid in materials(doc):
        check_mode(doc, g, "rgb")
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
    return [_write(out_dir, "pigments_cycles.py", text)]
