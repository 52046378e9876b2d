"""Options of the posterior sampling, as they appear under ``posterior:`` in a config file (issue 5).

Unknown keys are errors (``extra="forbid"``). Every default is stated here with its reason; the priors are
declared in :class:`PriorOptions` and described in :mod:`naraehon_fit._posterior`.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = ["PosteriorOptions", "PriorOptions", "MeanFreePathPrior", "ConvergenceOptions", "NutsOptions"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class MeanFreePathPrior(_Strict):
    r"""The prior of the length scale: the fitter's sigma_s'(lambda) at d_ref (mm^-1), through the transport
    scattering mean free path l_s' = 1/sigma_s' (equal to the transport mean free path 1/sigma_t' where the
    absorption is weak, alpha' -> 1). The prior is put on the scattering part because that is what the grains'
    geometry sets; the absorption is a property of the mineral, and sigma_a = sigma_s' (1 - alpha')/alpha' follows.

    ``kind: grain`` (default): ln l_s' ~ Normal(ln(ratio * d_ref), log_sd^2), truncated to the model's
    ``sigma_s_bounds_per_mm``, independently for each coefficient of sigma_s'. Reasoning (radiative transfer in a
    packed powder): spheres of diameter d at volume fraction f with extinction efficiency Q ~ 2 (grains large
    against the wavelength) have a scattering mean free path l_s = 2d / (3 f Q) ~ 0.7 d for f ~ 0.5; the
    transport value is l_s' = l_s / (1 - g) with the asymmetry parameter g ~ 0.7-0.9 of large grains, so
    l_s' ~ (2-7) d. Hence ``ratio = 3`` and ``log_sd = ln 3`` (68% of the prior mass within l_s' in [1, 9] d_ref,
    95% within [1/3, 27] d_ref).

    ``kind: log_uniform``: uniform in ln sigma_s' over the model's ``sigma_s_bounds_per_mm`` (7 decades by
    default; where the data do not fix the scale, the posterior then fills the bounds).

    Attributes:
        kind: ``grain`` or ``log_uniform``.
        ratio: median l' / d_ref (dimensionless, > 0).
        log_sd: standard deviation of ln l' (natural log, > 0).
    """

    kind: Literal["grain", "log_uniform"] = "grain"
    ratio: float = Field(default=3.0, gt=0)
    log_sd: float = Field(default=1.0986122886681098, gt=0)


class PriorOptions(_Strict):
    """The priors (all independent; each is a proper density on its parameter's open interval).

    Attributes:
        albedo: prior of the reduced albedo alpha'(lambda) of each spectral coefficient at d_ref: ``uniform`` on
            (0, 1).
        mean_free_path: the length-scale prior, see :class:`MeanFreePathPrior`.
        scalars: prior of eta (or the Cauchy A, B), m_ref, beta, k, gamma and the instrument scales:
            ``bounds``: uniform on the model's bounds (``eta_bounds``, ``beta_bounds``, ...) except m_ref and the
            scales, which are log-uniform on theirs (they are positive scale factors).
    """

    albedo: Literal["uniform"] = "uniform"
    mean_free_path: MeanFreePathPrior = MeanFreePathPrior()
    scalars: Literal["bounds"] = "bounds"


class ConvergenceOptions(_Strict):
    """When to stop sampling (emcee): every parameter has N > ``min_tau_multiple`` * tau and tau changed by less
    than ``tau_rel_change`` since the previous check (emcee's recommendation), checked every ``check_every``
    steps, up to ``max_steps``. A run stopped at the cap is reported as not converged.

    Attributes:
        min_tau_multiple: N must exceed this many autocorrelation times (default 50).
        tau_rel_change: largest relative change of tau between checks (default 0.01, i.e. 1%).
        check_every: steps between checks (default 100).
        max_steps: step cap (default 20000).
        burn_in_tau: discard this many times the largest tau before summarising (default 2).
    """

    min_tau_multiple: float = Field(default=50.0, gt=0)
    tau_rel_change: float = Field(default=0.01, gt=0)
    check_every: int = Field(default=100, ge=10)
    max_steps: int = Field(default=20000, ge=10)
    burn_in_tau: float = Field(default=2.0, ge=0)


class NutsOptions(_Strict):
    """NUTS through blackjax (window adaptation of the step size and a diagonal mass matrix).

    Attributes:
        chains: independent chains (vmapped; default 4).
        warmup: adaptation steps per chain (default 500).
        samples: kept draws per chain (default 1000).
        target_accept: target acceptance rate of the adaptation (default 0.8).
        max_rhat: split-R-hat above which the run is reported as not converged (default 1.01).
    """

    chains: int = Field(default=4, ge=1)
    warmup: int = Field(default=500, ge=10)
    samples: int = Field(default=1000, ge=10)
    target_accept: float = Field(default=0.8, gt=0, lt=1)
    max_rhat: float = Field(default=1.01, gt=1)


class PosteriorOptions(_Strict):
    """The ``posterior:`` section.

    Attributes:
        enabled: sample after the least-squares fit (``fit-pigment --no-posterior`` overrides it).
        sampler: ``emcee`` (default; the affine-invariant ensemble, log-probability jit-compiled and vmapped over
            walkers) or ``nuts`` (blackjax, on the same log-density, for parametrisations with many dimensions).
        parametrisation: ``auto`` (default): the fit's own parametrisation, except that emcee on more than
            ``max_emcee_dim`` dimensions samples a B-spline spectral basis of ``n_basis`` coefficients instead
            (refitted by least squares first; emcee needs >= 2 ndim walkers and mixes poorly far above ~30
            dimensions); ``fit``: always the fit's own; ``bspline``: always the B-spline basis.
        n_basis: coefficients of the B-spline basis used by ``auto``/``bspline`` (default 12: knots ~33 nm apart
            over 400-700 nm; on the shipped gunjo set 10 coefficients misfit (least-squares cost 571 against 148
            for 12 and 103 for one value per wavelength, BIC 1244 / 409 / 426)).
        max_emcee_dim: dimension above which ``auto`` switches emcee to the B-spline basis (default 32).
        walkers: emcee walkers; default max(32, 2 ndim + 2), rounded up to even.
        init_scale: the walkers start at the least-squares solution plus ``init_scale`` times a draw from the
            Laplace (Gaussian) approximation of the posterior there (default 0.1, a small ball).
        thin: keep every ``thin``-th step of the summarised chain; ``auto`` (default): max(1, min tau / 4).
        seed: random seed of the walkers' start and of the sampler (default 0).
        convergence: the stopping rule.
        nuts: NUTS settings.
        priors: the priors.
        checkpoint_every: steps buffered between writes of the chain to the HDF5 file; ``auto`` (default): every
            second, and at every convergence check (``check_every`` steps). Writing (and H5Fflush-ing) every step
            doubled the time per step of the default gunjo posterior; a SIGKILL now loses at most the last second
            of steps, and ``--resume`` continues exactly from the last written one (its random state is stored).
        predictive_draws: posterior draws for the predictive band of fit.png (default 200).
        prior_draws: prior draws for the identifiability comparison (default 4000).
        prior_dominated: a quantity whose posterior 68% width exceeds this fraction of its prior's is reported as
            "set by the prior" (default 0.5).
        corr_threshold: pairs of sampled parameters with |correlation| above this are reported (default 0.95).
        fisher_rcond: singular values of the weighted Jacobian below this fraction of the largest are reported
            as singular directions of the Fisher information (default 1e-6).
    """

    enabled: bool = True
    sampler: Literal["emcee", "nuts"] = "emcee"
    parametrisation: Literal["auto", "fit", "bspline"] = "auto"
    n_basis: int = Field(default=12, ge=4)
    max_emcee_dim: int = Field(default=32, ge=1)
    walkers: int | None = Field(default=None, ge=4)
    init_scale: float = Field(default=0.1, gt=0, le=10)
    thin: int | Literal["auto"] = "auto"
    seed: int = 0
    convergence: ConvergenceOptions = ConvergenceOptions()
    nuts: NutsOptions = NutsOptions()
    priors: PriorOptions = PriorOptions()
    checkpoint_every: int | Literal["auto"] = "auto"
    predictive_draws: int = Field(default=200, ge=10)
    prior_draws: int = Field(default=4000, ge=100)
    prior_dominated: float = Field(default=0.5, gt=0, lt=1)
    corr_threshold: float = Field(default=0.95, gt=0, lt=1)
    fisher_rcond: float = Field(default=1e-6, gt=0, lt=1)

    @model_validator(mode="after")
    def _checks(self):
        if isinstance(self.thin, int) and self.thin < 1:
            raise ValueError(f"thin={self.thin} must be >= 1 or 'auto'")
        if isinstance(self.checkpoint_every, int) and self.checkpoint_every < 1:
            raise ValueError(f"checkpoint_every={self.checkpoint_every} must be >= 1 or 'auto'")
        return self
