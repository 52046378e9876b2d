"""OpenEXR tables and previews of the library (issue 6, part 4).

* ``rho_dt_lut``: rho_dt(cos theta, m) of Eq. (3) for one eta, float32, one channel ``Y``; x = cos theta
  (columns), y = Beckmann m (rows); the axes are stored in the header (``cos_theta``, ``roughness_m``) with eta.
* ``profile``: R_d(r) of Eq. (4) per RGB channel (the library's RGB set), mm^-2, one row; the radius axis
  (``r_mm``) in the header. The darkening of the grain law is folded into the render albedo, as in the library.
* ``swatches``: one tile per (pigment, grain), the spectral reflectance factor under a given light and view
  (:func:`~naraehon_fit.reflectance_factor`) as linear sRGB (float32 EXR, scene-referred, 1 = perfect white)
  and as an 8-bit sRGB PNG; the tile order is in the EXR header (``swatch_tiles``).

Every file is written atomically (:mod:`naraehon_fit.files`). The OpenEXR package is imported inside the functions
that write or read EXR files: ``import naraehon_fit`` does not load it (a test checks that).
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from collections.abc import Mapping, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from naraehon_fit.files import write_atomic, write_bytes_atomic
from naraehon_fit.outputs.colour import linear_srgb, srgb_encode
from naraehon_fit.outputs.renderers.common import LibraryLike, as_json
from naraehon_fit.physics import dipole_profile, rho_dt
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.pigment import resolve_rho_dt_method
from naraehon_fit.physics.reflectance import reflectance_factor

__all__ = ["read_exr", "write_png", "write_profile", "write_rho_dt_lut", "write_swatches"]


def _write_exr(path: str, channels: dict[str, np.ndarray], attrs: dict) -> str:
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    for k, v in attrs.items():
        if isinstance(v, np.ndarray):
            header[k] = v.astype(np.float32)
        else:
            header[k] = v
    chans = {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in channels.items()}
    write_atomic(path, lambda tmp: OpenEXR.File(header, chans).write(tmp))
    return path


def read_exr(path: str) -> tuple[dict, dict[str, np.ndarray]]:
    """(header, channels) of an EXR file (channels as numpy arrays)."""
    import OpenEXR

    f = OpenEXR.File(os.fspath(path))
    return f.header(), {k: np.asarray(c.pixels) for k, c in f.channels().items()}


def write_rho_dt_lut(
    path: str,
    eta: float,
    *,
    n_cos: int = 32,
    n_m: int = 16,
    m_range: tuple[float, float] = (0.02, 1.0),
    normalization: str = "unit",
) -> str:
    """rho_dt over cos theta in [0, 1] (uniform, n_cos points) and m in m_range (log-uniform, n_m points)."""
    cos_axis = np.linspace(0.0, 1.0, n_cos)
    m_axis = np.geomspace(m_range[0], m_range[1], n_m)
    f = jax.jit(rho_dt, static_argnames=("normalization",))
    table = np.asarray(f(jnp.asarray(cos_axis)[None, :], jnp.asarray(m_axis)[:, None], float(eta), normalization))
    attrs = {
        "naraehon_table": "rho_dt",
        "naraehon_description": "directional transmittance of the rough boundary, Eq. (3) of the paper "
        "(Torrance-Sparrow, Beckmann, V-cavity); pixel (x, y) = (cos_theta[x], roughness_m[y]); dimensionless",
        "cos_theta": cos_axis,
        "roughness_m": m_axis,
        "eta": float(eta),
        "eta_repr": repr(float(eta)),
        "beckmann_normalization": normalization,
    }
    return _write_exr(path, {"Y": table}, attrs)


def write_profile(path: str, rgb: Mapping[str, Any], *, r_max_mm: float | None = None, n_r: int = 64) -> str:
    """R_d(r) per RGB channel (mm^-2) for a library grain's ``rgb`` block; r in [0, r_max] mm, uniform."""
    sa = np.asarray(rgb["sigma_a_mm"], dtype=np.float64)
    ss = np.asarray(rgb["sigma_s_mm"], dtype=np.float64)
    eta = float(rgb["eta"])
    if r_max_mm is None:
        sigma_tr = np.sqrt(3.0 * sa * (sa + ss))
        r_max_mm = float(5.0 / max(np.min(sigma_tr), 1e-3 * np.min(sa + ss)))
    r = np.linspace(0.0, r_max_mm, n_r)
    chans = {}
    for c, name in enumerate("RGB"):
        chans[name] = np.asarray(dipole_profile(jnp.asarray(r), sa[c], ss[c], eta))[None, :]
    attrs = {
        "naraehon_table": "dipole_profile",
        "naraehon_description": "R_d(r) of the Jensen 2001 dipole, Eq. (4), per linear-sRGB channel, mm^-2; "
        "pixel x = r_mm[x]",
        "r_mm": r,
        "sigma_a_mm": sa,
        "sigma_s_prime_mm": ss,
        "eta": eta,
    }
    return _write_exr(path, chans, attrs)


