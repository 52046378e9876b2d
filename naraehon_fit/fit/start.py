"""The data-driven start of the fit, and the deterministic perturbations of multi-start.

With eta and m_ref from the options, beta = 0 and the grain law's exponent neutral, the measured level minus the
specular part, divided by the boundary transmittances, estimates each grain's diffuse reflectance (Eq. 2). The
grain law's exponent is the pooled slope of that signal against log(d_ref/d): of the log diffuse level for a law
acting on the darkening, of the albedo's log-odds for a law acting on scattering. Per wavelength
:func:`naraehon_fit.physics.dipole.albedo_from_total` turns the level at d_ref into alpha'. sigma_s' starts at
1/d_ref (the grain size as mean free path) or ``fit.start_sigma_s_per_mm``. Clamping here only places the
start inside the domain; the fit itself is unclamped.
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from naraehon_fit.fit.options import Bounds, FitOptions, ModelOptions
from naraehon_fit.fit.parametrisation import NEUTRAL_EXPONENTS
from naraehon_fit.fit.problem import FitProblem
from naraehon_fit.fit.transforms import log_unbounded, logit
from naraehon_fit.physics.dipole import albedo_from_total, dipole_total
from naraehon_fit.physics.grains import GrainLaw
from naraehon_fit.physics.reflectance import reflectance_components

__all__ = ["spectral_start", "start_offsets", "start_theta"]


def _start_scalars(m: ModelOptions, fit: FitOptions) -> tuple[float, float, float]:
    """(eta, m_ref, beta) of the start: the fixed values, else the options' starts (inside their bounds)."""
    eta0 = m.fixed.get("eta", m.fixed.get("eta_A", fit.start_eta))
    eta0 = float(np.clip(eta0, m.eta_bounds.lo + 1e-3, m.eta_bounds.hi - 1e-3))
    m0 = float(np.clip(m.fixed.get("m_ref", fit.start_m_ref), m.m_ref_bounds.lo * 1.001, m.m_ref_bounds.hi * 0.999))
    beta0 = float(m.fixed.get("beta", 0.0))
    return eta0, m0, beta0


def _start_sigma_s(problem: FitProblem, fit: FitOptions) -> float:
    """The start's sigma_s' (mm^-1): ``fit.start_sigma_s_per_mm`` or 1/d_ref, 1 % inside its bounds."""
    sb = problem.param.model.sigma_s_bounds_per_mm
    st = fit.start_sigma_s_per_mm or 1.0 / (problem.param.d_ref_um * 1e-3)
    return float(np.clip(st, sb.lo * 1.01, sb.hi / 1.01))


def _diffuse_levels(problem: FitProblem, y, eta0, m0, beta0) -> Float[Array, "n_meas n_wl"]:
    """Each grain's diffuse level: (data - specular part) / boundary transmittances, under wide illumination."""
    param = problem.param
    m = param.model
    tiny = 1e-9
    rows: dict[int, Array] = {}
    for g in problem.groups:
        d = jnp.asarray(g.d_um, y.dtype)[:, None]
        rough = m0 * (d / param.d_ref_um) ** beta0
        wide = dataclasses.replace(g.geometry, spot_radius_mm=None)
        spec, sub = reflectance_components(
            wide, tiny, 1.0, eta0, rough, m.beckmann_normalization, rho_dt_method=problem.rho_dt_method
        )
        trans = sub / dipole_total(tiny, 1.0, eta0)
        est = (y[jnp.asarray(g.index)] - spec) / trans
        for row, j in enumerate(g.index):
            rows[int(j)] = est[row]
    return jnp.stack([rows[j] for j in range(len(problem.measurements))])


