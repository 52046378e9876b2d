# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""Measurement geometry."""

from __future__ import annotations

import dataclasses
import math
from typing import Literal, SupportsFloat, cast

import numpy as np

__all__ = ["Geometry"]

Kind = Literal["bidirectional", "hemispherical"]


def _number(v: object) -> float | None:
    """``float(v)`` for an int, a float or a NumPy integer or floating scalar (not a bool); None otherwise."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
        return None
    return float(cast("SupportsFloat", v))


@dataclasses.dataclass(frozen=True)
class Geometry:
    """How a spectrum was measured.

    Attributes:
        incidence_deg: polar angle of the light, degrees, in [0, 90).
        view_deg: polar angle of the detector, degrees, in [0, 90) (ignored for ``"hemispherical"``).
        azimuth_deg: relative azimuth between light and detector, degrees; 180 is the mirror configuration.
        spot_radius_mm: radius of the illuminated disk, mm (> 0); ``None`` when the illuminated area is much
            larger than the diffusion length (the subsurface term is then the dipole's total).
        kind: ``"bidirectional"`` (a goniophotometer reading) or ``"hemispherical"`` (directional--hemispherical,
            as an integrating sphere measures, specular included).
    """

    incidence_deg: float = 0.0
    view_deg: float = 0.0
    azimuth_deg: float = 180.0
    spot_radius_mm: float | None = None
    kind: Kind = "bidirectional"

    def __post_init__(self) -> None:
        for name in ("incidence_deg", "view_deg"):
            v = getattr(self, name)
            x = _number(v)
            if x is None:
                raise ValueError(f"Geometry.{name} must be a number of degrees, got {v!r}")
            if not (0.0 <= x < 90.0):
                raise ValueError(f"Geometry.{name}={v} is outside its valid range [0, 90) degrees")
            object.__setattr__(self, name, x)
        a = self.azimuth_deg
        x = _number(a)
        if x is None or not math.isfinite(x):
            raise ValueError(f"Geometry.azimuth_deg must be a finite number of degrees, got {a!r}")
        if not (-360.0 <= x <= 360.0):
            raise ValueError(f"Geometry.azimuth_deg={a} is outside its valid range [-360, 360] degrees")
        object.__setattr__(self, "azimuth_deg", x)
        r = self.spot_radius_mm
        if r is not None:
            x = _number(r)
            if x is None:
                raise ValueError(f"Geometry.spot_radius_mm must be a number of mm or None, got {r!r}")
            if not (x > 0.0):
                raise ValueError(f"Geometry.spot_radius_mm={r} is outside its valid range (0, inf] mm (None = wide)")
            object.__setattr__(self, "spot_radius_mm", x)
        if self.kind not in ("bidirectional", "hemispherical"):
            raise ValueError(f"Geometry.kind={self.kind!r}: valid values are 'bidirectional' and 'hemispherical'")

    @property
    def wide(self) -> bool:
        """True when the illuminated area is effectively infinite (closed-form total diffuse reflectance)."""
        return self.spot_radius_mm is None or math.isinf(self.spot_radius_mm)

    def directions(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit vectors (light, view) pointing away from the surface, normal +z; the light lies in the xz-plane."""
        ti = math.radians(self.incidence_deg)
        to = math.radians(self.view_deg)
        ph = math.radians(self.azimuth_deg)
        wi = np.array([math.sin(ti), 0.0, math.cos(ti)])
        wo = np.array([math.sin(to) * math.cos(ph), math.sin(to) * math.sin(ph), math.cos(to)])
        return wi, wo

    def to_dict(self) -> dict[str, float | str | None]:
        """The fields by name (degrees, mm), as configs and fit.json hold them."""
        return dataclasses.asdict(self)
