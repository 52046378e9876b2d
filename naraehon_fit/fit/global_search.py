"""The global search of the fit: a space-filling design over the few nonlinear scalars, each point improved by
a short batched solve, the best points starting the full solve.

The fit's parameters split into a few shared scalars (eta or the Cauchy A, B; the roughness law's m_ref and beta;
the grain law's exponent) and the spectral blocks (logit alpha'(lambda), log sigma_s'(lambda)). Given the scalars,
the spectrum at lambda depends on the spectral values at lambda only, and the data fix the spectral blocks well:
the start of the spectral blocks can be read off the data for any scalars. So the search

1. lays a Halton design of ``fit.global_search.points`` points over the free scalars, in their unconstrained
   coordinates, over the physically plausible box :data:`DESIGN_BOX` (intersected with the fit's bounds);
2. at each point starts the spectral blocks from the data (:func:`naraehon_fit.fit.start.spectral_start`, the
   scalars traced) and runs ``fit.global_search.steps`` Levenberg--Marquardt iterations in a fixed loop, the
   first ``profile_steps`` of them with the scalars held (a profile: variable projection solved iteratively),
   the rest with every parameter free; all points in one program (a loop over batches of vmapped points);
3. returns the ``keep`` points of lowest cost, which the solve (:mod:`naraehon_fit.fit.solve`) takes as starts
   of the full least squares, beside the data-driven start.

Which of profile and free short solves finds the global basin more often was measured (BENCHMARKS.md, "global
fit"); the short solves' costs also serve the honesty rule of the fit: a run is reported converged only if no
point the fit tried, in the search or in the full solve, has a lower cost
(:func:`naraehon_fit.fit.pipeline.fit_pigment`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from naraehon_fit.fit.bordered import BorderedLayout, bordered_layout, lstsq
from naraehon_fit.fit.jacobian import residuals_and_jacobian, residuals_and_pieces
from naraehon_fit.fit.options import FitOptions
from naraehon_fit.fit.parametrisation import ETA_B_BOUNDS, scalar_names
from naraehon_fit.fit.problem import FitProblem
from naraehon_fit.fit.start import spectral_start, start_theta
from naraehon_fit.fit.transforms import bounded, log_bounded, log_unbounded, unbounded

__all__ = [
    "DESIGN_BOX",
    "LENGTH_SCALE",
    "design_box",
    "global_starts",
    "halton",
    "length_scale_searched",
    "profile_solver",
    "search_enabled",
]

#: The physically plausible range of each scalar, in its physical unit, that the design covers (m_ref uniform in
#: log). eta: the relative indices of pigment minerals (about 1.4 to 2.3 in the visible, hematite above); m_ref:
#: Beckmann rms slopes of powder surfaces at the reference size; beta: the roughness exponent of the law
#: m = m_ref (d/d_ref)^beta; k, gamma: the grain laws' exponents around their geometric-optics value 1; eta_B:
#: the Cauchy dispersion of minerals (um^2). The fit's bounds stay wider: this box only places the starts.
#: The design's length-scale coordinate (not a parameter of its own): a factor on the start's sigma_s', uniform in
#: log over DESIGN_BOX's (1/30, 30), searched where a measurement has a finite spot (the only geometry whose
#: reflectance depends on the length scale, not on alpha' alone). The recovery battery's noise-free misses were
#: fits that stopped with sigma_s' a factor 3-20 from its truth (BENCHMARKS.md "recovery").
LENGTH_SCALE = "sigma_s_scale"
DESIGN_BOX = {
    "eta": (1.3, 2.4),
    "eta_A": (1.3, 2.3),
    "eta_B": (0.0, 0.03),
    "m_ref": (0.03, 1.0),
    "beta": (-1.5, 1.5),
    "k": (0.0, 2.0),
    "gamma": (0.0, 2.0),
    LENGTH_SCALE: (1.0 / 30.0, 30.0),
}
_PRIMES = (2, 3, 5, 7, 11, 13, 17, 19)
#: design points evaluated together (vmapped) in the loop over the design.
DESIGN_BATCH = 4


def halton(n: int, dim: int, skip: int = 1) -> np.ndarray:
    """The first ``n`` points (after ``skip``) of the Halton sequence in [0, 1)^dim (radical inverses in the
    first ``dim`` primes): a deterministic low-discrepancy design.

    Arguments:
        n: number of points; dim: dimension (<= 8); skip: leading points left out (the first is the origin).

    Returns:
        The points, shape (n, dim).
    """
    if dim > len(_PRIMES):
        raise ValueError(f"halton: dim={dim} exceeds {len(_PRIMES)}")
    out = np.zeros((n, dim))
    for j, base in enumerate(_PRIMES[:dim]):
        for i in range(n):
            k, f, x = i + skip, 1.0, 0.0
            while k > 0:
                f /= base
                x += f * (k % base)
                k //= base
            out[i, j] = x
    return out


def _interval(problem: FitProblem, name: str) -> tuple[float, float, bool]:
    """(lo, hi, uniform in log) of the fit's reparametrisation of the scalar ``name``."""
    m = problem.param.model
    if name in ("eta", "eta_A"):
        return m.eta_bounds.lo, m.eta_bounds.hi, False
    if name == "eta_B":
        return ETA_B_BOUNDS[0], ETA_B_BOUNDS[1], False
    b = getattr(m, f"{name}_bounds")
    return b.lo, b.hi, name == "m_ref"


