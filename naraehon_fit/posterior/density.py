"""The log-posterior of a prepared fit problem, and the point and ball its samplers start from.

The posterior is over the fitter's unconstrained coordinates theta (MODEL.md, the fit's parametrisation):

    ln p(theta | y) = -1/2 sum_i ((model_i(theta) - y_i) w_i / s)^2 + ln p(theta) + const,

with w_i = 1/std_i where the measurements give a std (s = 1), or w_i = 1 and s the least-squares residual scale
where they do not (a plug-in noise level, stated in the report). The prior ln p(theta) is
:mod:`naraehon_fit.posterior.priors`. The log-density is one pure function of (theta, y, w): jit-compiled, vmapped
over walkers (emcee ``vectorize=True``), differentiated for NUTS, and re-used without recompiling across data
sets of the same shape (simulation-based calibration). A non-finite value is returned as -inf, never NaN.

The samplers start in a small ball around the posterior mode, drawn from the Laplace approximation of the
posterior there (:func:`start_ball`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Float

from naraehon_fit.fit import residual_function
from naraehon_fit.posterior.priors import Prior

__all__ = ["LogPosterior", "make_log_posterior", "start_ball", "start_point"]

# largest standard deviation (theta units) of the start ball along any direction, before init_scale
_MAX_START_SD = 1.0
# BFGS steps of the search for the posterior mode that the walkers start from
_MAP_MAX_STEPS = 2000


@dataclasses.dataclass(frozen=True, eq=False)
class LogPosterior:
    """ln p(theta | y) of a prepared fit problem.

    Attributes:
        problem: the :class:`naraehon_fit.fit.FitProblem` (or any object with ``y``, ``weight``, ``weighted``
            and ``residuals(theta, y, w)``).
        prior: the :class:`naraehon_fit.posterior.priors.Prior`.
        noise_scale: s, dividing the weighted residuals (1 for data with a std).
        fn: (theta, y, w) -> ln p (pure, jax).
        batched: jit(vmap(fn)) over theta.
        single: jit(fn).
        jacobian: jit: theta -> d(residuals / s)/d theta at the problem's data (the fitter's structured one).
        find_map: jit: (theta_start, y, w) -> (the posterior mode found by BFGS, ln p there); None: no search.
    """

    problem: Any
    prior: Prior
    noise_scale: float
    fn: Callable
    batched: Callable
    single: Callable
    jacobian: Callable
    find_map: Callable | None = None

    @property
    def ndim(self) -> int:
        """The number of sampled coordinates."""
        return self.prior.size

    def numpy_batched(self, batch: int, y=None, w=None, sizes=()) -> Callable[[np.ndarray], np.ndarray]:
        """A numpy (n, ndim) -> (n,) function evaluating ln p in chunks of at most ``batch`` rows.

        Each chunk is padded (by repeating its last row) to the smallest of ``batch`` and ``sizes`` that holds
        it, so that only those shapes are ever compiled (emcee's moves propose half the ensemble at a time).

        **Arguments:** ``batch``: the largest chunk; ``y``, ``w``: the data and weights (default: the problem's);
        ``sizes``: further chunk sizes to compile.

        **Returns:** the function.
        """
        y = jnp.asarray(self.problem.y if y is None else y)
        w = jnp.asarray(self.problem.weight if w is None else w)
        shapes = sorted({int(batch), *(int(s) for s in sizes if 0 < int(s) < batch)})
        batched = self.batched

        def f(x):
            x = np.asarray(x, dtype=np.float64)
            n = x.shape[0]
            if n in shapes:  # the common case: one call, no copy, no padding
                return np.asarray(batched(x, y, w))
            out = np.empty(n)
            for s in range(0, n, batch):
                chunk = x[s : s + batch]
                k = chunk.shape[0]
                size = next(m for m in shapes if m >= k)
                if k < size:
                    chunk = np.concatenate([chunk, np.repeat(chunk[-1:], size - k, axis=0)])
                out[s : s + k] = np.asarray(batched(chunk, y, w))[:k]
            return out

        return f


def make_log_posterior(problem, prior: Prior, noise_scale: float = 1.0) -> LogPosterior:
    """The log-posterior of ``problem`` under ``prior`` (the module docstring's equation).

    **Arguments:**

    - ``problem``: a :class:`naraehon_fit.fit.FitProblem` (its structured Jacobian is used), or any object with
      ``y``, ``weight`` and ``residuals(theta, y, w)`` (the Jacobian is then ``jax.jacfwd``'s).
    - ``prior``: the prior on theta.
    - ``noise_scale``: s (1 for data with a std).

    **Returns:** the :class:`LogPosterior`.
    """
    inv_s = 1.0 / float(noise_scale)

    def fn(theta, y, w):
        r = problem.residuals(theta, y, w) * inv_s
        lp = -0.5 * jnp.sum(r * r) + prior.log_prob(theta)
        return jnp.where(jnp.isfinite(lp), lp, -jnp.inf)

    batched = jax.jit(jax.vmap(fn, in_axes=(0, None, None)))
    single = jax.jit(fn)
    y0, w0 = jnp.asarray(problem.y), jnp.asarray(problem.weight)
    if hasattr(problem, "param"):  # a FitProblem: per-wavelength diagonal blocks by two JVPs, dense scalar columns
        structured = residual_function(problem)[2]
        jacobian = jax.jit(lambda t: structured(t, y0, w0) * inv_s)
    else:  # any other residual function (tests)
        jacobian = jax.jit(jax.jacfwd(lambda t: problem.residuals(t, y0, w0) * inv_s))

    @jax.jit
    def find_map(theta_start, y, w):
        # optimistix is imported when this is first traced, not with the package: a fit served from the program
        # cache never needs it (BENCHMARKS.md, the warm run's imports)
        import optimistix as optx

        solver = optx.BFGS(rtol=1e-9, atol=1e-9)
        sol = optx.minimise(
            lambda t, args: -fn(t, *args), solver, theta_start, args=(y, w), max_steps=_MAP_MAX_STEPS, throw=False
        )
        return sol.value, fn(sol.value, y, w)

    return LogPosterior(problem, prior, float(noise_scale), fn, batched, single, jacobian, find_map)


def laplace_factor(lp: LogPosterior, theta0: np.ndarray) -> np.ndarray:
    """L with L L^T the Laplace covariance of the posterior at theta0 (floored and capped).

    The inverse of the Gauss--Newton curvature J^T J / s^2 of the likelihood plus the prior's curvature
    -d^2 ln p (positive in every coordinate, so directions the data leave free keep the prior's width).
    Eigenvalues are floored at 1e-12 of the largest; no direction is wider than ``_MAX_START_SD`` in theta.
    """
    th = jnp.asarray(theta0)
    jac = np.asarray(lp.jacobian(th))
    hp = -np.asarray(jax.hessian(lp.prior.log_prob)(th))
    h = jac.T @ jac + 0.5 * (hp + hp.T)
    if not np.all(np.isfinite(h)):
        return np.eye(theta0.size)
    ev, vec = np.linalg.eigh(h)
    ev = np.abs(ev)
    ev = np.maximum(ev, 1e-12 * max(ev.max(), 1e-300))
    # a direction only the (nearly flat) prior constrains gets at most unit width in theta
    return vec * np.minimum(1.0 / np.sqrt(ev), _MAX_START_SD)


def _prior_aware_start(lp: LogPosterior, theta0: np.ndarray) -> np.ndarray:
    """The least-squares solution, with coordinates the data left to drift where the prior has no mass moved
    back: the length scale to within 3 prior sd of its median, every coordinate to |u| <= 12 (the sigmoid's
    image within 6e-6 of a bound). Only the walkers' start is moved, never the sampled density."""
    th = np.array(theta0, dtype=np.float64)
    pr = lp.prior
    if pr.gauss_index.size:
        span = pr.L_hi - pr.L_lo
        u = th[pr.gauss_index]
        L = pr.L_lo + span / (1.0 + np.exp(-np.clip(u, -700, 700)))
        Lc = np.clip(L, pr.mu - 3 * pr.sd, pr.mu + 3 * pr.sd)
        p = np.clip((Lc - pr.L_lo) / span, 1e-12, 1 - 1e-12)
        th[pr.gauss_index] = np.where(Lc != L, np.log(p) - np.log1p(-p), u)
    return np.clip(th, -12.0, 12.0)


def start_point(lp: LogPosterior, theta0: np.ndarray, y=None, w=None) -> tuple[np.ndarray, dict[str, Any]]:
    """The point the samplers start around: the posterior mode.

    BFGS on -ln p from the least-squares solution and from a copy of it with the coordinates the data left to
    drift where the prior has no mass moved back; the higher mode wins. The least-squares solution itself is a
    poor start where the data leave a direction free: it may sit far out where only the prior decides (e.g.
    sigma_s' at its upper bound), and moving such coordinates by hand to where the prior has mass can cost ln p
    thousands, which the walkers then take tens of thousands of steps to recover. The mode is where the
    posterior is.

    **Arguments:** ``lp``: the log-posterior; ``theta0``: the least-squares solution; ``y``, ``w``: the data and
    weights (default: the problem's).

    **Returns:** (the start, (ndim,); for fit.json, ln p before and after the search from each candidate and
    which was chosen).
    """
    y = jnp.asarray(lp.problem.y if y is None else y)
    w = jnp.asarray(lp.problem.weight if w is None else w)
    cands = {"least_squares": np.asarray(theta0, dtype=np.float64), "prior_aware": _prior_aware_start(lp, theta0)}
    best, info = None, {}
    for name, c in cands.items():
        val0 = float(lp.single(jnp.asarray(c), y, w))
        x, val = (c, val0) if lp.find_map is None else (np.asarray(a) for a in lp.find_map(jnp.asarray(c), y, w))
        x, val = np.asarray(x, dtype=np.float64), float(val)
        if not (np.all(np.isfinite(x)) and np.isfinite(val)) or val < val0:
            x, val = c, val0
        info[name] = {"log_prob_start": val0, "log_prob_mode": val}
        if best is None or val > best[1]:
            best = (x, val, name)
    assert best is not None
    info["chosen"] = best[2]
    return best[0], info


def start_ball(
    lp: LogPosterior, theta0: Float[np.ndarray, " ndim"], n: int, init_scale: float, seed: int
) -> tuple[Float[np.ndarray, "n ndim"], dict[str, Any]]:
    """``n`` start points: the posterior mode (:func:`start_point`) plus ``init_scale`` times draws from the
    Laplace approximation there (:func:`laplace_factor`), from ``numpy.random.default_rng(seed)``.

    **Returns:** (the points, (n, ndim); :func:`start_point`'s information).
    """
    rng = np.random.default_rng(seed)
    start, info = start_point(lp, theta0)
    L = laplace_factor(lp, start)
    return start[None, :] + init_scale * rng.standard_normal((n, lp.ndim)) @ L.T, info
