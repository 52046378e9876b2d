"""The one in-memory type for a measured spectrum."""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from naraehon_fit.errors import InputError
from naraehon_fit.files import read_input, write_text_atomic
from naraehon_fit.jsonio import parse_json
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.startup.helper import run

__all__ = ["Measurement", "Provenance"]


@dataclasses.dataclass(frozen=True)
class Provenance:
    """Where a measurement came from: the file (path as given and resolved) and its sha256."""

    path: str
    sha256: str
    format: str = ""
    extra: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"path": self.path, "sha256": self.sha256, "format": self.format, "extra": dict(self.extra)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Provenance:
        return cls(path=d["path"], sha256=d["sha256"], format=d.get("format", ""), extra=dict(d.get("extra", {})))


@dataclasses.dataclass(frozen=True, eq=False)
class Measurement:
    """A measured spectrum of one pigment swatch.

    Attributes:
        wavelength_nm: strictly increasing wavelengths, nm, shape (n,).
        values: reflectance factor (relative to a perfect Lambertian reflector, 0..~1), shape (n,).
        geometry: how it was measured.
        std: optional per-point standard deviation of ``values``, shape (n,).
        grain: grain number of the pigment (higher is finer), if known.
        grain_size_um: mean grain size, µm, if known (required where Table 1 has no size).
        sample: free-form sample metadata (pigment name, notes, instrument...).
        provenance: file path and sha256.
    """

    wavelength_nm: np.ndarray
    values: np.ndarray
    geometry: Geometry = dataclasses.field(default_factory=Geometry)
    std: np.ndarray | None = None
    grain: int | None = None
    grain_size_um: float | None = None
    sample: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    provenance: Provenance | None = None

    def __post_init__(self):
        wl = np.asarray(self.wavelength_nm, dtype=np.float64)
        v = np.asarray(self.values, dtype=np.float64)
        if wl.ndim != 1 or v.shape != wl.shape:
            raise ValueError(
                f"Measurement: wavelength_nm {wl.shape} and values {v.shape} must be 1-D of the same length"
            )
        object.__setattr__(self, "wavelength_nm", wl)
        object.__setattr__(self, "values", v)
        if self.std is not None:
            s = np.asarray(self.std, dtype=np.float64)
            if s.shape != wl.shape:
                raise ValueError(f"Measurement: std {s.shape} must match wavelength_nm {wl.shape}")
            object.__setattr__(self, "std", s)

    # ------------------------------------------------------------------------------------------------------
    @property
    def range_nm(self) -> tuple[float, float]:
        """(first, last) wavelength, nm."""
        return float(self.wavelength_nm[0]), float(self.wavelength_nm[-1])

    def resample(self, wavelength_nm, method: str = "linear") -> Measurement:
        """The measurement on another wavelength grid (nm), through colour-science interpolation.

        Never extrapolates: a grid reaching beyond the measured range is an :class:`InputError` naming both
        ranges. ``method`` is ``"linear"`` (default: no overshoot on noisy data), ``"sprague"`` (uniform data
        only) or ``"cubic"`` (cubic spline). Wavelengths that coincide with measured ones return the measured
        value. The standard deviation is propagated exactly for ``"linear"``
        (sigma^2 = (1-t)^2 sigma_0^2 + t^2 sigma_1^2, independent points) and linearly interpolated otherwise.
        """
        grid = np.asarray(wavelength_nm, dtype=np.float64).ravel()
        if grid.size == 0 or not np.all(np.isfinite(grid)):
            raise InputError("fit grid must be a non-empty set of finite wavelengths (nm)")
        if grid.size > 1 and not np.all(np.diff(grid) > 0):
            raise InputError("fit grid wavelengths must be strictly increasing")
        lo, hi = self.range_nm
        tol = 1e-9 * max(1.0, abs(hi))
        if grid[0] < lo - tol or grid[-1] > hi + tol:
            where = self.provenance.path if self.provenance is not None else None
            raise InputError(
                f"fit range {grid[0]:g}-{grid[-1]:g} nm reaches beyond the measured range {lo:g}-{hi:g} nm; "
                f"narrow fit.wavelength_nm (no extrapolation is done)",
                file=where,
            )
        grid = np.clip(grid, lo, hi)  # only removes round-off within tol
        values = _interpolate(self.wavelength_nm, self.values, grid, method)
        std = None
        if self.std is not None:
            if method == "linear":
                std = _linear_std(self.wavelength_nm, self.std, grid)
            else:
                std = np.interp(grid, self.wavelength_nm, self.std)
        return dataclasses.replace(self, wavelength_nm=grid, values=values, std=std)

    # ------------------------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """A JSON-ready dict (floats kept exactly: JSON writes the shortest repr that reads back identically)."""
        return {
            "format": JSON_FORMAT,
            "version": JSON_VERSION,
            "wavelength_nm": [float(x) for x in self.wavelength_nm],
            "values": [float(x) for x in self.values],
            "std": None if self.std is None else [float(x) for x in self.std],
            "geometry": self.geometry.to_dict(),
            "grain": self.grain,
            "grain_size_um": None if self.grain_size_um is None else float(self.grain_size_um),
            "sample": dict(self.sample),
            "provenance": None if self.provenance is None else self.provenance.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, file: str | None = None) -> Measurement:
        """Inverse of :meth:`to_dict`; problems are :class:`InputError` naming the key."""
        if not isinstance(d, Mapping) or d.get("format") != JSON_FORMAT:
            raise InputError(f'not a naraehon_fit measurement (expected "format": "{JSON_FORMAT}")', file=file)
        known = {
            "format",
            "version",
            "wavelength_nm",
            "values",
            "std",
            "geometry",
            "grain",
            "grain_size_um",
            "sample",
            "provenance",
        }
        for k in d:
            if k not in known:
                raise InputError(f"unknown key; valid keys are {sorted(known)}", file=file, key=str(k))
        for k in ("wavelength_nm", "values"):
            if k not in d:
                raise InputError("missing required key", file=file, key=k)
        try:
            geometry = Geometry(**d.get("geometry", {}))
        except (TypeError, ValueError) as e:
            raise InputError(str(e), file=file, key="geometry") from None
        prov = d.get("provenance")
        try:
            wl, values, std = _spectrum_arrays(d)
            return cls(
                wavelength_nm=wl,
                values=values,
                std=std,
                geometry=geometry,
                grain=_grain_number(d.get("grain")),
                grain_size_um=_grain_size(d.get("grain_size_um")),
                sample=_sample(d.get("sample", {})),
                provenance=None if prov is None else Provenance.from_dict(prov),
            )
        except (TypeError, ValueError) as e:
            raise InputError(str(e), file=file) from None

    def to_json(self, path: str | os.PathLike | None = None) -> str:
        """The project's JSON form; written atomically to ``path`` when given. Returns the text."""
        text = json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n"
        if path is not None:
            write_text_atomic(path, text)
        return text

    @classmethod
    def from_json(cls, source: str | os.PathLike) -> Measurement:
        """Read the project's JSON form from a path (or from JSON text starting with ``{``)."""
        if isinstance(source, str) and source.lstrip().startswith("{"):
            text, file = source, None
        else:
            file = str(source)
            text = read_input(source, "measurement file")
        return cls.from_dict(parse_json(text, file), file=file)


