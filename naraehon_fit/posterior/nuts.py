"""NUTS (blackjax) on the log-posterior: window adaptation per chain, then a fixed number of draws, chains vmapped.

The chains start in the ball around the posterior mode (:func:`naraehon_fit.posterior.density.start_ball`).
Converged when split-R-hat < ``nuts.max_rhat`` and N > 50 tau for every parameter.

This module imports blackjax; the package imports it only when NUTS is run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import blackjax
import jax
import jax.numpy as jnp
import numpy as np

from naraehon_fit.posterior.autocorr import integrated_time, split_rhat
from naraehon_fit.posterior.chain import Chain
from naraehon_fit.posterior.density import LogPosterior, start_ball
from naraehon_fit.posterior.options import NutsOptions, PosteriorOptions

__all__ = ["run_nuts"]


def _chain_kernel(logdensity: Callable, no: NutsOptions) -> Callable:
    """jit: (warm-up key, sampling key, start) -> one chain's (positions, ln p, acceptance rate, integration
    steps, divergences, adapted step size)."""

    @jax.jit
    def one_chain(key_warm, key_sample, x0):
        # blackjax's own annotations are looser than its objects (run's keywords, the states' fields): Any here
        warm: Any = blackjax.window_adaptation(blackjax.nuts, logdensity, target_acceptance_rate=no.target_accept)
        (state, params), _ = warm.run(key_warm, x0, num_steps=no.warmup)
        kernel: Callable[..., Any] = blackjax.nuts(logdensity, **params).step

        def body(st, k):
            st, info = kernel(k, st)
            return st, (st.position, st.logdensity, info.acceptance_rate, info.num_integration_steps, info.is_divergent)

        _, (pos, logd, acc, nsteps, div) = jax.lax.scan(body, state, jax.random.split(key_sample, no.samples))
        return pos, logd, acc, nsteps, div, params["step_size"]

    return one_chain


def _verdict(samples: np.ndarray, rhat: np.ndarray, divergences: int, opts: PosteriorOptions) -> tuple[bool, str]:
    """(converged, the verdict in words): split-R-hat < ``nuts.max_rhat`` and N > min_tau_multiple tau."""
    tau = integrated_time(samples)
    n = samples.shape[0]
    mult = opts.convergence.min_tau_multiple
    converged = bool(np.all(n > mult * tau)) and bool(np.all(rhat < opts.nuts.max_rhat))
    reason = (
        f"split-R-hat max {np.max(rhat):.4f} (limit {opts.nuts.max_rhat}), N = {n} vs "
        f"{mult:g} tau max {mult * np.max(tau):.1f}"
    )
    if divergences:
        reason += f"; {divergences} divergent transitions"
    return converged, ("converged: " if converged else "not converged: ") + reason


def run_nuts(
    lp: LogPosterior,
    theta0: np.ndarray,
    opts: PosteriorOptions | None = None,
    *,
    progress: Callable[[str], None] | None = None,
) -> Chain:
    """NUTS (blackjax) on the same log-density as emcee: window adaptation per chain, then ``nuts.samples``
    draws per chain, chains vmapped.

    **Arguments:** ``lp``: the log-posterior; ``theta0``: the least-squares solution, (ndim,); ``opts``: options
    (``nuts``, ``seed``, ``init_scale``, ``convergence.min_tau_multiple``); ``progress``: callback for a line.

    **Returns:** the :class:`~naraehon_fit.posterior.chain.Chain`; converged when split-R-hat < ``nuts.max_rhat``
    and N > ``min_tau_multiple`` tau for every parameter.
    """
    opts = opts or PosteriorOptions()
    no = opts.nuts
    say = progress or (lambda m: None)
    y, w = jnp.asarray(lp.problem.y), jnp.asarray(lp.problem.weight)

    def logdensity(theta):
        return lp.fn(theta, y, w)

    t0 = time.perf_counter()
    p0, start_info = start_ball(lp, theta0, no.chains, opts.init_scale, opts.seed)
    inits = jnp.asarray(p0)
    keys = jax.random.split(jax.random.key(opts.seed), 2 * no.chains)
    say(f"NUTS: {no.chains} chains x ({no.warmup} warm-up + {no.samples} draws), {lp.ndim} parameters")
    out = jax.vmap(_chain_kernel(logdensity, no))(keys[: no.chains], keys[no.chains :], inits)
    pos, logd, acc, nsteps, div, step = (np.asarray(o) for o in jax.block_until_ready(out))
    t = time.perf_counter() - t0
    samples = np.swapaxes(pos, 0, 1)  # (n, chains, ndim)
    rhat = split_rhat(samples)
    converged, reason = _verdict(samples, rhat, int(div.sum()), opts)
    return Chain(
        sampler="nuts",
        samples=samples,
        log_prob=np.swapaxes(logd, 0, 1),
        acceptance=acc.mean(axis=1),
        converged=converged,
        reason=reason,
        tau_history=[],
        timings={"setup_s": 0.0, "sampling_s": t},
        extra={
            "chains": no.chains,
            "warmup": no.warmup,
            "draws": no.samples,
            "step_size": step.tolist(),
            "mean_integration_steps": float(nsteps.mean()),
            "divergences": int(div.sum()),
            "rhat_max": float(np.max(rhat)),
            "start": start_info,
        },
    )
