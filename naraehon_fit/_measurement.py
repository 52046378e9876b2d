"""The one in-memory type for a measured spectrum."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from ._geometry import Geometry

__all__ = ["Measurement", "Provenance"]


@dataclasses.dataclass(frozen=True)
class Provenance:
    """Where a measurement came from: the file (path as given and resolved) and its sha256."""

    path: str
    sha256: str
    format: str = ""
    extra: Mapping[str, Any] = dataclasses.field(default_factory=dict)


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