def write_png(path: str, rgb8: np.ndarray) -> str:
    """An 8-bit RGB PNG (no dependencies: zlib + the PNG chunk layout)."""
    img = np.ascontiguousarray(rgb8, dtype=np.uint8)
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + img[y].tobytes() for y in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    data = (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(raw, 6))
        + chunk(b"IEND", b"")
    )

    write_bytes_atomic(path, data)
    return path


def swatch_colours(
    library_doc: LibraryLike, geometry: Geometry, selection: Sequence[tuple[str, dict]] | None = None
) -> tuple[list[str], np.ndarray]:
    """Linear sRGB (n, 3) of each (pigment, grain) under ``geometry``, recomputed with reflectance_factor from
    the library's spectral coefficients (or, in an RGB-only library, from its RGB set). Returns (labels, rgb)."""
    library_doc = as_json(library_doc)
    rf_fn = jax.jit(reflectance_factor, static_argnames=("geometry", "normalization", "rho_dt_method"))

    def method(eta) -> str:
        e = np.asarray(eta, dtype=np.float64)
        return resolve_rho_dt_method("auto", [geometry], (float(e.min()), float(e.max())))

    labels, cols = [], []
    for p in library_doc["pigments"]:
        wl = np.asarray(p["wavelength_nm"])
        for g in p["grains"]:
            label = f"{p['name']}#{g['grain'] if g['grain'] is not None else ''}@{g['grain_size_um']:g}um"
            if "spectral" in g:
                ra = np.asarray(g["spectral"]["render"]["albedo"])
                rf = np.asarray(
                    rf_fn(
                        geometry,
                        jnp.asarray(1.0 - ra),
                        jnp.asarray(ra),
                        jnp.asarray(g["eta"]),
                        jnp.asarray(g["roughness_m"]),
                        normalization=p["beckmann_normalization"],
                        rho_dt_method=method(g["eta"]),
                    )
                )
                cols.append(linear_srgb(rf, wl))
            else:
                ra = np.asarray(g["rgb"]["albedo"])
                cols.append(
                    np.asarray(
                        rf_fn(
                            geometry,
                            jnp.asarray(1.0 - ra),
                            jnp.asarray(ra),
                            jnp.asarray(g["rgb"]["eta"]),
                            jnp.asarray(g["roughness_m"]),
                            normalization=p["beckmann_normalization"],
                            rho_dt_method=method(g["rgb"]["eta"]),
                        )
                    )
                )
            labels.append(label)
    return labels, np.asarray(cols, dtype=np.float64).reshape(-1, 3)


def write_swatches(
    exr_path: str, png_path: str, library_doc: LibraryLike, geometry: Geometry, *, tile: int = 16
) -> tuple[str, str]:
    """A sheet of swatches, one row per pigment and one tile per grain; linear EXR and sRGB PNG."""
    library_doc = as_json(library_doc)
    labels, rgb = swatch_colours(library_doc, geometry)
    rows = [len(p["grains"]) for p in library_doc["pigments"]]
    n_rows, n_cols = max(len(rows), 1), max(max(rows, default=1), 1)
    img = np.zeros((n_rows * tile, n_cols * tile, 3), dtype=np.float64)
    k = 0
    tiles = []
    for i, n in enumerate(rows):
        for j in range(n):
            img[i * tile : (i + 1) * tile, j * tile : (j + 1) * tile, :] = rgb[k]
            tiles.append(f"{i},{j}:{labels[k]}")
            k += 1
    attrs = {
        "naraehon_table": "swatches",
        "naraehon_description": "reflectance factor (pi x BRDF) of each pigment and grain as linear sRGB "
        "(D65, CIE 1931 2 deg), rendered with reflectance_factor; row = pigment, column = grain",
        "swatch_tiles": tiles if tiles else ["(empty)"],
        "tile_px": int(tile),
        "geometry": json.dumps(geometry.to_dict()),
    }
    _write_exr(exr_path, {"RGB": img}, attrs)
    write_png(png_path, np.round(255.0 * srgb_encode(img)).astype(np.uint8))
    return exr_path, png_path
