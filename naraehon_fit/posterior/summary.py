"""The posterior summary: burn-in, thinning, tau and ESS, percentiles in physical units, identifiability, and the
posterior predictive band.

tau, acceptance fraction and ESS = N_kept * n_chains / tau per sampled parameter; median, 16/84 and 2.5/97.5
percentiles of every physical quantity (the fitter's ``quantities`` of theta, plus the common length scale
``sigma_s_common``) with its ESS; the identifiability section (:mod:`naraehon_fit.posterior.identifiability`);
a posterior predictive band per measurement and wavelength.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Float

from naraehon_fit.fit import DESCRIPTIONS, UNITS
from naraehon_fit.posterior.autocorr import integrated_time
from naraehon_fit.posterior.chain import Chain
from naraehon_fit.posterior.density import LogPosterior
from naraehon_fit.posterior.drift import Drift, chain_drift
from naraehon_fit.posterior.identifiability import identifiability, to_list
from naraehon_fit.posterior.options import PosteriorOptions
from naraehon_fit.posterior.priors import Prior

__all__ = ["PosteriorResult", "physical_quantities", "summarise"]

_PCTS = (2.5, 16.0, 50.0, 84.0, 97.5)
# rows per call of the quantity map: every call has this shape (the last chunk padded), so it is compiled once and
# found in the persistent compilation cache by later runs whatever the chain's length
_Q_CHUNK = 2048
_QFN_CACHE: dict[int, tuple[Any, Callable]] = {}
_COMMON_UNIT = "mm^-1"
_COMMON_DESCRIPTION = (
    "geometric mean of sigma_s' over the fit wavelengths (the common length scale of sigma_a and sigma_s')"
)


@dataclasses.dataclass(frozen=True, eq=False)
class PosteriorResult:
    """The posterior summary (see :meth:`to_json` for the fit.json section).

    Attributes:
        chain: the sampler's :class:`~naraehon_fit.posterior.chain.Chain`.
        names: theta's entries.
        tau, ess: (ndim,) of the kept chain (steps; draws).
        discard, thin: the burn-in dropped and the thinning of the kept draws.
        quantities: per physical quantity: unit, description, median, p16, p84, p2.5, p97.5, ess.
        identifiability: fit.json's ``posterior.identifiability``.
        predictive: percentiles of the model and of replicated data, (n_measurements, n_wavelengths) each.
        flat_theta: the kept, thinned draws of theta, (n, ndim).
        prior: the prior sampled under.
        parametrisation: what was sampled (spectral basis, number of parameters, grain law, d_ref, note).
        noise: the noise model, in words.
        wavelength_nm: the fit wavelengths.
        timings: seconds of the summary.
        fit: the least-squares result whose problem was sampled (a B-spline refit under ``auto``).
        drift: the kept chain's drift between its first and last thirds (:mod:`naraehon_fit.posterior.drift`).
    """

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
    fit: Any = None
    drift: Drift | None = None

    @property
    def converged(self) -> bool:
        """The sampler's stopping rule was met."""
        return self.chain.converged

    @property
    def min_ess(self) -> float:
        """Smallest ESS over the sampled parameters and the reported physical quantities."""
        q = [np.nanmin(np.atleast_1d(v["ess"])) for v in self.quantities.values() if v.get("ess") is not None]
        return float(min([np.min(self.ess)] + q))

    def to_json(self) -> dict:
        """fit.json's ``posterior`` section (non-finite numbers as null)."""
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
            "acceptance_fraction": to_list(np.mean(c.acceptance)),
            "acceptance_fraction_per_chain": to_list(c.acceptance),
            "tau": {n: to_list(t) for n, t in zip(self.names, self.tau)},
            "ess": {n: to_list(e) for n, e in zip(self.names, self.ess)},
            "min_ess": to_list(self.min_ess),
            "priors": dict(self.prior.description),
            "quantities": {
                k: {kk: (to_list(vv) if isinstance(vv, np.ndarray) else vv) for kk, vv in v.items()}
                for k, v in self.quantities.items()
            },
            "identifiability": self.identifiability,
            "drift": None if self.drift is None else self.drift.to_json(),
            "sampler_statistics": c.extra,
            "timings": {**c.timings, **self.timings},
        }


def _quantity_fn(param) -> Callable:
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


def physical_quantities(param, theta: Float[np.ndarray, "n ndim"]) -> dict[str, np.ndarray]:
    """The physical quantities (the fitter's, plus ``sigma_s_common``) of the rows of theta, each (n, ...).

    Evaluated in chunks of a fixed number of rows (the last padded), so that one compiled shape serves every
    chain length.

    **Arguments:** ``param``: the fit problem's parametrisation; ``theta``: (n, ndim).

    **Returns:** quantity name -> values, physical units (fit.json's).
    """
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


