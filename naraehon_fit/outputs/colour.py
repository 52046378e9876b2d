"""Spectral reflectance to colour (linear sRGB, sRGB, CIELAB) under D65 and the CIE 1931 2° observer.

colour-science supplies the tables (CMFs, D65, the sRGB matrix); the reduction itself is a fixed linear map
W (3 x n_wl) from a reflectance spectrum sampled on any wavelength grid to linear sRGB, so that the RGB of a
sum is the sum of the RGBs (which is what makes the per-channel inversion of the library exact).
colour-science is imported lazily (it is slow to import).
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["linear_srgb_weights", "linear_srgb", "srgb_encode", "lab_from_linear_srgb"]

_FINE = np.arange(360.0, 831.0, 1.0)


def fine_interpolation_matrix(wavelength_nm: np.ndarray) -> np.ndarray:
    """(n_fine, n_wl) matrix P with fine = P @ coarse: linear interpolation of a spectrum sampled on the
    strictly increasing ``wavelength_nm`` onto the 1 nm grid 360-830 nm, held constant beyond its ends."""
    wl = np.asarray(wavelength_nm, dtype=np.float64)
    idx = np.clip(np.searchsorted(wl, _FINE, side="right") - 1, 0, wl.size - 2)
    t = np.clip((_FINE - wl[idx]) / (wl[idx + 1] - wl[idx]), 0.0, 1.0)
    p = np.zeros((_FINE.size, wl.size))
    rows = np.arange(_FINE.size)
    p[rows, idx] += 1.0 - t
    p[rows, idx + 1] += t
    return p


@functools.lru_cache(maxsize=1)
def _xyz_weights_fine() -> np.ndarray:
    """(3, n_fine) weights on the 1 nm grid 360-830 nm: cmf(lambda) D65(lambda) / sum(ybar D65), so that a
    perfect reflector has Y = 1."""
    import colour

    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].copy().align(colour.SpectralShape(360, 830, 1))
    d65 = colour.SDS_ILLUMINANTS["D65"].copy().align(colour.SpectralShape(360, 830, 1))
    w = cmfs.values.T * d65.values[None, :]
    return w / w[1].sum()


@functools.lru_cache(maxsize=1)
def _xyz_to_linear_srgb() -> np.ndarray:
    import colour

    return np.asarray(colour.RGB_COLOURSPACES["sRGB"].matrix_XYZ_to_RGB, dtype=np.float64)


def linear_srgb_weights(wavelength_nm) -> np.ndarray:
    """The linear map (3, n_wl) from a reflectance spectrum on ``wavelength_nm`` (nm, increasing) to linear sRGB.

    The spectrum is interpolated linearly onto a 1 nm grid and held constant beyond the grid's ends (the
    visible range beyond a 400-700 nm fit grid weighs little); integrated against x̄ȳz̄ · D65, normalised so that
    a perfect reflector has Y = 1; then the sRGB matrix (D65 white, no adaptation). A perfect reflector maps to
    (1, 1, 1) to within the rounding of the published sRGB matrix (~1e-4).
    """
    wl = np.asarray(wavelength_nm, dtype=np.float64)
    if wl.ndim != 1 or wl.size < 2 or np.any(np.diff(wl) <= 0):
        raise ValueError("wavelength_nm must be a strictly increasing 1-D grid of at least 2 points (nm)")
    return _xyz_to_linear_srgb() @ (_xyz_weights_fine() @ fine_interpolation_matrix(wl))


def linear_srgb(reflectance, wavelength_nm) -> np.ndarray:
    """Linear sRGB (..., 3) of reflectance spectra (..., n_wl) on ``wavelength_nm``."""
    return np.asarray(reflectance, dtype=np.float64) @ linear_srgb_weights(wavelength_nm).T


def srgb_encode(rgb_linear) -> np.ndarray:
    """The sRGB transfer function (IEC 61966-2-1) of linear values, clipped to [0, 1] first."""
    import colour

    return np.asarray(colour.cctf_encoding(np.clip(np.asarray(rgb_linear, dtype=np.float64), 0.0, 1.0), "sRGB"))


def lab_from_linear_srgb(rgb_linear) -> np.ndarray:
    """CIELAB (D65 white, 2° observer) of linear sRGB values (not clipped: out-of-gamut colours keep their Lab)."""
    import colour

    rgb = np.asarray(rgb_linear, dtype=np.float64)
    xyz = rgb @ np.linalg.inv(_xyz_to_linear_srgb()).T
    white = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"]
    return np.asarray(colour.XYZ_to_Lab(xyz, white))