def _float_array(d: Mapping[str, Any], key: str) -> np.ndarray:
    """``d[key]`` as a 1-D array of finite floats (ValueError naming the key otherwise)."""
    try:
        a = np.asarray(d[key], dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{key}: must be a list of numbers") from None
    if a.ndim != 1:
        raise ValueError(f"{key}: must be a flat list of numbers, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{key}: every entry must be a finite number (NaN and Infinity are not measurements)")
    return a


def _spectrum_arrays(d: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(wavelengths nm, values, std or None) of a JSON measurement, with the promises of a Measurement checked:
    at least two strictly increasing finite wavelengths, as many finite values, a finite non-negative std."""
    wl = _float_array(d, "wavelength_nm")
    values = _float_array(d, "values")
    if wl.size < 2:
        raise ValueError(f"wavelength_nm: a spectrum needs at least two wavelengths, got {wl.size}")
    if not np.all(np.diff(wl) > 0):
        raise ValueError("wavelength_nm: must be strictly increasing")
    if values.shape != wl.shape:
        raise ValueError(f"values: {values.size} entries for {wl.size} wavelengths")
    std = None if d.get("std") is None else _float_array(d, "std")
    if std is not None and (std.shape != wl.shape or np.any(std < 0)):
        raise ValueError(f"std: must be {wl.size} non-negative numbers, one per wavelength")
    return wl, values, std


def _grain_number(value: Any) -> int | None:
    """The grain number (a positive integer, MODEL.md Table 1) or None."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise ValueError(f"grain: must be a positive whole grain number or null, got {value!r}")
    return value


def _grain_size(value: Any) -> float | None:
    """The grain size, µm (finite, > 0), or None."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not (0 < float(value) < float("inf")):
        raise ValueError(f"grain_size_um: must be a finite size > 0 um or null, got {value!r}")
    return float(value)


def _sample(value: Any) -> dict[str, Any]:
    """The sample description: a JSON object."""
    if not isinstance(value, Mapping):
        raise TypeError(f"sample: must be an object of key: value pairs, got {type(value).__name__}")
    return dict(value)


JSON_FORMAT = "naraehon_fit.measurement"
JSON_VERSION = 1


INTERPOLATION_METHODS = ("cubic", "linear", "sprague")


def _interpolate(x: np.ndarray, y: np.ndarray, grid: np.ndarray, method: str) -> np.ndarray:
    if method not in INTERPOLATION_METHODS:
        raise InputError(f"interpolation method {method!r}: valid values are {list(INTERPOLATION_METHODS)}")
    if x.size < 2:
        raise InputError("a spectrum needs at least two wavelengths to be resampled")
    if method == "sprague" and not np.allclose(np.diff(x), x[1] - x[0], rtol=1e-9, atol=0):
        raise InputError("Sprague interpolation needs uniformly spaced wavelengths; use 'linear' or 'cubic'")
    if method == "sprague" and x.size < 6:
        raise InputError("Sprague interpolation needs at least six wavelengths")
    # in the fit-pigment helper process when there is one (naraehon_fit.startup.helper): colour-science is
    # imported there
    return run(
        _colour_resample, np.asarray(x, np.float64), np.asarray(y, np.float64), np.asarray(grid, np.float64), method
    )


def _colour_resample(x: np.ndarray, y: np.ndarray, grid: np.ndarray, method: str) -> np.ndarray:
    """colour-science's interpolant ``method`` through (x, y) evaluated on ``grid`` (checked by the caller)."""
    # Imported here, not at the top: colour-science's import is what the helper process overlaps with JAX's
    # (BENCHMARKS.md, "fit"), so the main process of a command-line fit must not import it.
    from colour import SpectralDistribution
    from colour.algebra import CubicSplineInterpolator, LinearInterpolator, SpragueInterpolator

    interpolators = {"linear": LinearInterpolator, "sprague": SpragueInterpolator, "cubic": CubicSplineInterpolator}
    sd = SpectralDistribution(y, x, interpolator=interpolators[method])
    out = np.asarray(sd[grid], dtype=np.float64)
    # colour evaluates the interpolant; make values at measured wavelengths exactly the measured ones.
    idx = np.searchsorted(x, grid)
    hit = (idx < x.size) & (x[np.minimum(idx, x.size - 1)] == grid)
    out[hit] = y[idx[hit]]
    return out


def _linear_std(x: np.ndarray, s: np.ndarray, grid: np.ndarray) -> np.ndarray:
    j = np.clip(np.searchsorted(x, grid, side="right") - 1, 0, x.size - 2)
    t = (grid - x[j]) / (x[j + 1] - x[j])
    t = np.clip(t, 0.0, 1.0)
    return np.sqrt(((1.0 - t) * s[j]) ** 2 + (t * s[j + 1]) ** 2)
