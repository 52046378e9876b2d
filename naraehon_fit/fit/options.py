"""Options of the model and of the fit, as they appear under ``model:`` and ``fit:`` in a config file.

Unknown keys are errors (:class:`~naraehon_fit.strict.StrictModel`). Every bound below is a bound of a
reparametrisation (the fitter maps an unconstrained number through log, softplus or a scaled sigmoid onto the
open interval): nothing is clipped."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator, model_validator

from naraehon_fit.physics.grains import law_names
from naraehon_fit.physics.transport import transport_names
from naraehon_fit.strict import StrictModel

__all__ = ["MAX_GRID_POINTS", "Bounds", "FitOptions", "GlobalSearch", "ModelOptions", "WavelengthGrid"]


class Bounds(StrictModel):
    """An open interval (lo, hi) in physical units, for a sigmoid reparametrisation."""

    lo: float
    hi: float

    @model_validator(mode="after")
    def _ordered(self):
        if not self.hi > self.lo:
            raise ValueError(f"hi ({self.hi}) must be greater than lo ({self.lo})")
        return self


class ModelOptions(StrictModel):
    """What is fitted (the ``model:`` section).

    Attributes:
        grain_law: the name of a registered grain law (:func:`naraehon_fit.physics.grains.law_names`):
            ``paper`` (R_d (d_ref/d)^1), ``power`` (R_d (d_ref/d)^k, k fitted) or ``scattering``
            (sigma_s'(d) = sigma_s'_ref (d_ref/d)^gamma, gamma fitted, no darkening factor).
        beckmann_normalization: ``unit`` (default, normalised Eq. 8) or ``paper`` (Eq. 8 as printed).
        spectral_basis: of logit alpha'(lambda): ``grid`` (one coefficient per fit wavelength, default) or
            ``bspline`` (a clamped cubic B-spline in log(lambda) with ``n_basis`` coefficients).
        n_basis: number of alpha' B-spline coefficients (``bspline`` only; >= 4).
        scattering_basis: of log sigma_s'(lambda): ``bspline`` (default, ``n_scattering_basis`` coefficients; a
            power law in lambda is exactly representable) or ``grid`` (per wavelength: then sigma_a and sigma_s'
            are both free per wavelength, and the common length scale is undetermined wherever only alpha'
            reaches the data).
        n_scattering_basis: number of sigma_s' B-spline coefficients (>= 4).
        eta_model: ``scalar`` (one eta) or ``cauchy`` (eta(lambda) = A + B / lambda^2, lambda in µm).
        d_ref_um: reference grain size of the grain laws, µm; default the finest grain of the series.
            Under ``paper``/``power`` it is part of the model (MODEL.md note 4), so give it when comparing fits.
        fixed: parameters held fixed at the given physical value (any of eta, m_ref, beta, k, gamma,
            eta_A, eta_B).
        instrument_scale: nuisance factor multiplying a whole spectrum, for relative data: ``none``, ``shared``
            (one for the series) or ``per_measurement``.
        eta_bounds, m_ref_bounds, beta_bounds, k_bounds, gamma_bounds, scale_bounds: open intervals of the
            sigmoid reparametrisations (physical units).
        sigma_s_bounds_per_mm: open interval of sigma_s' (mm^-1), a sigmoid in log sigma_s'.
        rho_dt: how the boundary transmittance rho_dt is evaluated: ``auto`` (default: the shipped table where
            every angle is <= 75 deg and eta's bounds lie in [1, 3], else the quadrature), ``table`` or
            ``quadrature`` (the reference integral; slower to compile and to run). See
            :func:`naraehon_fit.optics.rho_dt`.
        transport: the light transport below the boundary (:mod:`naraehon_fit.physics.transport`): ``dipole``
            (default, the paper's Eq. 2 with the Jensen dipole; wide or finite spot) or ``adding_doubling``
            (the radiative transfer of a semi-infinite layer, what a volumetric path tracer solves; wide
            illumination only: a measurement with a finite spot is an error).
    """

    grain_law: str = Field(default="paper", json_schema_extra=lambda schema: schema.update(enum=list(law_names())))
    beckmann_normalization: Literal["unit", "paper"] = "unit"
    spectral_basis: Literal["grid", "bspline"] = "grid"
    n_basis: int = Field(default=8, ge=4)
    scattering_basis: Literal["grid", "bspline"] = "bspline"
    n_scattering_basis: int = Field(default=4, ge=4)
    eta_model: Literal["scalar", "cauchy"] = "scalar"
    d_ref_um: float | None = Field(default=None, gt=0)
    fixed: dict[Literal["eta", "m_ref", "beta", "k", "gamma", "eta_A", "eta_B"], float] = Field(default_factory=dict)
    instrument_scale: Literal["none", "shared", "per_measurement"] = "none"
    eta_bounds: Bounds = Bounds(lo=1.0, hi=3.0)
    m_ref_bounds: Bounds = Bounds(lo=0.01, hi=1.5)
    beta_bounds: Bounds = Bounds(lo=-3.0, hi=3.0)
    k_bounds: Bounds = Bounds(lo=-1.0, hi=4.0)
    gamma_bounds: Bounds = Bounds(lo=-3.0, hi=3.0)
    scale_bounds: Bounds = Bounds(lo=0.2, hi=5.0)
    sigma_s_bounds_per_mm: Bounds = Bounds(lo=1e-2, hi=1e5)
    rho_dt: Literal["auto", "table", "quadrature"] = "auto"
    transport: str = Field(
        default="dipole", json_schema_extra=lambda schema: schema.update(enum=list(transport_names()))
    )

    @field_validator("grain_law")
    @classmethod
    def _registered_law(cls, name: str) -> str:
        if name not in law_names():
            valid = ", ".join(repr(n) for n in law_names())
            raise ValueError(f"grain law {name!r} is not known; valid values are {valid}")
        return name

    @field_validator("transport")
    @classmethod
    def _registered_transport(cls, name: str) -> str:
        if name not in transport_names():
            valid = ", ".join(repr(n) for n in transport_names())
            raise ValueError(f"transport {name!r} is not known; valid values are {valid}")
        return name

    @model_validator(mode="after")
    def _consistent(self):
        if self.eta_bounds.lo < 1.0:
            raise ValueError(f"eta_bounds.lo={self.eta_bounds.lo} must be >= 1 (the dipole's domain)")
        for name in ("m_ref", "scale"):
            b = getattr(self, f"{name}_bounds")
            if b.lo <= 0:
                raise ValueError(f"{name}_bounds.lo={b.lo} must be > 0")
        if self.sigma_s_bounds_per_mm.lo <= 0:
            raise ValueError(f"sigma_s_bounds_per_mm.lo={self.sigma_s_bounds_per_mm.lo} must be > 0")
        bounds = {
            "eta": self.eta_bounds,
            "m_ref": self.m_ref_bounds,
            "beta": self.beta_bounds,
            "k": self.k_bounds,
            "gamma": self.gamma_bounds,
        }
        for name, value in self.fixed.items():
            b = bounds.get(name)
            if b is not None and not (b.lo < value < b.hi):
                raise ValueError(f"fixed.{name}={value} is outside its bounds ({b.lo}, {b.hi})")
        if "eta" in self.fixed and self.eta_model == "cauchy":
            raise ValueError("fixed.eta needs eta_model: scalar (fix eta_A / eta_B for the Cauchy model)")
        return self


#: the most wavelengths a fit grid may have (a typo in its step must not allocate the machine's memory).
MAX_GRID_POINTS = 100_000


class WavelengthGrid(StrictModel):
    """The fit grid, nm: start, stop (inclusive) and step."""

    start: float = Field(gt=0)
    stop: float = Field(gt=0)
    step: float = Field(gt=0)

    @model_validator(mode="after")
    def _ordered(self):
        if not self.stop > self.start:
            raise ValueError(f"stop ({self.stop} nm) must be greater than start ({self.start} nm)")
        n = (self.stop - self.start) / self.step + 1
        if not n <= MAX_GRID_POINTS:
            raise ValueError(f"the grid has {n:.3g} wavelengths; at most {MAX_GRID_POINTS} (a larger step?)")
        return self


class GlobalSearch(StrictModel):
    """The global search of the fit (``fit.global_search``; :mod:`naraehon_fit.fit.global_search`).

    Attributes:
        points: design points over the free scalars (eta, m_ref, beta, the law's exponent), each started from
            the data and improved by a short solve; 0 turns the search off (the data-driven start and
            ``multistart`` only).
        keep: the design points of lowest cost after their short solves that start the full solve (<= ``points``).
        steps: Levenberg--Marquardt iterations of each design point's short solve (a fixed loop, all points in one
            vmapped program).
        profile_steps: how many of those hold the scalars fixed and move the spectral blocks only (a profile, or
            variable projection); the rest move every parameter. 0 by default: on the benchmark truths the
            free short solve finds the global basin from more design points (BENCHMARKS.md, "global fit").
    """

    points: int = Field(default=64, ge=0, le=4096)
    keep: int = Field(default=2, ge=1)
    steps: int = Field(default=20, ge=1, le=1000)
    profile_steps: int = Field(default=0, ge=0)

    @model_validator(mode="after")
    def _consistent(self):
        if self.points and self.keep > self.points:
            raise ValueError(f"keep ({self.keep}) must not exceed points ({self.points})")
        if self.profile_steps > self.steps:
            raise ValueError(f"profile_steps ({self.profile_steps}) must not exceed steps ({self.steps})")
        return self


class FitOptions(StrictModel):
    """How it is fitted (the ``fit:`` section).

    Attributes:
        wavelength_nm: the fit grid.
        solver: ``both`` (default: Levenberg--Marquardt and Dogleg from every start, the lowest cost kept),
            ``lm`` or ``dogleg`` alone. Both, because neither finds the better minimum everywhere: on the shipped
            gunjo set LM stops in a local minimum at cost 816 where Dogleg reaches 148.8 (its stationary end, see
            ``stationary_tol``), on the USGS malachite series Dogleg also ends lower, and on noise-free
            wide-illumination data LM stalls with beta at its bound where Dogleg reaches the exact solution;
            with the earlier per-wavelength gunjo model LM was the better one (103.2 against 109.6; BENCHMARKS.md,
            "fit").
        linear_solver: how each step's linear least-squares problem is solved. ``auto`` (default): where a spectral
            block has one value per wavelength (``spectral_basis: grid``), by eliminating the per-wavelength blocks
            from the normal equations (:mod:`naraehon_fit.fit.bordered`; cost linear in wavelengths), else dense;
            ``dense``: always optimistix's dense solves (QR for Levenberg--Marquardt, SVD for Dogleg).
        rtol, atol: the solver's relative/absolute tolerances on steps and on the cost.
        max_steps: iteration cap. A run that reaches it has failed, unless it is stationary (below).
        stationary_tol: a run that reaches ``max_steps`` is still accepted (status "stationary") when a
            Gauss--Newton step from its end, limited to one unit of the unconstrained parameters along each
            singular direction of the Jacobian (an e-fold of a bounded parameter's odds or scale), would lower the
            cost by at most ``stationary_tol`` residual variances (chi^2 / 2 units for std-weighted residuals).
            Along a well-determined direction the step is |u_k . r| standard deviations and the gain half its
            square: 0.01 bounds such steps by 0.14 sigma. This is the case of a fit whose cost has converged while
            a parameter keeps creeping towards a bound along a direction the data hardly determine (the
            trust-region solvers' step-size test then never passes; the unlimited Gauss--Newton step there would
            be tens of units): the shipped gunjo fit's Dogleg run ends so, its sigma_s' running to the upper bound.
            0 disables it.
        global_search: the global search over the shared scalars (default on: 64 Halton points over their
            plausible box, each started from the data and improved by 20 Levenberg--Marquardt steps in one
            vmapped program, the best 2 starting the full solve beside the data-driven start; ``{points: 0}``
            turns it off). A fit is reported converged only if no point it
            tried, profiled or solved, reached a lower cost (BENCHMARKS.md, "global fit").
        multistart: number of starts perturbed from the data-driven one (1 = the data-driven start only; others
            perturb its length scale and scalar parameters deterministically from ``seed``).
        seed: seed of the extra starts.
        weighting: ``std`` (residuals divided by the measurement std where given) or ``none``.
        start_sigma_s_per_mm: the start's sigma_s' (mm^-1); default 1 / d_ref (the grain size as mean free path).
        start_eta, start_m_ref: the start's eta and m_ref.
        rcond: relative singular-value cut-off of the Jacobian: directions below it are flagged singular.
    """

    wavelength_nm: WavelengthGrid = WavelengthGrid(start=400.0, stop=700.0, step=10.0)
    solver: Literal["both", "lm", "dogleg"] = "both"
    linear_solver: Literal["auto", "dense"] = "auto"
    rtol: float = Field(default=1e-8, gt=0)
    atol: float = Field(default=1e-10, gt=0)
    max_steps: int = Field(default=2000, ge=1)
    stationary_tol: float = Field(default=0.01, ge=0)
    global_search: GlobalSearch = GlobalSearch()
    multistart: int = Field(default=1, ge=1)
    seed: int = 0
    weighting: Literal["std", "none"] = "std"
    start_sigma_s_per_mm: float | None = Field(default=None, gt=0)
    start_eta: float = Field(default=1.6, gt=1)
    start_m_ref: float = Field(default=0.3, gt=0)
    rcond: float = Field(default=1e-8, gt=0, lt=1)
