"""The one home of colour: reflectance spectra to CIE XYZ, linear sRGB, sRGB and CIELAB under D65 and the
CIE 1931 2° observer, and the CIEDE2000 colour difference.

colour-science supplies the tables (CMFs, D65, the sRGB matrix) and the Lab / ΔE00 formulas; the spectral
reduction itself is a fixed linear map W (3 x n_wl) from a reflectance spectrum sampled on any wavelength grid,
so that the colour of a sum is the sum of the colours (which is what makes the per-channel inversion of the
library exact). Spectra are interpolated linearly onto a 1 nm grid over 360-830 nm and held at their end
values beyond their grid (a 400-700 nm grid misses little of the visible's weight).

This module imports neither JAX nor colour-science at import time: the fit-pigment helper process runs
:func:`colour_delta_e2000` (it must not import JAX), and colour-science takes about a second to import (it is
imported inside the functions that need it, and preloaded by the helper process).
"""

from __future__ import annotations

import functools

import numpy as np
from jaxtyping import Float  # not jaxtyping.ArrayLike: that one imports JAX, which the helper process must not
from numpy.typing import ArrayLike

from naraehon_fit.startup.helper import run

__all__ = [
    "colour_delta_e2000",
    "delta_e2000",
    "fine_interpolation_matrix",
    "lab_d65",
    "lab_from_linear_srgb",
    "linear_srgb",
    "linear_srgb_weights",
    "srgb_encode",
    "xyz_weights",
]

_FINE = np.arange(360.0, 831.0, 1.0)
_OBSERVER = "CIE 1931 2 Degree Standard Observer"


def _f64(v) -> np.ndarray:
    """A plain float64 numpy array: what is sent to the helper process (a JAX array would import JAX there)."""
    return np.asarray(v, dtype=np.float64)


def fine_interpolation_matrix(wavelength_nm: Float[ArrayLike, " n_wl"]) -> Float[np.ndarray, "n_fine n_wl"]:
    """The matrix P with fine = P @ coarse: linear interpolation of a spectrum on ``wavelength_nm``.

    **Arguments:** ``wavelength_nm``: strictly increasing grid, nm.

    **Returns:** (471, n_wl): rows are the 1 nm grid 360-830 nm; the spectrum is held constant beyond its ends.
    """
    wl = np.asarray(wavelength_nm, dtype=np.float64)
    idx = np.clip(np.searchsorted(wl, _FINE, side="right") - 1, 0, wl.size - 2)
    t = np.clip((_FINE - wl[idx]) / (wl[idx + 1] - wl[idx]), 0.0, 1.0)
    p = np.zeros((_FINE.size, wl.size))
    rows = np.arange(_FINE.size)
    p[rows, idx] += 1.0 - t
    p[rows, idx + 1] += t
    return p


@functools.lru_cache(maxsize=1)
def _cmf_d65() -> np.ndarray:
    """(3, n_fine) products x̄ȳz̄(λ) · D65(λ) on the 1 nm grid 360-830 nm (colour-science's tables)."""
    import colour

    shape = colour.SpectralShape(360, 830, 1)
    cmfs = colour.MSDS_CMFS[_OBSERVER].copy().align(shape)
    d65 = colour.SDS_ILLUMINANTS["D65"].copy().align(shape)
    return cmfs.values.T * d65.values[None, :]


@functools.lru_cache(maxsize=1)
def _xyz_weights_fine() -> np.ndarray:
    """(3, n_fine) weights normalised so that a perfect reflector has Y = 1."""
    w = _cmf_d65()
    return w / w[1].sum()


@functools.lru_cache(maxsize=1)
def _xyz100_weights_fine() -> np.ndarray:
    """(3, n_fine) weights normalised so that a perfect reflector has Y = 100 (colour-science's XYZ scale)."""
    w = _cmf_d65()
    return 100.0 * w / w[1].sum()


@functools.lru_cache(maxsize=1)
def _xyz_to_linear_srgb() -> np.ndarray:
    import colour

    return np.asarray(colour.RGB_COLOURSPACES["sRGB"].matrix_XYZ_to_RGB, dtype=np.float64)


def _d65_white() -> np.ndarray:
    import colour

    return colour.CCS_ILLUMINANTS[_OBSERVER]["D65"]


def xyz_weights(wavelength_nm: Float[ArrayLike, " n_wl"]) -> Float[np.ndarray, "3 n_wl"]:
    """The linear map W with XYZ = W @ R (Y = 100 for a perfect reflector) for a reflectance R on ``wavelength_nm``
    (nm, increasing)."""
    return _xyz100_weights_fine() @ fine_interpolation_matrix(wavelength_nm)


