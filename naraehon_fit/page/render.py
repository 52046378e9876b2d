# pyright: reportUnknownMemberType=false
"""Relighting a mapped page (``fit-pigment render``): every pixel's pigment, grain size and exposure, under a
light it was never captured with.

Per pixel, the spectral reflectance factor R(λ) = s · R_p(λ; d, light, view) (:func:`reflectance`) is the
model's, through the same tables as the map (cubic Hermite in ln d, the model's slopes). The image
(:func:`render`) is the radiance relative to a white diffuser lit head-on by the same light::

    L(λ) = R(λ) cos θ_i

turned into linear sRGB (CIE 1931 2°, D65, :func:`naraehon_fit.outputs.colour.linear_srgb_weights`) and, for
the PNG, sRGB-encoded. Pixels without a fit are black. A crop (``row, col, height, width``) and an integer
magnification (each pixel repeated, so that the pixel grid stays visible) give the paper's "magnified detail".
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from naraehon_fit.errors import InputError
from naraehon_fit.page.pigments import PagePigment, model_from_dict
from naraehon_fit.page.pixels import pigment_rows
from naraehon_fit.page.store import PageStore
from naraehon_fit.page.tables import build_tables, camera_geometry

__all__ = ["Crop", "reflectance", "render", "render_wavelengths", "store_pigments", "write_render"]

#: the spectral sampling of a render, nm (within the pigments' common range and 380-780 nm)
RENDER_STEP_NM = 5.0


@dataclasses.dataclass(frozen=True)
class Crop:
    """A window of the page, pixels."""

    row: int
    col: int
    height: int
    width: int

    def slices(self, rows: int, cols: int) -> tuple[slice, slice]:
        if self.row + self.height > rows or self.col + self.width > cols or min(self.height, self.width) < 1:
            raise InputError(
                f"crop {self.row},{self.col},{self.height},{self.width} is outside the {rows} x {cols} page",
                key="--crop",
            )
        return slice(self.row, self.row + self.height), slice(self.col, self.col + self.width)


def store_pigments(store: PageStore) -> list[PagePigment]:
    """The pigments of a finished map, from the forward models its attributes hold."""
    return [
        PagePigment(p["name"], model_from_dict(p["model"]), p["source"], bool(p["synthetic"]))
        for p in store.attrs["pigments"]
    ]


def render_wavelengths(pigments: Sequence[PagePigment]) -> np.ndarray:
    """The render's grid: every RENDER_STEP_NM nm over the pigments' common fitted range within 380-780 nm."""
    lo = max([380.0] + [float(p.model.wavelength_nm[0]) for p in pigments])
    hi = min([780.0] + [float(p.model.wavelength_nm[-1]) for p in pigments])
    if hi - lo < 2 * RENDER_STEP_NM:
        raise InputError(f"the pigments share no visible range to render (common range {lo:g}-{hi:g} nm)")
    start = math.ceil(lo / RENDER_STEP_NM) * RENDER_STEP_NM
    return np.arange(start, hi + 1e-9, RENDER_STEP_NM)


@jax.jit
def _pixel_spectra(values, slopes, log_d, pigment, u, scale):
    return scale[:, None] * pigment_rows(values, slopes, log_d, pigment, u)


def reflectance(
    store: PageStore,
    light: tuple[float, float],
    view: tuple[float, float] | None = None,
    wavelength_nm: np.ndarray | None = None,
    crop: Crop | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(wavelengths, R) of the mapped page under ``light`` = (azimuth, elevation) in degrees, seen from ``view`` =
    (zenith, azimuth) (default the capture's): R is (rows, cols, bands), 0 where no pixel was fitted."""
    attrs = store.attrs
    pigments = store_pigments(store)
    wl = render_wavelengths(pigments) if wavelength_nm is None else np.asarray(wavelength_nm, dtype=np.float64)
    vz, va = view if view is not None else (attrs["view"]["zenith_deg"], attrs["view"]["azimuth_deg"])
    _check_angles(light, (vz, va))
    lo, hi = attrs["grain_size_range_um"]
    tables = build_tables(pigments, [camera_geometry(light[0], light[1], vz, va)], wl, lo, hi, attrs["grid_points"])
    rows, cols = (slice(None), slice(None)) if crop is None else crop.slices(*store.read("pigment").shape)
    pig, u, s = (
        store.read("pigment", rows, cols),
        np.log(store.read("grain_size_um", rows, cols)),
        store.read("scale", rows, cols),
    )
    ok = pig >= 0
    out = np.zeros(pig.shape + (wl.size,))
    if ok.any():
        spectra = _pixel_spectra(
            jnp.asarray(tables.values),
            jnp.asarray(tables.slopes),
            jnp.asarray(tables.log_d),
            jnp.asarray(pig[ok].astype(np.int32)),
            jnp.asarray(u[ok]),
            jnp.asarray(s[ok]),
        )
        out[ok] = np.asarray(spectra)
    return wl, out


def _check_angles(light: tuple[float, float], view: tuple[float, float]) -> None:
    az, el = light
    if not (math.isfinite(az) and -360 <= az <= 360 and 0 < el <= 90):
        raise InputError(f"light {az:g},{el:g}: azimuth in [-360, 360] and elevation in (0, 90] degrees", key="--light")
    if not (0 <= view[0] < 90 and -360 <= view[1] <= 360):
        raise InputError(f"view {view[0]:g},{view[1]:g}: zenith in [0, 90), azimuth in [-360, 360]", key="--view")


def render(
    store: PageStore,
    light: tuple[float, float],
    view: tuple[float, float] | None = None,
    crop: Crop | None = None,
    magnify: int = 1,
) -> np.ndarray:
    """Linear sRGB (rows·magnify, cols·magnify, 3) of the page under ``light`` (see the module's doc)."""
    from naraehon_fit.outputs.colour import linear_srgb

    if not 1 <= magnify <= 64:
        raise InputError(f"magnification {magnify}: valid range is 1-64", key="--scale")
    wl, refl = reflectance(store, light, view, crop=crop)
    rgb = linear_srgb(refl, wl) * math.cos(math.radians(90.0 - light[1]))
    if magnify > 1:
        rgb = np.repeat(np.repeat(rgb, magnify, axis=0), magnify, axis=1)
    return rgb


def write_render(rgb_linear: np.ndarray, out: str | pathlib.Path, attrs: dict[str, str]) -> list[pathlib.Path]:
    """``<out>.exr`` (linear sRGB, float32, scene-referred) and ``<out>.png`` (sRGB, 8 bit), both atomically."""
    import OpenEXR

    from naraehon_fit.files import write_atomic
    from naraehon_fit.outputs.colour import srgb_encode
    from naraehon_fit.outputs.exr import write_png

    base = pathlib.Path(out)
    base = base.with_suffix("") if base.suffix.lower() in (".png", ".exr") else base
    exr, png = base.with_suffix(".exr"), base.with_suffix(".png")
    chans = {c: np.ascontiguousarray(rgb_linear[..., i], dtype=np.float32) for i, c in enumerate("RGB")}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage, **attrs}
    write_atomic(exr, lambda tmp: OpenEXR.File(header, chans).write(tmp))
    write_png(str(png), np.round(srgb_encode(rgb_linear) * 255.0).astype(np.uint8))
    return [exr, png]