def _quantity_summary(qpost: dict[str, np.ndarray], nsteps: int, nch: int) -> dict[str, dict[str, Any]]:
    """Unit, description, percentiles and ESS of every quantity that is not fixed (draws (nsteps * nch, ...))."""
    quantities: dict[str, dict[str, Any]] = {}
    for k, v in qpost.items():
        if np.all(np.ptp(v, axis=0) == 0):  # a fixed parameter
            continue
        pc = np.percentile(v, _PCTS, axis=0)
        qchain = v.reshape((nsteps, nch) + v.shape[1:]).reshape(nsteps, nch, -1)
        if nsteps >= 4:
            essq = (nsteps * nch / integrated_time(qchain)).reshape(v.shape[1:])
        else:
            essq = np.full(v.shape[1:], np.nan)
        common = k == "sigma_s_common"
        quantities[k] = {
            "unit": UNITS.get(k, _COMMON_UNIT if common else "1"),
            "description": DESCRIPTIONS.get(k, _COMMON_DESCRIPTION if common else ""),
            "median": pc[2],
            "p16": pc[1],
            "p84": pc[3],
            "p2.5": pc[0],
            "p97.5": pc[4],
            "ess": essq,
        }
    return quantities


def predictive(
    lp: LogPosterior, flat: np.ndarray, opts: PosteriorOptions, rng: np.random.Generator
) -> dict[str, np.ndarray]:
    """Percentiles of y_rep = model(theta) + noise over ``opts.predictive_draws`` posterior draws, per measurement
    and wavelength: ``model_p2.5``, ``model_p50``, ``model_p97.5`` (the model alone) and ``p2.5`` ... ``p97.5``."""
    n = min(opts.predictive_draws, flat.shape[0])
    idx = rng.choice(flat.shape[0], n, replace=False)
    pred = np.asarray(jax.jit(jax.vmap(lp.problem.predict_all))(jnp.asarray(flat[idx])))
    sd = lp.noise_scale / np.asarray(lp.problem.weight)
    rep = pred + rng.standard_normal(pred.shape) * sd[None]
    pm = np.percentile(pred, _PCTS, axis=0)
    pr = np.percentile(rep, _PCTS, axis=0)
    return {
        "model_p2.5": pm[0],
        "model_p50": pm[2],
        "model_p97.5": pm[4],
        "p2.5": pr[0],
        "p16": pr[1],
        "p50": pr[2],
        "p84": pr[3],
        "p97.5": pr[4],
    }


def _parametrisation(lp: LogPosterior, n_names: int) -> dict[str, Any]:
    """What was sampled, for fit.json."""
    param = lp.problem.param
    basis = param.model.spectral_basis
    return {
        "spectral_basis": basis,
        "n_basis": int(param.model.n_basis) if basis == "bspline" else None,
        "n_parameters": n_names,
        "grain_law": param.model.grain_law,
        "d_ref_um": float(param.d_ref_um),
    }


def summarise(
    lp: LogPosterior, chain: Chain, opts: PosteriorOptions | None = None, *, fisher_theta: np.ndarray | None = None
) -> PosteriorResult:
    """Burn-in, thinning, tau/ESS, percentiles in physical units, identifiability and predictive band.

    **Arguments:** ``lp``: the log-posterior sampled; ``chain``: the sampler's chain; ``opts``: thinning, draws and
    thresholds; ``fisher_theta``: where the Fisher information is evaluated (default: the posterior median).

    **Returns:** the :class:`PosteriorResult`.
    """
    opts = opts or PosteriorOptions()
    t0 = time.perf_counter()
    param = lp.problem.param
    names = lp.prior.names
    x = chain.samples
    discard = min(int(chain.extra.get("burn_in", 0)), x.shape[0] // 2)
    post = x[discard:]
    tau = integrated_time(post)
    ess = post.shape[0] * post.shape[1] / tau
    thin = opts.thin if isinstance(opts.thin, int) else max(1, int(np.min(tau) / 4))
    thinned = post[::thin]
    flat = thinned.reshape(-1, x.shape[-1])
    qpost = physical_quantities(param, flat)  # chunked: bounded memory, one compiled shape
    rng = np.random.default_rng(opts.seed + 1)
    qprior = physical_quantities(param, lp.prior.sample(rng, opts.prior_draws))  # prior draws, the same map
    quantities = _quantity_summary(qpost, thinned.shape[0], thinned.shape[1])
    ident = identifiability(lp, param.wavelength_nm, names, flat, qpost, qprior, opts, fisher_theta)
    pred = predictive(lp, flat, opts, rng)
    noise = (
        "Gaussian, the measurement std"
        if lp.problem.weighted
        else f"Gaussian, plug-in std = the least-squares residual scale {lp.noise_scale:.4g}"
    )
    return PosteriorResult(
        chain=chain,
        names=names,
        tau=tau,
        ess=ess,
        discard=discard,
        thin=thin,
        quantities=quantities,
        identifiability=ident,
        predictive=pred,
        flat_theta=flat,
        prior=lp.prior,
        parametrisation=_parametrisation(lp, len(names)),
        noise=noise,
        wavelength_nm=np.asarray(lp.problem.wavelength_nm),
        timings={"summary_s": time.perf_counter() - t0},
        drift=chain_drift(post, chain.log_prob[discard:], names, opts.drift_sd, tau),
    )
