"""What the data determine and what they leave to the prior: the identifiability section of the posterior summary.

Four reports, each a part of fit.json's ``posterior.identifiability``:

1. quantities set by the prior: the posterior's central 68% half-width (of ln x for positive quantities) over the
   prior's, above ``prior_dominated``; sigma_a, sigma_s' and sigma_t' are judged by their common length scale,
   sigma_s' (sigma_a = sigma_s' (1 - alpha')/alpha'), since their own prior widths also contain the albedo's;
2. strongly correlated pairs of sampled parameters (|corr| > ``corr_threshold``);
3. singular directions of the Fisher information J^T J of the scaled residuals at the posterior median
   (relative singular value of J < ``fisher_rcond``);
4. parameters at a bound of their sigmoid's image.
"""

from __future__ import annotations

import math
from typing import Any

import jax.numpy as jnp
import numpy as np

from naraehon_fit.posterior.density import LogPosterior
from naraehon_fit.posterior.options import PosteriorOptions

__all__ = ["identifiability", "to_list"]

# Quantities reported on a log scale when comparing posterior and prior widths (positive by construction).
_POSITIVE = {"sigma_a", "sigma_s_prime", "sigma_t", "m_ref", "scale", "sigma_s_common"}
# sigma_a, sigma_s' and sigma_t' = sigma_s'/alpha' share one length scale, that of sigma_s' (the fitter's scale block)
_SCALED = ("sigma_a", "sigma_s_prime", "sigma_t")
# Relative distance (in the sigmoid's image, 0..1) from a bound within which a parameter is "at the bound".
_BOUND_TOL = 1e-3
_ALBEDO_BOUND_TOL = 1e-6
# the correlated pairs listed in fit.json (all are counted)
_MAX_PAIRS = 50


def to_list(a):
    """A number or array as JSON: floats (nested lists), with None for non-finite values."""
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 0:
        v = float(a)
        return v if math.isfinite(v) else None
    if a.ndim == 1:
        return [None if not math.isfinite(v) else float(v) for v in a.ravel().tolist()]
    return [to_list(r) for r in a]


def _width(x: np.ndarray, log: bool) -> np.ndarray:
    """Half the central 68% width along axis 0 (of ln x for positive quantities)."""
    if log:
        x = np.log(np.maximum(x, 1e-300))
    lo, hi = np.percentile(x, [16.0, 84.0], axis=0)
    return 0.5 * (hi - lo)


def _where(flag: np.ndarray, wl: np.ndarray) -> str:
    """Which entries of a per-wavelength (or per-coefficient) flag are set, in words."""
    if flag.size == wl.size:
        lst = [f"{lam:g}" for lam in wl[flag]]
        unit = " nm"
    else:
        lst, unit = [str(i) for i in np.nonzero(flag)[0]], ""
    return f"{int(flag.sum())}/{flag.size}: {', '.join(lst[:6])}{', ...' if len(lst) > 6 else ''}{unit}"


def _width_table(qpost: dict, qprior: dict, opts: PosteriorOptions) -> dict[str, dict[str, Any]]:
    """Posterior over prior width of every quantity that has a prior and is not fixed."""
    table = {}
    for k, v in qpost.items():
        if k not in qprior or np.all(np.ptp(v, axis=0) == 0):
            continue
        log = k in _POSITIVE
        wpost = np.atleast_1d(_width(v, log))
        wprior = np.atleast_1d(_width(qprior[k], log))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(wprior > 0, wpost / wprior, np.nan)
        table[k] = {
            "posterior_over_prior_width": to_list(ratio),
            "set_by_prior": [bool(b) for b in ratio > opts.prior_dominated],
            "scale": "log" if log else "linear",
        }
    return table