def _exponent(law: GrainLaw, m: ModelOptions, signal, xc: np.ndarray, sxx: float, dt):
    """The law's exponent at the start: fixed (by the law or the options), neutral where the sizes do not vary,
    else the pooled slope of ``signal`` (n_meas, n_wl) against the centred log(d_ref/d) ``xc``, kept 1 % of its
    interval inside its bounds."""
    name = law.exponent
    if name is None:
        return jnp.asarray(law.fixed.get("k", NEUTRAL_EXPONENTS["k"]), dt)
    if name in m.fixed or sxx == 0.0:
        return jnp.asarray(m.fixed.get(name, NEUTRAL_EXPONENTS[name]), dt)
    slope = jnp.mean(jnp.asarray(xc, dt) @ (signal - jnp.mean(signal, axis=0))) / sxx
    b: Bounds = getattr(m, f"{name}_bounds")
    return jnp.clip(slope, b.lo + 0.01 * (b.hi - b.lo), b.hi - 0.01 * (b.hi - b.lo))


def _albedo_logits(law: GrainLaw, m: ModelOptions, est, x: np.ndarray, eta_j, dt):
    """(logit alpha'(lambda) at d_ref, the law's exponent) from the diffuse levels ``est`` of the grains."""
    xc = x - x.mean()
    sxx = float(xc @ xc)
    # A law that inverts its own size relation (e.g. hapke) gives alpha'(d_ref) and its exponent from every grain's
    # albedo (sizes passed relative to d_ref: d/d_ref = exp(-x)); a fixed exponent is passed, not estimated.
    name = law.exponent
    fixed = None if name is None or name not in m.fixed else m.fixed[name]
    alb = albedo_from_total(jnp.clip(est, 1e-4, 0.95), eta_j)
    ref = law.reference_albedo(alb, np.exp(-x), 1.0, eta_j, fixed)
    if ref is not None:
        exponent = ref[1]
        if name is not None and fixed is None:
            b: Bounds = getattr(m, f"{name}_bounds")
            exponent = jnp.clip(exponent, b.lo + 0.01 * (b.hi - b.lo), b.hi - 0.01 * (b.hi - b.lo))
        return logit(jnp.clip(ref[0], 1e-9, 1 - 1e-9)), jnp.asarray(exponent, dt)
    if law.acts_on == "scattering":
        # sigma_s'(d) = sigma_s'_ref (d_ref/d)^gamma at fixed sigma_a: the odds alpha'/(1 - alpha') of each grain
        # are the reference odds times (d_ref/d)^gamma, a straight line in log(d_ref/d): pooled slope = gamma.
        alb = albedo_from_total(jnp.clip(est, 1e-4, 0.95), eta_j)
        logit_j = logit(jnp.clip(alb, 1e-9, 1 - 1e-9))
        exponent = _exponent(law, m, logit_j, xc, sxx, dt)
        return jnp.mean(logit_j - exponent * jnp.asarray(x, dt)[:, None], axis=0), exponent
    # R_d (d_ref/d)^k: the log diffuse level is a straight line in log(d_ref/d) with slope k.
    logd = jnp.log(jnp.clip(est, 1e-6, None)) if law.exponent is not None else None
    exponent = _exponent(law, m, logd, xc, sxx, dt)
    level = jnp.mean(est * jnp.exp(-exponent * jnp.asarray(x, dt))[:, None], axis=0)
    alb = albedo_from_total(jnp.clip(level, 1e-4, 0.95), eta_j)
    return logit(jnp.clip(alb, 1e-9, 1 - 1e-9)), exponent


