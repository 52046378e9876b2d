"""Small SYNTHETIC problems for the posterior's tests, benchmarks and simulation-based calibration.

Everything here is generated, not measured: a series of grain sizes under one geometry, spectra computed by the
fitter's own forward map (:meth:`naraehon_fit.fit.FitProblem.predict_all`, i.e. ``predict_spectrum``) from a
stated truth theta, plus Gaussian noise of a stated std (a relative part and a floor), drawn from a seeded
numpy generator.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from naraehon_fit.fit import FitOptions, FitProblem, ModelOptions, prepare
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.grains import get_law
from naraehon_fit.spectra.measurement import Measurement, Provenance

__all__ = ["TRUTH_SMALL", "small_problem", "with_data"]

#: the truth of :func:`small_problem`: per wavelength (450, 500, 550, 600 nm) sigma_a and sigma_s' at d_ref
#: (mm^-1), a weakly absorbing blue pigment; eta, m_ref, beta fixed.
TRUTH_SMALL = {
    "wavelength_nm": [450.0, 500.0, 550.0, 600.0],
    "sigma_a": [0.5, 1.0, 2.0, 4.0],
    "sigma_s_prime": [60.0, 55.0, 50.0, 45.0],
    "eta": 1.6,
    "m_ref": 0.2,
    "beta": 0.3,
    "gamma": 1.0,
    "grain_sizes_um": [5.0, 15.0, 50.0],
}


def small_problem(
    spot_radius_mm: float | None,
    *,
    rel_noise: float = 0.003,
    floor: float = 1e-4,
    seed: int = 0,
    grain_law: str = "scattering",
) -> tuple[FitProblem, np.ndarray, list[Measurement]]:
    """A 4-wavelength, 3-grain SYNTHETIC problem with eta, m_ref, beta (and the exponent of a law acting on the
    scattering, gamma) fixed: 8 free parameters, alpha' per wavelength and 4 B-spline coefficients of ln sigma_s'.

    Under the ``scattering`` law (default) sigma_s'(d) = sigma_s'_ref (d_ref/d)^gamma with sigma_a fixed, so each
    grain has its own alpha'(d) and length scale: with a finite spot (spot_radius_mm) the three grains fix both
    alpha' and sigma_s' at each wavelength; with wide illumination (None) only the ratio sigma_a/sigma_s' is
    fixed, not the common scale (MODEL.md). (Under ``paper`` all grains share one subsurface reflectance per
    wavelength, and even a finite spot cannot separate alpha' from the scale.)

    Returns:
        (problem with noisy data, the truth theta, the measurements).
    """
    t = TRUTH_SMALL
    wl = np.asarray(t["wavelength_nm"])
    geom = Geometry(incidence_deg=45.0, view_deg=0.0, azimuth_deg=180.0, spot_radius_mm=spot_radius_mm)
    placeholder = [
        Measurement(
            wavelength_nm=wl,
            values=np.full(wl.shape, 0.5),
            std=np.full(wl.shape, 0.01),
            geometry=geom,
            grain_size_um=d,
            sample={"synthetic": True},
        )
        for d in t["grain_sizes_um"]
    ]
    fixed = {"eta": t["eta"], "m_ref": t["m_ref"], "beta": t["beta"]}
    law = get_law(grain_law)
    if law.acts_on == "scattering" and law.exponent is not None:  # the size exponent of sigma_s' is the truth's
        fixed[law.exponent] = t[law.exponent]
    model = ModelOptions.model_validate({"grain_law": grain_law, "fixed": fixed})
    grid = {"start": float(wl[0]), "stop": float(wl[-1]), "step": float(wl[1] - wl[0])}
    fit = FitOptions.model_validate({"wavelength_nm": grid})
    problem = prepare(placeholder, model, fit)
    sa, ss = np.asarray(t["sigma_a"]), np.asarray(t["sigma_s_prime"])
    theta = problem.param.theta_from_physical(ss / (sa + ss), ss, {}, np.ones(0))
    problem, ms = with_data(problem, theta, rel_noise=rel_noise, floor=floor, seed=seed)
    return problem, theta, ms


def with_data(
    problem: FitProblem,
    theta: np.ndarray,
    *,
    rel_noise: float = 0.003,
    floor: float = 1e-4,
    seed: int = 0,
    std: float | None = None,
) -> tuple[FitProblem, list[Measurement]]:
    """``problem`` with its data replaced by predict_all(theta) + N(0, std^2), std = rel_noise * R + floor (or the
    constant ``std`` when given)."""
    rng = np.random.default_rng(seed)
    clean = np.asarray(problem.predict_all(jnp.asarray(theta)))
    sd = rel_noise * np.abs(clean) + floor if std is None else np.full(clean.shape, float(std))
    y = clean + sd * rng.standard_normal(clean.shape)
    ms = [
        dataclasses.replace(
            m,
            values=y[i],
            std=sd[i],
            sample={"synthetic": True, "seed": seed},
            provenance=Provenance(path=f"<synthetic posterior case {i} seed {seed}>", sha256="", format="synthetic"),
        )
        for i, m in enumerate(problem.measurements)
    ]
    return dataclasses.replace(problem, y=y, weight=1.0 / sd, measurements=tuple(ms)), ms
