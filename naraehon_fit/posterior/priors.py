"""The priors of the posterior (issue 5), on the fitter's unconstrained coordinates theta.

Every entry of theta is mapped by the fitter onto an open interval through a logistic sigmoid p = s(u)
(the fit's parametrisation, MODEL.md): alpha' = s(u); ln sigma_s' = ln lo + (ln hi - ln lo) s(u) (the fitter's
length scale; sigma_a = sigma_s' (1 - alpha')/alpha');
eta, beta, k, gamma, eta_A, eta_B = lo + (hi - lo) s(u); ln m_ref and ln scale likewise in log. A prior uniform
on the image interval (uniform alpha', eta, beta, k, gamma; log-uniform sigma_s', m_ref, scale) is, in u,

    ln p(u) = ln s(u) + ln s(-u) = -softplus(-u) - softplus(u),

finite for every real u (so the log-density is never NaN and needs no -inf outside a support: the support is all
of R^n). The mean-free-path prior of the length scale sigma_s' (see
:class:`naraehon_fit.posterior.options.MeanFreePathPrior`) adds the Gaussian in L = ln sigma_s',
ln p(u) = -(L - mu)^2 / (2 s^2) + ln s(u) + ln s(-u) + const, with mu = -ln(ratio * d_ref), i.e.
ln l_s' ~ N(ln(ratio d_ref), s^2) truncated to the bounds, l_s' = 1/sigma_s'.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from naraehon_fit.fit import ETA_B_BOUNDS
from naraehon_fit.posterior.options import PriorOptions

__all__ = ["Prior", "build_prior"]


def _log_sigmoid_pair(u):
    """ln s(u) + ln s(-u), the log-density in u of a uniform prior on the sigmoid's image."""
    return -jax.nn.softplus(-u) - jax.nn.softplus(u)


@dataclasses.dataclass(frozen=True, eq=False)
class Prior:
    """Independent priors for every entry of theta (static description + pure functions).

    Attributes:
        names: theta's entry names (the fitter's).
        gauss_index: entries of the length-scale block under the mean-free-path prior (empty for log-uniform).
        L_lo, L_hi: ln of the length scale's bounds (mm^-1).
        mu, sd: mean and standard deviation of ln sigma_s' under the mean-free-path prior.
        description: name -> human-readable prior (for fit.json).
    """

    names: tuple[str, ...]
    gauss_index: np.ndarray
    L_lo: float
    L_hi: float
    mu: float
    sd: float
    description: dict[str, str]

    @property
    def size(self) -> int:
        return len(self.names)

    def log_prob(self, theta):
        """ln p(theta) up to a constant (finite for every finite theta)."""
        lp = jnp.sum(_log_sigmoid_pair(theta))
        if self.gauss_index.size:
            u = theta[jnp.asarray(self.gauss_index)]
            L = self.L_lo + (self.L_hi - self.L_lo) * jax.nn.sigmoid(u)
            lp = lp - 0.5 * jnp.sum(((L - self.mu) / self.sd) ** 2)
        return lp

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n independent draws of theta from the prior, shape (n, size)."""
        p = rng.uniform(0.0, 1.0, (n, self.size))
        p = np.clip(p, 1e-15, 1 - 1e-15)
        if self.gauss_index.size:
            m = self.gauss_index.size
            L = np.empty((n, m))
            todo = np.ones((n, m), dtype=bool)
            while todo.any():  # rejection onto the bounds (they lie many sd from mu: almost never repeats)
                draw = rng.normal(self.mu, self.sd, (n, m))
                ok = todo & (draw > self.L_lo) & (draw < self.L_hi)
                L[ok] = draw[ok]
                todo &= ~ok
            p[:, self.gauss_index] = np.clip((L - self.L_lo) / (self.L_hi - self.L_lo), 1e-15, 1 - 1e-15)
        return np.log(p) - np.log1p(-p)


def _scale_block(param) -> str:
    """The block of theta that carries the length scale (the fitter's ``log_sigma_s``: ln sigma_s' through a
    sigmoid; ``log_sigma_t`` in an earlier parametrisation)."""
    for b in ("log_sigma_s", "log_sigma_t"):
        if b in param.slices:
            return b
    raise ValueError(f"the parametrisation has no length-scale block (blocks: {sorted(param.slices)})")


def build_prior(param, options: PriorOptions) -> Prior:
    """The prior of every entry of a fit parametrisation's theta under ``options`` (the module docstring).

    **Arguments:** ``param``: the fit problem's parametrisation (``FitProblem.param``); ``options``: the priors.

    **Returns:** the :class:`Prior`. Raises ``ValueError`` for a parameter block without a prior.
    """
    m = param.model
    scale_block = _scale_block(param)
    sym = "sigma_s'" if scale_block == "log_sigma_s" else "sigma_t'"
    sb = getattr(m, f"{scale_block[4:]}_bounds_per_mm")
    L_lo, L_hi = math.log(sb.lo), math.log(sb.hi)
    mfp = options.mean_free_path
    d_ref_mm = param.d_ref_um * 1e-3
    mu = -math.log(mfp.ratio * d_ref_mm)
    sl = param.slices[scale_block]
    gauss = np.arange(sl.start, sl.stop) if mfp.kind == "grain" else np.zeros(0, dtype=int)
    desc: dict[str, str] = {}
    known = {"logit_albedo", scale_block, "m_ref", "scale", "eta", "eta_A", "eta_B", "beta", "k", "gamma"}
    for i, name in enumerate(param.names):
        block = name.split("[")[0]
        if block not in known:
            raise ValueError(f"no prior is defined for the fit parameter {name!r} (known blocks: {sorted(known)})")
        if block == "logit_albedo":
            desc[name] = "alpha' uniform on (0, 1)"
        elif block == scale_block:
            if mfp.kind == "grain":
                desc[name] = (
                    f"ln(1/{sym}) ~ Normal(ln({mfp.ratio:g} d_ref), {mfp.log_sd:.4g}^2), d_ref = "
                    f"{param.d_ref_um:g} um, truncated to {sym} in ({sb.lo:g}, {sb.hi:g}) mm^-1"
                )
            else:
                desc[name] = f"{sym} log-uniform on ({sb.lo:g}, {sb.hi:g}) mm^-1"
        elif block in ("m_ref", "scale"):
            b = getattr(m, f"{block}_bounds")
            desc[name] = f"{block} log-uniform on ({b.lo:g}, {b.hi:g})"
        elif block == "eta_B":
            desc[name] = f"eta_B uniform on ({ETA_B_BOUNDS[0]:g}, {ETA_B_BOUNDS[1]:g}) um^2"
        else:
            key = "eta" if block in ("eta", "eta_A") else block
            b = getattr(m, f"{key}_bounds", None)
            desc[name] = f"{block} uniform on ({b.lo:g}, {b.hi:g})" if b is not None else f"{block} uniform"
    return Prior(tuple(param.names), gauss, L_lo, L_hi, mu, mfp.log_sd, desc)
