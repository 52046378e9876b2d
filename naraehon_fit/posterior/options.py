"""Options of the posterior sampling, as they appear under ``posterior:`` in a config file (issue 5).

Unknown keys are errors (``extra="forbid"``). Every default is stated here with its reason; the priors are
declared in :class:`PriorOptions` and described in :mod:`naraehon_fit.posterior.priors`.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from naraehon_fit.strict import StrictModel

__all__ = ["ConvergenceOptions", "MeanFreePathPrior", "MoveOptions", "NutsOptions", "PosteriorOptions", "PriorOptions"]


class MeanFreePathPrior(StrictModel):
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


class PriorOptions(StrictModel):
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


class ConvergenceOptions(StrictModel):
    """When to stop sampling (emcee): every parameter has N > ``min_tau_multiple`` * tau and tau changed by less
    than ``tau_rel_change`` since the previous check (emcee's recommendation), checked every ``check_every``
    steps, up to ``max_steps``. A run stopped at the cap is reported as not converged. The estimate of tau made at a
    check is computed while the next ``check_every`` steps are sampled and judged at the next check (the chain
    stops ``check_every`` steps after the estimate that met the rule; at the cap it is judged at once).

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


class NutsOptions(StrictModel):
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


class MoveOptions(StrictModel):
    r"""One emcee proposal ("move") of the mixture under ``posterior.moves``; at each step emcee picks one move of
    the list at random with probability proportional to its ``weight`` and updates the whole ensemble with it,
    one half against the other. Every move keeps the posterior invariant, so any mixture samples the same
    posterior; they differ in how fast the chain mixes (the autocorrelation time tau).

    - ``stretch``: the affine-invariant stretch move of Goodman & Weare (2010), emcee's default:
      x' = c + z (x - c) with c another walker and z in [1/a, a] with density ~ 1/sqrt(z). Parameter ``a`` (> 1,
      default 2).
    - ``de``: differential evolution (ter Braak 2006; emcee.moves.DEMove): x' = x + gamma (x_j - x_k) with two other
      walkers j, k and gamma = gamma0 (1 + sigma N(0, 1)). Parameters ``gamma0`` (> 0, default
      2.38 / sqrt(2 ndim), the optimal scale of a Gaussian random-walk proposal) and ``sigma`` (>= 0, default
      1e-5).
    - ``de_snooker``: the differential-evolution snooker update (ter Braak & Vrugt 2008), a jump along the line
      through x and another walker z: x' = x + gammas e [(z1 - z2) . e], e = (x - z)/|x - z|. Parameter
      ``gammas`` (> 0, default 1.7). Our own vectorised implementation, not emcee 3.1.6's DESnookerMove, which
      does not leave the posterior invariant (see :class:`naraehon_fit.posterior.moves.SnookerMove`).

    Attributes:
        kind: ``stretch``, ``de`` or ``de_snooker``.
        weight: relative probability of the move (> 0; the weights need not sum to 1).
        a, gamma0, sigma, gammas: the move's parameters (only those of its kind; unset: the defaults above).
    """

    kind: Literal["stretch", "de", "de_snooker"]
    weight: float = Field(default=1.0, gt=0, allow_inf_nan=False)
    a: float | None = Field(default=None, gt=1, allow_inf_nan=False)
    gamma0: float | None = Field(default=None, gt=0, allow_inf_nan=False)
    sigma: float | None = Field(default=None, ge=0, allow_inf_nan=False)
    gammas: float | None = Field(default=None, gt=0, allow_inf_nan=False)

    @model_validator(mode="after")
    def _params_of_kind(self):
        allowed = {"stretch": {"a"}, "de": {"gamma0", "sigma"}, "de_snooker": {"gammas"}}[self.kind]
        wrong = [k for k in ("a", "gamma0", "sigma", "gammas") if getattr(self, k) is not None and k not in allowed]
        if wrong:
            raise ValueError(
                f"move kind {self.kind!r} takes {', '.join(sorted(allowed))} (and weight), not {', '.join(wrong)}"
            )
        return self

    def params(self) -> dict:
        """The keyword arguments of the emcee move (those set)."""
        return {k: getattr(self, k) for k in ("a", "gamma0", "sigma", "gammas") if getattr(self, k) is not None}


#: the default move mixture (chosen by measurement on the default gunjo posterior; BENCHMARKS.md, posterior)
DEFAULT_MOVES = (MoveOptions(kind="de", weight=0.8), MoveOptions(kind="de_snooker", weight=0.2))


class PosteriorOptions(StrictModel):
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
        moves: emcee's proposal mixture, a list of :class:`MoveOptions` (default: ``de`` with weight 0.8 and
            ``de_snooker`` with weight 0.2). On the default gunjo posterior emcee's default stretch move alone
            mixed several times slower than differential-evolution mixtures, at about the same cost per step
            (BENCHMARKS.md, posterior); the snooker part (ter Braak & Vrugt 2008) guards against curved
            posteriors.
        convergence: the stopping rule.
        nuts: NUTS settings.
        priors: the priors.
        checkpoint_every: steps buffered between writes of the chain to the HDF5 file; ``auto`` (default): every
            second, and at every convergence check (``check_every`` steps). Writing (and H5Fflush-ing) every step
            doubled the time per step of the default gunjo posterior; a SIGKILL loses at most the last second of
            steps, and ``--resume`` continues exactly from the last written one (its random state is stored).
        predictive_draws: posterior draws for the predictive band of fit.png (default 200).
        prior_draws: prior draws for the identifiability comparison (default 4000).
        prior_dominated: a quantity whose posterior 68% width exceeds this fraction of its prior's is reported as
            "set by the prior" (default 0.5).
        corr_threshold: pairs of sampled parameters with |correlation| above this are reported (default 0.95).
        fisher_rcond: singular values of the weighted Jacobian below this fraction of the largest are reported
            as singular directions of the Fisher information (default 1e-6).
        drift_sd: a sampled parameter whose ensemble mean moved by more than this many of its standard deviations
            between the first and the last third of the kept steps is reported as still drifting (default 0.3:
            five times what a converged emcee run of 32 walkers shows at most, sqrt(6 / (50 x 32)) = 0.06;
            :mod:`naraehon_fit.posterior.drift`).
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
    moves: tuple[MoveOptions, ...] = Field(default=DEFAULT_MOVES, min_length=1)
    convergence: ConvergenceOptions = ConvergenceOptions()
    nuts: NutsOptions = NutsOptions()
    priors: PriorOptions = PriorOptions()
    checkpoint_every: int | Literal["auto"] = "auto"
    predictive_draws: int = Field(default=200, ge=10)
    prior_draws: int = Field(default=4000, ge=100)
    prior_dominated: float = Field(default=0.5, gt=0, lt=1)
    corr_threshold: float = Field(default=0.95, gt=0, lt=1)
    fisher_rcond: float = Field(default=1e-6, gt=0, lt=1)
    drift_sd: float = Field(default=0.3, gt=0, allow_inf_nan=False)

    @model_validator(mode="after")
    def _checks(self):
        if isinstance(self.thin, int) and self.thin < 1:
            raise ValueError(f"thin={self.thin} must be >= 1 or 'auto'")
        if isinstance(self.checkpoint_every, int) and self.checkpoint_every < 1:
            raise ValueError(f"checkpoint_every={self.checkpoint_every} must be >= 1 or 'auto'")
        return self
