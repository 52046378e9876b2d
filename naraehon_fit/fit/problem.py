"""The prepared least-squares problem: a grain series on the fit grid, its parametrisation and its residuals.

One parameter set per pigment, shared by every grain of the series, is mapped to a spectrum per measurement by
:func:`naraehon_fit.physics.pigment.predict_spectrum` (Eq. 2 with the grain law, MODEL.md note 4). Measurements
sharing a geometry are evaluated together, the grain sizes as a column.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Literal

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from naraehon_fit.errors import InputError
from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.fit.parametrisation import ETA_B_BOUNDS, Parametrisation
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.grains import get_law, grain_size_um
from naraehon_fit.physics.pigment import predict_spectrum, resolve_rho_dt_method
from naraehon_fit.physics.transport import get_transport
from naraehon_fit.spectra.measurement import Measurement

__all__ = ["FitProblem", "GeometryGroup", "fit_grid", "prepare"]


def fit_grid(fit: FitOptions) -> np.ndarray:
    """The fit wavelengths, nm: start..stop inclusive in steps of step."""
    g = fit.wavelength_nm
    n = math.floor((g.stop - g.start) / g.step + 1e-9) + 1
    return g.start + g.step * np.arange(n)


@dataclasses.dataclass(frozen=True, eq=False)
class GeometryGroup:
    """Measurements sharing one geometry (evaluated together, the grain sizes as a column).

    Attributes:
        geometry: the shared geometry.
        index: their positions in the measurement list.
        d_um: their grain sizes, µm.
        scale_index: the instrument scale of each.
    """

    geometry: Geometry
    index: np.ndarray
    d_um: np.ndarray
    scale_index: np.ndarray


@dataclasses.dataclass(frozen=True, eq=False)
class FitProblem:
    """A prepared least-squares problem: data on the fit grid, the parametrisation and the residual function.

    ``residuals(theta)`` is (model - data) / std (or model - data) flattened over measurements and wavelengths;
    ``log_likelihood(theta)`` = -1/2 |residuals|^2 (Gaussian, up to a constant) for a sampler.

    Attributes:
        param: the parametrisation of theta.
        measurements: the series, in the order given.
        wavelength_nm: the fit grid, nm, shape (n_wl,).
        y: the data on the grid, (n_meas, n_wl).
        weight: 1/std or 1, (n_meas, n_wl); weighted says which.
        d_um: grain size of each measurement, µm, (n_meas,).
        groups: the measurements by geometry.
        labels: a label (the file, else "measurement i") of each measurement.
        rho_dt_method: ``table`` or ``quadrature``, resolved from ``model.rho_dt`` by :func:`prepare`.
    """

    param: Parametrisation
    measurements: tuple[Measurement, ...]
    wavelength_nm: np.ndarray
    y: np.ndarray
    weight: np.ndarray
    weighted: bool
    d_um: np.ndarray
    groups: tuple[GeometryGroup, ...]
    labels: tuple[str, ...]
    rho_dt_method: Literal["table", "quadrature"] = "quadrature"

    @property
    def n_data(self) -> int:
        """The number of data points, n_meas * n_wl."""
        return int(self.y.size)

    def predict_all(self, theta: Float[Array, " n"], spectral=None) -> Float[Array, "n_meas n_wl"]:
        """Model spectra for every measurement, (n_meas, n_wl), instrument scales applied.

        Per geometry, :func:`predict_spectrum` is evaluated once with the grain sizes as a column (it broadcasts),
        so the boundary terms are computed once per grain and the dipole once per wavelength. ``spectral``
        overrides the per-wavelength values (see :meth:`Parametrisation.to_physical`)."""
        params, scales = self.param.to_physical(theta, spectral)
        law = self.param.law
        norm = self.param.model.beckmann_normalization
        rows = []
        for g in self.groups:
            d = jnp.asarray(g.d_um, theta.dtype)[:, None]
            pred = jnp.broadcast_to(
                predict_spectrum(params, g.geometry, d, law, norm, self.rho_dt_method, self.param.model.transport),
                (g.d_um.size, self.wavelength_nm.size),
            )
            if self.param.n_scales:
                pred = pred * scales[jnp.asarray(g.scale_index)][:, None]
            rows.append(pred)
        if len(rows) == 1:
            return rows[0]
        order = np.concatenate([g.index for g in self.groups])
        inv = np.empty_like(order)
        inv[order] = np.arange(order.size)
        return jnp.concatenate(rows, axis=0)[jnp.asarray(inv)]

    def residuals(self, theta: Float[Array, " n"], y=None, weight=None) -> Float[Array, " n_data"]:
        """(model - y) * weight, flattened (``y``, ``weight`` default to the problem's own)."""
        y = self.y if y is None else y
        weight = self.weight if weight is None else weight
        return ((self.predict_all(theta) - y) * weight).ravel()

    def log_likelihood(self, theta: Float[Array, " n"]) -> Float[Array, ""]:
        """-1/2 |residuals|^2 (Gaussian, up to a constant)."""
        r = self.residuals(theta)
        return -0.5 * jnp.sum(r * r)


# --- the data on the fit grid --------------------------------------------------------------------------------


def _label(m: Measurement, i: int) -> str:
    if m.provenance is not None and m.provenance.path:
        return str(m.provenance.path)
    return f"measurement {i}"


def _on_grid(m: Measurement, wl: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray | None]:
    """Values (and std) of ``m`` on the fit grid: exact when the grids agree, else linear interpolation inside
    the measured range only (a fit range beyond the data is an error naming both ranges)."""
    mw = m.wavelength_nm
    if mw.shape == wl.shape and np.allclose(mw, wl, rtol=0, atol=1e-6):
        return m.values, m.std
    if hasattr(m, "resample"):
        r = m.resample(wl)
        return r.values, r.std
    lo, hi = float(mw[0]), float(mw[-1])
    if wl[0] < lo - 1e-6 or wl[-1] > hi + 1e-6:
        raise InputError(
            f"the fit range {wl[0]:g}-{wl[-1]:g} nm extends beyond the measured range {lo:g}-{hi:g} nm",
            file=_label(m, i),
        )
    ok = np.isfinite(m.values)
    v = np.interp(wl, mw[ok], m.values[ok])
    s = None if m.std is None else np.interp(wl, mw[ok], m.std[ok])
    return v, s


def _uses_std(measurements: Sequence[Measurement], fit: FitOptions) -> bool:
    """Whether the residuals are divided by the std: ``weighting: std`` and a std for every measurement (a std
    for some but not all is an error)."""
    has_std = [m.std is not None for m in measurements]
    if fit.weighting == "std" and any(has_std) and not all(has_std):
        missing = [_label(m, i) for i, m in enumerate(measurements) if m.std is None]
        raise InputError(
            f"a std is given for some measurements but not for {', '.join(missing)}; give it for all or set "
            f"fit.weighting: none",
            key="fit.weighting",
        )
    return fit.weighting == "std" and all(has_std)


def _series_on_grid(measurements: Sequence[Measurement], wl: np.ndarray, weighted: bool):
    """(values, weights, grain sizes in µm, labels) of every measurement on the fit grid, checked."""
    ys, ws, ds, labels = [], [], [], []
    for i, m in enumerate(measurements):
        label = _label(m, i)
        try:
            d = grain_size_um(m.grain, m.grain_size_um)
        except ValueError as e:
            raise InputError(str(e), file=label, key="grain_size_um") from None
        v, s = _on_grid(m, wl, i)
        if not np.all(np.isfinite(v)):
            raise InputError("values on the fit grid contain NaN or Inf", file=label)
        w = np.ones_like(v)
        if weighted:
            if s is None or not np.all(np.isfinite(s)) or np.any(s <= 0):
                raise InputError("std on the fit grid must be finite and > 0", file=label, key="std")
            w = 1.0 / s
        ys.append(v)
        ws.append(w)
        ds.append(d)
        labels.append(label)
    return np.stack(ys), np.stack(ws), np.asarray(ds), tuple(labels)


# --- the problem ---------------------------------------------------------------------------------------------


def _scale_count(model: ModelOptions, n_meas: int) -> int:
    return {"none": 0, "shared": 1, "per_measurement": n_meas}[model.instrument_scale]


def _check_sizes(model: ModelOptions, d_um: np.ndarray) -> None:
    """A law that fits an exponent of the grain size needs at least two distinct sizes."""
    if get_law(model.grain_law).needs_several_sizes and np.unique(d_um).size < 2:
        raise InputError(
            f"grain_law {model.grain_law!r} fits an exponent of the grain size: it needs at least two distinct "
            f"grain sizes (got {np.unique(d_um).size})",
            key="model.grain_law",
        )


def _check_transport(model: ModelOptions, measurements: Sequence[Measurement], labels: Sequence[str]) -> None:
    """Every measurement's geometry must be one that ``model.transport`` models (adding-doubling: wide only)."""
    transport = get_transport(model.transport)
    for m, label in zip(measurements, labels, strict=True):
        transport.check_geometry(m.geometry, key="geometry.spot_radius_mm (model.transport)", file=label)


def _group_by_geometry(
    measurements: Sequence[Measurement], d_um: np.ndarray, n_scales: int
) -> tuple[GeometryGroup, ...]:
    by_geom: dict[Geometry, list[int]] = {}
    for i, m in enumerate(measurements):
        by_geom.setdefault(m.geometry, []).append(i)
    groups = []
    for geom, idx in by_geom.items():
        idx = np.asarray(idx)
        sidx = np.zeros(idx.size, dtype=int) if n_scales == 1 else idx.copy()
        groups.append(GeometryGroup(geom, idx, d_um[idx], sidx))
    return tuple(groups)


def _eta_interval(model: ModelOptions, wl: np.ndarray) -> tuple[float, float]:
    """The closed interval that eta (or the Cauchy eta(lambda) on the grid) can take in the fit."""
    if model.eta_model == "scalar":
        if "eta" in model.fixed:
            return (model.fixed["eta"], model.fixed["eta"])
        return (model.eta_bounds.lo, model.eta_bounds.hi)
    a = (model.fixed["eta_A"],) * 2 if "eta_A" in model.fixed else (model.eta_bounds.lo, model.eta_bounds.hi)
    b = (model.fixed["eta_B"],) * 2 if "eta_B" in model.fixed else ETA_B_BOUNDS
    inv = 1.0 / (np.asarray(wl, dtype=float) * 1e-3) ** 2
    vals = [ai + bi * v for ai in a for bi in b for v in (inv.min(), inv.max())]
    return (float(min(vals)), float(max(vals)))


def prepare(measurements: Sequence[Measurement], model: ModelOptions, fit: FitOptions) -> FitProblem:
    """Check the measurements and put them on the fit grid.

    Arguments:
        measurements: the series (any geometries; grain sizes from ``grain_size_um`` or Table 1).
        model: the model options; fit: the fit options (grid, weighting).

    Returns:
        The prepared problem.

    Raises:
        InputError: no measurements, a missing grain size or std, a fit range beyond the data, too few sizes
            for the grain law, a basis larger than the grid.
    """
    if not measurements:
        raise InputError("no measurements to fit", key="measurements")
    wl = fit_grid(fit)
    weighted = _uses_std(measurements, fit)
    y, weight, d_um, labels = _series_on_grid(measurements, wl, weighted)
    d_ref = model.d_ref_um if model.d_ref_um is not None else float(np.min(d_um))
    n_scales = _scale_count(model, len(measurements))
    param = Parametrisation.build(wl, model, d_ref, n_scales)
    _check_sizes(model, d_um)
    _check_transport(model, measurements, labels)
    groups = _group_by_geometry(measurements, d_um, n_scales)
    method = resolve_rho_dt_method(model.rho_dt, [g.geometry for g in groups], _eta_interval(model, wl))
    get_transport(model.transport).check_eta_interval(*_eta_interval(model, wl))
    return FitProblem(param, tuple(measurements), wl, y, weight, weighted, d_um, groups, labels, method)
