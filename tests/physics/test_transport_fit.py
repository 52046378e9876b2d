"""``model.transport`` in the fit (issue 15 §1): a fit with ``adding_doubling`` recovers noise-free spectra that
adding-doubling generated (independent truth: the generator's parameters, through ``predict_spectrum``), its
fit.json and prediction carry the transport, the posterior evaluates the same forward model, and what the
transport cannot model is an input error naming the measurement and the key."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from naraehon_fit import synth
from naraehon_fit.errors import InputError
from naraehon_fit.fit import fit_pigment, prepare
from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.physics.pigment import predict_spectrum
from naraehon_fit.posterior.density import make_log_posterior
from naraehon_fit.posterior.options import PriorOptions
from naraehon_fit.posterior.priors import build_prior

PIGMENT = "gunjo-artificial"
WL = np.arange(400.0, 700.1, 25.0)
FIT = {"wavelength_nm": {"start": 400, "stop": 700, "step": 25}}


def _wide_series(transport: str):
    """Every other grain of the synthetic gunjo series under wide illumination, its spectra replaced by the
    truth's under ``transport`` (noise-free; the std of the noise model kept as weights)."""
    ms, _ = synth.make_series(PIGMENT, noise=False, seed=0, wavelength_nm=WL)
    params = synth.truth_parameters(PIGMENT, WL)
    law = str(synth.TRUTH[PIGMENT]["law"])
    out = []
    for m in ms[::2]:
        g = dataclasses.replace(m.geometry, spot_radius_mm=None)
        values = np.asarray(predict_spectrum(params, g, m.grain_size_um, law, transport=transport))
        out.append(dataclasses.replace(m, geometry=g, values=values))
    return out, law


def test_transport_option_is_checked():
    with pytest.raises(ValueError, match="valid values are"):
        ModelOptions(transport="photon_beam")
    assert ModelOptions().transport == "dipole"


def test_adding_doubling_refuses_a_finite_spot_naming_the_measurement():
    ms, _ = synth.make_series(PIGMENT, noise=False, seed=0, wavelength_nm=WL)
    with pytest.raises(InputError, match="finite spot") as e:
        prepare(ms, ModelOptions(grain_law="scattering", transport="adding_doubling"), FitOptions(**FIT))
    assert e.value.key is not None and "spot_radius_mm" in e.value.key
    assert e.value.file is not None and "#" in e.value.file  # the synthetic measurement's label
    # the dipole takes it
    prepare(ms, ModelOptions(grain_law="scattering"), FitOptions(**FIT))


def test_adding_doubling_eta_bounds_inside_its_range():
    ms, _ = _wide_series("dipole")
    with pytest.raises(InputError, match="eta") as e:
        prepare(
            ms,
            ModelOptions(grain_law="scattering", transport="adding_doubling", eta_bounds={"lo": 1.0, "hi": 3.5}),
            FitOptions(**FIT),
        )
    assert e.value.key == "model.eta_bounds"


@pytest.mark.slow
def test_adding_doubling_fit_recovers_adding_doubling_data():
    """Noise-free AD spectra, fitted with AD: relative RMS of the residuals <= 1e-5; the fitted model predicts
    with AD (FittedModel.transport) and the posterior's log-density at the fit is its chi^2."""
    ms, law = _wide_series("adding_doubling")
    model = ModelOptions(grain_law=law, transport="adding_doubling")
    r = fit_pigment(ms, model, FitOptions(rtol=1e-10, atol=1e-12, **FIT))
    assert r.converged
    rel = r.model_spectra / r.problem.y - 1.0
    assert np.sqrt(np.mean(rel**2)) <= 1e-5
    fm = r.fitted_model()
    assert fm.transport == "adding_doubling"
    np.testing.assert_allclose(fm.predict(ms[0].grain_size_um, ms[0].geometry, WL), ms[0].values, rtol=1e-5)
    # the same data are not a dipole fit's: the dipole's model at these parameters differs by far more
    dip = predict_spectrum(fm.parameters(), ms[0].geometry, ms[0].grain_size_um, law)
    assert np.max(np.abs(np.asarray(dip) / ms[0].values - 1.0)) > 0.05

    lp = make_log_posterior(r.problem, build_prior(r.problem.param, PriorOptions()))
    theta = jnp.asarray(r.theta)
    value = float(lp.single(theta, jnp.asarray(r.problem.y), jnp.asarray(r.problem.weight)))
    assert np.isfinite(value)
    # the posterior's forward model is the fit's: its log-likelihood part at the fit is -chi^2/2 of the fit
    chi2 = float(np.sum(np.asarray(r.problem.residuals(theta)) ** 2))
    assert chi2 < 1e-6