def linear_srgb_weights(wavelength_nm: Float[ArrayLike, " n_wl"]) -> Float[np.ndarray, "3 n_wl"]:
    """The linear map (3, n_wl) from a reflectance spectrum on ``wavelength_nm`` (nm, increasing) to linear sRGB.

    The spectrum is interpolated linearly onto a 1 nm grid and held constant beyond the grid's ends; integrated
    against x̄ȳz̄ · D65, normalised so that a perfect reflector has Y = 1; then the sRGB matrix (D65 white, no
    adaptation). A perfect reflector maps to (1, 1, 1) to within the rounding of the published sRGB matrix
    (~1e-4).

    **Raises:** ``ValueError`` if the grid is not strictly increasing with at least 2 points.
    """
    wl = np.asarray(wavelength_nm, dtype=np.float64)
    if wl.ndim != 1 or wl.size < 2 or np.any(np.diff(wl) <= 0):
        raise ValueError("wavelength_nm must be a strictly increasing 1-D grid of at least 2 points (nm)")
    return _xyz_to_linear_srgb() @ (_xyz_weights_fine() @ fine_interpolation_matrix(wl))


def linear_srgb(
    reflectance: Float[ArrayLike, "*batch n_wl"], wavelength_nm: Float[ArrayLike, " n_wl"]
) -> Float[np.ndarray, "*batch 3"]:
    """Linear sRGB (..., 3) of reflectance spectra (..., n_wl) on ``wavelength_nm`` (nm)."""
    return np.asarray(reflectance, dtype=np.float64) @ linear_srgb_weights(wavelength_nm).T


def srgb_encode(rgb_linear: Float[ArrayLike, "*batch"]) -> Float[np.ndarray, "*batch"]:
    """The sRGB transfer function (IEC 61966-2-1) of linear values, clipped to [0, 1] first."""
    import colour

    return np.asarray(colour.cctf_encoding(np.clip(np.asarray(rgb_linear, dtype=np.float64), 0.0, 1.0), "sRGB"))


def lab_from_linear_srgb(rgb_linear: Float[ArrayLike, "*batch 3"]) -> Float[np.ndarray, "*batch 3"]:
    """CIELAB (D65 white, 2° observer) of linear sRGB values (not clipped: out-of-gamut colours keep their Lab)."""
    import colour

    rgb = np.asarray(rgb_linear, dtype=np.float64)
    xyz = rgb @ np.linalg.inv(_xyz_to_linear_srgb()).T
    return np.asarray(colour.XYZ_to_Lab(xyz, _d65_white()))


def lab_d65(
    wavelength_nm: Float[ArrayLike, " n_wl"], reflectance: Float[ArrayLike, "*batch n_wl"]
) -> Float[np.ndarray, "*batch 3"]:
    """CIELAB (D65, CIE 1931 2°) of reflectance spectra (..., n_wl) sampled on ``wavelength_nm`` (nm)."""
    import colour

    xyz = np.asarray(reflectance, dtype=np.float64) @ xyz_weights(wavelength_nm).T
    return colour.XYZ_to_Lab(xyz / 100.0, _d65_white())


def delta_e2000(
    wavelength_nm: Float[ArrayLike, " n_wl"],
    a: Float[ArrayLike, "*batch n_wl"],
    b: Float[ArrayLike, "*batch n_wl"],
) -> Float[np.ndarray, "*batch"]:
    """CIEDE2000 colour difference between reflectance-factor spectra, under D65 and the CIE 1931 2° observer.

    Runs in the fit-pigment helper process when there is one (:mod:`naraehon_fit.startup.helper`), where
    colour-science is already imported; the result does not depend on where it is computed.

    **Arguments:**
        wavelength_nm: the spectra's grid, nm, increasing.
        a, b: reflectance factors (..., n_wl; 1 = perfect white diffuser).

    **Returns:** ΔE00 per spectrum (dimensionless, ~1 = just noticeable).
    """
    return run(colour_delta_e2000, _f64(wavelength_nm), _f64(a), _f64(b))


def colour_delta_e2000(
    wavelength_nm: Float[np.ndarray, " n_wl"], a: Float[np.ndarray, "*batch n_wl"], b: Float[np.ndarray, "*batch n_wl"]
) -> Float[np.ndarray, "*batch"]:
    """:func:`delta_e2000` computed in this process (what the helper process runs)."""
    import colour

    return np.asarray(colour.delta_E(lab_d65(wavelength_nm, a), lab_d65(wavelength_nm, b), method="CIE 2000"))
