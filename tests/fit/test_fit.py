"""The least-squares fit (issue 4): recovery of known truth from the synthetic generator, calibrated
uncertainties, the structured Jacobian against plain forward-mode AD, and failures reported as failures.

The truth is independent of the fitter: :mod:`naraehon_fit.spectra.synth` draws spectra from stated parameters through
``predict_spectrum``; the fitter sees only the spectra (and their std)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from naraehon_fit import synth
from naraehon_fit.errors import FitWarning, InputError
from naraehon_fit.fit import FitFailed, fit_grid, fit_pigment, prepare, residual_function
from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.fit.parametrisation import AT_BOUND_TOL
from naraehon_fit.fit.transforms import bspline_basis

WL = np.arange(400.0, 701.0, 10.0)
PIGMENT = "gunjo-artificial"
SCALARS = ("eta", "m_ref", "beta", "gamma")


def _truth_quantities(truth):
    sa = synth.sigma_a_truth(PIGMENT, WL)
    ss = synth.sigma_s_truth(PIGMENT, WL)
    return {
        "sigma_a": sa,
        "sigma_s_prime": ss,
        "albedo": ss / (sa + ss),
        **{k: truth[k] for k in SCALARS},
    }


@pytest.fixture(scope="module")
def noise_free():
    ms, truth = synth.make_series(PIGMENT, noise=False, seed=0)
    fit = FitOptions(rtol=1e-10, atol=1e-12)
    return fit_pigment(ms, ModelOptions(grain_law="scattering"), fit), truth


@pytest.fixture(scope="module")
def noisy():
    ms, truth = synth.make_series(PIGMENT, noise=True, seed=0)
    return fit_pigment(ms, ModelOptions(grain_law="scattering"), FitOptions()), truth


@pytest.mark.slow
def test_noise_free_spectra_reproduced(noise_free):
    result, _ = noise_free
    assert result.converged
    rel = np.abs(result.model_spectra / result.problem.y - 1.0)
    assert rel.max() < 1e-6, rel.max()


@pytest.mark.slow
def test_noise_free_parameters_recovered(noise_free):
    result, truth = noise_free
    expect = _truth_quantities(truth)
    checked = 0
    for name, value in expect.items():
        q = result.quantities[name]
        det = np.atleast_1d(q.determined)
        assert det.all(), f"{name} flagged undetermined on data that fix it (0.5 mm spot, 9 grain sizes)"
        rel = np.abs(np.atleast_1d(q.value) / np.atleast_1d(value) - 1.0)
        assert rel.max() < 1e-6, (name, rel.max())
        checked += rel.size
    assert checked == 3 * WL.size + len(SCALARS)


@pytest.mark.slow
def test_noisy_truth_within_three_sigma(noisy):
    result, truth = noisy
    expect = _truth_quantities(truth)
    z = []
    for name, value in expect.items():
        q = result.quantities[name]
        det = np.atleast_1d(q.determined)
        zz = (np.atleast_1d(q.value) - np.atleast_1d(value)) / np.atleast_1d(q.sigma)
        z.extend(np.abs(zz[det]).tolist())
    z = np.asarray(z)
    assert z.size >= 3 * WL.size
    frac = np.mean(z < 3.0)
    assert frac >= 0.95, f"only {frac:.1%} of parameters within 3 sigma (max |z| = {z.max():.2f})"
    # and the uncertainties are not absurdly inflated: the scalars must be well determined
    for name in SCALARS:
        q = result.quantities[name]
        assert q.sigma < 0.05 * abs(q.value) + 0.01


def test_structured_jacobian_matches_forward_mode():
    ms, _ = synth.make_series(PIGMENT, noise=False, seed=0)
    ms = ms[::3]
    for opts in (
        ModelOptions(grain_law="power", instrument_scale="shared"),
        ModelOptions(grain_law="scattering", spectral_basis="bspline", n_basis=4, scattering_basis="grid"),
    ):
        prob = prepare(ms, opts, FitOptions(wavelength_nm={"start": 400, "stop": 700, "step": 50}))
        res, plain, jac = residual_function(prob)
        theta = jnp.asarray(np.random.default_rng(3).normal(0.0, 0.7, prob.param.size))
        y, w = jnp.asarray(prob.y), jnp.asarray(prob.weight) * 1.7
        j_ref = jax.jacfwd(plain)(theta, y, w)
        np.testing.assert_allclose(jac(theta, y, w), j_ref, rtol=1e-10, atol=1e-12 * float(jnp.abs(j_ref).max()))
        np.testing.assert_allclose(
            jax.jacfwd(res)(theta, y, w), j_ref, rtol=1e-10, atol=1e-12 * float(jnp.abs(j_ref).max())
        )


def test_reparametrisation_finite_at_extremes():
    """Bounds by reparametrisation: any real theta maps inside the bounds, with finite values and gradients."""
    ms, _ = synth.make_series(PIGMENT, noise=False, seed=0)
    opts = ModelOptions(grain_law="power")
    prob = prepare(ms[:2], opts, FitOptions(wavelength_nm={"start": 400, "stop": 700, "step": 100}))
    for big in (-40.0, 40.0):
        theta = jnp.full(prob.param.size, big)
        q = prob.param.quantities(theta)
        b = opts.eta_bounds
        assert b.lo <= float(q["eta"]) <= b.hi
        assert opts.k_bounds.lo <= float(q["k"]) <= opts.k_bounds.hi
        assert np.all(np.asarray(q["sigma_a"]) > 0)
        g = jax.grad(lambda t: jnp.sum(prob.residuals(t) ** 2))(theta)
        assert np.all(np.isfinite(np.asarray(g)))


def test_bspline_partition_of_unity_and_power_law_exact():
    x = np.log(WL)
    b = bspline_basis(x, 4)
    np.testing.assert_allclose(b.sum(axis=1), 1.0, atol=1e-14)
    # a cubic spline space in log(lambda) contains straight lines: log(s0 (lambda/550)^-b) is exact
    target = np.log(90.0) - 0.5 * (x - np.log(550.0))
    c = np.linalg.lstsq(b, target, rcond=None)[0]
    np.testing.assert_allclose(b @ c, target, atol=1e-12)


@pytest.mark.slow
def test_wide_illumination_flags_length_scale():
    """MODEL.md: with illumination much wider than the diffusion length and the paper's law, only alpha' is
    determined: sigma_a and sigma_s' must be reported undetermined, alpha' determined."""
    import dataclasses

    ms, _ = synth.make_series(PIGMENT, noise=False, seed=0)
    wide = [dataclasses.replace(m, geometry=dataclasses.replace(m.geometry, spot_radius_mm=None)) for m in ms[::2]]
    from naraehon_fit.physics.pigment import predict_spectrum

    params = synth.truth_parameters(PIGMENT, wide[0].wavelength_nm)
    wide = [
        dataclasses.replace(m, values=np.asarray(predict_spectrum(params, m.geometry, m.grain_size_um, "paper")))
        for m in wide
    ]
    r = fit_pigment(
        wide, ModelOptions(grain_law="paper"), FitOptions(wavelength_nm={"start": 400, "stop": 700, "step": 25})
    )
    assert np.all(r.quantities["albedo"].determined)
    assert not np.any(r.quantities["sigma_a"].determined)
    assert not np.any(r.quantities["sigma_s_prime"].determined)
    assert np.all(np.isnan(r.quantities["sigma_a"].sigma))
    assert r.null_directions.shape[1] >= 1
    assert any("sigma_a" in u for u in r.undetermined())


@pytest.mark.slow
def test_not_converged_is_a_failure():
    ms, _ = synth.make_series(PIGMENT, noise=True, seed=0)
    with pytest.raises(FitFailed, match="did not converge"):
        fit_pigment(
            ms[:3],
            ModelOptions(grain_law="scattering"),
            FitOptions(max_steps=2, wavelength_nm={"start": 400, "stop": 700, "step": 50}),
        )


def test_input_errors():
    ms, _ = synth.make_series(PIGMENT, noise=False, seed=0)
    with pytest.raises(InputError, match="beyond the measured range"):
        fit_pigment(ms, ModelOptions(), FitOptions(wavelength_nm={"start": 300, "stop": 700, "step": 10}))
    with pytest.raises(InputError, match="at least two distinct"):
        fit_pigment(ms[:1], ModelOptions(grain_law="power"), FitOptions())
    with pytest.raises(InputError, match="no measurements"):
        fit_pigment([], ModelOptions(), FitOptions())


def test_fit_grid_inclusive():
    g = fit_grid(FitOptions(wavelength_nm={"start": 400, "stop": 700, "step": 10}))
    assert g[0] == 400 and g[-1] == 700 and g.size == 31 and math.isclose(g[1] - g[0], 10)


def test_at_bound_flags_follow_the_sigmoid():
    """Parametrisation.at_bound: a parameter's flag is set exactly where its sigmoid is within AT_BOUND_TOL of
    0 or 1 (|u| > logit(1 - tol)), with the sign of the bound; sigma_a and sigma_t follow sigma_s'."""
    ms, _ = synth.make_series(PIGMENT, noise=False, seed=0)
    prob = prepare(
        ms[:3], ModelOptions(grain_law="scattering"), FitOptions(wavelength_nm={"start": 400, "stop": 700, "step": 50})
    )
    param = prob.param
    edge = math.log((1 - AT_BOUND_TOL) / AT_BOUND_TOL)
    theta = np.zeros(param.size)
    theta[param.slices["eta"]] = edge + 1e-6
    theta[param.slices["m_ref"]] = -(edge + 1e-6)
    theta[param.slices["beta"]] = edge - 1e-6
    theta[param.slices["log_sigma_s"]] = (
        10.0  # the B-spline is a partition of unity: log-sigmoid argument 10 everywhere
    )
    flags = param.at_bound(theta)
    assert int(flags["eta"]) == 1 and int(flags["m_ref"]) == -1 and int(flags["beta"]) == 0 and int(flags["gamma"]) == 0
    assert np.all(flags["sigma_s_prime"] == 1) and np.all(flags["sigma_a"] == 1) and np.all(flags["sigma_t"] == 1)
    theta[param.slices["log_sigma_s"]] = 0.0
    assert not np.any(param.at_bound(theta)["sigma_s_prime"])
    # far past a bound (a fit pressed there can end at u ~ -1e3; the warnings are errors in the tests): flagged,
    # and no overflow on the way
    theta[param.slices["log_sigma_s"]] = -1185.0
    theta[param.slices["m_ref"]] = 800.0
    flags = param.at_bound(theta)
    assert np.all(flags["sigma_s_prime"] == -1) and int(flags["m_ref"]) == 1


def test_parameter_pushed_against_its_bound_is_reported_so():
    """Noise-free data made with eta = 1.73, fitted with eta confined to (1.0, 1.5): the fit must press eta
    against 1.5 and say so (at_bound +1, not determined, no 1 sigma), not report a 1 sigma for it."""
    ms, truth = synth.make_series(PIGMENT, noise=False, seed=0)
    assert truth["eta"] > 1.5
    model = ModelOptions(grain_law="scattering", eta_bounds={"lo": 1.0, "hi": 1.5})
    with pytest.warns(FitWarning, match="eta ended at its upper bound 1.5"):  # and warns (issue 18)
        r = fit_pigment(ms[::2], model, FitOptions(wavelength_nm={"start": 400, "stop": 700, "step": 25}))
    assert any(line.startswith("eta ended at its upper bound") for line in r.warnings)
    eta = r.quantities["eta"]
    assert float(eta.value) == pytest.approx(1.5, abs=0.01)
    assert int(eta.at_bound) == 1 and not bool(eta.determined) and np.isnan(eta.sigma)
    assert "eta" in r.at_bounds() and "eta" in r.undetermined()
    assert r.quantities["albedo"].at_bound is None  # alpha' -> 1 is a physical limit, never flagged
