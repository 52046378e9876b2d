"""The samples a sampler run returns (emcee or NUTS), before burn-in, thinning and summary."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from jaxtyping import Float

__all__ = ["Chain"]


@dataclasses.dataclass(frozen=True, eq=False)
class Chain:
    """Samples of theta (the fitter's unconstrained coordinates) from a sampler run.

    Attributes:
        sampler: ``emcee`` or ``nuts``.
        samples: (n_steps, n_chains, ndim) (emcee: walkers as chains; NUTS: independent chains, warm-up dropped).
        log_prob: (n_steps, n_chains), ln p(theta | y) up to a constant.
        acceptance: (n_chains,), per chain acceptance fraction (NUTS: mean acceptance probability).
        converged: the stopping rule was met; ``reason`` says why or why not.
        reason: the stopping rule's verdict, in words (fit.json's ``posterior.status``).
        tau_history: (step, max tau) at each convergence check (emcee).
        timings: seconds, by stage.
        extra: sampler-specific statistics (fit.json's ``posterior.sampler_statistics``).
        resumed_from: the step an interrupted emcee chain was continued from (0: a new chain).
    """

    sampler: str
    samples: Float[np.ndarray, "n_steps n_chains ndim"]
    log_prob: Float[np.ndarray, "n_steps n_chains"]
    acceptance: Float[np.ndarray, " n_chains"]
    converged: bool
    reason: str
    tau_history: list[tuple[int, float]]
    timings: dict[str, float]
    extra: dict[str, Any]
    resumed_from: int = 0
