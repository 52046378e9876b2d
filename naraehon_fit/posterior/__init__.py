"""The posterior of a pigment's parameters: priors, the log-density, emcee and NUTS sampling, summaries."""

from naraehon_fit.posterior.options import PosteriorOptions as PosteriorOptions, PriorOptions as PriorOptions
from naraehon_fit.posterior.priors import Prior as Prior, build_prior as build_prior
from naraehon_fit.posterior.sampler import (
    PosteriorResult as PosteriorResult,
    make_log_posterior as make_log_posterior,
    posterior_problem as posterior_problem,
    run_emcee as run_emcee,
    run_nuts as run_nuts,
    sample_posterior as sample_posterior,
    write_corner as write_corner,
)
