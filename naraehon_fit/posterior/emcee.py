"""emcee on the log-posterior until the convergence rule is met or the step cap is reached.

The run is a state (:class:`EmceeState`: the ensemble's last step, the chain's length, what the convergence checks
know), a step (:func:`step`: emcee's moves for a block of steps, up to the next check) and a driver
(:func:`run_emcee`) that writes the chain to its file, runs the convergence checks and reports progress.

The walkers start in a small ball around the posterior mode (:func:`naraehon_fit.posterior.density.start_ball`).
The chain is checked every ``check_every`` steps and stops when every parameter has N > 50 tau and tau changed by
less than 1% since the previous estimate (the integrated autocorrelation time of
:func:`naraehon_fit.posterior.autocorr.integrated_time`; a check certain to fail, N well below 50 tau, skips the
estimate), or at the step cap (then reported as not converged). Each estimate runs in a worker thread while the
next ``check_every`` steps are sampled and is judged at the next check (:func:`check`), so a chain stops
``check_every`` steps after the estimate that met the rule; the estimates are the ones a run judging each at
once would make (same steps, same burn-in). The steps go to an HDF5 file in emcee's layout with the sampler's
random state (:mod:`naraehon_fit.posterior.checkpoint`), written every second and at every check, so that
``resume=True`` continues an interrupted run from its last stored step exactly as if it had not stopped.

This module imports emcee; the package imports it only when a chain is sampled.
"""

from __future__ import annotations

import concurrent.futures
import os
import pathlib
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import emcee
import jax.numpy as jnp
import numpy as np

from naraehon_fit.posterior.autocorr import integrated_time
from naraehon_fit.posterior.chain import Chain
from naraehon_fit.posterior.checkpoint import CheckpointBackend, options_fingerprint
from naraehon_fit.posterior.density import LogPosterior, start_ball
from naraehon_fit.posterior.moves import emcee_moves, split_sizes, walker_count
from naraehon_fit.posterior.options import ConvergenceOptions, PosteriorOptions

__all__ = ["Checks", "EmceeState", "Estimate", "check", "run_emcee", "step"]

# tau is re-estimated once N reaches this fraction of 50 tau (previous estimate) ...
_CHECK_NEAR = 0.95
# ... or the chain has grown by this factor since the last estimate
_CHECK_GROWTH = 1.25


class Estimate(NamedTuple):
    """An estimate of the integrated autocorrelation time, made at a convergence check.

    Attributes:
        step: the chain's length when it was made.
        burn_in: the steps it left out at the start of the chain.
        tau: (ndim,), in steps; while the worker thread computes it, its Future.
    """

    step: int
    burn_in: int
    tau: Any


class Checks(NamedTuple):
    """What the convergence checks know.

    Attributes:
        tau: the tau of the last judged estimate (None before the first).
        last_step: the step of the last estimate started (None before the first).
        pending: the estimate started at the previous check, to be judged at the next one.
        judged: the last judged estimate.
    """

    tau: np.ndarray | None = None
    last_step: int | None = None
    pending: Estimate | None = None
    judged: Estimate | None = None


class EmceeState(NamedTuple):
    """Where an emcee run stands between two blocks of steps (the chain itself is in the backend).

    Attributes:
        ensemble: emcee's state after the last step: the walkers' positions, their ln p and the sampler's random
            state.
        iteration: the steps in the chain.
        checks: what the convergence checks know.
        converged: the stopping rule was met.
        history: (step, max tau) of each estimate judged while sampling (replayed checks are not repeated).
    """

    ensemble: emcee.State
    iteration: int
    checks: Checks = Checks()
    converged: bool = False
    history: tuple[tuple[int, float], ...] = ()


