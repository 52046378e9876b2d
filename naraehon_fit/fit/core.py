"""The least-squares fit of a pigment's grain series (issue 4; MODEL.md).

One parameter set per pigment, shared by every grain of the series, is mapped to a spectrum per measurement by
:func:`naraehon_fit.physics.pigment.predict_spectrum` (the single place the grain laws live). The parameters are

* per wavelength (or per coefficient of a smooth basis): the reduced albedo alpha'(lambda) at the reference
  grain size through a logistic; the reduced scattering coefficient sigma_s'(lambda) through a sigmoid in
  log sigma_s', by default on a cubic B-spline in log(lambda) with 4 coefficients (scattering is smooth in
  wavelength; a power law sigma_s' ~ lambda^-b is exactly representable), per wavelength on request; then
  sigma_a = sigma_s' (1 - alpha')/alpha', positive by construction. This separates what broad illumination
  determines (alpha') from what it does not (the common length scale), MODEL.md "Two consequences";
* eta (or the Cauchy A, B), the roughness law m_ref and beta, the grain law's k or gamma, each through a scaled
  sigmoid onto its open interval;
* optional instrument scales (nuisance) for relative data.

Bounds are reparametrisations, never clipping. The residuals are jit-compiled; the solver is optimistix's
Levenberg--Marquardt (or Dogleg) with forward-mode Jacobians, started from the data (per wavelength the measured
diffuse level gives alpha' by :func:`naraehon_fit.optics.albedo_from_total`). The covariance is the SVD
pseudo-inverse of J^T J at the solution; directions with singular values below ``rcond`` are flagged, and every
physical quantity is reported with its 1 sigma and whether the data determined it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from naraehon_fit.errors import InputError
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.grains import grain_size_um as _table_size
from naraehon_fit.spectra.measurement import Measurement
from naraehon_fit.physics.pigment import PigmentParameters, predict_spectrum, resolve_rho_dt_method
from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.startup.programs import call_cached

__all__ = [
    "FitProblem",
    "FitResult",
    "FitFailed",
    "Parametrisation",
    "fit_pigment",
    "fit_grid",
]

# Open interval of the Cauchy coefficient B of eta(lambda) = A + B / lambda^2, µm^2 (minerals: ~0.005--0.02).
ETA_B_BOUNDS = (0.0, 0.1)
# A physical quantity whose gradient has more than this relative weight on a singular direction is "undetermined".
NULL_LOADING_TOL = 1e-3
# Relative 1 sigma above which a determined quantity is reported as "poorly determined".
POOR_REL_SIGMA = 0.5
# A bounded parameter whose sigmoid is within this of 0 or 1 is "at its bound" (|u| > 4.6: e.g. sigma_s' above
# 0.87x its upper bound in a (1e-2, 1e4) mm^-1 range, eta within 0.02 of a bound of (1, 3)). There the data push
# it against the bound, and the Jacobian's column, damped by the sigmoid's slope, says nothing of its 1 sigma.
AT_BOUND_TOL = 1e-2


class FitFailed(RuntimeError):
    """The solver did not converge (CLI exit status 1). Carries the solver's status message."""

    def __init__(self, message: str, *, status: str = "", steps: int | None = None):
        super().__init__(message)
        self.status = status
        self.steps = steps


# --- reparametrisations -------------------------------------------------------------------------------------


def _bounded(u, lo, hi):
    """lo + (hi - lo) sigmoid(u): R -> (lo, hi)."""
    return lo + (hi - lo) * jax.nn.sigmoid(u)


def _unbounded(x, lo, hi):
    """Inverse of :func:`_bounded` (numpy, for starts)."""
    p = (np.asarray(x, dtype=np.float64) - lo) / (hi - lo)
    p = np.clip(p, 1e-12, 1 - 1e-12)  # a start on the boundary is moved inside (starts only, not the fit)
    return np.log(p) - np.log1p(-p)


def _log_bounded(u, lo, hi):
    """exp(log lo + (log hi - log lo) sigmoid(u)): R -> (lo, hi), uniform in log."""
    return jnp.exp(_bounded(u, math.log(lo), math.log(hi)))


def _log_unbounded(x, lo, hi):
    return _unbounded(np.log(x), math.log(lo), math.log(hi))


def _bspline_basis(x: np.ndarray, n_basis: int, degree: int = 3) -> np.ndarray:
    """Clamped B-spline basis (Cox--de Boor) on [x[0], x[-1]] with uniform interior knots: shape (len(x), n_basis).
    Rows sum to one (partition of unity)."""
    a, b = float(x[0]), float(x[-1])
    n_interior = n_basis - degree - 1
    interior = np.linspace(a, b, n_interior + 2)[1:-1] if n_interior > 0 else np.array([])
    t = np.concatenate([np.full(degree + 1, a), interior, np.full(degree + 1, b)])
    xx = np.clip(x, a, b)
    # degree 0
    basis = np.zeros((x.size, t.size - 1))
    for i in range(t.size - 1):
        if t[i] < t[i + 1]:
            basis[:, i] = (xx >= t[i]) & (xx < t[i + 1])
    last = np.nonzero(t[:-1] < t[1:])[0][-1]
    basis[xx == b, last] = 1.0
    for p in range(1, degree + 1):
        new = np.zeros((x.size, t.size - 1 - p))
        for i in range(t.size - 1 - p):
            d1 = t[i + p] - t[i]
            d2 = t[i + p + 1] - t[i + 1]
            left = (xx - t[i]) / d1 * basis[:, i] if d1 > 0 else 0.0
            right = (t[i + p + 1] - xx) / d2 * basis[:, i + 1] if d2 > 0 else 0.0
            new[:, i] = left + right
        basis = new
    return basis


