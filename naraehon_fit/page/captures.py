"""A page's captures, opened and checked against each other, and calibrated a window at a time.

Calibration of capture l (raw counts C, dark D, white frame W of a reference of reflectance factor R_w)::

    R = R_w (C − D) / (W − D)

or, with a ``reference_region`` on the capture itself, W − D is the region's mean per band (the light is taken as
uniform over the page). The result is the reflectance factor of each pixel under that light (1 = a perfect white
diffuser).
"""

from __future__ import annotations

import dataclasses
import pathlib

import numpy as np

from naraehon_fit.errors import InputError
from naraehon_fit.page.config import PageConfig
from naraehon_fit.page.cubes import CubeSource, open_cube

__all__ = ["CaptureSet", "open_captures"]

#: the largest difference between a file's wavelengths and the config's, nm
WAVELENGTH_TOLERANCE_NM = 0.5


@dataclasses.dataclass(frozen=True, eq=False)
class _Capture:
    cube: CubeSource
    white: CubeSource | None
    dark: CubeSource | None
    white_per_band: np.ndarray | None  # (B,) from a reference region: (C - D) averaged over it


@dataclasses.dataclass(frozen=True, eq=False)
class CaptureSet:
    """The captures of a page: same shape (rows, cols, bands), common wavelengths (nm), a mask (True = fit)."""

    captures: tuple[_Capture, ...]
    wavelength_nm: np.ndarray
    rows: int
    cols: int
    mask: CubeSource | None
    white_reflectance: float

    def reflectance(self, rows: slice, cols: slice) -> tuple[np.ndarray, np.ndarray]:
        """(R, valid) of a window: R (h, w, L, B) calibrated reflectance factors, valid (h, w) pixels to fit
        (inside the mask, every value finite).

        **Raises:** :class:`InputError` naming the white file and a pixel where W − D ≤ 0 (no usable reference).
        """
        out = []
        for c in self.captures:
            raw = c.cube.read(rows, cols)
            dark = c.dark.read(rows, cols) if c.dark is not None else 0.0
            if c.white_per_band is not None:
                den = np.broadcast_to(c.white_per_band, raw.shape)
            else:
                assert c.white is not None
                den = c.white.read(rows, cols) - dark
                bad = ~(den > 0)
                if np.any(bad):
                    r, q, b = np.argwhere(bad)[0]
                    raise InputError(
                        f"white minus dark is {den[r, q, b]:g} (must be > 0) at row {rows.start + r}, column "
                        f"{cols.start + q}, band {b}: the white frame does not cover this pixel",
                        file=c.white.file,
                    )
            out.append(self.white_reflectance * (raw - dark) / den)
        refl = np.stack(out, axis=2)
        valid = np.all(np.isfinite(refl), axis=(2, 3))
        if self.mask is not None:
            valid &= self.mask.read(rows, cols)[:, :, 0] != 0
        return refl, valid


def _check_same(name: str, what: CubeSource, ref: CubeSource, cfg: PageConfig, *loc: str | int) -> None:
    if what.shape != ref.shape:
        raise cfg.error(
            f"{name} {what.file} has shape {what.shape} (rows, cols, bands); the first capture {ref.file} has "
            f"{ref.shape}: every capture and reference frame must match",
            *loc,
        )


def _wavelengths(cfg: PageConfig, first: CubeSource) -> np.ndarray:
    file_wl, cfg_wl = first.wavelengths_nm, cfg.wavelengths_nm
    if cfg_wl is None and file_wl is None:
        raise cfg.error(f"{first.file} does not carry its wavelengths: give wavelengths_nm", "wavelengths_nm")
    wl = np.asarray(cfg_wl if cfg_wl is not None else file_wl, dtype=np.float64)
    if wl.size != first.shape[2]:
        raise cfg.error(f"{wl.size} wavelengths for {first.shape[2]} bands of {first.file}", "wavelengths_nm")
    if file_wl is not None and cfg_wl is not None:
        diff = np.max(np.abs(np.asarray(file_wl) - wl)) if file_wl.size == wl.size else np.inf
        if diff > WAVELENGTH_TOLERANCE_NM:
            raise cfg.error(f"wavelengths_nm differ from those in {first.file} by {diff:g} nm", "wavelengths_nm")
    if np.any(np.diff(wl) <= 0):
        raise cfg.error(f"the bands of {first.file} are not in increasing wavelength", "wavelengths_nm")
    return wl


def _open(cfg: PageConfig, p: str, fmt: str, band_axis: str) -> CubeSource:
    return open_cube(pathlib.Path(cfg.resolve(p)), fmt, band_axis)


def _reference_white(cfg: PageConfig, i: int, cube: CubeSource, dark: CubeSource | None) -> np.ndarray:
    reg = cfg.captures[i].reference_region
    assert reg is not None
    r0, c0, r1, c1 = reg.row, reg.col, reg.row + reg.height, reg.col + reg.width
    if r1 > cube.shape[0] or c1 > cube.shape[1]:
        raise cfg.error(
            f"the region ends at row {r1}, column {c1}, outside the {cube.shape[:2]} image",
            "captures",
            i,
            "reference_region",
        )
    win = cube.read(slice(r0, r1), slice(c0, c1)) - (dark.read(slice(r0, r1), slice(c0, c1)) if dark else 0.0)
    white = np.mean(win, axis=(0, 1))
    if not np.all(np.isfinite(white) & (white > 0)):
        raise cfg.error(
            "the reference region's mean (minus dark) must be > 0 in every band", "captures", i, "reference_region"
        )
    return white


def open_captures(cfg: PageConfig) -> CaptureSet:
    """Open every capture and reference of ``cfg`` and check them against each other (shapes, bands,
    wavelengths); read nothing but headers and reference regions."""
    caps: list[_Capture] = []
    first: CubeSource | None = None
    for i, spec in enumerate(cfg.captures):
        try:
            fmt = spec.cube_format()
        except ValueError as e:
            raise cfg.error(str(e), "captures", i, "format") from None
        cube = _open(cfg, spec.file, fmt, spec.band_axis)
        first = first or cube
        _check_same("capture", cube, first, cfg, "captures", i, "file")
        white = _open(cfg, spec.white, fmt, spec.band_axis) if spec.white else None
        dark = _open(cfg, spec.dark, fmt, spec.band_axis) if spec.dark else None
        for name, f in (("white", white), ("dark", dark)):
            if f is not None:
                _check_same(f"{name} frame", f, first, cfg, "captures", i, name)
        ref = _reference_white(cfg, i, cube, dark) if spec.reference_region is not None else None
        caps.append(_Capture(cube, white, dark, ref))
    assert first is not None
    wl = _wavelengths(cfg, first)
    mask = None
    if cfg.mask is not None:
        mask = open_cube(pathlib.Path(cfg.resolve(cfg.mask)), "tiff", "last")
        if mask.shape[:2] != first.shape[:2]:
            raise cfg.error(f"mask {mask.file} is {mask.shape[:2]}; the captures are {first.shape[:2]}", "mask")
    return CaptureSet(tuple(caps), wl, first.shape[0], first.shape[1], mask, cfg.white_reflectance)
