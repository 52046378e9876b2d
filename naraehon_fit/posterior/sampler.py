"""Posterior sampling of a pigment fit: emcee (default) or NUTS, convergence, identifiability (issue 5).

The posterior is over the fitter's unconstrained coordinates theta (:class:`naraehon_fit.fit.core.Parametrisation`):

    ln p(theta | y) = -1/2 sum_i ((model_i(theta) - y_i) w_i / s)^2 + ln p(theta) + const,

with w_i = 1/std_i where the measurements give a std (s = 1), or w_i = 1 and s the least-squares residual scale
where they do not (a plug-in noise level, stated in the report). The prior ln p(theta) is
:mod:`naraehon_fit.posterior.priors`. The log-density is one pure function of (theta, y, w): jit-compiled, vmapped over
walkers (emcee ``vectorize=True``), differentiated for NUTS, and re-used without recompiling across data sets
of the same shape (simulation-based calibration). A non-finite value is returned as -inf, never NaN.

Sampling (emcee, the proposal mixture ``posterior.moves``: differential evolution and its snooker update by
default, :func:`_emcee_moves`): walkers start in a small ball around the posterior mode, drawn from the Laplace approximation
of the posterior there (Gauss--Newton curvature of the likelihood, from the fitter's structured Jacobian, plus the
prior's, so that directions the data leave free still get a finite width, capped at 1 in theta). The mode is
found by BFGS on -ln p from the least-squares solution and from a copy of it with the coordinates the data left to
drift where the prior has no mass moved back (the higher mode wins); starting at the least-squares solution
itself, or at the moved copy, left the walkers tens of thousands of steps of burn-in where the prior and the data
disagree. The chain is checked every ``check_every`` steps and stops when every parameter has N > 50 tau and tau
changed by less than 1% since the previous estimate (the integrated autocorrelation time estimator of
:func:`emcee.autocorr.integrated_time`; a check certain to fail, N well below 50 tau, skips the estimate), or at
the step cap (then reported as not converged). Each estimate runs in a worker thread while the next
``check_every`` steps are sampled and is judged at the next check, so a chain stops ``check_every`` steps after
the estimate that met the rule. The steps go to an HDF5 file in emcee's
:class:`emcee.backends.HDFBackend` layout, with the sampler's random state, written every second and at every
check (``checkpoint_every``), so that ``resume=True`` continues an interrupted run from its last stored step
exactly as if it had not stopped.

The summary: tau, acceptance fraction and ESS = N_kept * n_walkers / tau per sampled parameter; median, 16/84
and 2.5/97.5 percentiles of every physical quantity; an identifiability section (quantities whose posterior is
hardly narrower than their prior, strongly correlated pairs, singular directions of the Fisher information,
parameters at a bound); a posterior predictive band per measurement.
"""

from __future__ import annotations

import dataclasses
import math
import os
import pathlib
import time
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from naraehon_fit.errors import InputError
from naraehon_fit.posterior.options import PosteriorOptions
from naraehon_fit.posterior.priors import Prior, build_prior

__all__ = [
    "LogPosterior",
    "Chain",
    "PosteriorResult",
    "make_log_posterior",
    "run_emcee",
    "run_nuts",
    "summarise",
    "sample_posterior",
    "posterior_problem",
    "write_corner",
    "CHAIN_FILE",
]

CHAIN_FILE = "posterior_chain.h5"
_GROUP = "mcmc"
# Quantities reported on a log scale when comparing posterior and prior widths (positive by construction).
_POSITIVE = {"sigma_a", "sigma_s_prime", "sigma_t", "m_ref", "scale", "sigma_s_common"}
# sigma_a, sigma_s' and sigma_t' = sigma_s'/alpha' share one length scale, that of sigma_s' (the fitter's scale block)
_SCALED = ("sigma_a", "sigma_s_prime", "sigma_t")
_PCTS = (2.5, 16.0, 50.0, 84.0, 97.5)
# Relative distance (in the sigmoid's image, 0..1) from a bound within which a parameter is "at the bound".
_BOUND_TOL = 1e-3
_ALBEDO_BOUND_TOL = 1e-6
# largest standard deviation (theta units) of the walkers' start ball along any direction, before init_scale
_MAX_START_SD = 1.0
# checkpoint_every: auto: the chain is written to its file at least this often (s), and at every convergence check
_CHECKPOINT_S = 1.0
# convergence checks (run_emcee): tau is re-estimated once N reaches this fraction of 50 tau (previous estimate) ...
_CHECK_NEAR = 0.95
# ... or the chain has grown by this factor since the last estimate
_CHECK_GROWTH = 1.25
# BFGS steps of the search for the posterior mode that the walkers start from
_MAP_MAX_STEPS = 2000


# --- the log-density ------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class LogPosterior:
    """ln p(theta | y) of a prepared fit problem.

    Attributes:
        problem: the :class:`naraehon_fit.fit.core.FitProblem`.
        prior: the :class:`naraehon_fit.posterior.priors.Prior`.
        noise_scale: s, dividing the weighted residuals (1 for data with a std).
        fn: (theta, y, w) -> ln p (pure, jax); batched: jit(vmap(fn)) over theta.
    """

    problem: Any
    prior: Prior
    noise_scale: float
    fn: Callable
    batched: Callable
    single: Callable
    jacobian: Callable  # jit: theta -> d(residuals / s)/d theta at the problem's data (the fitter's structured one)
    find_map: Callable | None = None  # jit: (theta_start, y, w) -> (the posterior mode found by BFGS, ln p there)

    @property
    def ndim(self) -> int:
        return self.prior.size

    def numpy_batched(self, batch: int, y=None, w=None, sizes=()) -> Callable[[np.ndarray], np.ndarray]:
        """A numpy (n, ndim) -> (n,) function evaluating in chunks of at most ``batch`` rows, each padded (by
        repeating its last row) to the smallest of ``batch`` and ``sizes`` that holds it, so that only those
        shapes are ever compiled (emcee's moves propose half or a quarter of the ensemble at a time)."""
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
    """The log-posterior of ``problem`` under ``prior`` (see the module docstring)."""
    inv_s = 1.0 / float(noise_scale)

    def fn(theta, y, w):
        r = problem.residuals(theta, y, w) * inv_s
        lp = -0.5 * jnp.sum(r * r) + prior.log_prob(theta)
        return jnp.where(jnp.isfinite(lp), lp, -jnp.inf)

    batched = jax.jit(jax.vmap(fn, in_axes=(0, None, None)))
    single = jax.jit(fn)
    y0, w0 = jnp.asarray(problem.y), jnp.asarray(problem.weight)
    if hasattr(problem, "param"):  # a FitProblem: the fitter's structured Jacobian (per-wavelength diagonal
        from naraehon_fit.fit.core import _residual_function  # blocks by two JVPs, dense columns only for the scalars)

        structured = _residual_function(problem)[2]
        jacobian = jax.jit(lambda t: structured(t, y0, w0) * inv_s)
    else:  # any other residual function (tests)
        jacobian = jax.jit(jax.jacfwd(lambda t: problem.residuals(t, y0, w0) * inv_s))

    @jax.jit
    def find_map(theta_start, y, w):
        import optimistix as optx

        sol = optx.minimise(lambda t, args: -fn(t, *args), optx.BFGS(rtol=1e-9, atol=1e-9), theta_start,
                            args=(y, w), max_steps=_MAP_MAX_STEPS, throw=False)
        return sol.value, fn(sol.value, y, w)

    return LogPosterior(problem, prior, float(noise_scale), fn, batched, single, jacobian, find_map)