# --- the parametrisation ------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class Parametrisation:
    """Map between the unconstrained vector theta and the physical parameters (static: no arrays traced).

    Attributes:
        wavelength_nm: the fit grid, nm.
        model: the model options.
        d_ref_um: the reference grain size, µm.
        n_scales: number of instrument-scale nuisance parameters.
        names: the name of every entry of theta.
    """

    wavelength_nm: np.ndarray
    model: ModelOptions
    d_ref_um: float
    n_scales: int
    names: tuple[str, ...]
    slices: dict[str, slice]
    basis: np.ndarray | None  # alpha': (n_wl, n_basis) or None for the per-wavelength grid
    basis_s: np.ndarray | None  # sigma_s': (n_wl, n_scattering_basis) or None

    @staticmethod
    def build(wavelength_nm: np.ndarray, model: ModelOptions, d_ref_um: float, n_scales: int) -> Parametrisation:
        wl = np.asarray(wavelength_nm, dtype=np.float64)
        def make(kind, n, key):
            if kind == "grid":
                return None, [f"{lam:g}nm" for lam in wl]
            if n > wl.size:
                raise InputError(f"{key}={n} exceeds the {wl.size} wavelengths of the fit grid", key=f"model.{key}")
            return _bspline_basis(np.log(wl), n), [f"c{i}" for i in range(n)]

        basis_a, labels_a = make(model.spectral_basis, model.n_basis, "n_basis")
        basis_s, labels_s = make(model.scattering_basis, model.n_scattering_basis, "n_scattering_basis")
        names: list[str] = []
        slices: dict[str, slice] = {}

        def add(block: str, labels: Sequence[str]):
            slices[block] = slice(len(names), len(names) + len(labels))
            names.extend(f"{block}[{lab}]" if len(labels) > 1 or lab else block for lab in labels)

        add("logit_albedo", labels_a)
        add("log_sigma_s", labels_s)
        for s in _scalar_names(model):
            if s not in model.fixed:
                add(s, [""])
        if n_scales:
            add("scale", [str(i) for i in range(n_scales)] if n_scales > 1 else [""])
        return Parametrisation(wl, model, float(d_ref_um), n_scales, tuple(names), slices, basis_a, basis_s)

    @property
    def size(self) -> int:
        return len(self.names)

    @staticmethod
    def _expand(basis, c):
        return c if basis is None else jnp.asarray(basis, c.dtype) @ c

    def _scalar(self, theta, name):
        m = self.model
        if name in m.fixed:
            return jnp.asarray(m.fixed[name], theta.dtype)
        u = theta[self.slices[name]][0]
        if name == "eta":
            return _bounded(u, m.eta_bounds.lo, m.eta_bounds.hi)
        if name == "eta_A":
            return _bounded(u, m.eta_bounds.lo, m.eta_bounds.hi)
        if name == "eta_B":
            return _bounded(u, *ETA_B_BOUNDS)
        if name == "m_ref":
            return _log_bounded(u, m.m_ref_bounds.lo, m.m_ref_bounds.hi)
        b = getattr(m, f"{name}_bounds")
        return _bounded(u, b.lo, b.hi)

    def eta_of(self, theta, wavelength_nm=None):
        """eta (scalar) or eta(lambda) = A + B / lambda_µm^2 (Cauchy) on ``wavelength_nm`` (default the fit grid)."""
        if self.model.eta_model == "scalar":
            return self._scalar(theta, "eta")
        wl = self.wavelength_nm if wavelength_nm is None else wavelength_nm
        lam_um = jnp.asarray(wl, theta.dtype) * 1e-3
        return self._scalar(theta, "eta_A") + self._scalar(theta, "eta_B") / (lam_um * lam_um)

    def spectral_values(self, theta) -> tuple[Array, Array]:
        """(logit alpha'(lambda), unconstrained log sigma_s'(lambda)) on the fit grid (through the bases)."""
        return (
            self._expand(self.basis, theta[self.slices["logit_albedo"]]),
            self._expand(self.basis_s, theta[self.slices["log_sigma_s"]]),
        )

    def to_physical(self, theta: Float[Array, " n"], spectral=None) -> tuple[PigmentParameters, Array]:
        """theta -> (PigmentParameters at d_ref, instrument scales). ``spectral`` optionally overrides the
        per-wavelength values of :meth:`spectral_values` (for the structured Jacobian)."""
        m = self.model
        a_wl, s_wl = self.spectral_values(theta) if spectral is None else spectral
        b = m.sigma_s_bounds_per_mm
        sigma_s = _log_bounded(s_wl, b.lo, b.hi)
        one = jnp.ones((), theta.dtype)
        k = self._scalar(theta, "k") if m.grain_law == "power" else one
        gamma = self._scalar(theta, "gamma") if m.grain_law == "scattering" else 0.0 * one
        params = PigmentParameters(
            sigma_a=sigma_s * jnp.exp(-a_wl),  # sigma_s' (1 - alpha')/alpha' with alpha' = sigmoid(a)
            sigma_s_prime=sigma_s,
            eta=self.eta_of(theta),
            m_ref=self._scalar(theta, "m_ref"),
            beta=self._scalar(theta, "beta"),
            k=k,
            gamma=gamma,
            d_ref_um=self.d_ref_um,
        )
        if self.n_scales:
            sb = m.scale_bounds
            scales = _log_bounded(theta[self.slices["scale"]], sb.lo, sb.hi)
        else:
            scales = jnp.ones((0,), theta.dtype)
        return params, scales

    def quantities(self, theta) -> dict[str, Array]:
        """The reported physical quantities (name -> array), all functions of theta (for error propagation)."""
        p, scales = self.to_physical(theta)
        albedo = p.sigma_s_prime / (p.sigma_a + p.sigma_s_prime)
        q = {
            "sigma_a": p.sigma_a,
            "sigma_s_prime": p.sigma_s_prime,
            "albedo": albedo,
            "sigma_t": p.sigma_a + p.sigma_s_prime,
        }
        if self.model.eta_model == "scalar":
            q["eta"] = p.eta
        else:
            q["eta_A"] = self._scalar(theta, "eta_A")
            q["eta_B"] = self._scalar(theta, "eta_B")
            q["eta"] = p.eta
        q["m_ref"] = p.m_ref
        q["beta"] = p.beta
        if self.model.grain_law == "power":
            q["k"] = p.k
        if self.model.grain_law == "scattering":
            q["gamma"] = p.gamma
        if self.n_scales:
            q["scale"] = scales
        return q

    def at_bound(self, theta) -> dict[str, np.ndarray]:
        """Reported quantity name -> -1 / +1 where it sits at its lower / upper bound (sigmoid within
        ``AT_BOUND_TOL`` of 0 or 1), 0 inside; only for quantities with a bound of their own or derived from
        sigma_s' (sigma_a and sigma_t share its scale). alpha' in (0, 1) is not flagged: alpha' -> 1 is a physical
        limit, not a chosen bound."""
        theta = np.asarray(theta, dtype=np.float64)

        def flag(u):
            sg = 1.0 / (1.0 + np.exp(-np.asarray(u, dtype=np.float64)))
            return np.where(sg < AT_BOUND_TOL, -1, np.where(sg > 1.0 - AT_BOUND_TOL, 1, 0))

        s_wl = np.asarray(self.spectral_values(jnp.asarray(theta))[1])
        out = {"sigma_s_prime": flag(s_wl)}
        out["sigma_a"] = out["sigma_t"] = np.abs(out["sigma_s_prime"])  # the same wavelengths, no direction
        for name in _scalar_names(self.model):
            if name in self.model.fixed or name not in self.slices:
                continue
            out[name] = flag(theta[self.slices[name]][0])
        if self.n_scales:
            out["scale"] = flag(theta[self.slices["scale"]])
        return out

    def fixed_quantities(self) -> dict[str, float]:
        out = {k: float(v) for k, v in self.model.fixed.items()}
        if self.model.grain_law == "paper":
            out["k"] = 1.0
        return out

    def theta_from_physical(self, albedo, sigma_s, scalars: dict[str, float], scales) -> np.ndarray:
        """Unconstrained theta for given physical values (starts; values on a bound are moved inside)."""
        m = self.model
        theta = np.zeros(self.size)
        a = _unbounded(np.clip(albedo, 1e-9, 1 - 1e-9), 0.0, 1.0)
        b = m.sigma_s_bounds_per_mm
        t = _log_unbounded(np.broadcast_to(sigma_s, self.wavelength_nm.shape), b.lo, b.hi)
        if self.basis is not None:
            a = np.linalg.lstsq(self.basis, a, rcond=None)[0]
        if self.basis_s is not None:
            t = np.linalg.lstsq(self.basis_s, t, rcond=None)[0]
        theta[self.slices["logit_albedo"]] = a
        theta[self.slices["log_sigma_s"]] = t
        for name in _scalar_names(m):
            if name in m.fixed:
                continue
            v = scalars[name]
            if name in ("eta", "eta_A"):
                u = _unbounded(v, m.eta_bounds.lo, m.eta_bounds.hi)
            elif name == "eta_B":
                u = _unbounded(v, *ETA_B_BOUNDS)
            elif name == "m_ref":
                u = _log_unbounded(v, m.m_ref_bounds.lo, m.m_ref_bounds.hi)
            else:
                bb = getattr(m, f"{name}_bounds")
                u = _unbounded(v, bb.lo, bb.hi)
            theta[self.slices[name]] = u
        if self.n_scales:
            sb = m.scale_bounds
            theta[self.slices["scale"]] = _log_unbounded(np.asarray(scales), sb.lo, sb.hi)
        return theta


