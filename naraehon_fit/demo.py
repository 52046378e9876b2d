"""A short forward-model demonstration (``python -m naraehon_fit.demo``)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from rich.console import Console
from rich.table import Table

from naraehon_fit import optics
from naraehon_fit.physics import Geometry, reflectance_factor

__all__ = ["main"]


def main() -> None:
    """Print the reflectance factor of an azurite-like layer at a few wavelengths (illustrative numbers)."""
    console = Console()
    wl = np.arange(400.0, 701.0, 50.0)
    # An azurite-like absorption: low in the blue, high in the red (illustrative numbers, mm^-1).
    sigma_a = jnp.asarray(0.5 + 20.0 / (1.0 + np.exp(-(wl - 560.0) / 25.0)))
    sigma_s = jnp.full_like(sigma_a, 40.0)
    geom = Geometry(incidence_deg=45.0, view_deg=0.0, azimuth_deg=180.0, spot_radius_mm=0.5)
    table = Table(title="Reflectance factor of an azurite-like layer (45°/0°, 0.5 mm spot, η = 1.73, m = 0.3)")
    table.add_column("λ (nm)")
    table.add_column("σ_a (mm⁻¹)")
    table.add_column("α′")
    table.add_column("R_disk")
    table.add_column("reflectance factor")
    rdisk = optics.dipole_disk(0.5, sigma_a, sigma_s, 1.73)
    rf = reflectance_factor(geom, sigma_a, sigma_s, 1.73, 0.3)
    for k in range(wl.size):
        table.add_row(
            f"{wl[k]:.0f}",
            f"{float(sigma_a[k]):.3f}",
            f"{float(sigma_s[k] / (sigma_a[k] + sigma_s[k])):.4f}",
            f"{float(rdisk[k]):.4f}",
            f"{float(rf[k]):.4f}",
        )
    console.print(table)


if __name__ == "__main__":
    main()