def _laplace_factor(lp: LogPosterior, theta0: np.ndarray) -> np.ndarray:
    """L with L L^T the Laplace covariance of the posterior at theta0: the inverse of the Gauss--Newton
    curvature J^T J / s^2 of the likelihood (forward-mode Jacobian) plus the prior's curvature -d^2 ln p (which is
    positive in every coordinate, so directions the data leave free keep the prior's width). Eigenvalues are
    floored at 1e-12 of the largest."""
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


def _start_point(lp: LogPosterior, theta0: np.ndarray, y=None, w=None) -> tuple[np.ndarray, dict]:
    """The point the walkers start around: the posterior mode (BFGS on -ln p) found from the least-squares
    solution and from :func:`_prior_aware_start`, whichever has the higher ln p.

    The least-squares solution itself is a poor start where the data leave a direction free: it may sit far out
    where only the prior decides (e.g. sigma_s' at its upper bound), and moving such coordinates by hand to where
    the prior has mass can cost ln p thousands, which the walkers then take tens of thousands of steps to recover
    (what made the default gunjo posterior hit its step cap). The mode is where the posterior is."""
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
    info["chosen"] = best[2]
    return best[0], info


# --- the chain storage ----------------------------------------------------------------------------------------


def _emcee_backend_class():
    import emcee

    class _CheckpointBackend(emcee.backends.Backend):
        """emcee's in-memory backend (amortised growth) mirrored into an HDF5 file in the layout of
        :class:`emcee.backends.HDFBackend` (group ``mcmc``), flushed every ``every`` steps."""

        def __init__(self, path: pathlib.Path | None, every: int | str = 1):
            super().__init__(dtype=np.float64)
            self.path = path
            self.every = None if every == "auto" else int(every)  # None: by time, _CHECKPOINT_S
            self._last_flush = time.perf_counter()
            self._pending = 0
            self._stored = 0  # steps in the file
            self._file = None

        def reset(self, nwalkers, ndim):
            super().reset(nwalkers, ndim)
            self._cap = 0

        def grow(self, ngrow, blobs):
            need = self.iteration + ngrow
            if need > self.chain.shape[0]:
                cap = max(need, 2 * self.chain.shape[0])
                c = np.empty((cap, self.nwalkers, self.ndim))
                c[: self.iteration] = self.chain[: self.iteration]
                lpr = np.empty((cap, self.nwalkers))
                lpr[: self.iteration] = self.log_prob[: self.iteration]
                self.chain, self.log_prob = c, lpr

        def save_step(self, state, accepted):
            super().save_step(state, accepted)
            self._pending += 1
            if (self._pending >= self.every if self.every is not None
                    else time.perf_counter() - self._last_flush >= _CHECKPOINT_S):
                self.flush()

        # -- the file
        def create_file(self, attrs: dict):
            import h5py

            tmp = self.path.with_name(self.path.name + ".tmp")
            with h5py.File(tmp, "w") as f:
                g = f.create_group(_GROUP)
                g.attrs["version"] = emcee.__version__
                g.attrs["nwalkers"] = self.nwalkers
                g.attrs["ndim"] = self.ndim
                g.attrs["has_blobs"] = False
                g.attrs["iteration"] = 0
                for k, v in attrs.items():
                    g.attrs[k] = v
                g.create_dataset("accepted", data=np.zeros(self.nwalkers))
                g.create_dataset("chain", (0, self.nwalkers, self.ndim), maxshape=(None, self.nwalkers, self.ndim),
                                 dtype=np.float64, chunks=(64, self.nwalkers, self.ndim))
                g.create_dataset("log_prob", (0, self.nwalkers), maxshape=(None, self.nwalkers), dtype=np.float64,
                                 chunks=(64, self.nwalkers))
            os.replace(tmp, self.path)
            self._stored = 0

        def flush(self):
            """Write the steps not yet in the file; the file is kept open and flushed (HDF5 H5Fflush), so that after
            a flush it is complete on disk. ``iteration`` is written last."""
            self._pending = 0
            self._last_flush = time.perf_counter()
            if self.path is None or self._stored == self.iteration:
                return
            import h5py

            if self._file is None:
                self._file = h5py.File(self.path, "a")
            a, b = self._stored, self.iteration
            g = self._file[_GROUP]
            g["chain"].resize(b, axis=0)
            g["log_prob"].resize(b, axis=0)
            g["chain"][a:b] = self.chain[a:b]
            g["log_prob"][a:b] = self.log_prob[a:b]
            g["accepted"][:] = self.accepted
            for i, v in enumerate(self.random_state):
                g.attrs[f"random_state_{i}"] = v
            g.attrs["iteration"] = b
            self._file.flush()
            self._stored = b

        def close(self):
            self.flush()
            if self._file is not None:
                self._file.close()
                self._file = None

        def load_file(self) -> dict:
            """Restore the chain, acceptance counts and random state from the file; returns its attributes."""
            import h5py

            try:
                with h5py.File(self.path, "r") as f:
                    g = f[_GROUP]
                    attrs = dict(g.attrs)
                    n = int(attrs["iteration"])
                    chain = np.asarray(g["chain"][:n])
                    logp = np.asarray(g["log_prob"][:n])
                    acc = np.asarray(g["accepted"][:])
            except (OSError, KeyError) as e:
                raise InputError(
                    f"cannot resume: the chain file is unreadable ({e}); delete it or run without --resume",
                    file=str(self.path),
                ) from None
            self.reset(int(attrs["nwalkers"]), int(attrs["ndim"]))
            self.grow(n, None)
            self.chain[:n] = chain
            self.log_prob[:n] = logp
            self.accepted = acc
            self.iteration = n
            self._stored = n
            rs = [attrs[k] for k in sorted((k for k in attrs if k.startswith("random_state_")),
                                           key=lambda s: int(s.rsplit("_", 1)[1]))]
            self.random_state = tuple(rs) if rs else None
            return attrs

    return _CheckpointBackend