def _scalar_names(model: ModelOptions) -> list[str]:
    names = ["eta"] if model.eta_model == "scalar" else ["eta_A", "eta_B"]
    names += ["m_ref", "beta"]
    if model.grain_law == "power":
        names.append("k")
    if model.grain_law == "scattering":
        names.append("gamma")
    return names


UNITS = {
    "sigma_a": "mm^-1",
    "sigma_s_prime": "mm^-1",
    "sigma_t": "mm^-1",
    "albedo": "1",
    "eta": "1",
    "eta_A": "1",
    "eta_B": "um^2",
    "m_ref": "1",
    "beta": "1",
    "k": "1",
    "gamma": "1",
    "scale": "1",
}

DESCRIPTIONS = {
    "sigma_a": "absorption coefficient at d_ref",
    "sigma_s_prime": "reduced scattering coefficient at d_ref",
    "sigma_t": "reduced extinction sigma_a + sigma_s' at d_ref",
    "albedo": "reduced albedo alpha' at d_ref",
    "eta": "relative refractive index",
    "eta_A": "Cauchy A of eta(lambda) = A + B/lambda^2",
    "eta_B": "Cauchy B of eta(lambda) = A + B/lambda^2 (lambda in um)",
    "m_ref": "Beckmann roughness at d_ref",
    "beta": "roughness exponent, m = m_ref (d/d_ref)^beta",
    "k": "darkening exponent, R_d (d_ref/d)^k",
    "gamma": "scattering exponent, sigma_s'(d) = sigma_s'_ref (d_ref/d)^gamma",
    "scale": "instrument scale (nuisance)",
}


# --- the data -----------------------------------------------------------------------------------------------


def fit_grid(fit: FitOptions) -> np.ndarray:
    """The fit wavelengths, nm: start..stop inclusive in steps of step."""
    g = fit.wavelength_nm
    n = int(math.floor((g.stop - g.start) / g.step + 1e-9)) + 1
    return g.start + g.step * np.arange(n)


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


@dataclasses.dataclass(frozen=True, eq=False)
class _Group:
    """Measurements sharing one geometry (vmapped over grain sizes)."""

    geometry: Geometry
    index: np.ndarray  # positions in the measurement list
    d_um: np.ndarray
    scale_index: np.ndarray