def _set_by_prior(table: dict[str, dict[str, Any]], wl: np.ndarray, opts: PosteriorOptions) -> dict[str, Any]:
    """Report 1: the quantities set by the prior (the length-scale family through sigma_s')."""
    by_prior = []
    scale_flag = np.asarray(table.get("sigma_s_prime", {}).get("set_by_prior", []), dtype=bool)
    for k, t in table.items():
        if k in _SCALED and scale_flag.size:
            t["set_by_prior_via_common_scale"] = [bool(b) for b in scale_flag]
            if scale_flag.any():
                by_prior.append(f"{k} in its scale, common to sigma_a and sigma_s' ({_where(scale_flag, wl)})")
            continue
        flag = np.asarray(t["set_by_prior"], dtype=bool)
        if flag.any():
            by_prior.append(k if flag.size == 1 else f"{k} ({_where(flag, wl)})")
    out: dict[str, Any] = {"set_by_prior": by_prior, "width_ratio": table}
    out["width_rule"] = (
        f"set by the prior: the posterior 68% half-width (of ln x for positive quantities) exceeds "
        f"{opts.prior_dominated:g} of the prior's; sigma_a, sigma_s' and sigma_t' are judged by their "
        f"common length scale, sigma_s' (sigma_a = sigma_s' (1 - alpha')/alpha')"
    )
    cs = table.get("sigma_s_common")
    if cs is not None:
        out["common_scale"] = {
            "quantity": "sigma_s_common = exp(mean over lambda of ln sigma_s')",
            "posterior_over_prior_width": cs["posterior_over_prior_width"][0],
            "set_by_prior": cs["set_by_prior"][0],
        }
    return out


def _correlated_pairs(flat: np.ndarray, names: tuple[str, ...], opts: PosteriorOptions) -> dict[str, Any]:
    """Report 2: pairs of sampled parameters with |correlation| above corr_threshold, strongest first."""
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
    return {
        "correlated_pairs": pairs[:_MAX_PAIRS],
        "n_correlated_pairs": len(pairs),
        "corr_threshold": opts.corr_threshold,
    }


def _fisher(lp: LogPosterior, th: np.ndarray, names: tuple[str, ...], opts: PosteriorOptions) -> dict[str, Any]:
    """Report 3: the singular directions of the Fisher information J^T J of the scaled residuals at ``th``."""
    jac = np.asarray(lp.jacobian(jnp.asarray(th)))
    s, vt = (np.linalg.svd(jac, full_matrices=False)[i] for i in (1, 2))
    rel = s / s[0] if s.size and s[0] > 0 else s
    sing = []
    for i in np.nonzero(rel < opts.fisher_rcond)[0]:
        v = vt[i]
        top = np.argsort(-np.abs(v))[:6]
        sing.append(
            {
                "relative_singular_value": float(rel[i]),
                "direction": {names[j]: float(v[j]) for j in top if abs(v[j]) > 0.05},
            }
        )
    return {
        "relative_singular_values": to_list(rel),
        "rcond": opts.fisher_rcond,
        "singular_directions": sing,
        "at": "posterior median of theta",
    }


def _at_bound(flat: np.ndarray, names: tuple[str, ...]) -> list[dict[str, str]]:
    """Report 4: parameters whose 95% interval reaches within _BOUND_TOL of a bound of the sigmoid's image (for
    alpha' only within 1e-6 of 0 or 1, i.e. sigma_a/sigma_s' < 1e-6)."""
    at = []
    p = 1.0 / (1.0 + np.exp(-np.clip(flat, -700, 700)))
    lo, hi = np.percentile(p, [2.5, 97.5], axis=0)
    for i, n in enumerate(names):
        tol = _ALBEDO_BOUND_TOL if n.startswith("logit_albedo") else _BOUND_TOL
        if lo[i] < tol:
            at.append({"parameter": n, "bound": "lower"})
        elif hi[i] > 1 - tol:
            at.append({"parameter": n, "bound": "upper"})
    return at


def identifiability(
    lp: LogPosterior,
    wavelength_nm: np.ndarray,
    names: tuple[str, ...],
    flat: np.ndarray,
    qpost: dict[str, np.ndarray],
    qprior: dict[str, np.ndarray],
    opts: PosteriorOptions,
    fisher_theta: np.ndarray | None = None,
) -> dict[str, Any]:
    """The identifiability section (the module docstring's four reports).

    **Arguments:** ``lp``: the log-posterior; ``wavelength_nm``: the fit wavelengths; ``names``: theta's entries;
    ``flat``: the kept posterior draws of theta, (n, ndim); ``qpost``, ``qprior``: the physical quantities of the
    posterior and of prior draws; ``opts``: the thresholds; ``fisher_theta``: where the Fisher information is
    evaluated (default: the posterior median of theta).

    **Returns:** fit.json's ``posterior.identifiability``.
    """
    wl = np.asarray(wavelength_nm)
    out = _set_by_prior(_width_table(qpost, qprior, opts), wl, opts)
    out.update(_correlated_pairs(flat, names, opts))
    th = np.median(flat, axis=0) if fisher_theta is None else np.asarray(fisher_theta)
    out["fisher"] = _fisher(lp, th, names, opts)
    out["at_bound"] = _at_bound(flat, names)
    return out