# --- the chains -----------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class Chain:
    """Samples of theta from a sampler run.

    Attributes:
        sampler: ``emcee`` or ``nuts``.
        samples: (n_steps, n_chains, ndim) (emcee: walkers as chains; NUTS: independent chains, warm-up dropped).
        log_prob: (n_steps, n_chains).
        acceptance: per chain acceptance fraction (NUTS: mean acceptance probability).
        converged: the stopping rule was met; reason says why or why not.
        tau_history: (steps, max tau) at each check (emcee).
        timings: seconds.
        extra: sampler-specific statistics.
    """

    sampler: str
    samples: np.ndarray
    log_prob: np.ndarray
    acceptance: np.ndarray
    converged: bool
    reason: str
    tau_history: list
    timings: dict
    extra: dict
    resumed_from: int = 0


def _tau(x: np.ndarray, c: float = 5.0, dtype=np.float64) -> np.ndarray:
    """Integrated autocorrelation time per parameter of (n_steps, n_chains, ndim): the estimator of
    :func:`emcee.autocorr.integrated_time` (the normalised autocorrelation function of each chain by FFT, averaged
    over chains; tau = 1 + 2 sum_{t=1}^{M} rho(t) with Sokal's window, the smallest M >= c tau(M)), vectorised
    over chains (emcee's loops over them one at a time in Python, which made each convergence check of a long
    chain cost seconds).

    No reliability check is made here (the stopping rule N > 50 tau is the check, and it is reported), so nothing
    warns on a short chain. A chain that never moved (zero variance) carries no information on tau and is left
    out of the average; a parameter whose every chain is constant gets tau = inf.

    ``dtype``: the precision of the FFTs (the convergence checks use float32, half the cost: its relative error
    on tau, ~1e-6, is far below the 1% the stopping rule resolves; the reported tau is float64)."""
    x = np.asarray(x)
    if x.ndim == 1:
        x = x[:, None, None]
    elif x.ndim == 2:
        x = x[:, :, None]
    n = x.shape[0]
    if n < 2:
        return np.full(x.shape[-1], np.inf)
    out = _tau_lags(x, c, max(1, n // 4), dtype)
    redo = np.isnan(out)  # the window lies beyond n/4 lags (a chain far too short): all lags
    if redo.any():
        out[redo] = _tau_lags(x[:, :, redo], c, n - 1, dtype)
    return out


def _tau_lags(x: np.ndarray, c: float, lags: int, dtype=np.float64) -> np.ndarray:
    """_tau from the autocorrelation at lags 0..``lags`` only; NaN for a parameter whose window is not found
    there. Zero-padding a chain of n steps to P >= n + lags gives its linear autocorrelation at lags <= P - n
    exactly (the circular wrap-around only reaches larger lags): lags = n - 1 is the full function (emcee pads
    to 2 * the next power of two >= n); the convergence checks need lags up to c tau < n / 10 only."""
    import scipy.fft

    n, nch, nd = x.shape
    nfft = scipy.fft.next_fast_len(n + lags, real=True)
    out = np.empty(nd)
    # a group of parameters at a time, all its chains in one FFT along contiguous rows (memory ~64 MB a group)
    group = max(1, int(64e6 // (2 * np.dtype(dtype).itemsize * nfft * nch)))
    for g0 in range(0, nd, group):
        z = np.array(x[:, :, g0 : g0 + group].transpose(2, 1, 0), dtype=np.float64)  # (group, chains, n)
        z -= z.mean(axis=-1, keepdims=True)
        z = z.astype(dtype, copy=False)
        f = scipy.fft.rfft(z, n=nfft, axis=-1)
        acf = scipy.fft.irfft(f.real**2 + f.imag**2, n=nfft, axis=-1)[..., : lags + 1]
        del f
        for j in range(acf.shape[0]):
            a = acf[j]  # (chains, lags + 1)
            ok = a[:, 0] > 0
            if not ok.any():
                out[g0 + j] = np.inf
                continue
            rho = (a[ok] / a[ok, :1]).mean(axis=0, dtype=np.float64)
            taus = 2.0 * np.cumsum(rho) - 1.0
            m = np.arange(taus.size) < c * taus
            if m.all():  # no window within these lags (emcee: the first index, 0, when even all n lags pass)
                out[g0 + j] = np.nan if lags < n - 1 else taus[0]
            else:
                out[g0 + j] = taus[np.argmin(m)]
    return out


def _walkers(opts: PosteriorOptions, ndim: int) -> int:
    n = opts.walkers if opts.walkers is not None else max(32, 2 * ndim + 2)
    n += n % 2
    if n < 2 * ndim:
        raise InputError(
            f"posterior.walkers={n}: emcee needs at least 2 * ndim = {2 * ndim} walkers for {ndim} parameters",
            key="posterior.walkers",
        )
    need = max({"stretch": 1, "de": 2, "de_snooker": 3}[m.kind] for m in opts.moves)
    if n // 2 < need:
        raise InputError(
            f"posterior.walkers={n}: the moves {', '.join(sorted({m.kind for m in opts.moves}))} need at least "
            f"{2 * need} walkers (each half-ensemble moves against {need} walker(s) of the other)",
            key="posterior.walkers",
        )
    return n


def _snooker_move_class():
    import emcee

    class SnookerMove(emcee.moves.RedBlueMove):
        r"""The differential-evolution snooker update (ter Braak & Vrugt 2008, Stat. Comput. 18, 435), vectorised
        over the walkers of a half-ensemble.

        For a walker x and three distinct walkers z, z1, z2 of the complementary half: e = (x - z)/|x - z|,
        x' = x + gamma e [(z1 - z2) . e], accepted with the extra factor (|x' - z| / |x - z|)^(ndim - 1) (the
        Jacobian of the polar coordinates about z: the proposal lives on the line through z and x). It is
        reversible because z1 and z2 are exchangeable (the reverse jump is the forward one with them swapped).

        Not emcee's own DESnookerMove: in emcee 3.1.6 that divides x - z by |x - z|^(1/2) instead of |x - z| and
        uses the exponent (ndim - 1)/2 (fixed upstream after 3.1.6, dfm/emcee pull request 531); the jump then
        scales with |x - z| and is not reversible, so that version does not leave the posterior invariant.
        """

        def __init__(self, gammas: float = 1.7, **kwargs):
            self.gammas = float(gammas)
            super().__init__(**kwargs)

        def get_proposal(self, s, c, random):
            c = np.concatenate(c, axis=0)
            ns, ndim = s.shape
            if c.shape[0] < 3:
                raise ValueError("the snooker move needs at least 3 walkers in the complementary half-ensemble")
            pick = np.argsort(random.rand(ns, c.shape[0]), axis=1)[:, :3]  # 3 distinct walkers per proposal
            z, z1, z2 = c[pick[:, 0]], c[pick[:, 1]], c[pick[:, 2]]
            delta = s - z
            r = np.sqrt(np.einsum("ij,ij->i", delta, delta))
            ok = r > 0
            e = delta / np.where(ok, r, 1.0)[:, None]
            q = s + (self.gammas * np.einsum("ij,ij->i", z1 - z2, e))[:, None] * e
            dq = q - z
            r_new = np.sqrt(np.einsum("ij,ij->i", dq, dq))
            with np.errstate(divide="ignore"):
                factor = (ndim - 1.0) * (np.log(r_new) - np.log(np.where(ok, r, 1.0)))
            # x on top of z (probability zero): no move
            return np.where(ok[:, None], q, s), np.where(ok, factor, 0.0)

    return SnookerMove


def _emcee_moves(opts: PosteriorOptions) -> list:
    """The emcee move mixture of ``opts.moves``: [(move, weight)], the weights normalised. ``de_snooker`` is
    :func:`_snooker_move_class` (see there why not emcee's DESnookerMove)."""
    import emcee

    cls = {"stretch": emcee.moves.StretchMove, "de": emcee.moves.DEMove, "de_snooker": _snooker_move_class()}
    total = sum(m.weight for m in opts.moves)
    return [(cls[m.kind](**m.params()), m.weight / total) for m in opts.moves]


def _split_sizes(nwalkers: int) -> tuple[int, ...]:
    """The numbers of walkers the moves propose at once: the two halves of the ensemble."""
    return tuple(sorted({nwalkers // 2, nwalkers - nwalkers // 2}))


def _options_fingerprint(lp: LogPosterior, opts: PosteriorOptions, nwalkers: int) -> dict:
    import hashlib
    import json

    key = {
        "names": list(lp.prior.names),
        "nwalkers": nwalkers,
        "priors": opts.priors.model_dump(),
        "init_scale": opts.init_scale,
        "seed": opts.seed,
        "moves": [m.model_dump() for m in opts.moves],
        "y_sha256": hashlib.sha256(np.ascontiguousarray(lp.problem.y, dtype=np.float64).tobytes()).hexdigest(),
        "noise_scale": lp.noise_scale,
    }
    return {"fingerprint": hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()}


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
    """Sample with emcee until converged (N > 50 tau, tau stable to 1%) or the step cap.

    Args:
        lp: the log-posterior.
        theta0: the least-squares solution (unconstrained coordinates).
        opts: options (walkers, convergence, seed...).
        chain_path: the HDF5 file of the chain (None: in memory only).
        resume: continue the chain stored in ``chain_path`` (it must come from the same problem and options).
        progress: callback receiving a line per check.
        vectorize: evaluate the walkers in one vmapped call (True) or one at a time (False, for benchmarks).
        max_steps: override of the step cap (benchmarks/tests).
    """
    import emcee

    opts = opts or PosteriorOptions()
    conv = opts.convergence
    cap = int(max_steps or conv.max_steps)
    say = progress or (lambda m: None)
    ndim = lp.ndim
    nw = _walkers(opts, ndim)
    path = None if chain_path is None else pathlib.Path(chain_path)
    backend = _emcee_backend_class()(path, opts.checkpoint_every)
    fp = _options_fingerprint(lp, opts, nw)
    t0 = time.perf_counter()
    sizes = _split_sizes(nw)
    if vectorize:
        f = lp.numpy_batched(max(sizes), sizes=sizes)
    else:
        y, w = jnp.asarray(lp.problem.y), jnp.asarray(lp.problem.weight)
        single = lp.single

        def f(x):
            return float(single(np.asarray(x, dtype=np.float64), y, w))

    sampler = emcee.EnsembleSampler(nw, ndim, f, vectorize=vectorize, backend=backend, moves=_emcee_moves(opts))
    resumed_from = 0
    start_info: dict = {}
    if resume and path is not None and path.exists():
        attrs = backend.load_file()
        if attrs.get("fingerprint") != fp["fingerprint"]:
            raise InputError(
                "cannot resume: the stored chain comes from another problem, prior, seed or walker count; "
                "delete it or run without --resume",
                file=str(path),
            )
        resumed_from = backend.iteration
        if resumed_from == 0:
            resume = False
        else:
            state = emcee.State(backend.chain[resumed_from - 1].copy(), log_prob=backend.log_prob[resumed_from - 1].copy(),
                                random_state=backend.random_state)
            say(f"resuming the chain at step {resumed_from} ({path})")
    elif resume and path is not None:
        say(f"no chain to resume at {path}: starting a new one")
        resume = False
    if not resume:
        rng = np.random.default_rng(opts.seed)
        start, start_info = _start_point(lp, theta0)
        L = _laplace_factor(lp, start)
        p0 = start[None, :] + opts.init_scale * rng.standard_normal((nw, ndim)) @ L.T
        backend.reset(nw, ndim)
        if path is not None:
            backend.create_file(fp)
        state = emcee.State(p0, random_state=np.random.RandomState(opts.seed).get_state())
    t_setup = time.perf_counter() - t0
    tau_hist = []
    converged = False
    reason = ""
    t1 = time.perf_counter()
    discard = 0

    def burn(it, prev):
        # a burn-in of burn_in_tau * (the previous estimate of tau), at most half of the chain
        return int(min(it // 2, conv.burn_in_tau * np.max(prev))) if prev is not None else it // 2

    import concurrent.futures

    clock = {"checks": 0.0, "wait": 0.0}

    def tau_of(x):
        t = time.perf_counter()
        out = _tau(x, dtype=np.float32)
        clock["checks"] += time.perf_counter() - t
        return out

    def due(it, last, prev):
        """Whether the check at step ``it`` estimates tau (the estimate costs an FFT of the whole chain).
        A check is skipped, as certain to fail, while N < _CHECK_NEAR * 50 tau of the previous estimate, unless the
        chain has grown by _CHECK_GROWTH since that estimate (tau may have grown, or shrunk)."""
        if prev is None or last is None or it >= _CHECK_GROWTH * last:
            return True
        return it - burn(it, prev) >= _CHECK_NEAR * conv.min_tau_multiple * np.max(prev)

    # The estimate of tau made at a check is judged at the next check (check_every steps later), and computed in
    # a worker thread meanwhile (the FFTs release the GIL): on a free core the checks cost no wall time. The
    # estimates are the ones a run judging each at once would make (same steps, same burn-in); a chain that meets
    # the rule at step s stops at s + check_every (or at the cap, where the last estimate is judged at once).
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=1)
    chk = {"old_tau": None, "last_est": None, "pending": None, "result": None}

    def judge(quiet=False):
        """Judge the pending estimate; True when the rule is met (chk['result'] holds (step, burn-in, tau))."""
        it_e, d, fut = chk["pending"]
        chk["pending"] = None
        t = time.perf_counter()
        tau = fut.result() if isinstance(fut, concurrent.futures.Future) else fut
        clock["wait"] += time.perf_counter() - t
        kept = it_e - d
        prev = chk["old_tau"]
        ok_len = bool(np.all(kept > conv.min_tau_multiple * tau))
        ok_stable = prev is not None and bool(np.all(np.abs(prev - tau) / tau < conv.tau_rel_change))
        chk["old_tau"] = tau
        chk["result"] = (it_e, d, tau)
        if not quiet:
            tau_hist.append((it_e, float(np.max(tau))))
            say(f"emcee step {it_e}/{cap}: max tau {np.max(tau):.1f}, kept N / ({conv.min_tau_multiple:g} tau) "
                f"{kept / (conv.min_tau_multiple * np.max(tau)):.2f}, acceptance "
                f"{float(np.mean(backend.accepted / max(backend.iteration, 1))):.2f}")
        return ok_len and ok_stable

    def check(it, now=False, quiet=False):
        """At a check (step ``it``, a multiple of check_every): judge the previous estimate, then start one at it
        if it is due. True when the rule is met."""
        if chk["pending"] is not None and judge(quiet):
            return True
        if due(it, chk["last_est"], chk["old_tau"]):
            chk["last_est"] = it
            d = burn(it, chk["old_tau"])
            x = backend.chain[d:it]  # rows the sampler never writes again
            chk["pending"] = (it, d, tau_of(x) if now else pool.submit(tau_of, x))
        return False

    def converged_reason():
        it_e, d, _ = chk["result"]
        return (f"N = {it_e - d} steps after a burn-in of {d} > {conv.min_tau_multiple:g} tau for every "
                f"parameter, and tau changed by < {100 * conv.tau_rel_change:g}% since the previous check "
                f"(estimate at step {it_e})")

    if backend.iteration >= conv.check_every:  # resuming: the checks the interrupted run made, again
        for c in range(conv.check_every, backend.iteration + 1, conv.check_every):
            if check(c, now=True, quiet=True):
                converged = True
                break
    try:
        while not converged and backend.iteration < cap:
            n = min(conv.check_every - backend.iteration % conv.check_every, cap - backend.iteration)
            state = sampler.run_mcmc(state, n, skip_initial_state_check=True)
            backend.flush()
            it = backend.iteration
            if it % conv.check_every == 0 and check(it):
                converged = True
        if not converged and chk["pending"] is not None:  # at the cap: the last estimate, at once
            converged = judge()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        backend.close()
    if converged:
        reason = converged_reason()
        discard = chk["result"][1]
    else:
        it = backend.iteration
        if chk["result"] is not None and chk["result"][0] == it:
            _, discard, tau = chk["result"]
        elif it >= 4:
            discard = burn(it, chk["old_tau"])
            tau = tau_of(backend.chain[discard:it])
        else:
            discard, tau = 0, np.full(ndim, np.inf)
        kept = it - discard
        bad = [lp.prior.names[i] for i in np.nonzero(~(kept > conv.min_tau_multiple * tau))[0]]
        reason = (f"NOT CONVERGED: stopped at the step cap ({cap}): N = {kept} steps after burn-in <= "
                  f"{conv.min_tau_multiple:g} tau for {len(bad)} parameter(s)"
                  + (f" ({', '.join(bad[:5])}{', ...' if len(bad) > 5 else ''})" if bad else "")
                  + ("" if bad else f"; tau still changing by > {100 * conv.tau_rel_change:g}%"))
    it = backend.iteration
    t_sample = time.perf_counter() - t1
    return Chain(
        sampler="emcee",
        samples=backend.chain[:it].copy(),
        log_prob=backend.log_prob[:it].copy(),
        acceptance=backend.accepted / max(it, 1),
        converged=converged,
        reason=reason,
        tau_history=tau_hist,
        timings={"setup_s": t_setup, "sampling_s": t_sample, "tau_checks_s": clock["checks"],
                 "tau_checks_wait_s": clock["wait"]},
        extra={"walkers": nw, "steps": it, "burn_in": discard, "vectorized": vectorize,
               "moves": [m.model_dump(exclude_none=True) for m in opts.moves],
               "chain_file": None if path is None else str(path), "start": start_info},
        resumed_from=resumed_from,
    )


def _split_rhat(x: np.ndarray) -> np.ndarray:
    """Split-R-hat per parameter of (n, chains, ndim) (Gelman et al., BDA3 eq. 11.4)."""
    n = x.shape[0] // 2
    if n < 2:
        return np.full(x.shape[-1], np.inf)
    s = np.concatenate([x[:n], x[n : 2 * n]], axis=1)
    m = s.mean(axis=0)
    w = s.var(axis=0, ddof=1).mean(axis=0)
    b = n * m.var(axis=0, ddof=1)
    var = (n - 1) / n * w + b / n
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.sqrt(var / w)


def run_nuts(
    lp: LogPosterior,
    theta0: np.ndarray,
    opts: PosteriorOptions | None = None,
    *,
    progress: Callable[[str], None] | None = None,
) -> Chain:
    """NUTS (blackjax) on the same log-density: window adaptation per chain, then ``nuts.samples`` draws per
    chain, chains vmapped. Converged when split-R-hat < ``nuts.max_rhat`` and N > 50 tau for every parameter."""
    import blackjax

    opts = opts or PosteriorOptions()
    no = opts.nuts
    say = progress or (lambda m: None)
    y, w = jnp.asarray(lp.problem.y), jnp.asarray(lp.problem.weight)

    def logdensity(theta):
        return lp.fn(theta, y, w)

    t0 = time.perf_counter()
    rng = np.random.default_rng(opts.seed)
    start, start_info = _start_point(lp, theta0, y, w)
    L = _laplace_factor(lp, start)
    inits = jnp.asarray(start[None] + opts.init_scale * rng.standard_normal((no.chains, lp.ndim)) @ L.T)
    keys = jax.random.split(jax.random.key(opts.seed), 2 * no.chains)

    @jax.jit
    def one_chain(key_warm, key_sample, x0):
        warm = blackjax.window_adaptation(blackjax.nuts, logdensity, target_acceptance_rate=no.target_accept)
        (state, params), _ = warm.run(key_warm, x0, num_steps=no.warmup)
        kernel = blackjax.nuts(logdensity, **params).step

        def body(st, k):
            st, info = kernel(k, st)
            return st, (st.position, st.logdensity, info.acceptance_rate, info.num_integration_steps,
                        info.is_divergent)

        _, (pos, logd, acc, nsteps, div) = jax.lax.scan(body, state, jax.random.split(key_sample, no.samples))
        return pos, logd, acc, nsteps, div, params["step_size"]

    say(f"NUTS: {no.chains} chains x ({no.warmup} warm-up + {no.samples} draws), {lp.ndim} parameters")
    out = jax.vmap(one_chain)(keys[: no.chains], keys[no.chains :], inits)
    pos, logd, acc, nsteps, div, step = (np.asarray(o) for o in jax.block_until_ready(out))
    t = time.perf_counter() - t0
    samples = np.swapaxes(pos, 0, 1)  # (n, chains, ndim)
    tau = _tau(samples)
    rhat = _split_rhat(samples)
    n = samples.shape[0]
    ok_tau = bool(np.all(n > opts.convergence.min_tau_multiple * tau))
    ok_rhat = bool(np.all(rhat < no.max_rhat))
    converged = ok_tau and ok_rhat
    reason = (f"split-R-hat max {np.max(rhat):.4f} (limit {no.max_rhat}), N = {n} vs "
              f"{opts.convergence.min_tau_multiple:g} tau max {opts.convergence.min_tau_multiple * np.max(tau):.1f}")
    if int(div.sum()):
        reason += f"; {int(div.sum())} divergent transitions"
    return Chain(
        sampler="nuts",
        samples=samples,
        log_prob=np.swapaxes(logd, 0, 1),
        acceptance=acc.mean(axis=1),
        converged=converged,
        reason=("converged: " if converged else "not converged: ") + reason,
        tau_history=[],
        timings={"setup_s": 0.0, "sampling_s": t},
        extra={"chains": no.chains, "warmup": no.warmup, "draws": no.samples, "step_size": step.tolist(),
               "mean_integration_steps": float(nsteps.mean()), "divergences": int(div.sum()),
               "rhat_max": float(np.max(rhat)), "start": start_info},
    )


# --- the summary ----------------------------------------------------------------------------------------------


# rows per call of the quantity map: every call has this shape (the last chunk padded), so it is compiled once and
# found in the persistent compilation cache by later runs whatever the chain's length
_Q_CHUNK = 2048
_QFN_CACHE: dict[int, tuple[Any, Callable]] = {}


def _quantity_fn(param):
    """theta -> dict of the reported physical quantities, plus the common length scale ``sigma_s_common`` (the
    geometric mean of sigma_s' over the fit wavelengths: sigma_a = sigma_s' (1 - alpha')/alpha' shares it).
    One jitted function per parametrisation (re-used by the summary and the corner plot)."""
    hit = _QFN_CACHE.get(id(param))
    if hit is not None and hit[0] is param:
        return hit[1]

    def q(theta):
        d = dict(param.quantities(theta))
        d["sigma_s_common"] = jnp.exp(jnp.mean(jnp.log(d["sigma_s_prime"])))
        return d

    fn = jax.jit(jax.vmap(q))
    if len(_QFN_CACHE) > 4:
        _QFN_CACHE.clear()
    _QFN_CACHE[id(param)] = (param, fn)
    return fn


def _quantities(param, theta: np.ndarray) -> dict[str, np.ndarray]:
    """The quantities of :func:`_quantity_fn` for rows theta (n, ndim), in chunks of _Q_CHUNK rows."""
    qfn = _quantity_fn(param)
    theta = np.asarray(theta, dtype=np.float64)
    n = theta.shape[0]
    parts = []
    for i in range(0, n, _Q_CHUNK):
        chunk = theta[i : i + _Q_CHUNK]
        k = chunk.shape[0]
        if k < _Q_CHUNK:
            chunk = np.concatenate([chunk, np.repeat(chunk[-1:], _Q_CHUNK - k, axis=0)])
        parts.append({key: np.asarray(v)[:k] for key, v in qfn(chunk).items()})
    return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}


def _width(x: np.ndarray, log: bool) -> np.ndarray:
    """Half the central 68% width along axis 0 (of ln x for positive quantities)."""
    if log:
        x = np.log(np.maximum(x, 1e-300))
    lo, hi = np.percentile(x, [16.0, 84.0], axis=0)
    return 0.5 * (hi - lo)


def _to_list(a):
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 0:
        v = float(a)
        return v if math.isfinite(v) else None
    return [None if not math.isfinite(v) else float(v) for v in a.ravel().tolist()] if a.ndim == 1 else [
        _to_list(r) for r in a
    ]


@dataclasses.dataclass(frozen=True, eq=False)
class PosteriorResult:
    """The posterior summary (see :meth:`to_json` for the fit.json section)."""

    chain: Chain
    names: tuple[str, ...]
    tau: np.ndarray
    ess: np.ndarray
    discard: int
    thin: int
    quantities: dict[str, dict[str, Any]]
    identifiability: dict[str, Any]
    predictive: dict[str, np.ndarray]
    flat_theta: np.ndarray
    prior: Prior
    parametrisation: dict[str, Any]
    noise: str
    wavelength_nm: np.ndarray
    timings: dict
    fit: Any = None  # the least-squares result whose problem was sampled (a B-spline refit under ``auto``)

    @property
    def converged(self) -> bool:
        return self.chain.converged

    @property
    def min_ess(self) -> float:
        """Smallest ESS over the sampled parameters and the reported physical quantities."""
        q = [np.nanmin(np.atleast_1d(v["ess"])) for v in self.quantities.values() if v.get("ess") is not None]
        return float(min([np.min(self.ess)] + q))

    def to_json(self) -> dict:
        c = self.chain
        return {
            "converged": bool(c.converged),
            "status": c.reason,
            "sampler": c.sampler,
            "parametrisation": self.parametrisation,
            "noise": self.noise,
            "steps": int(c.samples.shape[0]),
            "chains": int(c.samples.shape[1]),
            "resumed_from_step": int(c.resumed_from),
            "discard": self.discard,
            "thin": self.thin,
            "acceptance_fraction": _to_list(np.mean(c.acceptance)),
            "acceptance_fraction_per_chain": _to_list(c.acceptance),
            "tau": {n: _to_list(t) for n, t in zip(self.names, self.tau)},
            "ess": {n: _to_list(e) for n, e in zip(self.names, self.ess)},
            "min_ess": _to_list(self.min_ess),
            "priors": dict(self.prior.description),
            "quantities": {
                k: {kk: (_to_list(vv) if isinstance(vv, np.ndarray) else vv) for kk, vv in v.items()}
                for k, v in self.quantities.items()
            },
            "identifiability": self.identifiability,
            "sampler_statistics": c.extra,
            "timings": {**c.timings, **self.timings},
        }


def summarise(lp: LogPosterior, chain: Chain, opts: PosteriorOptions | None = None, *,
              fisher_theta: np.ndarray | None = None) -> PosteriorResult:
    """Burn-in, thinning, tau/ESS, percentiles in physical units, identifiability and predictive band."""
    opts = opts or PosteriorOptions()
    t0 = time.perf_counter()
    param = lp.problem.param
    names = lp.prior.names
    x = chain.samples
    discard = int(chain.extra.get("burn_in", 0))
    discard = min(discard, x.shape[0] // 2)
    post = x[discard:]
    tau = _tau(post)
    n_kept = post.shape[0]
    ess = n_kept * post.shape[1] / tau
    thin = opts.thin if isinstance(opts.thin, int) else max(1, int(np.min(tau) / 4))
    thinned = post[::thin]
    flat = thinned.reshape(-1, x.shape[-1])
    # posterior quantities (chunked: bounded memory, one compiled shape)
    qpost = _quantities(param, flat)
    # prior draws through the same map
    rng = np.random.default_rng(opts.seed + 1)
    prior_theta = lp.prior.sample(rng, opts.prior_draws)
    qprior = _quantities(param, prior_theta)
    nsteps_t, nch = thinned.shape[0], thinned.shape[1]
    quantities: dict[str, dict[str, Any]] = {}
    from naraehon_fit.fit.core import DESCRIPTIONS, UNITS

    for k, v in qpost.items():
        if np.all(np.ptp(v, axis=0) == 0):  # a fixed parameter
            continue
        pc = np.percentile(v, _PCTS, axis=0)
        qchain = v.reshape((nsteps_t, nch) + v.shape[1:]).reshape(nsteps_t, nch, -1)
        if nsteps_t >= 4:
            tq = _tau(qchain)
            essq = (nsteps_t * nch / tq).reshape(v.shape[1:])
        else:
            essq = np.full(v.shape[1:], np.nan)
        quantities[k] = {
            "unit": UNITS.get(k, "mm^-1" if k == "sigma_s_common" else "1"),
            "description": DESCRIPTIONS.get(k, "geometric mean of sigma_s' over the fit wavelengths (the common "
                                               "length scale of sigma_a and sigma_s')" if k == "sigma_s_common" else ""),
            "median": pc[2],
            "p16": pc[1],
            "p84": pc[3],
            "p2.5": pc[0],
            "p97.5": pc[4],
            "ess": essq,
        }
    ident = _identifiability(lp, param, names, flat, qpost, qprior, opts, fisher_theta)
    pred = _predictive(lp, flat, opts, rng)
    basis = param.model.spectral_basis
    parametrisation = {
        "spectral_basis": basis,
        "n_basis": int(param.model.n_basis) if basis == "bspline" else None,
        "n_parameters": len(names),
        "grain_law": param.model.grain_law,
        "d_ref_um": float(param.d_ref_um),
    }
    noise = ("Gaussian, the measurement std" if lp.problem.weighted
             else f"Gaussian, plug-in std = the least-squares residual scale {lp.noise_scale:.4g}")
    return PosteriorResult(
        chain=chain, names=names, tau=tau, ess=ess, discard=discard, thin=thin, quantities=quantities,
        identifiability=ident, predictive=pred, flat_theta=flat, prior=lp.prior, parametrisation=parametrisation,
        noise=noise, wavelength_nm=np.asarray(lp.problem.wavelength_nm), timings={"summary_s": time.perf_counter() - t0},
    )


def _identifiability(lp, param, names, flat, qpost, qprior, opts, fisher_theta) -> dict:
    wl = np.asarray(param.wavelength_nm)
    out: dict[str, Any] = {}
    # 1. set by the prior. sigma_a, sigma_s' and sigma_t' are judged by their common scale (sigma_s'): their own
    # prior widths also contain the albedo's prior, which the data may well have replaced.
    by_prior = []
    table = {}

    def where(flag):
        if flag.size == wl.size:
            lst = [f"{lam:g}" for lam in wl[flag]]
            unit = " nm"
        else:
            lst, unit = [str(i) for i in np.nonzero(flag)[0]], ""
        return f"{int(flag.sum())}/{flag.size}: {', '.join(lst[:6])}{', ...' if len(lst) > 6 else ''}{unit}"

    for k, v in qpost.items():
        if k not in qprior or np.all(np.ptp(v, axis=0) == 0):
            continue
        log = k in _POSITIVE
        wpost = np.atleast_1d(_width(v, log))
        wprior = np.atleast_1d(_width(qprior[k], log))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(wprior > 0, wpost / wprior, np.nan)
        table[k] = {"posterior_over_prior_width": _to_list(ratio), "set_by_prior": [bool(b) for b in ratio > opts.prior_dominated],
                    "scale": "log" if log else "linear"}
    scale_flag = np.asarray(table.get("sigma_s_prime", {}).get("set_by_prior", []), dtype=bool)
    for k, t in table.items():
        if k in _SCALED and scale_flag.size:
            t["set_by_prior_via_common_scale"] = [bool(b) for b in scale_flag]
            if scale_flag.any():
                by_prior.append(f"{k} in its scale, common to sigma_a and sigma_s' ({where(scale_flag)})")
            continue
        flag = np.asarray(t["set_by_prior"], dtype=bool)
        if flag.any():
            by_prior.append(k if flag.size == 1 else f"{k} ({where(flag)})")
    out["set_by_prior"] = by_prior
    out["width_ratio"] = table
    out["width_rule"] = (f"set by the prior: the posterior 68% half-width (of ln x for positive quantities) exceeds "
                         f"{opts.prior_dominated:g} of the prior's; sigma_a, sigma_s' and sigma_t' are judged by their "
                         f"common length scale, sigma_s' (sigma_a = sigma_s' (1 - alpha')/alpha')")
    cs = table.get("sigma_s_common")
    if cs is not None:
        out["common_scale"] = {
            "quantity": "sigma_s_common = exp(mean over lambda of ln sigma_s')",
            "posterior_over_prior_width": cs["posterior_over_prior_width"][0],
            "set_by_prior": cs["set_by_prior"][0],
        }
    # 2. correlated pairs (sampled parameters)
    pairs = []
    if flat.shape[0] > 2:
        sd = flat.std(axis=0)
        ok = sd > 0
        c = np.corrcoef(flat[:, ok].T) if ok.sum() > 1 else np.zeros((0, 0))
        idx = np.nonzero(ok)[0]
        iu = np.triu_indices(c.shape[0], 1)
        strong = np.abs(c[iu]) > opts.corr_threshold
        order = np.argsort(-np.abs(c[iu][strong]))
        for j in order:
            a, b = iu[0][strong][j], iu[1][strong][j]
            pairs.append({"a": names[idx[a]], "b": names[idx[b]], "corr": float(c[a, b])})
    out["correlated_pairs"] = pairs[:50]
    out["n_correlated_pairs"] = len(pairs)
    out["corr_threshold"] = opts.corr_threshold
    # 3. Fisher information J^T J of the (scaled) residuals at the posterior median
    th = np.median(flat, axis=0) if fisher_theta is None else np.asarray(fisher_theta)
    jac = np.asarray(lp.jacobian(jnp.asarray(th)))
    s, vt = (np.linalg.svd(jac, full_matrices=False)[i] for i in (1, 2))
    rel = s / s[0] if s.size and s[0] > 0 else s
    sing = []
    for i in np.nonzero(rel < opts.fisher_rcond)[0]:
        v = vt[i]
        top = np.argsort(-np.abs(v))[:6]
        sing.append({"relative_singular_value": float(rel[i]),
                     "direction": {names[j]: float(v[j]) for j in top if abs(v[j]) > 0.05}})
    out["fisher"] = {"relative_singular_values": _to_list(rel), "rcond": opts.fisher_rcond,
                     "singular_directions": sing, "at": "posterior median of theta"}
    # 4. at a bound (in the sigmoid's image; for alpha' only within 1e-6 of 0 or 1, i.e. sigma_a/sigma_s' < 1e-6)
    at = []
    p = 1.0 / (1.0 + np.exp(-np.clip(flat, -700, 700)))
    lo, hi = np.percentile(p, [2.5, 97.5], axis=0)
    for i, n in enumerate(names):
        tol = _ALBEDO_BOUND_TOL if n.startswith("logit_albedo") else _BOUND_TOL
        if lo[i] < tol:
            at.append({"parameter": n, "bound": "lower"})
        elif hi[i] > 1 - tol:
            at.append({"parameter": n, "bound": "upper"})
    out["at_bound"] = at
    return out


def _predictive(lp, flat, opts, rng) -> dict[str, np.ndarray]:
    """Percentiles of y_rep = model(theta) + noise over posterior draws, per measurement and wavelength."""
    n = min(opts.predictive_draws, flat.shape[0])
    idx = rng.choice(flat.shape[0], n, replace=False)
    pred = np.asarray(jax.jit(jax.vmap(lp.problem.predict_all))(jnp.asarray(flat[idx])))
    sd = lp.noise_scale / np.asarray(lp.problem.weight)
    rep = pred + rng.standard_normal(pred.shape) * sd[None]
    pm = np.percentile(pred, _PCTS, axis=0)
    pr = np.percentile(rep, _PCTS, axis=0)
    return {"model_p2.5": pm[0], "model_p50": pm[2], "model_p97.5": pm[4],
            "p2.5": pr[0], "p16": pr[1], "p50": pr[2], "p84": pr[3], "p97.5": pr[4]}


# --- the whole step -------------------------------------------------------------------------------------------


def posterior_problem(fit_result, opts: PosteriorOptions, *, fit_options=None, progress=None):
    """The (problem, theta0, noise_scale, note) to sample for a least-squares result under ``opts``.

    ``parametrisation: auto`` keeps the fit's own parametrisation unless emcee would have more than
    ``max_emcee_dim`` dimensions: then the series is refitted by least squares with a B-spline spectral basis of
    ``n_basis`` coefficients, and that is sampled."""
    problem = fit_result.problem
    model = problem.param.model
    switch = opts.parametrisation == "bspline" or (
        opts.parametrisation == "auto" and opts.sampler == "emcee" and problem.param.size > opts.max_emcee_dim
    )
    note = "the least-squares fit's parametrisation"
    if switch and not (model.spectral_basis == "bspline" and model.n_basis == opts.n_basis):
        from naraehon_fit.fit.core import FitOptions, fit_pigment

        say = progress or (lambda m: None)
        new_model = model.model_copy(update={"spectral_basis": "bspline", "n_basis": opts.n_basis})
        fit_opts = fit_options or FitOptions(
            wavelength_nm={"start": float(problem.wavelength_nm[0]), "stop": float(problem.wavelength_nm[-1]),
                           "step": float(np.diff(problem.wavelength_nm).mean()) if problem.wavelength_nm.size > 1 else 1.0}
        )
        say(f"posterior: {problem.param.size} parameters are too many for emcee; refitting with a B-spline basis "
            f"of {opts.n_basis} coefficients")
        fit_result = fit_pigment(list(problem.measurements), new_model, fit_opts)
        problem = fit_result.problem
        note = (f"B-spline spectral basis with {opts.n_basis} coefficients (refitted by least squares; the fit's own "
                f"parametrisation had too many dimensions for emcee)")
    noise = 1.0 if problem.weighted else float(fit_result.residual_scale)
    return problem, np.asarray(fit_result.theta, dtype=np.float64), noise, note, fit_result


def sample_posterior(
    fit_result,
    opts: PosteriorOptions | None = None,
    *,
    out_dir: str | os.PathLike | None = None,
    resume: bool = False,
    progress: Callable[[str], None] | None = None,
    fit_options=None,
) -> PosteriorResult:
    """Sample the posterior of a least-squares fit and summarise it (the ``fit-pigment`` posterior step).
    ``fit_options`` (the config's ``fit:``) are used for a B-spline refit under ``parametrisation: auto``.

    The emcee chain is stored in ``out_dir/posterior_chain.h5`` (emcee's HDF5 layout); ``resume`` continues it.
    """
    opts = opts or PosteriorOptions()
    problem, theta0, noise, note, used = posterior_problem(fit_result, opts, fit_options=fit_options,
                                                           progress=progress)
    prior = build_prior(problem.param, opts.priors)
    lp = make_log_posterior(problem, prior, noise)
    if opts.sampler == "emcee":
        path = None if out_dir is None else pathlib.Path(out_dir) / CHAIN_FILE
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
        chain = run_emcee(lp, theta0, opts, chain_path=path, resume=resume, progress=progress)
    else:
        chain = run_nuts(lp, theta0, opts, progress=progress)
    res = summarise(lp, chain, opts)
    res.parametrisation["note"] = note
    return dataclasses.replace(res, fit=used)


# --- plots ----------------------------------------------------------------------------------------------------


def write_corner(res: PosteriorResult, path: str | os.PathLike, n_wavelengths: int = 3) -> pathlib.Path:
    """corner.png: the non-spectral parameters and alpha', sigma_t' at a few representative wavelengths
    (the quartiles of the fit range), from the thinned posterior draws. Written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import corner
    import matplotlib.pyplot as plt

    flat = res.flat_theta
    # recompute the quantities on the kept draws (cheap) through the stored summary's map
    lp_param = None if res.fit is None else res.fit.problem.param
    if lp_param is None:
        raise ValueError("write_corner needs a result from sample_posterior")
    q = _quantities(lp_param, flat[:20000])
    wl = res.wavelength_nm
    picks = np.unique(np.round(np.linspace(0, wl.size - 1, n_wavelengths + 2)[1:-1]).astype(int))
    cols, labels = [], []
    for k in ("eta", "eta_A", "eta_B", "m_ref", "beta", "k", "gamma"):
        if k in q and np.ndim(q[k]) == 1 and np.std(q[k]) > 0:
            cols.append(q[k])
            labels.append(k)
    if "scale" in q:
        for j in range(q["scale"].shape[1]):
            cols.append(q["scale"][:, j])
            labels.append(f"scale[{j}]")
    for i in picks:
        cols.append(q["albedo"][:, i])
        labels.append(f"alpha'({wl[i]:g} nm)")
        cols.append(np.log10(q["sigma_t"][:, i]))
        labels.append(f"log10 sigma_t'({wl[i]:g} nm)")
    data = np.stack(cols, axis=1)
    keep = np.ptp(data, axis=0) > 1e-12 * np.maximum(np.abs(data).max(axis=0), 1e-300)  # corner needs a range
    data, labels = data[:, keep], [lab for lab, k in zip(labels, keep) if k]
    fig = corner.corner(data, labels=labels, quantiles=[0.16, 0.5, 0.84], show_titles=True, title_fmt=".3g",
                        label_kwargs={"fontsize": 8}, title_kwargs={"fontsize": 7})
    fig.suptitle(f"posterior ({res.chain.sampler}, {'converged' if res.converged else 'NOT CONVERGED'})", y=1.0)
    path = pathlib.Path(path)
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=80)
    plt.close(fig)
    os.replace(tmp, path)
    return path
