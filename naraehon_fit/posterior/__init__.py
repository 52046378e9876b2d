"""The posterior of a pigment's parameters: priors, the log-density, emcee and NUTS sampling, summaries.

* :mod:`.options`: the ``posterior:`` section of a config; :mod:`.priors`: the priors on theta;
* :mod:`.density`: ln p(theta | y) and the samplers' start; :mod:`.autocorr`: tau and R-hat;
* :mod:`.emcee` (the driver), :mod:`.moves` (its proposals), :mod:`.checkpoint` (its HDF5 file); :mod:`.nuts`;
* :mod:`.summary` (with :mod:`.identifiability` and :mod:`.drift`), :mod:`.plots` (corner.png), :mod:`.run` (the
  whole step);
* :mod:`.cases`: small SYNTHETIC problems for tests and benchmarks.

``run_emcee`` and ``run_nuts`` load on first use: their modules import emcee and blackjax, which
``import naraehon_fit`` does not.
"""

import importlib as _importlib
from typing import TYPE_CHECKING as _TYPE_CHECKING

from naraehon_fit.posterior.chain import Chain as Chain
from naraehon_fit.posterior.density import LogPosterior as LogPosterior, make_log_posterior as make_log_posterior
from naraehon_fit.posterior.drift import Drift as Drift, chain_drift as chain_drift
from naraehon_fit.posterior.options import PosteriorOptions as PosteriorOptions, PriorOptions as PriorOptions
from naraehon_fit.posterior.plots import write_corner as write_corner
from naraehon_fit.posterior.priors import Prior as Prior, build_prior as build_prior
from naraehon_fit.posterior.run import (
    CHAIN_FILE as CHAIN_FILE,
    posterior_problem as posterior_problem,
    sample_posterior as sample_posterior,
)
from naraehon_fit.posterior.summary import PosteriorResult as PosteriorResult, summarise as summarise

if _TYPE_CHECKING:
    from naraehon_fit.posterior.emcee import run_emcee as run_emcee
    from naraehon_fit.posterior.nuts import run_nuts as run_nuts

_LAZY = {"run_emcee": "naraehon_fit.posterior.emcee", "run_nuts": "naraehon_fit.posterior.nuts"}

__all__ = [
    "CHAIN_FILE",
    "Chain",
    "Drift",
    "LogPosterior",
    "PosteriorOptions",
    "PosteriorResult",
    "Prior",
    "PriorOptions",
    "build_prior",
    "chain_drift",
    "make_log_posterior",
    "posterior_problem",
    "run_emcee",
    "run_nuts",
    "sample_posterior",
    "summarise",
    "write_corner",
]


def __getattr__(name):
    if name in _LAZY:
        return getattr(_importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