def spectral_start(
    problem: FitProblem, fit: FitOptions, y: Float[Array, "n_meas n_wl"], eta, m_ref, beta, log_sigma_s_factor=None
) -> tuple[Array, Array, Array]:
    """The spectral blocks of the data-driven start for given scalars (traced: the scalars may be tracers).

    Arguments:
        problem: the prepared problem.
        fit: the fit options (the start's sigma_s').
        y: the data on the fit grid, (n_meas, n_wl).
        eta: the refractive index (the Cauchy A for ``eta_model: cauchy``); m_ref, beta: the roughness law's
            parameters.
        log_sigma_s_factor: the log of a factor on the start's sigma_s' (traced; None: 0), kept 0.5 % of the
            log-interval inside the sigma_s' bounds.

    Returns:
        (logit alpha' coefficients, unconstrained log sigma_s' coefficients, the grain law's exponent read off
        the data), the coefficients in the bases of the parametrisation.
    """
    param = problem.param
    m = param.model
    dt = y.dtype
    est = _diffuse_levels(problem, y, eta, m_ref, beta)
    x = np.log(param.d_ref_um / problem.d_um)  # log(d_ref/d) per measurement
    a, exponent = _albedo_logits(param.law, m, est, x, jnp.asarray(eta, dt), dt)
    sb = m.sigma_s_bounds_per_mm
    st = _start_sigma_s(problem, fit)
    if log_sigma_s_factor is None:
        t = float(log_unbounded(st, sb.lo, sb.hi)) * jnp.ones_like(a)
    else:
        span = math.log(sb.hi / sb.lo)
        p = (math.log(st / sb.lo) + jnp.asarray(log_sigma_s_factor, dt)) / span
        t = logit(jnp.clip(p, 0.005, 0.995)) * jnp.ones_like(a)
    if param.basis is not None:
        a = jnp.asarray(np.linalg.pinv(param.basis), dt) @ a
    if param.basis_s is not None:
        t = jnp.asarray(np.linalg.pinv(param.basis_s), dt) @ t
    return a, t, exponent


def start_theta(problem: FitProblem, fit: FitOptions, y: Float[Array, "n_meas n_wl"]) -> Float[Array, " n"]:
    """The data-driven start (traced, inside the solve's jit; see the module docstring).

    Arguments:
        problem: the prepared problem.
        fit: the fit options (the start's eta, m_ref and sigma_s').
        y: the data on the fit grid (an argument of the program, not the problem's own).

    Returns:
        theta at the start, shape (n,).
    """
    param = problem.param
    m = param.model
    law = param.law
    dt = y.dtype
    eta0, m0, beta0 = _start_scalars(m, fit)
    a, t, exponent = spectral_start(problem, fit, y, eta0, m0, beta0)
    st = _start_sigma_s(problem, fit)
    scalars = {"eta": eta0, "eta_A": eta0, "eta_B": 0.01, "m_ref": m0, "beta": beta0, **NEUTRAL_EXPONENTS}
    np_theta = param.theta_from_physical(np.full(param.wavelength_nm.shape, 0.5), st, scalars, np.ones(param.n_scales))
    theta = jnp.asarray(np_theta, dt)
    theta = theta.at[param.slices["logit_albedo"]].set(a)
    theta = theta.at[param.slices["log_sigma_s"]].set(t)
    if law.exponent is not None and law.exponent in param.slices:
        b = getattr(m, f"{law.exponent}_bounds")
        theta = theta.at[param.slices[law.exponent]].set(logit((exponent - b.lo) / (b.hi - b.lo)))
    return theta


def start_offsets(problem: FitProblem, n: int, seed: int) -> np.ndarray:
    """Deterministic perturbations of the start for multi-start (the first is zero): the length scale sigma_s'
    over +-2 in its unconstrained coordinate, the scalars by O(1) in theirs.

    Arguments:
        problem: the prepared problem; n: the number of starts; seed: the seed of the perturbations.

    Returns:
        The offsets in theta, shape (n, n_theta).
    """
    rng = np.random.default_rng(seed)
    out = np.zeros((n, problem.param.size))
    sl = problem.param.slices
    scalar_idx = [i for i, nm in enumerate(problem.param.names) if "[" not in nm and not nm.startswith("scale")]
    for i in range(1, n):
        out[i, sl["log_sigma_s"]] = rng.uniform(-2.0, 2.0)
        out[i, scalar_idx] = rng.normal(0.0, 0.7, len(scalar_idx))
    return out
