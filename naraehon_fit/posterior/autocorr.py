"""How far apart two draws of a chain must be to count as independent: the integrated autocorrelation time, and
split-R-hat across chains.

The integrated autocorrelation time tau of a chain (Sokal 1997; Goodman & Weare 2010, section 3) is
tau = 1 + 2 sum_{t >= 1} rho(t), rho the normalised autocorrelation function; a chain of N steps carries about
N / tau independent draws (the effective sample size, ESS). :func:`integrated_time` is the estimator of
:func:`emcee.autocorr.integrated_time`, vectorised over chains.
"""

from __future__ import annotations

from typing import cast

import numpy as np
from jaxtyping import Float
from numpy.typing import DTypeLike

__all__ = ["integrated_time", "split_rhat"]

# bytes of FFT work space per group of parameters transformed at once
_FFT_BYTES = 64e6


def integrated_time(
    x: Float[np.ndarray, "n_steps ..."], c: float = 5.0, dtype: DTypeLike = np.float64
) -> Float[np.ndarray, " ndim"]:
    """Integrated autocorrelation time tau per parameter.

    The estimator of :func:`emcee.autocorr.integrated_time`: the normalised autocorrelation function of each
    chain by FFT, averaged over chains; tau = 1 + 2 sum_{t=1}^{M} rho(t) with Sokal's window, the smallest M with
    M >= c tau(M). Vectorised over chains (emcee loops over them in Python, which made each convergence check of
    a long chain cost seconds).

    No reliability check is made here (the stopping rule N > 50 tau is the check, and it is reported), so nothing
    warns on a short chain. A chain that never moved (zero variance) carries no information on tau and is left
    out of the average; a parameter whose every chain is constant gets tau = inf.

    **Arguments:**

    - ``x``: the chain, (n_steps, n_chains, ndim); (n_steps, n_chains) and (n_steps,) are read as one parameter.
    - ``c``: Sokal's window constant.
    - ``dtype``: the precision of the FFTs (float32 halves their cost; its relative error on tau, ~1e-6, is far
      below the 1% the stopping rule resolves).

    **Returns:** tau, (ndim,), float64, in steps.
    """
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


def _tau_lags(x: np.ndarray, c: float, lags: int, dtype: DTypeLike = np.float64) -> np.ndarray:
    """:func:`integrated_time` from the autocorrelation at lags 0..``lags`` only; NaN for a parameter whose window
    is not found there. Zero-padding a chain of n steps to P >= n + lags gives its linear autocorrelation at
    lags <= P - n exactly (the circular wrap-around only reaches larger lags): lags = n - 1 is the full function
    (emcee pads to 2 * the next power of two >= n); the convergence checks need lags up to c tau < n / 10 only."""
    # scipy.fft is imported on first use: its import costs more than the rest of `import naraehon_fit` after JAX
    # (tests/outputs/test_api.py::test_import_stays_light keeps the package import light)
    import scipy.fft

    n, nch, nd = x.shape
    nfft = cast(int, scipy.fft.next_fast_len(n + lags, real=True))
    out = np.empty(nd)
    # a group of parameters at a time, all its chains in one FFT along contiguous rows
    group = max(1, int(_FFT_BYTES // (2 * np.dtype(dtype).itemsize * nfft * nch)))
    for g0 in range(0, nd, group):
        z = np.array(x[:, :, g0 : g0 + group].transpose(2, 1, 0), dtype=np.float64)  # (group, chains, n)
        z -= z.mean(axis=-1, keepdims=True)
        z = z.astype(dtype, copy=False)
        f = np.asarray(scipy.fft.rfft(z, n=nfft, axis=-1))
        acf = np.asarray(scipy.fft.irfft(np.real(f) ** 2 + np.imag(f) ** 2, n=nfft, axis=-1))[..., : lags + 1]
        del f
        for j in range(acf.shape[0]):
            out[g0 + j] = _window(acf[j], c, lags, n)
    return out


def _window(acf: np.ndarray, c: float, lags: int, n: int) -> float:
    """tau of one parameter from its chains' autocovariances (chains, lags + 1), by Sokal's window."""
    ok = acf[:, 0] > 0
    if not ok.any():
        return np.inf
    rho = (acf[ok] / acf[ok, :1]).mean(axis=0, dtype=np.float64)
    taus = 2.0 * np.cumsum(rho) - 1.0
    m = np.arange(taus.size) < c * taus
    if m.all():  # no window within these lags (emcee: the first index, 0, when even all n lags pass)
        return np.nan if lags < n - 1 else taus[0]
    return taus[np.argmin(m)]


def split_rhat(x: Float[np.ndarray, "n_steps n_chains ndim"]) -> Float[np.ndarray, " ndim"]:
    """Split-R-hat per parameter (Gelman et al., Bayesian Data Analysis, 3rd ed., eq. 11.4).

    **Arguments:** ``x``: the chains, (n_steps, n_chains, ndim); each is split into its two halves.

    **Returns:** R-hat, (ndim,) (1 for chains that agree; inf for chains shorter than 4 steps).
    """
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