@dataclasses.dataclass(frozen=True, eq=False)
class FitProblem:
    """A prepared least-squares problem: data on the fit grid, the parametrisation and the residual function.

    ``residuals(theta)`` is (model - data) / std (or model - data) flattened over measurements and wavelengths;
    ``log_likelihood(theta)`` = -1/2 |residuals|^2 (Gaussian, up to a constant) for a sampler (issue 5).
    """

    param: Parametrisation
    measurements: tuple[Measurement, ...]
    wavelength_nm: np.ndarray
    y: np.ndarray  # (n_meas, n_wl)
    weight: np.ndarray  # (n_meas, n_wl), 1/std or 1
    weighted: bool
    d_um: np.ndarray  # (n_meas,)
    groups: tuple[_Group, ...]
    labels: tuple[str, ...]
    rho_dt_method: str = "quadrature"  # "table" or "quadrature", resolved from model.rho_dt by prepare()

    @property
    def n_data(self) -> int:
        return int(self.y.size)

    def predict_all(self, theta, spectral=None) -> Array:
        """Model spectra for every measurement, (n_meas, n_wl), instrument scales applied.

        Per geometry, :func:`predict_spectrum` is evaluated once with the grain sizes as a column (it broadcasts),
        so the boundary terms are computed once per grain and the dipole once per wavelength."""
        params, scales = self.param.to_physical(theta, spectral)
        law = self.param.model.grain_law
        norm = self.param.model.beckmann_normalization
        rows = []
        for g in self.groups:
            d = jnp.asarray(g.d_um, theta.dtype)[:, None]
            pred = jnp.broadcast_to(
                predict_spectrum(params, g.geometry, d, law, norm, self.rho_dt_method),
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

    def residuals(self, theta, y=None, weight=None):
        y = self.y if y is None else y
        weight = self.weight if weight is None else weight
        return ((self.predict_all(theta) - y) * weight).ravel()

    def log_likelihood(self, theta):
        r = self.residuals(theta)
        return -0.5 * jnp.sum(r * r)


def _scale_count(model: ModelOptions, n_meas: int) -> int:
    return {"none": 0, "shared": 1, "per_measurement": n_meas}[model.instrument_scale]


def prepare(measurements: Sequence[Measurement], model: ModelOptions, fit: FitOptions) -> FitProblem:
    """Check the measurements and put them on the fit grid (errors are :class:`InputError`)."""
    if not measurements:
        raise InputError("no measurements to fit", key="measurements")
    wl = fit_grid(fit)
    ys, ws, ds, labels = [], [], [], []
    has_std = [m.std is not None for m in measurements]
    weighted = fit.weighting == "std" and all(has_std)
    if fit.weighting == "std" and any(has_std) and not all(has_std):
        missing = [_label(m, i) for i, m in enumerate(measurements) if m.std is None]
        raise InputError(
            f"a std is given for some measurements but not for {', '.join(missing)}; give it for all or set "
            f"fit.weighting: none",
            key="fit.weighting",
        )
    for i, m in enumerate(measurements):
        label = _label(m, i)
        try:
            d = _table_size(m.grain, m.grain_size_um)
        except ValueError as e:
            raise InputError(str(e), file=label, key="grain_size_um") from None
        v, s = _on_grid(m, wl, i)
        if not np.all(np.isfinite(v)):
            raise InputError("values on the fit grid contain NaN or Inf", file=label)
        w = np.ones_like(v)
        if weighted:
            if not np.all(np.isfinite(s)) or np.any(s <= 0):
                raise InputError("std on the fit grid must be finite and > 0", file=label, key="std")
            w = 1.0 / s
        ys.append(v)
        ws.append(w)
        ds.append(d)
        labels.append(label)
    ds = np.asarray(ds)
    d_ref = model.d_ref_um if model.d_ref_um is not None else float(np.min(ds))
    n_scales = _scale_count(model, len(measurements))
    param = Parametrisation.build(wl, model, d_ref, n_scales)
    if model.grain_law in ("power", "scattering") and np.unique(ds).size < 2:
        raise InputError(
            f"grain_law {model.grain_law!r} fits an exponent of the grain size: it needs at least two distinct "
            f"grain sizes (got {np.unique(ds).size})",
            key="model.grain_law",
        )
    by_geom: dict[Geometry, list[int]] = {}
    for i, m in enumerate(measurements):
        by_geom.setdefault(m.geometry, []).append(i)
    groups = []
    for geom, idx in by_geom.items():
        idx = np.asarray(idx)
        sidx = np.zeros(idx.size, dtype=int) if n_scales == 1 else idx.copy()
        groups.append(_Group(geom, idx, ds[idx], sidx))
    method = resolve_rho_dt_method(model.rho_dt, [g.geometry for g in groups], _eta_interval(model, wl))
    return FitProblem(
        param, tuple(measurements), wl, np.stack(ys), np.stack(ws), weighted, ds, tuple(groups), tuple(labels),
        method,
    )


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


# --- the start ----------------------------------------------------------------------------------------------


def _logit(p):
    return jnp.log(p) - jnp.log1p(-p)


def _start_theta_traced(problem: FitProblem, fit: FitOptions, y):
    """The data-driven start (traced, inside the solve's jit): with eta and m_ref from the options, beta = 0 and
    k = 1 (gamma = 0), the measured level minus the specular part, divided by the boundary transmittances and
    the grain law's darkening, estimates the diffuse reflectance; per wavelength :func:`albedo_from_total` turns
    its mean over the series into alpha'. sigma_s' starts at 1/d_ref (or ``fit.start_sigma_s_per_mm``).
    Clamping here only places the start inside the domain; the fit itself is unclamped."""
    from naraehon_fit.physics.reflectance import reflectance_components
    from naraehon_fit.physics import albedo_from_total, dipole_total

    param = problem.param
    m = param.model
    dt = y.dtype
    eta0 = m.fixed.get("eta", m.fixed.get("eta_A", fit.start_eta))
    eta0 = float(np.clip(eta0, m.eta_bounds.lo + 1e-3, m.eta_bounds.hi - 1e-3))
    m0 = float(np.clip(m.fixed.get("m_ref", fit.start_m_ref), m.m_ref_bounds.lo * 1.001, m.m_ref_bounds.hi * 0.999))
    beta0 = float(m.fixed.get("beta", 0.0))
    tiny = 1e-9
    rows = [None] * len(problem.measurements)
    for g in problem.groups:
        d = jnp.asarray(g.d_um, dt)[:, None]
        rough = m0 * (d / param.d_ref_um) ** beta0
        wide = dataclasses.replace(g.geometry, spot_radius_mm=None)
        spec, sub = reflectance_components(
            wide, tiny, 1.0, eta0, rough, m.beckmann_normalization, rho_dt_method=problem.rho_dt_method
        )
        trans = sub / dipole_total(tiny, 1.0, eta0)
        est = (y[jnp.asarray(g.index)] - spec) / trans
        for row, j in enumerate(g.index):
            rows[j] = est[row]
    est = jnp.stack(rows)  # (n_meas, n_wl): diffuse level of each grain
    x = np.log(param.d_ref_um / problem.d_um)  # log(d_ref/d) per measurement
    xc = x - x.mean()
    sxx = float(xc @ xc)
    eta_j = jnp.asarray(eta0, dt)
    law = m.grain_law
    exponent = None
    if law == "scattering":
        # sigma_s'(d) = sigma_s'_ref (d_ref/d)^gamma at fixed sigma_a: the odds alpha'/(1 - alpha') of each grain
        # are the reference odds times (d_ref/d)^gamma, a straight line in log(d_ref/d): pooled slope = gamma.
        alb = albedo_from_total(jnp.clip(est, 1e-4, 0.95), eta_j)
        logit_j = _logit(jnp.clip(alb, 1e-9, 1 - 1e-9))
        if "gamma" in m.fixed or sxx == 0.0:
            exponent = jnp.asarray(m.fixed.get("gamma", 0.0), dt)
        else:
            exponent = jnp.mean(jnp.asarray(xc, dt) @ (logit_j - jnp.mean(logit_j, axis=0))) / sxx
            gb = m.gamma_bounds
            exponent = jnp.clip(exponent, gb.lo + 0.01 * (gb.hi - gb.lo), gb.hi - 0.01 * (gb.hi - gb.lo))
        a = jnp.mean(logit_j - exponent * jnp.asarray(x, dt)[:, None], axis=0)
    else:
        # R_d (d_ref/d)^k: the log diffuse level is a straight line in log(d_ref/d) with slope k.
        if law == "paper":
            k0 = jnp.asarray(1.0, dt)
        elif "k" in m.fixed or sxx == 0.0:
            k0 = jnp.asarray(m.fixed.get("k", 1.0), dt)
        else:
            logd = jnp.log(jnp.clip(est, 1e-6, None))
            k0 = jnp.mean(jnp.asarray(xc, dt) @ (logd - jnp.mean(logd, axis=0))) / sxx
            kb = m.k_bounds
            k0 = jnp.clip(k0, kb.lo + 0.01 * (kb.hi - kb.lo), kb.hi - 0.01 * (kb.hi - kb.lo))
        exponent = k0
        level = jnp.mean(est * jnp.exp(-k0 * jnp.asarray(x, dt))[:, None], axis=0)
        alb = albedo_from_total(jnp.clip(level, 1e-4, 0.95), eta_j)
        a = _logit(jnp.clip(alb, 1e-9, 1 - 1e-9))
    sb = m.sigma_s_bounds_per_mm
    st = fit.start_sigma_s_per_mm or 1.0 / (param.d_ref_um * 1e-3)
    st = float(np.clip(st, sb.lo * 1.01, sb.hi / 1.01))
    t = float(_log_unbounded(st, sb.lo, sb.hi)) * jnp.ones_like(a)
    if param.basis is not None:
        a = jnp.asarray(np.linalg.pinv(param.basis), dt) @ a
    if param.basis_s is not None:
        t = jnp.asarray(np.linalg.pinv(param.basis_s), dt) @ t
    scalars = {"eta": eta0, "eta_A": eta0, "eta_B": 0.01, "m_ref": m0, "beta": beta0, "k": 1.0, "gamma": 0.0}
    np_theta = param.theta_from_physical(
        np.full(param.wavelength_nm.shape, 0.5), st, scalars, np.ones(param.n_scales)
    )
    theta = jnp.asarray(np_theta, dt)
    theta = theta.at[param.slices["logit_albedo"]].set(a)
    theta = theta.at[param.slices["log_sigma_s"]].set(t)
    for name in ("k", "gamma"):
        if name in param.slices:
            bb = getattr(m, f"{name}_bounds")
            theta = theta.at[param.slices[name]].set(_logit((exponent - bb.lo) / (bb.hi - bb.lo)))
    return theta


def _start_offsets(problem: FitProblem, n: int, seed: int) -> np.ndarray:
    """Deterministic perturbations of the start for multi-start (the first is zero): the length scale sigma_s'
    over +-2 in its unconstrained coordinate, the scalars by O(1) in theirs."""
    rng = np.random.default_rng(seed)
    out = np.zeros((n, problem.param.size))
    sl = problem.param.slices
    scalar_idx = [i for i, nm in enumerate(problem.param.names) if "[" not in nm and not nm.startswith("scale")]
    for i in range(1, n):
        out[i, sl["log_sigma_s"]] = rng.uniform(-2.0, 2.0)
        out[i, scalar_idx] = rng.normal(0.0, 0.7, len(scalar_idx))
    return out


# --- the solve ----------------------------------------------------------------------------------------------


SOLVER_NAMES = {"lm": "LevenbergMarquardt", "dogleg": "Dogleg"}


def _solver_keys(fit: FitOptions) -> tuple[str, ...]:
    return ("lm", "dogleg") if fit.solver == "both" else (fit.solver,)


def _solver(key: str, fit: FitOptions):
    import lineax as lx
    import optimistix as optx

    if key == "lm":
        return optx.LevenbergMarquardt(rtol=fit.rtol, atol=fit.atol)
    # The undamped dogleg sub-problem is rank-deficient where the data do not fix a direction: SVD handles it.
    return optx.Dogleg(rtol=fit.rtol, atol=fit.atol, linear_solver=lx.SVD())


def _residual_function(problem: FitProblem):
    """The residuals as a function with an explicit Jacobian in its JVP rule.

    optimistix linearises the residual function at several places of its loop; with this rule each
    linearisation is the forward-mode Jacobian (``jax.jacfwd``, computed once) times the tangent, which keeps both
    the compiled program and the per-step cost to one Jacobian."""

    def plain(theta, y, w):
        return problem.residuals(theta, y, w)

    @jax.custom_jvp
    def residuals(theta, y, w):
        return plain(theta, y, w)

    param = problem.param
    n_wl = problem.wavelength_nm.size
    sa, st = param.slices["logit_albedo"], param.slices["log_sigma_s"]
    assert sa.start == 0 and st.start == sa.stop, "theta layout: spectral blocks first"
    rest = np.arange(st.stop, param.size)

    def jacobian(theta, y, w):
        """The Jacobian with its structure used: the spectrum at lambda depends on the spectral values at lambda
        only, so their block is diagonal per wavelength (one JVP each for alpha' and sigma_s'), and only the few
        scalar parameters get a dense column (jax.jacfwd)."""
        spec = param.spectral_values(theta)
        wflat = jnp.reshape(w, (-1, n_wl))

        def pred_spec(a_wl, t_wl):
            return problem.predict_all(theta, (a_wl, t_wl)) * wflat

        ones = jnp.ones_like(spec[0])
        zeros = jnp.zeros_like(spec[0])
        _, da = jax.jvp(pred_spec, spec, (ones, zeros))
        _, dt = jax.jvp(pred_spec, spec, (zeros, ones))
        eye = jnp.eye(n_wl, dtype=theta.dtype)
        ja = (da[:, :, None] * eye[None]).reshape(-1, n_wl)
        jt = (dt[:, :, None] * eye[None]).reshape(-1, n_wl)
        if param.basis is not None:
            ja = ja @ jnp.asarray(param.basis, theta.dtype)
        if param.basis_s is not None:
            jt = jt @ jnp.asarray(param.basis_s, theta.dtype)
        cols = [ja, jt]  # theta is laid out [logit_albedo, log_sigma_s, scalars..., scales...]
        if rest.size:
            def pred_rest(u):
                th = theta.at[jnp.asarray(rest)].set(u)
                return (problem.predict_all(th, spec) * wflat).ravel()

            cols.append(jax.jacfwd(pred_rest)(theta[jnp.asarray(rest)]))
        return jnp.concatenate(cols, axis=1)

    @residuals.defjvp
    def _jvp(primals, tangents):
        theta, y, w = primals
        d_theta, d_y, d_w = tangents
        jac = jacobian(theta, y, w)
        r = plain(theta, y, w)
        pred_minus_y = r / jnp.ravel(w)
        return r, jac @ d_theta - jnp.ravel(d_y * w) + pred_minus_y * jnp.ravel(d_w)

    return residuals, plain, jacobian


def _gauss_newton_decrease(jac, r, rcond, max_step=1.0):
    """The cost decrease that a Gauss--Newton step from here predicts, each of its components along the right
    singular vectors v_k of the Jacobian limited to ``max_step`` (in the unconstrained parameters theta).

    With J = U S V^T and g = U^T r, the linear model's cost along v_k is 1/2 (g_k + s_k t)^2: the unlimited step
    t = -g_k / s_k gains g_k^2 / 2 (the whole Gauss--Newton decrease is 1/2 |P r|^2, P the projector onto the
    Jacobian's range), a step limited to |t| <= T gains |g_k| s_k T - s_k^2 T^2 / 2. The limit keeps a direction
    the data hardly determine (s_k tiny, where the linear model would ask for a step of tens of units, i.e. many
    e-folds of a bounded parameter's odds or scale) from counting with a gain that no nearby point offers.
    Directions with s_k <= rcond * s_max are left out. Zero at a stationary point of the cost."""
    u, sv, _ = jnp.linalg.svd(jac, full_matrices=False)
    keep = sv > rcond * sv[0]
    g = jnp.abs(u.T @ r)
    s_safe = jnp.where(keep, sv, 1.0)
    within = g <= s_safe * max_step
    gain = jnp.where(within, 0.5 * g * g, g * s_safe * max_step - 0.5 * (s_safe * max_step) ** 2)
    return jnp.sum(jnp.where(keep, gain, 0.0))


def _residual_variance(costs, problem: FitProblem):
    """The variance unit of the stationarity test: 1 for std-weighted residuals (the cost is chi^2 / 2), else
    the residual variance 2 cost / (n - p) of each run."""
    if problem.weighted:
        return jnp.ones_like(costs)
    return 2.0 * costs / max(problem.n_data - problem.param.size, 1)




def _program_parts(problem: FitProblem, fit: FitOptions) -> list[bytes | str]:
    """Everything the solve program of :func:`_make_solve` closes over (its key in the program cache): the
    options, the parametrisation (grid, bases, names), the grain sizes and geometries, the rho_dt method. The
    data and weights are arguments of the program, not part of it."""
    param = problem.param
    parts: list[bytes | str] = [
        "fit-solve-v1", fit.model_dump_json(), param.model.model_dump_json(), repr(param.d_ref_um),
        repr(param.n_scales), repr(param.names), repr(sorted((k, v.start, v.stop) for k, v in param.slices.items())),
        np.ascontiguousarray(param.wavelength_nm).tobytes(), np.ascontiguousarray(problem.d_um).tobytes(),
        problem.rho_dt_method, repr(problem.weighted), repr(len(problem.measurements)),
    ]
    for b in (param.basis, param.basis_s):
        parts.append(b"none" if b is None else np.ascontiguousarray(b).tobytes() + repr(b.shape).encode())
    for g in problem.groups:
        parts += [repr(g.geometry), np.ascontiguousarray(g.index).tobytes(), np.ascontiguousarray(g.d_um).tobytes(),
                  np.ascontiguousarray(g.scale_index).tobytes()]
    return parts


def _make_solve(problem: FitProblem, fit: FitOptions) -> Callable:
    """One jitted program: (y, weight, start offsets) -> per start: theta, result code, steps, cost; for the best
    start: the residuals, the Jacobian and the physical quantities with their Jacobian."""
    import optimistix as optx

    solvers = [_solver(k, fit) for k in _solver_keys(fit)]
    residuals, plain, _ = _residual_function(problem)
    # A jit inside the program: optimistix traces the residuals (and their JVPs, batched for the Jacobian) many
    # times over for each solver; through a jitted function every retrace after the first reuses its jaxpr
    # (trace + lower of the solve 5.2 -> 1.8 s, the compiled program the same; BENCHMARKS.md "fit").
    residuals = jax.jit(residuals)

    def fn(theta, args):
        return residuals(theta, *args)

    def one_with(solver, theta0, y, w):
        sol = optx.least_squares(
            fn, solver, theta0, args=(y, w), options={"jac": "fwd"}, max_steps=fit.max_steps, throw=False
        )
        info = sol.state.f_info
        r = info.residual
        return sol.value, sol.result._value, sol.stats["num_steps"], 0.5 * jnp.sum(r * r), r, info.jac.as_matrix()

    def flat_q(theta):
        # The pytree order (sorted keys), the same as jax.eval_shape's dict in fit_pigment.
        return jnp.concatenate([jnp.ravel(v) for v in jax.tree_util.tree_leaves(problem.param.quantities(theta))])

    # XLA's default options: LLVM level 0 was measured (cold solve 13.4 -> 12.1 s, warm 1.4 -> 2.1 s; BENCHMARKS.md)
    @jax.jit
    def solve(y, w, offsets):
        theta0 = _start_theta_traced(problem, fit, y)
        starts = theta0[None, :] + offsets
        per_solver = []
        for solver in solvers:  # every solver from every start: (solver, start) flattened, solver-major
            one = functools.partial(one_with, solver)
            if offsets.shape[0] == 1:
                per_solver.append(tuple(o[None] for o in one(starts[0], y, w)))
            else:
                per_solver.append(jax.vmap(one, in_axes=(0, None, None))(starts, y, w))
        thetas, codes, steps, costs, rs, jacs = (
            jnp.concatenate([ps[i] for ps in per_solver], axis=0) for i in range(6)
        )
        decrease = jax.vmap(functools.partial(_gauss_newton_decrease, rcond=fit.rcond))(jacs, rs)
        ok = codes == optx.RESULTS.successful._value
        stationary = (
            (codes == optx.RESULTS.nonlinear_max_steps_reached._value)
            & (decrease <= fit.stationary_tol * _residual_variance(costs, problem))
            & (fit.stationary_tol > 0)
        )
        usable = ok | stationary
        best = jnp.argmin(jnp.where(usable, costs, jnp.inf))
        best = jnp.where(jnp.any(usable), best, jnp.argmin(costs))
        theta = thetas[best]
        r = rs[best]
        pred = y + jnp.reshape(r, y.shape) / w
        return dict(
            theta0=theta0, thetas=thetas, codes=codes, steps=steps, costs=costs, best=best, r=r, jac=jacs[best],
            decrease=decrease, stationary=stationary, succeeded=ok,
            q=flat_q(theta), jq=jax.jacfwd(flat_q)(theta), pred=pred,
        )

    return solve


def _status_message(code: int) -> str:
    import optimistix as optx

    try:
        msg = optx.RESULTS._index_to_message[int(code)]
    except Exception:  # pragma: no cover - depends on optimistix internals
        msg = f"result code {int(code)}"
    return (msg.split("\n")[0] if msg else "successful")


# --- the result ---------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class Quantity:
    """A physical quantity with its 1 sigma: ``sigma`` is NaN where the data do not determine it (a singular
    direction of the Jacobian, or a value pushed against its bound), ``determined`` says which; ``at_bound``
    is -1 / +1 where the value sits at its lower / upper bound (1 for sigma_a and sigma_t where sigma_s' does), 0
    elsewhere."""

    name: str
    value: np.ndarray
    sigma: np.ndarray
    determined: np.ndarray
    unit: str
    fixed: bool = False
    at_bound: np.ndarray | None = None

    def to_json(self) -> dict:
        def lst(a, f=float):
            a = np.asarray(a)
            if a.ndim == 0:
                v = a.item()
                return None if (isinstance(v, float) and not math.isfinite(v)) else f(v)
            return [None if (isinstance(v, float) and not math.isfinite(v)) else f(v) for v in a.tolist()]

        return {
            "value": lst(self.value),
            "sigma": lst(self.sigma),
            "determined": lst(self.determined, bool),
            "at_bound": None if self.at_bound is None else lst(self.at_bound, int),
            "unit": self.unit,
            "fixed": self.fixed,
            "description": DESCRIPTIONS.get(self.name, ""),
        }


@dataclasses.dataclass(frozen=True, eq=False)
class FitResult:
    """A converged fit (a non-converged one raises :class:`FitFailed`).

    Attributes:
        problem: the prepared problem (data, parametrisation, residuals).
        params: the fitted PigmentParameters (at d_ref).
        scales: the instrument scales (empty if none).
        theta: the unconstrained solution; cov_theta its covariance (pseudo-inverse; NaN-free).
        quantities: name -> Quantity, physical units with 1 sigma.
        model_spectra: (n_meas, n_wl) fitted spectra on the fit grid.
        cost: 1/2 sum of squared (weighted) residuals; chi2 = 2 cost.
        bic: Bayesian information criterion.
        singular_values: of the (weighted) Jacobian; n_singular how many fall below rcond.
        null_directions: (n_theta, n_singular) the singular directions in theta.
        solver: steps, status, starts.
        timings: seconds per stage.
    """

    problem: FitProblem
    params: PigmentParameters
    scales: np.ndarray
    theta: np.ndarray
    cov_theta: np.ndarray
    quantities: dict[str, Quantity]
    model_spectra: np.ndarray
    cost: float
    bic: float
    residual_scale: float
    singular_values: np.ndarray
    null_directions: np.ndarray
    solver: dict[str, Any]
    timings: dict[str, float]

    theta_start: np.ndarray | None = None
    converged: bool = True

    @property
    def wavelength_nm(self) -> np.ndarray:
        return self.problem.wavelength_nm

    @property
    def grain_law(self) -> str:
        return self.problem.param.model.grain_law

    @property
    def n_params(self) -> int:
        return self.problem.param.size

    def undetermined(self) -> list[str]:
        """Names (with wavelength where spectral) of quantities the data do not determine."""
        out = []
        for q in self.quantities.values():
            det = np.atleast_1d(q.determined)
            if det.size == 1:
                if not det[0]:
                    out.append(q.name)
            elif not det.all():
                n_bad = int((~det).sum())
                out.append(f"{q.name} ({n_bad}/{det.size} wavelengths)")
        return out

    def at_bounds(self) -> list[str]:
        """Names (with the count of wavelengths where spectral) of quantities pushed against a bound."""
        out = []
        for q in self.quantities.values():
            if q.at_bound is None or q.fixed:
                continue
            hit = np.atleast_1d(q.at_bound) != 0
            if hit.any():
                out.append(q.name if hit.size == 1 else f"{q.name} ({int(hit.sum())}/{hit.size} wavelengths)")
        return out

    def poorly_determined(self) -> list[str]:
        out = []
        for q in self.quantities.values():
            if q.fixed:
                continue
            v = np.atleast_1d(q.value)
            s = np.atleast_1d(q.sigma)
            det = np.atleast_1d(q.determined)
            with np.errstate(invalid="ignore", divide="ignore"):
                poor = det & (s > POOR_REL_SIGMA * np.abs(v))
            if poor.any():
                out.append(q.name if v.size == 1 else f"{q.name} ({int(poor.sum())}/{v.size} wavelengths)")
        return out

    def predict(
        self,
        grain_size_um: float,
        geometry: Geometry | None = None,
        wavelength_nm: np.ndarray | None = None,
    ) -> np.ndarray:
        """Spectrum of a grain size (µm), measured or not, with the fitted parameters (see :class:`FittedModel`)."""
        return self.fitted_model().predict(grain_size_um, geometry, wavelength_nm)

    def fitted_model(self) -> FittedModel:
        from naraehon_fit.fit.predict import FittedModel

        p = self.params
        return FittedModel(
            wavelength_nm=self.wavelength_nm,
            sigma_a=np.asarray(p.sigma_a),
            sigma_s_prime=np.asarray(p.sigma_s_prime),
            eta=np.asarray(p.eta),
            eta_cauchy=(
                None
                if self.problem.param.model.eta_model == "scalar"
                else (float(self.quantities["eta_A"].value), float(self.quantities["eta_B"].value))
            ),
            m_ref=float(p.m_ref),
            beta=float(p.beta),
            k=float(p.k),
            gamma=float(p.gamma),
            d_ref_um=p.d_ref_um,
            grain_law=self.grain_law,
            normalization=self.problem.param.model.beckmann_normalization,
            geometry=self.problem.measurements[0].geometry,
        )


def _summarise(problem: FitProblem, theta, r, jac, qflat, jq, fit: FitOptions):
    """Covariance by SVD pseudo-inverse; propagation to the physical quantities; flags."""
    n, p = jac.shape
    u, s, vt = np.linalg.svd(jac, full_matrices=False)
    smax = s[0] if s.size else 0.0
    keep = s > fit.rcond * smax
    rank = int(keep.sum())
    rss = float(r @ r)
    if problem.weighted:
        s2 = 1.0
    else:
        dof = max(n - rank, 1)
        s2 = rss / dof
    v = vt.T
    vk = v[:, keep]
    cov = s2 * (vk / (s[keep] ** 2)) @ vk.T
    vnull = v[:, ~keep]
    var_q = np.einsum("ij,jk,ik->i", jq, cov, jq)
    norm_g = np.linalg.norm(jq, axis=1)
    load = np.linalg.norm(jq @ vnull, axis=1) if vnull.size else np.zeros(jq.shape[0])
    with np.errstate(invalid="ignore", divide="ignore"):
        rel_load = np.where(norm_g > 0, load / norm_g, 0.0)
    determined = rel_load < NULL_LOADING_TOL
    sigma_q = np.where(determined, np.sqrt(np.maximum(var_q, 0.0)), np.nan)
    return cov, s, vnull, rank, s2, sigma_q, determined


def fit_pigment(
    measurements: Sequence[Measurement],
    model: ModelOptions | None = None,
    fit: FitOptions | None = None,
    *,
    progress: Callable[[str], None] | None = None,
) -> FitResult:
    """Fit one shared parameter set to a pigment's grain series.

    Args:
        measurements: the series (any geometries; grain sizes from ``grain_size_um`` or Table 1).
        model: the model options (grain law, basis, eta model, d_ref, fixed parameters, nuisance scales).
        fit: the fit options (grid, solver, tolerances, starts, weighting).
        progress: optional callback receiving a short message per stage.

    Returns:
        A converged :class:`FitResult`.

    Raises:
        InputError: bad input (missing sizes, fit range beyond the data, ...).
        FitFailed: the solver did not converge from any start.
    """
    model = model or ModelOptions()
    fit = fit or FitOptions()
    say = progress or (lambda msg: None)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    problem = prepare(measurements, model, fit)
    offsets = _start_offsets(problem, fit.multistart, fit.seed)
    dtype = jnp.result_type(float)
    timings["prepare_s"] = time.perf_counter() - t0
    n_starts = offsets.shape[0]
    keys = _solver_keys(fit)
    runs = [(k, i) for k in keys for i in range(n_starts)]  # the order of the solve's flattened outputs
    say(f"solving {problem.param.size} parameters on {problem.n_data} data points ({fit.solver}, "
        f"{n_starts} start{'s' if n_starts > 1 else ''})")
    t1 = time.perf_counter()
    args = (jnp.asarray(problem.y, dtype), jnp.asarray(problem.weight, dtype), jnp.asarray(offsets, dtype))
    cache_info: dict[str, str] = {}
    out = call_cached(lambda: _make_solve(problem, fit), _program_parts(problem, fit), *args, stats=cache_info)
    out = {k: np.asarray(v) for k, v in jax.block_until_ready(out).items()}
    timings["solve_s"] = time.perf_counter() - t1
    best = int(out["best"])
    codes, steps, costs, thetas = out["codes"], out["steps"], out["costs"], out["thetas"]
    succeeded, stationary, decrease = out["succeeded"], out["stationary"], out["decrease"]

    def status(i: int) -> str:
        if succeeded[i]:
            return "successful"
        if stationary[i]:
            return (f"stationary: max_steps reached, but a Gauss-Newton step (at most one unit per direction) "
                    f"would lower the cost by only {float(decrease[i]):.3g} (fit.stationary_tol = "
                    f"{fit.stationary_tol:g} residual variances)")
        return _status_message(int(codes[i]))

    solver_stats = {
        "solver": SOLVER_NAMES[runs[best][0]],
        "solvers_run": [SOLVER_NAMES[k] for k in keys],
        "jacobian": "forward-mode (jax.jacfwd)",
        "rho_dt": problem.rho_dt_method,
        "rtol": fit.rtol,
        "atol": fit.atol,
        "max_steps": fit.max_steps,
        "stationary_tol": fit.stationary_tol,
        "program_cache": cache_info["program_cache"],
        "starts": n_starts,
        "best_start": runs[best][1],
        "steps": int(steps[best]),
        "status": status(best),
        "stationary": bool(stationary[best]),
        "predicted_decrease": float(decrease[best]),
        "per_start": [
            {"solver": SOLVER_NAMES[k], "start": i, "steps": int(steps[j]), "cost": float(costs[j]),
             "predicted_decrease": float(decrease[j]), "status": status(j)}
            for j, (k, i) in enumerate(runs)
        ],
    }
    usable = bool(succeeded[best]) or bool(stationary[best])
    if not usable or not np.all(np.isfinite(thetas[best])) or not math.isfinite(float(costs[best])):
        raise FitFailed(
            f"{' and '.join(solver_stats['solvers_run'])} did not converge from any of {n_starts} start(s): "
            f"{solver_stats['status']} after {int(steps[best])} steps (max_steps={fit.max_steps}; a further "
            f"Gauss-Newton step would lower the cost by {float(decrease[best]):.3g}, above fit.stationary_tol)",
            status=solver_stats["status"],
            steps=int(steps[best]),
        )
    t2 = time.perf_counter()
    theta = thetas[best]
    cov, sv, vnull, rank, s2, sigma_q, determined = _summarise(
        problem, theta, out["r"], out["jac"], out["q"], out["jq"], fit
    )
    param = problem.param
    shapes = jax.eval_shape(param.quantities, jax.ShapeDtypeStruct(theta.shape, theta.dtype))
    bounds_hit = param.at_bound(theta)
    quantities: dict[str, Quantity] = {}
    pos = 0
    for name, sds in shapes.items():
        size = int(np.prod(sds.shape))
        sl = slice(pos, pos + size)
        pos += size
        hit = bounds_hit.get(name)
        det = determined[sl].reshape(sds.shape)
        sig = sigma_q[sl].reshape(sds.shape)
        if hit is not None:
            hit = np.broadcast_to(hit, sds.shape).copy()
            det = det & (hit == 0)
            sig = np.where(det, sig, np.nan)
        quantities[name] = Quantity(
            name, out["q"][sl].reshape(sds.shape), sig, det, UNITS.get(name, "1"), at_bound=hit
        )
    for name, value in param.fixed_quantities().items():
        if name not in quantities:
            quantities[name] = Quantity(
                name, np.asarray(value), np.asarray(0.0), np.asarray(True), UNITS.get(name, "1"), fixed=True
            )
        else:
            q = quantities[name]
            quantities[name] = dataclasses.replace(q, sigma=np.zeros_like(q.sigma), fixed=True)
    gamma = quantities["gamma"].value if "gamma" in quantities else np.asarray(0.0)
    params = PigmentParameters(
        sigma_a=quantities["sigma_a"].value,
        sigma_s_prime=quantities["sigma_s_prime"].value,
        eta=quantities["eta"].value,
        m_ref=quantities["m_ref"].value,
        beta=quantities["beta"].value,
        k=quantities["k"].value if "k" in quantities else np.asarray(1.0),
        gamma=gamma,
        d_ref_um=param.d_ref_um,
    )
    scales = quantities["scale"].value if "scale" in quantities else np.ones(0)
    cost = float(costs[best])
    n = problem.n_data
    if problem.weighted:
        bic = 2.0 * cost + param.size * math.log(n)
    else:
        bic = n * math.log(max(2.0 * cost, 1e-300) / n) + param.size * math.log(n)
    timings["covariance_s"] = time.perf_counter() - t2
    solver_stats["rank"] = rank
    solver_stats["rcond"] = fit.rcond
    solver_stats["n_parameters"] = param.size
    solver_stats["n_data"] = n
    return FitResult(
        problem=problem,
        params=params,
        scales=np.atleast_1d(scales),
        theta=theta,
        cov_theta=cov,
        quantities=quantities,
        model_spectra=out["pred"],
        cost=cost,
        bic=float(bic),
        residual_scale=math.sqrt(s2),
        singular_values=sv,
        null_directions=vnull,
        solver=solver_stats,
        timings=timings,
        theta_start=out["theta0"],
    )


def compare_laws(
    measurements: Sequence[Measurement],
    model: ModelOptions | None = None,
    fit: FitOptions | None = None,
    *,
    laws: Sequence[str] = ("paper", "power", "scattering"),
    progress: Callable[[str], None] | None = None,
) -> list[tuple[str, FitResult | FitFailed]]:
    """Fit every grain law to the same data; returns (law, result or the failure), best (lowest BIC) first."""
    model = model or ModelOptions()
    out: list[tuple[str, FitResult | FitFailed]] = []
    for law in laws:
        opts = model.model_copy(update={"grain_law": law})
        if law == "paper" and "k" in opts.fixed:
            opts = opts.model_copy(update={"fixed": {a: b for a, b in opts.fixed.items() if a != "k"}})
        try:
            out.append((law, fit_pigment(measurements, opts, fit, progress=progress)))
        except FitFailed as e:
            out.append((law, e))
    return sorted(out, key=lambda lr: lr[1].bic if isinstance(lr[1], FitResult) else math.inf)