def length_scale_searched(problem: FitProblem) -> bool:
    """Whether the design searches the length scale (:data:`LENGTH_SCALE`): a measurement with a finite spot."""
    return any(g.geometry.spot_radius_mm is not None for g in problem.groups)


def design_box(problem: FitProblem) -> tuple[list[str], np.ndarray, np.ndarray]:
    """(free scalar names, then :data:`LENGTH_SCALE` where searched; lower and upper corner in their
    unconstrained coordinates) of the design: the :data:`DESIGN_BOX` of each free scalar, kept 1 % of the fit's
    interval inside its bounds; the length scale's coordinate is the log of its factor."""
    m = problem.param.model
    names = [s for s in scalar_names(m) if s not in m.fixed]
    lo, hi = _scalar_box(problem, names)
    if length_scale_searched(problem):
        a, b = DESIGN_BOX[LENGTH_SCALE]
        return [*names, LENGTH_SCALE], np.append(lo, math.log(a)), np.append(hi, math.log(b))
    return names, lo, hi


def _scalar_box(problem: FitProblem, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """The corners of the scalars' design in their unconstrained coordinates."""
    lo_u, hi_u = [], []
    for name in names:
        lo, hi, in_log = _interval(problem, name)
        a, b = DESIGN_BOX[name]
        if in_log:
            margin = 0.01 * math.log(hi / lo)
            a = min(max(a, lo * math.exp(margin)), hi * math.exp(-margin))
            b = max(min(b, hi * math.exp(-margin)), lo * math.exp(margin))
            lo_u.append(float(log_unbounded(a, lo, hi)))
            hi_u.append(float(log_unbounded(b, lo, hi)))
        else:
            margin = 0.01 * (hi - lo)
            a = min(max(a, lo + margin), hi - margin)
            b = max(min(b, hi - margin), lo + margin)
            lo_u.append(float(unbounded(a, lo, hi)))
            hi_u.append(float(unbounded(b, lo, hi)))
    return np.asarray(lo_u), np.asarray(hi_u)


def search_enabled(problem: FitProblem, fit: FitOptions) -> bool:
    """Whether the fit runs the global search: ``fit.global_search.points`` > 0 and a free scalar to search."""
    m = problem.param.model
    return bool(fit.global_search.points) and any(s not in m.fixed for s in scalar_names(m))


def _physical(problem: FitProblem, name: str, u):
    lo, hi, in_log = _interval(problem, name)
    return log_bounded(u, lo, hi) if in_log else bounded(u, lo, hi)


def _scalar_value(problem: FitProblem, values: dict[str, Array], name: str, default: float):
    """The physical value of a scalar at a design point: the design's, else the fixed one, else ``default``."""
    if name in values:
        return values[name]
    fixed: dict[str, float] = {str(k): v for k, v in problem.param.model.fixed.items()}
    return fixed.get(name, default)


def _design_theta(problem: FitProblem, fit: FitOptions, y, template, names: list[str], u) -> Array:
    """theta at one design point ``u`` (unconstrained scalars): the scalars set, the spectral blocks from the data
    given them (:func:`spectral_start`), the instrument scales as in ``template`` (the data-driven start)."""
    param = problem.param
    scalars = [(i, name) for i, name in enumerate(names) if name != LENGTH_SCALE]
    values = {name: _physical(problem, name, u[i]) for i, name in scalars}
    eta = _scalar_value(problem, values, "eta" if param.model.eta_model == "scalar" else "eta_A", fit.start_eta)
    m_ref = _scalar_value(problem, values, "m_ref", fit.start_m_ref)
    beta = _scalar_value(problem, values, "beta", 0.0)
    log_factor = u[names.index(LENGTH_SCALE)] if LENGTH_SCALE in names else None
    a, t, _ = spectral_start(problem, fit, y, eta, m_ref, beta, log_sigma_s_factor=log_factor)
    theta = template.at[param.slices["logit_albedo"]].set(a).at[param.slices["log_sigma_s"]].set(t)
    for i, name in scalars:
        theta = theta.at[param.slices[name]].set(u[i])
    return theta


def _marquardt(h_diag, free, lam, dmax):
    """Marquardt's damping lam * diag(J^T J) (floored by 1e-12 of its largest entry), unit where held."""
    d = h_diag + 1e-12 * dmax + 1e-300
    return jnp.where(free, lam * d, 1.0)


def _dense_step(problem: FitProblem, profile_steps: int) -> tuple[Callable, Callable]:
    """(evaluate, delta) of the short solves with a dense Jacobian (n_data, n): any parametrisation."""
    both = residuals_and_jacobian(problem, dense=True)
    n_spec = problem.param.slices["log_sigma_s"].stop  # the spectral blocks come first in theta

    def delta(lin, i, lam):
        r, jac = lin
        free = (jnp.arange(jac.shape[1]) < n_spec) | (i >= profile_steps)
        jf = jnp.where(free[None, :], jac, 0.0)
        h = jf.T @ jf
        d = jnp.diag(h)
        damp = _marquardt(d, free, lam, jnp.max(d))  # a held parameter: unit diagonal, no gradient
        return -jnp.linalg.solve(h + jnp.diag(damp), jf.T @ r)

    return both, delta


def _bordered_step(problem: FitProblem, layout: BorderedLayout, profile_steps: int) -> tuple[Callable, Callable]:
    """(evaluate, delta) of the short solves through the bordered QR (:func:`~naraehon_fit.fit.bordered.lstsq`):
    the step of :func:`_dense_step` (the damping as rows sqrt(lam diag(J^T J)) under J), at a cost linear in
    wavelengths."""
    both = residuals_and_pieces(problem)
    n_spec = problem.param.slices["log_sigma_s"].stop
    spectral_border = jnp.asarray(np.asarray(layout.border) < n_spec)
    local_index = jnp.asarray(layout.local_index())
    border_index = jnp.asarray(layout.border, dtype=int)

    def delta(lin, i, lam):
        r, loc, bord = lin
        free_b = spectral_border | (i >= profile_steps)
        bord = jnp.where(free_b, bord, 0.0)
        d_a = jnp.sum(loc * loc, axis=0)  # diag(J^T J) of the local columns, (n_wl, k)
        d_c = jnp.sum(bord * bord, axis=(0, 1))
        dmax = jnp.maximum(jnp.max(d_a), jnp.max(d_c, initial=0.0))
        damp = jnp.zeros((layout.size,), r.dtype).at[local_index].set(_marquardt(d_a, True, lam, dmax))
        damp = damp.at[border_index].set(_marquardt(d_c, free_b, lam, dmax))
        return -lstsq(layout, loc, bord, r, jnp.sqrt(damp))

    return both, delta


def profile_solver(problem: FitProblem, steps: int, profile_steps: int = 0, layout: BorderedLayout | None = None):
    """Short Levenberg--Marquardt solves in a fixed loop (static shapes, for vmap over design points): the first
    ``profile_steps`` iterations move the spectral blocks only, the scalars held fixed (the profile, variable
    projection solved iteratively), the remaining ``steps - profile_steps`` move every parameter. Marquardt's
    diagonal scaling; a step is taken only where it lowers the cost, the damping divided by 3 after a taken step
    and multiplied by 5 after a refused one.

    Arguments:
        problem: the prepared problem; steps: the number of iterations; profile_steps: how many of them hold the
            scalars fixed.
        layout: the Jacobian's bordered structure (:func:`~naraehon_fit.fit.bordered.bordered_layout`): the
            steps' linear solves then cost O(wavelengths); None: dense.

    Returns:
        ``run(theta, y, w) -> (theta, cost)``, cost = 1/2 |r|^2 at the end.
    """
    evaluate_lin, delta_of = (
        _dense_step(problem, profile_steps) if layout is None else _bordered_step(problem, layout, profile_steps)
    )

    def evaluate(theta, y, w):
        lin = evaluate_lin(theta, y, w)
        c = 0.5 * jnp.sum(lin[0] * lin[0])
        return lin, jnp.where(jnp.isfinite(c), c, jnp.inf)

    def step(carry, i, y, w):
        # The residuals and Jacobian travel with the point (one batched JVP per step, at the trial point).
        theta, lin, c, lam = carry
        delta = delta_of(lin, i, lam)
        trial = theta + jnp.where(jnp.isfinite(delta), delta, 0.0)
        lin_t, ct = evaluate(trial, y, w)
        ok = ct < c
        pick = functools.partial(jax.tree_util.tree_map, lambda a, b: jnp.where(ok, a, b))
        return (pick(trial, theta), pick(lin_t, lin), jnp.where(ok, ct, c), jnp.where(ok, lam / 3.0, lam * 5.0)), None

    def run(theta, y, w):
        init = (theta, *evaluate(theta, y, w), jnp.asarray(1e-2, theta.dtype))
        out, _ = jax.lax.scan(lambda s, i: step(s, i, y, w), init, jnp.arange(steps))
        return out[0], out[2]

    return run


def global_starts(
    problem: FitProblem,
    fit: FitOptions,
    y: Float[Array, "n_meas n_wl"],
    w: Float[Array, "n_meas n_wl"],
    template: Float[Array, " n"] | None = None,
) -> tuple[Float[Array, "keep n"], Float[Array, " points"], Float[Array, "points n"]]:
    """The global search (traced, inside the solve's program; see the module docstring).

    Arguments:
        problem: the prepared problem; fit: the fit options (``fit.global_search``).
        y, w: the data and weights on the fit grid, (n_meas, n_wl).
        template: the data-driven start (:func:`start_theta`, computed here if None): the design points take
            their instrument scales from it.

    Returns:
        (the ``keep`` thetas of lowest cost after the short solves, lowest first; every design point's cost
        after its short solve; every design point's theta after it).
    """
    gs = fit.global_search
    names, lo, hi = design_box(problem)
    template = start_theta(problem, fit, y) if template is None else template
    u = lo + (hi - lo) * halton(gs.points, max(len(names), 1))[:, : len(names)]
    layout = bordered_layout(problem) if fit.linear_solver == "auto" else None
    run = profile_solver(problem, gs.steps, gs.profile_steps, layout)

    def one(ui):
        theta = _design_theta(problem, fit, y, template, names, ui)
        return run(theta, y, w)

    # lax.map in small batches, not one vmap over every point: the model's intermediates (the rho_dt table per
    # wavelength under a Cauchy eta, the batched JVP's tangents) times 64 points exhausted 14 GB on a 4-grain
    # series; batches of DESIGN_BATCH keep the memory of a few points and the loop's overhead small.
    thetas, costs = jax.lax.map(one, jnp.asarray(u, y.dtype), batch_size=min(DESIGN_BATCH, gs.points))
    order = jnp.argsort(costs)[: gs.keep]
    return thetas[order], costs, thetas