class _TauWorker:
    """Estimates of tau (float32 FFTs, :func:`integrated_time`) in one worker thread: the FFTs release the GIL,
    so on a free core the checks cost no wall time. Keeps the seconds the estimates took and the seconds the
    sampler waited for them."""

    def __init__(self) -> None:
        self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=1)
        self.compute_s = 0.0
        self.wait_s = 0.0

    def estimate(self, x: np.ndarray) -> np.ndarray:
        """tau of the chain ``x`` (n_steps, n_walkers, ndim), in this thread."""
        t = time.perf_counter()
        out = integrated_time(x, dtype=np.float32)
        self.compute_s += time.perf_counter() - t
        return out

    def start(self, x: np.ndarray, now: bool = False) -> Any:
        """tau of ``x``: computed at once (``now``), or its Future from the worker thread."""
        return self.estimate(x) if now else self._pool.submit(self.estimate, x)

    def result(self, tau: Any) -> np.ndarray:
        """The value of what :meth:`start` returned (waiting for the worker thread)."""
        t = time.perf_counter()
        out = tau.result() if isinstance(tau, concurrent.futures.Future) else tau
        self.wait_s += time.perf_counter() - t
        return out

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def _burn_in(it: int, tau: np.ndarray | None, conv: ConvergenceOptions) -> int:
    """A burn-in of burn_in_tau * (the previous estimate of tau), at most half of the chain (half before any)."""
    return int(min(it // 2, conv.burn_in_tau * np.max(tau))) if tau is not None else it // 2


def _estimate_due(checks: Checks, it: int, conv: ConvergenceOptions) -> bool:
    """Whether the check at step ``it`` estimates tau (the estimate costs an FFT of the whole chain).

    A check is skipped, as certain to fail, while N < _CHECK_NEAR * 50 tau of the previous estimate, unless the
    chain has grown by _CHECK_GROWTH since that estimate (tau may have grown, or shrunk)."""
    if checks.tau is None or checks.last_step is None or it >= _CHECK_GROWTH * checks.last_step:
        return True
    return it - _burn_in(it, checks.tau, conv) >= _CHECK_NEAR * conv.min_tau_multiple * np.max(checks.tau)


def _judge(checks: Checks, conv: ConvergenceOptions, worker: _TauWorker) -> tuple[Checks, Estimate, bool]:
    """Judge the pending estimate: the rule is met when every parameter has N > min_tau_multiple tau and tau
    changed by less than tau_rel_change since the previously judged estimate.

    **Returns:** (the checks with the estimate judged, the estimate with its tau, whether the rule is met).
    """
    assert checks.pending is not None
    est = checks.pending
    tau = worker.result(est.tau)
    kept = est.step - est.burn_in
    prev = checks.tau
    ok_len = bool(np.all(kept > conv.min_tau_multiple * tau))
    ok_stable = prev is not None and bool(np.all(np.abs(prev - tau) / tau < conv.tau_rel_change))
    judged = est._replace(tau=tau)
    return checks._replace(tau=tau, pending=None, judged=judged), judged, ok_len and ok_stable


def check(
    checks: Checks, it: int, chain: np.ndarray, conv: ConvergenceOptions, worker: _TauWorker, *, now: bool = False
) -> tuple[Checks, Estimate | None, bool]:
    """The convergence check at step ``it`` (a multiple of check_every): judge the pending estimate, then, unless
    the rule is met, start the next estimate if it is due (in the worker thread, or at once with ``now``).

    **Arguments:** ``checks``: what the checks know; ``it``: the chain's length; ``chain``: the backend's chain
    array (its rows before ``it`` are never written again); ``conv``: the rule; ``worker``: the tau worker.

    **Returns:** (the new checks, the estimate judged here or None, whether the rule is met).
    """
    judged = None
    if checks.pending is not None:
        checks, judged, met = _judge(checks, conv, worker)
        if met:
            return checks, judged, True
    if _estimate_due(checks, it, conv):
        d = _burn_in(it, checks.tau, conv)
        checks = checks._replace(last_step=it, pending=Estimate(it, d, worker.start(chain[d:it], now)))
    return checks, judged, False


def step(sampler: emcee.EnsembleSampler, state: EmceeState, n: int) -> EmceeState:
    """``n`` more steps of emcee's moves from ``state`` (the sampler's backend stores them)."""
    ensemble = sampler.run_mcmc(state.ensemble, n, skip_initial_state_check=True)
    return state._replace(ensemble=ensemble, iteration=sampler.iteration)


def _log_prob_fn(lp: LogPosterior, nwalkers: int, vectorize: bool) -> Callable:
    """ln p for emcee: all the walkers of a half-ensemble in one vmapped call, or one walker per call."""
    if vectorize:
        sizes = split_sizes(nwalkers)
        return lp.numpy_batched(max(sizes), sizes=sizes)
    y, w = jnp.asarray(lp.problem.y), jnp.asarray(lp.problem.weight)
    single = lp.single

    def f(x):
        return float(single(np.asarray(x, dtype=np.float64), y, w))

    return f


def _initial_state(
    lp: LogPosterior,
    theta0: np.ndarray,
    opts: PosteriorOptions,
    backend: CheckpointBackend,
    nwalkers: int,
    resume: bool,
    say: Callable[[str], None],
) -> tuple[EmceeState, dict[str, Any]]:
    """The state to sample from: the stored chain's last step (``resume`` with a non-empty file from the same
    problem and options), or a new chain (its file created) starting in the ball around the posterior mode.

    **Returns:** (the state, the start point's information for fit.json; empty when resumed).
    """
    fingerprint = options_fingerprint(lp, opts, nwalkers)
    path = backend.path
    if resume and path is not None and path.exists():
        it = backend.resume(fingerprint)
        if it > 0:
            last = emcee.State(
                backend.chain[it - 1].copy(),
                log_prob=backend.log_prob[it - 1].copy(),
                random_state=backend.random_state,
            )
            say(f"resuming the chain at step {it} ({path})")
            return EmceeState(last, it), {}
    elif resume and path is not None:
        say(f"no chain to resume at {path}: starting a new one")
    p0, start_info = start_ball(lp, theta0, nwalkers, opts.init_scale, opts.seed)
    backend.reset(nwalkers, lp.ndim)
    if path is not None:
        backend.create_file(fingerprint)
    return EmceeState(emcee.State(p0, random_state=np.random.RandomState(opts.seed).get_state()), 0), start_info


def _replay_checks(state: EmceeState, chain: np.ndarray, conv: ConvergenceOptions, worker: _TauWorker) -> EmceeState:
    """Resuming: the checks the interrupted run made, again (estimates at once, not reported)."""
    checks = state.checks
    for c in range(conv.check_every, state.iteration + 1, conv.check_every):
        checks, _, met = check(checks, c, chain, conv, worker, now=True)
        if met:
            return state._replace(checks=checks, converged=True)
    return state._replace(checks=checks)


def _progress(judged: Estimate, cap: int, conv: ConvergenceOptions, backend: CheckpointBackend) -> str:
    """The progress line of a judged estimate."""
    tau = judged.tau
    kept = judged.step - judged.burn_in
    return (
        f"emcee step {judged.step}/{cap}: max tau {np.max(tau):.1f}, kept N / ({conv.min_tau_multiple:g} tau) "
        f"{kept / (conv.min_tau_multiple * np.max(tau)):.2f}, acceptance "
        f"{float(np.mean(backend.accepted / max(backend.iteration, 1))):.2f}"
    )


def _sample(
    sampler: emcee.EnsembleSampler,
    backend: CheckpointBackend,
    state: EmceeState,
    cap: int,
    conv: ConvergenceOptions,
    worker: _TauWorker,
    say: Callable[[str], None],
) -> EmceeState:
    """The driver loop: a block of steps to the next check, the chain written to its file, the check, progress;
    until the rule is met or the cap (where the last estimate is judged at once)."""

    def judged_at(state: EmceeState, checks: Checks, judged: Estimate | None, met: bool) -> EmceeState:
        state = state._replace(checks=checks, converged=met)
        if judged is None:
            return state
        say(_progress(judged, cap, conv, backend))
        return state._replace(history=(*state.history, (judged.step, float(np.max(judged.tau)))))

    while not state.converged and state.iteration < cap:
        state = step(sampler, state, min(conv.check_every - state.iteration % conv.check_every, cap - state.iteration))
        backend.flush()  # a checkpoint: the file now holds every step sampled
        if state.iteration % conv.check_every == 0:
            state = judged_at(state, *check(state.checks, state.iteration, backend.chain, conv, worker))
    if not state.converged and state.checks.pending is not None:
        state = judged_at(state, *_judge(state.checks, conv, worker))
    return state


def _verdict(
    state: EmceeState,
    backend: CheckpointBackend,
    cap: int,
    conv: ConvergenceOptions,
    lp: LogPosterior,
    worker: _TauWorker,
) -> tuple[str, int]:
    """(the stopping rule's verdict in words, the burn-in to discard) at the end of a run."""
    judged = state.checks.judged
    if state.converged:
        assert judged is not None
        reason = (
            f"N = {judged.step - judged.burn_in} steps after a burn-in of {judged.burn_in} > "
            f"{conv.min_tau_multiple:g} tau for every parameter, and tau changed by < {100 * conv.tau_rel_change:g}% "
            f"since the previous check (estimate at step {judged.step})"
        )
        return reason, judged.burn_in
    it = backend.iteration
    if judged is not None and judged.step == it:
        discard, tau = judged.burn_in, judged.tau
    elif it >= 4:
        discard = _burn_in(it, state.checks.tau, conv)
        tau = worker.estimate(backend.chain[discard:it])
    else:
        discard, tau = 0, np.full(lp.ndim, np.inf)
    kept = it - discard
    bad = [lp.prior.names[i] for i in np.nonzero(~(kept > conv.min_tau_multiple * tau))[0]]
    reason = (
        f"NOT CONVERGED: stopped at the step cap ({cap}): N = {kept} steps after burn-in <= "
        f"{conv.min_tau_multiple:g} tau for {len(bad)} parameter(s)"
        + (f" ({', '.join(bad[:5])}{', ...' if len(bad) > 5 else ''})" if bad else "")
        + ("" if bad else f"; tau still changing by > {100 * conv.tau_rel_change:g}%")
    )
    return reason, discard


def run_emcee(
    lp: LogPosterior,
    theta0: np.ndarray,
    opts: PosteriorOptions | None = None,
    *,
    chain_path: str | os.PathLike | None = None,
    resume: bool = False,
    progress: Callable[[str], None] | None = None,
    vectorize: bool = True,
    max_steps: int | None = None,
) -> Chain:
    """Sample with emcee until converged (N > 50 tau, tau stable to 1%) or the step cap (the module docstring).

    **Arguments:**

    - ``lp``: the log-posterior.
    - ``theta0``: the least-squares solution (unconstrained coordinates), (ndim,).
    - ``opts``: options (walkers, moves, convergence, seed...).
    - ``chain_path``: the HDF5 file of the chain (None: in memory only).
    - ``resume``: continue the chain stored in ``chain_path`` (it must come from the same problem and options).
    - ``progress``: callback receiving a line per judged convergence check.
    - ``vectorize``: evaluate the walkers in one vmapped call (True) or one at a time (False, for benchmarks).
    - ``max_steps``: override of the step cap (benchmarks/tests).

    **Returns:** the :class:`~naraehon_fit.posterior.chain.Chain` (walkers as chains).
    """
    opts = opts or PosteriorOptions()
    conv = opts.convergence
    cap = int(max_steps or conv.max_steps)
    say = progress or (lambda m: None)
    nw = walker_count(opts, lp.ndim)
    t0 = time.perf_counter()
    backend = CheckpointBackend(None if chain_path is None else pathlib.Path(chain_path), opts.checkpoint_every)
    sampler = emcee.EnsembleSampler(
        nw, lp.ndim, _log_prob_fn(lp, nw, vectorize), vectorize=vectorize, backend=backend, moves=emcee_moves(opts)
    )
    state, start_info = _initial_state(lp, theta0, opts, backend, nw, resume, say)
    resumed_from = state.iteration
    t1 = time.perf_counter()
    worker = _TauWorker()
    try:
        state = _replay_checks(state, backend.chain, conv, worker)
        state = _sample(sampler, backend, state, cap, conv, worker, say)
    finally:
        worker.close()
        backend.close()
    reason, discard = _verdict(state, backend, cap, conv, lp, worker)
    timings = {"setup_s": t1 - t0, "sampling_s": time.perf_counter() - t1, "tau_checks_s": worker.compute_s}
    timings["tau_checks_wait_s"] = worker.wait_s
    extra = _statistics(backend, opts, discard, vectorize, start_info)
    return _chain(backend, state, reason, timings, extra, resumed_from)


def _chain(
    backend: CheckpointBackend,
    state: EmceeState,
    reason: str,
    timings: dict[str, float],
    extra: dict[str, Any],
    resumed_from: int,
) -> Chain:
    """The finished run as a :class:`~naraehon_fit.posterior.chain.Chain` (copies of the stored steps)."""
    it = backend.iteration
    return Chain(
        sampler="emcee",
        samples=backend.chain[:it].copy(),
        log_prob=backend.log_prob[:it].copy(),
        acceptance=backend.accepted / max(it, 1),
        converged=state.converged,
        reason=reason,
        tau_history=list(state.history),
        timings=timings,
        extra=extra,
        resumed_from=resumed_from,
    )


def _statistics(
    backend: CheckpointBackend, opts: PosteriorOptions, discard: int, vectorize: bool, start: dict[str, Any]
) -> dict[str, Any]:
    """The run's statistics for fit.json (``posterior.sampler_statistics``)."""
    return {
        "walkers": backend.nwalkers,
        "steps": backend.iteration,
        "burn_in": discard,
        "vectorized": vectorize,
        "moves": [m.model_dump(exclude_none=True) for m in opts.moves],
        "chain_file": None if backend.path is None else str(backend.path),
        "start": start,
    }
