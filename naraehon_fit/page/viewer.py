"""``fit-pigment view --maps M --out page.html``: a self-contained HTML page (WebGL2, no network at view time)
that relights the mapped page as the user drags the light, with zoom, pan and a per-pixel readout.

What the page holds (all embedded, zlib-compressed, base64):

* per pixel, 16-bit: pigment + 1 (0 = no fit), the grain-size coordinate on the grid, the exposure scale, ΔE2000
  (and the relative 1σ of the grain size, for the readout);
* per pigment, a look-up table of the linear-sRGB reflectance factor over (grain size, light incidence angle
  and, for an oblique view, relative azimuth), computed by the model for the page's view
  (:func:`lookup_table`).

Each frame, the page's script interpolates the table at the light (bilinear in incidence and azimuth: the light
is the same for every pixel) into a (pigment, grain size) texture; the shader interpolates that linearly in the
grain size and shows the same quantity as :func:`naraehon_fit.page.render.render`: scale × reflectance factor ×
cos θ_i, sRGB-encoded. Between the table's nodes it differs from ``render`` by the
interpolation (stated in the tests, ΔE2000 median ≤ 2).
"""

from __future__ import annotations

import base64
import dataclasses
import importlib.resources
import json
import math
import pathlib
import zlib
from typing import Any

import jax.numpy as jnp
import numpy as np

from naraehon_fit.files import write_text_atomic
from naraehon_fit.page.pigments import PagePigment
from naraehon_fit.page.render import render_wavelengths, store_pigments
from naraehon_fit.page.store import PageStore
from naraehon_fit.page.tables import camera_geometry
from naraehon_fit.physics.pigment import predict_spectrum

__all__ = ["LookupTable", "lookup_table", "write_viewer"]

#: the table's incidence angles, degrees (0 to 88 every 2)
THETA_STEP_DEG = 2.0
N_THETA = 45
#: the table's relative azimuths for an oblique view, degrees (0 to 180 every 15)
PHI_STEP_DEG = 15.0
#: grain sizes in the table (log-even over the map's search range)
N_GRAIN = 64


@dataclasses.dataclass(frozen=True, eq=False)
class LookupTable:
    """Linear sRGB of the reflectance factor, shape (P, N_phi, N_theta, N_grain, 3), and its axes."""

    rgb: np.ndarray
    log_d: np.ndarray
    theta_deg: np.ndarray
    phi_deg: np.ndarray


def lookup_table(pigments: list[PagePigment], view: tuple[float, float], d_range: tuple[float, float]) -> LookupTable:
    """The viewer's table: every pigment under every tabulated light, for the view ``(zenith, azimuth)``."""
    from naraehon_fit.outputs.colour import linear_srgb_weights

    wl = render_wavelengths(pigments)
    weights = linear_srgb_weights(wl)
    log_d = np.linspace(math.log(d_range[0]), math.log(d_range[1]), N_GRAIN)
    d = jnp.asarray(np.exp(log_d))[:, None]
    theta = THETA_STEP_DEG * np.arange(N_THETA)
    phi = np.array([0.0]) if view[0] == 0.0 else PHI_STEP_DEG * np.arange(int(180 / PHI_STEP_DEG) + 1)
    out = np.zeros((len(pigments), phi.size, theta.size, log_d.size, 3))
    for i, p in enumerate(pigments):
        m = p.model
        params = m.parameters(wl)
        for a, ph in enumerate(phi):
            for b, th in enumerate(theta):
                g = camera_geometry(view[1] - ph, 90.0 - th, view[0], view[1])
                spec = predict_spectrum(params, g, d, m.grain_law, m.normalization, "auto", m.transport)
                out[i, a, b] = np.asarray(spec) @ weights.T
    return LookupTable(out, log_d, theta, phi)


def _pack(a: np.ndarray) -> str:
    return base64.b64encode(zlib.compress(np.ascontiguousarray(a).tobytes(), 6)).decode("ascii")


def _quantise(v: np.ndarray, lo: float, hi: float) -> np.ndarray:
    x = np.where(np.isfinite(v), (v - lo) / (hi - lo), 0.0)
    return np.round(np.clip(x, 0.0, 1.0) * 65535.0).astype(np.uint16)


def _pixel_payload(store: PageStore, lut: LookupTable) -> dict[str, Any]:
    pig = store.read("pigment")
    u = np.log(store.read("grain_size_um"))
    scale = store.read("scale")
    de = store.read("delta_e2000")
    rel = store.read("grain_size_sigma_um") / np.exp(u)
    s_max = float(np.nanmax(scale)) * 1.001 if np.isfinite(scale).any() else 1.0
    de_max = float(np.nanmax(de)) * 1.001 if np.isfinite(de).any() else 1.0
    pixels = np.stack(
        [
            (pig.astype(np.int32) + 1).astype(np.uint16),
            _quantise(u, float(lut.log_d[0]), float(lut.log_d[-1])),
            _quantise(scale, 0.0, s_max),
            _quantise(de, 0.0, de_max),
        ],
        axis=-1,
    )
    return {
        "rows": int(pig.shape[0]),
        "cols": int(pig.shape[1]),
        "pixels": _pack(pixels),
        "sigma_rel": _pack(_quantise(rel, 0.0, 1.0)),
        "scale_max": s_max,
        "delta_e_max": de_max,
    }


def viewer_document(store: PageStore) -> dict[str, Any]:
    """Everything the page embeds (JSON-ready)."""
    attrs = store.attrs
    pigments = store_pigments(store)
    view = (float(attrs["view"]["zenith_deg"]), float(attrs["view"]["azimuth_deg"]))
    lo, hi = attrs["grain_size_range_um"]
    lut = lookup_table(pigments, view, (lo, hi))
    return {
        "page": attrs["page"],
        "generator": attrs["generator"],
        "synthetic": bool(attrs.get("synthetic_library", False)),
        "pigments": [p.name for p in pigments],
        "view": {"zenith_deg": view[0], "azimuth_deg": view[1]},
        "log_d": [float(lut.log_d[0]), float(lut.log_d[-1])],
        "lut": {
            "data": _pack(lut.rgb.astype(np.float32)),
            "n_pigments": len(pigments),
            "n_phi": int(lut.phi_deg.size),
            "n_theta": int(lut.theta_deg.size),
            "n_grain": int(lut.log_d.size),
            "theta_step_deg": THETA_STEP_DEG,
            "phi_step_deg": PHI_STEP_DEG,
        },
        **_pixel_payload(store, lut),
    }


def write_viewer(store: PageStore, out: str | pathlib.Path) -> pathlib.Path:
    """Write the viewer page for ``store`` to ``out`` (atomically); returns its path."""
    template = importlib.resources.files("naraehon_fit.page").joinpath("viewer.html").read_text(encoding="utf-8")
    doc = json.dumps(viewer_document(store))
    html = template.replace("/*__DATA__*/null", doc.replace("</", "<\\/"))
    return write_text_atomic(out, html)
