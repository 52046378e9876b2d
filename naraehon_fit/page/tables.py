# pyright: reportUnknownMemberType=false
"""What a pixel needs from each pigment, computed once per page: the reflectance factor under every capture's
light, on the page's bands, on a log-even grid of grain sizes, with its exact derivative in ln d.

A pixel then only needs a search over this table and a one-dimensional refinement
(:mod:`naraehon_fit.page.pixels`): no model evaluation per pixel. Between grid points the spectra are cubic
Hermite interpolants in u = ln(d / 1 µm) with the model's own slopes (:func:`hermite`), accurate to O(Δu⁴).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from naraehon_fit.errors import InputError
from naraehon_fit.page.pigments import PagePigment
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.grains import roughness_from_grain
from naraehon_fit.physics.pigment import law_coefficients, predict_spectrum

__all__ = ["PageTables", "build_tables", "camera_geometry", "hermite", "pigment_spectra"]


def camera_geometry(
    light_azimuth_deg: float, light_elevation_deg: float, view_zenith_deg: float = 0.0, view_azimuth_deg: float = 0.0
) -> Geometry:
    """The :class:`Geometry` of a camera pixel: a distant light (wide illumination, so the dipole's total) at
    elevation ``light_elevation_deg`` above the page, and the camera at ``view_zenith_deg`` from the normal.
    Geometry's azimuth is the view's minus the light's (180 = the mirror direction)."""
    rel = (view_azimuth_deg - light_azimuth_deg + 180.0) % 360.0 - 180.0
    return Geometry(
        incidence_deg=90.0 - light_elevation_deg, view_deg=view_zenith_deg, azimuth_deg=rel, kind="bidirectional"
    )


@dataclasses.dataclass(frozen=True, eq=False)
class PageTables:
    """Per pigment, tabulated over the grain grid (all arrays float64).

    Attributes:
        names: the pigments, in library order (P of them).
        wavelength_nm: the page's bands, nm (B).
        log_d: u = ln(d / 1 µm) of the grid, evenly spaced (K).
        values: reflectance factor, (P, K, L·B): light-major (light l's bands at l·B ... l·B + B - 1).
        slopes: d values / du, same shape.
        sigma_a, sigma_s_prime: the law's coefficients at each grid size, mm⁻¹, (P, K, B).
        eta: refractive index per band, (P, B); roughness: Beckmann m at each grid size, (P, K).
    """

    names: tuple[str, ...]
    wavelength_nm: np.ndarray
    log_d: np.ndarray
    values: np.ndarray
    slopes: np.ndarray
    sigma_a: np.ndarray
    sigma_s_prime: np.ndarray
    eta: np.ndarray
    roughness: np.ndarray


def pigment_spectra(
    pigment: PagePigment, geometry: Geometry, wavelength_nm: np.ndarray, log_d: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(R, dR/du) of one pigment under one geometry at every u = ln d of ``log_d``: shapes (K, B).

    The derivative is forward-mode (``jax.jvp``) through the whole model, not a finite difference. The
    pigment's parameters are constants of the compiled program, so that rho_dt can take its table where eta
    lies inside it (``rho_dt_method="auto"``): a program per pigment and light, ~1 s each, once per page.
    """
    m = pigment.model
    params = m.parameters(wavelength_nm)

    def spectrum(u: jax.Array) -> jax.Array:
        return predict_spectrum(params, geometry, jnp.exp(u), m.grain_law, m.normalization, "auto", m.transport)

    def value_and_slope(u: jax.Array) -> tuple[jax.Array, jax.Array]:
        return jax.jvp(spectrum, (u,), (jnp.ones_like(u),))

    v, s = jax.jit(jax.vmap(value_and_slope))(jnp.asarray(log_d))
    return np.asarray(v, dtype=np.float64), np.asarray(s, dtype=np.float64)


def _coefficients(pigment: PagePigment, wavelength_nm: np.ndarray, log_d: np.ndarray):
    m = pigment.model
    params = m.parameters(wavelength_nm)
    d = jnp.exp(jnp.asarray(log_d))[:, None]
    sa, ss, _ = law_coefficients(params, m.grain_law, d)
    k, b = log_d.size, wavelength_nm.size
    rough = roughness_from_grain(d[:, 0], params.m_ref, params.d_ref_um, params.beta)
    eta = np.broadcast_to(np.asarray(params.eta, dtype=np.float64), (b,))
    return (
        np.broadcast_to(np.asarray(sa, dtype=np.float64), (k, b)),
        np.broadcast_to(np.asarray(ss, dtype=np.float64), (k, b)),
        eta,
        np.asarray(rough, dtype=np.float64),
    )


def build_tables(
    pigments: Sequence[PagePigment],
    geometries: Sequence[Geometry],
    wavelength_nm: np.ndarray,
    d_min_um: float,
    d_max_um: float,
    n_grid: int,
) -> PageTables:
    """Tabulate every pigment under every capture's geometry (:func:`pigment_spectra`) on ``n_grid`` sizes
    log-evenly from ``d_min_um`` to ``d_max_um`` (µm).

    **Raises:** :class:`InputError` if a band lies outside a pigment's fitted wavelength range (models are not
    extrapolated).
    """
    wl = np.asarray(wavelength_nm, dtype=np.float64)
    for p in pigments:
        lo, hi = float(p.model.wavelength_nm[0]), float(p.model.wavelength_nm[-1])
        if wl[0] < lo - 1e-9 or wl[-1] > hi + 1e-9:
            raise InputError(
                f"the page's bands {wl[0]:g}-{wl[-1]:g} nm extend beyond pigment {p.name!r}'s fitted range "
                f"{lo:g}-{hi:g} nm: drop those bands or use a fit that covers them",
                key="wavelengths_nm",
            )
    log_d = np.linspace(np.log(d_min_um), np.log(d_max_um), n_grid)
    values, slopes, sa, ss, eta, rough = [], [], [], [], [], []
    for p in pigments:
        per_light = [pigment_spectra(p, g, wl, log_d) for g in geometries]
        values.append(np.concatenate([v for v, _ in per_light], axis=1))
        slopes.append(np.concatenate([s for _, s in per_light], axis=1))
        c = _coefficients(p, wl, log_d)
        sa.append(c[0])
        ss.append(c[1])
        eta.append(c[2])
        rough.append(c[3])
    return PageTables(
        names=tuple(p.name for p in pigments),
        wavelength_nm=wl,
        log_d=log_d,
        values=np.stack(values),
        slopes=np.stack(slopes),
        sigma_a=np.stack(sa),
        sigma_s_prime=np.stack(ss),
        eta=np.stack(eta),
        roughness=np.stack(rough),
    )


def hermite(values: jax.Array, slopes: jax.Array, log_d: jax.Array, u: jax.Array) -> jax.Array:
    """Cubic Hermite interpolant of tabulated rows at u (in the grid's range): ``values``/``slopes`` (K, J) on the
    even grid ``log_d`` (K); returns (J,). Exact for cubics in u; O(Δu⁴) otherwise."""
    h = log_d[1] - log_d[0]
    x = (u - log_d[0]) / h
    i = jnp.clip(jnp.floor(x).astype(jnp.int32), 0, log_d.shape[0] - 2)
    t = x - i
    t2, t3 = t * t, t * t * t
    h00, h10 = 2 * t3 - 3 * t2 + 1, t3 - 2 * t2 + t
    h01, h11 = -2 * t3 + 3 * t2, t3 - t2
    return h00 * values[i] + h10 * h * slopes[i] + h01 * values[i + 1] + h11 * h * slopes[i + 1]
