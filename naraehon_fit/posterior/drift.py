"""Is the chain still moving? The drift of the ensemble between the first and the last third of the kept steps.

A chain that stopped at its step cap may have mixed slowly around a distribution it has reached, or it may still
be travelling towards it (a burn-in longer than the run). The stopping rule (N > 50 tau) cannot tell which; the
drift can. For every sampled coordinate x_j of the kept chain (after burn-in), with N steps and C chains:

    d_j = (mean of x_j over the last N/3 steps and all chains - mean over the first N/3 steps) / sd_j,

sd_j the standard deviation of x_j over the whole kept chain. A chain at its stationary distribution has
|d_j| ~ sqrt(2 tau_j / (C N / 3)) (two means of C N / 3 draws with autocorrelation time tau_j), well below 0.1 for
a converged run; a chain still travelling along a direction has |d_j| of order one there. The drift of ln p
(the median over the last third minus the median over the first) tells whether the chain is still climbing
(positive) or spreading out into the posterior's volume (negative) along the way.

This is a description of the chain, not a test: a parameter listed as drifting moved by more than
``posterior.drift_sd`` of its own spread during the kept run, and its percentiles describe where the chain has
been, not the posterior. The summary reports it, fit.json stores it (``posterior.drift``), and the command line
says what to do: continue the chain (``--resume``), raise the step cap, or give the data or a prior what the
drifting parameters lack.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from jaxtyping import Float

__all__ = ["Drift", "chain_drift"]


@dataclasses.dataclass(frozen=True)
class Drift:
    """The drift of a chain between the first and the last third of its kept steps.

    Attributes:
        names: the sampled coordinates.
        drift_sd: d_j per coordinate (module docstring), in standard deviations of the coordinate's kept draws.
        threshold: |d_j| above which a coordinate is listed as drifting (``posterior.drift_sd``).
        log_prob_change: median ln p over the last third minus the median over the first third (nats).
        steps: the kept steps the thirds were taken from.
        stationary_sd: per coordinate, sqrt(2 tau / (C N / 3)), the drift's typical size for a stationary chain
            with the autocorrelation time tau given (NaN where none was).
    """

    names: tuple[str, ...]
    drift_sd: np.ndarray
    threshold: float
    log_prob_change: float
    steps: int
    stationary_sd: np.ndarray

    @property
    def drifting(self) -> list[str]:
        """The coordinates with |d| > threshold, the largest drift first."""
        order = np.argsort(-np.abs(np.nan_to_num(self.drift_sd, nan=0.0)))
        return [self.names[i] for i in order if abs(self.drift_sd[i]) > self.threshold]

    def to_json(self) -> dict:
        """fit.json's ``posterior.drift`` section (non-finite numbers as null)."""

        def num(v: float) -> float | None:
            return float(v) if np.isfinite(v) else None

        return {
            "definition": (
                "d = (mean over the last third of the kept steps - mean over the first third) / sd over the kept "
                "steps, per sampled parameter; a stationary chain has |d| ~ stationary_sd = sqrt(2 tau / (chains x "
                "steps / 3))"
            ),
            "steps": self.steps,
            "threshold_sd": self.threshold,
            "drift_sd": {n: num(d) for n, d in zip(self.names, self.drift_sd)},
            "stationary_sd": {n: num(d) for n, d in zip(self.names, self.stationary_sd)},
            "drifting": self.drifting,
            "log_prob_change": num(self.log_prob_change),
        }


def chain_drift(
    samples: Float[np.ndarray, "n_steps n_chains ndim"],
    log_prob: Float[np.ndarray, "n_steps n_chains"],
    names: Sequence[str],
    threshold: float = 0.3,
    tau: np.ndarray | None = None,
) -> Drift:
    """The drift of a kept chain (burn-in already dropped) between its first and last thirds (module docstring).

    **Arguments:** ``samples``: the kept steps, (n_steps, n_chains, ndim); ``log_prob``: ln p of each,
    (n_steps, n_chains); ``names``: the coordinates' names; ``threshold``: |d| above which a coordinate is listed as
    drifting (standard deviations, > 0); ``tau``: the coordinates' autocorrelation times (steps), for the drift a
    stationary chain would show (optional).

    **Returns:** the :class:`Drift`. A chain of fewer than 3 steps has no thirds: every drift is NaN, and none is
    listed as drifting (nothing is known).
    """
    x = np.asarray(samples, dtype=np.float64)
    lp = np.asarray(log_prob, dtype=np.float64)
    n = x.shape[0]
    third = n // 3
    k = x.shape[-1]
    expected = np.full(k, np.nan) if tau is None else np.sqrt(2 * np.asarray(tau, float) / max(x.shape[1] * third, 1))
    if third < 1:
        return Drift(tuple(names), np.full(k, np.nan), float(threshold), float("nan"), n, expected)
    first, last = x[:third], x[n - third :]
    sd = x.reshape(-1, k).std(axis=0)
    diff = last.mean(axis=(0, 1)) - first.mean(axis=(0, 1))
    # a coordinate that never moved (sd 0) has not drifted either
    d = np.where(sd > 0, diff / np.where(sd > 0, sd, 1.0), 0.0)
    lp_first, lp_last = lp[:third][np.isfinite(lp[:third])], lp[n - third :][np.isfinite(lp[n - third :])]
    change = float(np.median(lp_last) - np.median(lp_first)) if lp_first.size and lp_last.size else float("nan")
    return Drift(tuple(names), d, float(threshold), change, n, expected)
