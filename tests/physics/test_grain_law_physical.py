"""The ``hapke`` grain law (Hapke's equivalent slab, naraehon_fit/physics/grains/slab.py, docs/model.md "Grains").

Independent truths: the slab's closed-form limits (w -> 1 as d -> 0, w -> S_e as alpha_int d -> infinity, its
first and second order in alpha_int d); the external diffuse Fresnel reflectance S_e against a numerical
integration of the Fresnel equations (a second method); the mean refracted chord <D> against a Monte Carlo ray
trace through a sphere, and the law's Theta = exp(-alpha <D>) against the numerical average of exp(-alpha l) over
that chord distribution (Jensen's inequality, equal to second order); the inversion at d_ref round-tripping;
monotonicity where the physics fixes it; the three older laws unchanged bit for bit through ``coefficients``;
the fit's structured-Jacobian assumption (wavelengths independent); recovery of known truth by the fitter.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from naraehon_fit.fit import fit_pigment
from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.grains import get_law, law_names, roughness_from_grain
from naraehon_fit.physics.grains.slab import (
    mean_path_factor,
    optical_depth_from_albedo,
    slab_albedo,
    surface_reflection,
)
from naraehon_fit.physics.pigment import PigmentParameters, law_coefficients, law_terms, predict_spectrum
from naraehon_fit.physics.reflectance import reflectance_factor
from naraehon_fit.spectra.measurement import Measurement

LAW = get_law("hapke")


def _albedo(d, d_ref, sa, ss, eta):
    a, s, dark = LAW.coefficients(d, d_ref, sa, ss, eta, None)
    assert dark == 1.0
    return np.asarray(s / (a + s)), np.asarray(a), np.asarray(s)


def _fresnel_unpolarised(cos_i: np.ndarray, n: float) -> np.ndarray:
    """Fresnel reflectance of a smooth interface, light from the medium of index 1 into index n (numpy)."""
    sin_t = np.sqrt(1.0 - cos_i**2) / n
    cos_t = np.sqrt(1.0 - sin_t**2)
    rs = (cos_i - n * cos_t) / (cos_i + n * cos_t)
    rp = (n * cos_i - cos_t) / (n * cos_i + cos_t)
    return 0.5 * (rs**2 + rp**2)


def test_external_reflectance_against_the_fresnel_integral():
    """S_e = 2 int_0^1 F(mu) mu dmu of the Fresnel equations (Gauss-Legendre, 200 nodes): within 3e-3 where F_dr
    is Jensen's fit (eta <= 1.986; the fit's error times eta^2), to 1e-9 where it is the exact closed form."""
    x, w = np.polynomial.legendre.leggauss(200)
    mu, w = 0.5 * (x + 1.0), 0.5 * w
    for eta, tol in ((1.2, 3e-3), (1.5, 3e-3), (1.8, 3e-3), (2.2, 1e-9), (2.8, 1e-9)):
        exact = 2.0 * np.sum(w * _fresnel_unpolarised(mu, eta) * mu)
        s_e, s_i = surface_reflection(eta)
        assert float(s_e) == pytest.approx(exact, abs=tol)
        assert float(s_i) == pytest.approx(1.0 - (1.0 - exact) / eta**2, abs=tol)  # reciprocity
        assert 0.0 < float(s_e) < float(s_i) < 1.0


def test_mean_chord_against_a_ray_trace_through_a_sphere():
    """<D>/d of Hapke's formula against rays traced through a unit-diameter sphere: impact parameters uniform
    over the projected disk, Snell refraction at the entry point, chord = d cos(theta_t). 4e5 rays: standard
    error ~2e-4; tolerance 1.5e-3. Also its limits: 2/3 at eta = 1 (Cauchy's 4V/S), -> 1 for eta -> infinity."""
    rng = np.random.default_rng(7)
    b = np.sqrt(rng.uniform(0.0, 1.0, 400_000))  # impact parameter / radius, uniform over the disk
    for eta in (1.0, 1.3, 1.6, 2.0, 3.0):
        sin_t = b / eta  # sin(theta_i) = b/R for a sphere
        chord = np.sqrt(1.0 - sin_t**2)  # 2R cos(theta_t) with 2R = 1
        assert float(mean_path_factor(eta)) == pytest.approx(chord.mean(), abs=1.5e-3)
    assert float(mean_path_factor(1.0)) == pytest.approx(2.0 / 3.0, abs=1e-15)
    assert float(mean_path_factor(1e3)) == pytest.approx(1.0, abs=1e-5)
    etas = np.linspace(1.0, 3.0, 41)
    assert np.all(np.diff(np.asarray(mean_path_factor(etas))) > 0)


def test_theta_against_the_chord_average():
    """The law's Theta = exp(-alpha <D>) against <exp(-alpha l)> integrated numerically over the refracted chord
    distribution (l = d sqrt(1 - s), s uniform on [0, 1/eta^2]): never above it (Jensen's inequality), and equal
    to it to second order, the difference being alpha^2 Var(l)/2 to within 2 % at alpha d = 1e-2."""
    x, w = np.polynomial.legendre.leggauss(200)
    for eta in (1.0, 1.5, 2.5):
        # over the chord l = sqrt(1 - s) itself (smooth): l on [u0, 1], u0 = sqrt(1 - 1/eta^2), density 2 eta^2 l
        u0 = math.sqrt(1.0 - 1.0 / eta**2)
        chord = u0 + 0.5 * (x + 1.0) * (1.0 - u0)
        ws = 0.5 * w * (1.0 - u0) * 2.0 * eta**2 * chord
        mean, var = np.sum(ws * chord), np.sum(ws * (chord - np.sum(ws * chord)) ** 2)
        assert float(mean_path_factor(eta)) == pytest.approx(mean, rel=1e-10)
        for ad in (1e-2, 0.3, 3.0, 30.0):
            exact = np.sum(ws * np.exp(-ad * chord))
            law = math.exp(-ad * float(mean_path_factor(eta)))
            assert law <= exact * (1 + 1e-12)
            if ad == 1e-2:
                assert exact - law == pytest.approx(0.5 * ad**2 * var * law, rel=2e-2)


def test_slab_limits_and_expansion():
    """w -> 1 as alpha_int <D> -> 0 (first order: 1 - w = (1 - S_e) tau/(1 - S_i), second order:
    times 1 - tau (1 + S_i)/(2 (1 - S_i))); w -> S_e as tau -> infinity."""
    for eta in (1.0, 1.4, 2.0, 3.0):
        s_e, s_i = (float(v) for v in surface_reflection(eta))
        for tau in (1e-9, 1e-6, 1e-3):
            _, omw = slab_albedo(tau, s_e, s_i)
            first = (1 - s_e) * tau / (1 - s_i)
            second = first * (1 - tau * (1 + s_i) / (2 * (1 - s_i)))
            assert float(omw) == pytest.approx(second, rel=5 * tau**2 / (1 - s_i) ** 2 + 1e-14)
        w, _ = slab_albedo(60.0, s_e, s_i)
        assert float(w) == pytest.approx(s_e, abs=1e-20)


def test_law_limits_in_grain_size():
    """Through ``coefficients``: w(d) -> 1 as d -> 0 at finite alpha_int; w(d) -> S_e as d -> infinity; in the
    weak-absorption limit sigma_a does not change with d and sigma_s' scales as d_ref/d (the ``terms`` limit)."""
    eta, d_ref = 1.6, 20.0
    s_e = float(surface_reflection(eta)[0])
    sa, ss = jnp.array([0.5, 5.0, 50.0]), jnp.array([50.0, 50.0, 50.0])
    w_small, _, _ = _albedo(d_ref * 1e-7, d_ref, sa, ss, eta)
    assert np.all(1.0 - w_small < 2e-7)
    w_large, _, _ = _albedo(d_ref * 1e6, d_ref, sa, ss, eta)
    np.testing.assert_allclose(w_large, s_e, rtol=1e-12)
    weak_a, weak_s = jnp.array([1e-7]), jnp.array([50.0])
    for d in (2.0, 200.0):
        for gamma in (None, 1.0, 0.4):
            a, s, _ = LAW.coefficients(d, d_ref, weak_a, weak_s, eta, gamma)
            s_mult, dark = LAW.terms(d, d_ref, gamma)
            assert float(a[0]) == pytest.approx(1e-7, rel=1e-5) and dark == 1.0
            assert float(s[0]) == pytest.approx(50.0 * float(s_mult), rel=1e-6)
            assert float(s_mult) == pytest.approx((d_ref / d) ** (1.0 if gamma is None else gamma), rel=1e-14)


def test_inversion_round_trips():
    """optical_depth_from_albedo inverts slab_albedo (tau up to 6, where 1 - z > 4e-4), and at d = d_ref the law
    returns sigma_a, sigma_s' as given (relative 1e-12), for albedos above S_e."""
    for eta in (1.0, 1.5, 2.6):
        s_e, s_i = surface_reflection(eta)
        tau = jnp.asarray(np.logspace(-10, math.log10(6.0), 60))
        _, omw = slab_albedo(tau, s_e, s_i)
        np.testing.assert_allclose(optical_depth_from_albedo(omw, s_e, s_i), tau, rtol=1e-9)
        albedo = jnp.linspace(float(s_e) + 0.01, 1.0 - 1e-9, 50)
        ss = jnp.full(50, 30.0)
        sa = ss * (1.0 - albedo) / albedo
        a, s, _ = LAW.coefficients(25.0, 25.0, sa, ss, eta, None)
        np.testing.assert_allclose(a, sa, rtol=1e-9)
        np.testing.assert_allclose(s, ss, rtol=1e-12)


def test_finer_is_brighter_in_the_volume_and_absorption_orders_the_albedo():
    """The slab alone: w(d) decreases with d at every absorption (finer brighter), and at one size w decreases
    with alpha_int (the albedo at d_ref orders the albedo at every d)."""
    eta, d_ref = 1.7, 30.0
    albedo_ref = jnp.linspace(0.2, 0.999, 40)
    ss = jnp.full(40, 30.0)
    sa = ss * (1.0 - albedo_ref) / albedo_ref
    sizes = np.geomspace(1.0, 1000.0, 25)
    w = np.stack([_albedo(d, d_ref, sa, ss, eta)[0] for d in sizes])
    s_e = float(surface_reflection(eta)[0])
    live = w[:-1, :-1] > s_e + 1e-9  # where w has not reached its floor S_e to rounding
    for axis, sign in ((0, -1.0), (1, 1.0)):
        step = sign * np.diff(w, axis=axis)[: w.shape[0] - 1, : w.shape[1] - 1]
        assert np.all(step >= -1e-15) and np.all(step[live] > 0)


def test_crossover_expressible_with_the_roughness_law():
    """Hematite's crossover (hemispherical, 8 deg): with m = m_ref (d/d_ref)^beta, beta < 0 (finer rougher), the
    finer grain is darker where the grain absorbs strongly (alpha_int d >> 1 for both sizes: w = S_e, only the
    boundary's specular part differs) and brighter where it absorbs weakly (the volume term wins)."""
    geom = Geometry(incidence_deg=8.0, view_deg=0.0, spot_radius_mm=None, kind="hemispherical")
    albedo_ref = jnp.array([0.22, 0.999])  # strongly and weakly absorbing wavelengths
    ss = jnp.full(2, 50.0)
    p = PigmentParameters(
        sigma_a=ss * (1 - albedo_ref) / albedo_ref,
        sigma_s_prime=ss,
        eta=jnp.asarray(2.2),
        m_ref=jnp.asarray(0.3),
        beta=jnp.asarray(-1.0),
        k=jnp.asarray(1.0),
        gamma=jnp.asarray(1.0),
        d_ref_um=40.0,
    )
    fine, coarse = (np.asarray(predict_spectrum(p, geom, d, "hapke")) for d in (5.0, 200.0))
    assert fine[0] < coarse[0] and fine[1] > coarse[1]


def _peaks(eta_b: float, spot_mm: float | None, sigma_t_power: float, sizes) -> list[float]:
    """Reflectance peak (nm, 1 nm grid) per grain size, for alpha_int = 1 + 2 ((lambda - 480)/100 nm)^2 mm^-1,
    eta(lambda) = 1.6 + B/lambda_um^2, sigma_t(d_ref) = 18 (lambda/550)^p mm^-1, 45/0 deg."""
    wl = np.arange(440.0, 541.0, 1.0)
    alpha = 1.0 + 2.0 * ((wl - 480.0) / 100.0) ** 2
    eta = jnp.asarray(1.6 + eta_b / (wl * 1e-3) ** 2)
    s_e, s_i = surface_reflection(eta)
    d_ref = 50.0
    w, omw = slab_albedo(jnp.asarray(alpha) * mean_path_factor(eta) * d_ref * 1e-3, s_e, s_i)
    sigma_t = jnp.asarray(18.0 * (wl / 550.0) ** sigma_t_power)
    p = PigmentParameters(sigma_t * omw, sigma_t * w, eta, *(jnp.asarray(v) for v in (0.3, 0.0, 1.0, 1.0)),
                          d_ref_um=d_ref)  # fmt: skip
    geom = Geometry(incidence_deg=45.0, view_deg=0.0, spot_radius_mm=spot_mm)
    return [
        float(wl[int(np.argmax(np.asarray(predict_spectrum(p, geom, d, "hapke", rho_dt_method="table"))))])
        for d in sizes
    ]


def test_peak_moves_to_longer_wavelengths_for_finer_grains():
    """The law maps alpha' monotonically at each wavelength, so under wide illumination and one eta the peak stays
    at the absorption minimum (480 nm) for every size. Two physical wavelength dependences move it to longer
    wavelengths for finer grains, as gunjo #9 -> #14: dispersion (eta and S_e higher in the blue weigh more
    where the volume term is weak, for coarse grains) and a finite spot (light lost beyond the spot where
    sigma_t' d is small, more in the red for sigma_t ~ lambda^-2)."""
    sizes = (500.0, 50.0, 5.0)
    assert _peaks(0.0, None, 0.0, sizes) == [480.0, 480.0, 480.0]
    dispersion = _peaks(0.05, None, 0.0, sizes)
    assert dispersion[0] < dispersion[1] < dispersion[2]
    spot = _peaks(0.0, 0.5, -2.0, sizes)
    assert spot[0] < spot[1] <= spot[2]


@pytest.mark.parametrize("dtype", [jnp.float64, jnp.float32])
def test_no_nan_at_the_edges(dtype):
    """Values and gradients finite at albedo -> 0 and -> 1 (sigma_a = 0), d -> 0 and large, eta = 1 and 3;
    float32 in, float32 out, within 1e-4 of float64."""

    def total(sa, ss, eta, d):
        a, s, _ = LAW.coefficients(d, 10.0, sa, ss, eta, None)
        return jnp.sum(a / (a + s) + jnp.log(s))

    grad = jax.jit(jax.grad(total, argnums=(0, 1, 2, 3)))
    forward = jax.jit(lambda sa, ss, eta, d: LAW.coefficients(d, 10.0, sa, ss, eta, None)[:2])

    sa = jnp.asarray([0.0, 1e-9, 1.0, 1e4, 1e8], dtype)
    ss = jnp.asarray([10.0, 10.0, 10.0, 10.0, 1e-3], dtype)
    for eta in (1.0, 1.0 + 1e-7, 1.5, 3.0):
        for d in (1e-6, 1e-2, 10.0, 1e5):
            eta_a, d_a = jnp.asarray(eta, dtype), jnp.asarray(d, dtype)
            a, s = forward(sa, ss, eta_a, d_a)
            assert a.dtype == dtype and s.dtype == dtype
            assert np.all(np.isfinite(a)) and np.all(np.isfinite(s)) and np.all(np.asarray(s) > 0)
            grads = grad(sa, ss, eta_a, d_a)
            assert all(np.all(np.isfinite(np.asarray(g))) for g in grads)
    # float32 against float64 where the albedo lies above S_e (the last two lie below: the law's ceiling there
    # holds 1 - z at 1e-6, which float32 resolves to 6e-8 only)
    sa, ss = sa[:3], ss[:3]
    a32, s32, _ = LAW.coefficients(jnp.float32(3.0), 10.0, sa.astype(jnp.float32), ss.astype(jnp.float32), 1.5, None)
    a64, s64, _ = LAW.coefficients(3.0, 10.0, sa.astype(jnp.float64), ss.astype(jnp.float64), 1.5, None)
    np.testing.assert_allclose(a32, a64, rtol=1e-4, atol=1e-30)
    np.testing.assert_allclose(s32, s64, rtol=1e-5)


@pytest.mark.parametrize("name", [n for n in law_names() if n != "hapke"])
def test_older_laws_unchanged_through_coefficients(name):
    """coefficients = (sigma_a as given, sigma_s' times the terms multiplier, the darkening) bit for bit, and
    predict_spectrum = reflectance_factor with the terms of the law (the code path before coefficients)."""
    law = get_law(name)
    sa, ss = jnp.array([0.3, 3.0, 30.0]), jnp.array([40.0, 20.0, 10.0])
    d = jnp.array([[5.0], [50.0]])
    for exponent in (None, 0.7) if law.exponent is not None else (None,):
        s_mult, dark = law.terms(d, 12.0, exponent)
        a, s, dk = law.coefficients(d, 12.0, sa, ss, 1.5, exponent)
        assert a is sa
        np.testing.assert_array_equal(np.asarray(s), np.asarray(ss * s_mult))
        np.testing.assert_array_equal(np.asarray(dk), np.asarray(dark))
    p = PigmentParameters(sa, ss, jnp.asarray(1.5), jnp.asarray(0.2), jnp.asarray(0.4), jnp.asarray(1.3),
                          jnp.asarray(0.8), d_ref_um=12.0)  # fmt: skip
    geom = Geometry(incidence_deg=30.0, view_deg=0.0, spot_radius_mm=0.5)
    s_mult, dark = law_terms(p, name, d)
    m = roughness_from_grain(d, p.m_ref, p.d_ref_um, p.beta)
    before = reflectance_factor(geom, sa, ss * s_mult, p.eta, m, darkening=dark, rho_dt_method="table")
    after = predict_spectrum(p, geom, d, name, rho_dt_method="table")
    np.testing.assert_array_equal(np.asarray(after), np.asarray(before))
    assert law_coefficients(p, name, d)[0] is sa


def test_law_terms_refuses_the_absorbing_law():
    p = PigmentParameters(jnp.ones(2), jnp.ones(2), *(jnp.asarray(v) for v in (1.5, 0.2, 0.0, 1.0, 0.0)), d_ref_um=5.0)
    with pytest.raises(NotImplementedError, match="law_coefficients"):
        law_terms(p, "hapke", 10.0)


def test_wavelengths_stay_independent():
    """The fit's structured Jacobian needs the spectrum at lambda to depend on the spectral values at lambda only:
    the Jacobians of predict_spectrum with respect to sigma_a and sigma_s' are diagonal."""
    sa, ss = jnp.array([0.3, 3.0, 30.0, 300.0]), jnp.array([40.0, 20.0, 10.0, 5.0])
    geom = Geometry(incidence_deg=45.0, view_deg=0.0, spot_radius_mm=0.5)

    def spectrum(sa, ss):
        p = PigmentParameters(sa, ss, *(jnp.asarray(v) for v in (1.6, 0.3, -0.5, 1.0, 0.8)), d_ref_um=20.0)
        return predict_spectrum(p, geom, 60.0, "hapke", rho_dt_method="table")

    for jac in jax.jit(jax.jacfwd(spectrum, argnums=(0, 1)))(sa, ss):
        jac = np.asarray(jac)
        assert np.all(np.diag(jac) != 0.0)
        np.testing.assert_array_equal(jac - np.diag(np.diag(jac)), 0.0)


def test_start_inverts_the_law_exactly():
    """reference_albedo pools each grain's alpha_int <D> over the sizes: for albedos made by the law itself it
    returns alpha'(d_ref) (relative 1e-10) and the law's gamma (1e-10), estimated or given."""
    eta, d_ref = 1.5, 30.0
    albedo_ref = jnp.array([0.3, 0.7, 0.95, 0.9999])
    ss = jnp.full(4, 20.0)
    sa = ss * (1 - albedo_ref) / albedo_ref
    d = np.array([3.0, 30.0, 90.0])
    for gamma in (1.0, 0.4, 1.7):
        alb = jnp.stack([LAW.coefficients(x, d_ref, sa, ss, eta, gamma)[1] for x in d])
        alb = alb / jnp.stack([sum(LAW.coefficients(x, d_ref, sa, ss, eta, gamma)[:2]) for x in d])
        for given in (None, gamma):
            ref, g = LAW.reference_albedo(alb, d, d_ref, eta, given)
            np.testing.assert_allclose(np.asarray(ref), albedo_ref, rtol=1e-10)
            assert float(g) == pytest.approx(gamma, rel=1e-10)


@pytest.mark.slow
def test_fit_recovers_a_truth_of_the_law():
    """Noise-free spectra made by the law (3 grains 5-80 µm, 45/0 deg, 0.5 mm spot, 7 wavelengths, gamma = 0.7)
    are fitted back to relative RMS <= 1e-5 per spectrum, with eta, beta and gamma recovered to 1e-3. (Slow: ~30 s
    of CPU.)"""
    wl = np.arange(400.0, 701.0, 50.0)
    sa = 2.0 + 30.0 * np.exp(-(((wl - 620.0) / 60.0) ** 2))
    ss = 60.0 * (wl / 550.0) ** -1.0
    truth = PigmentParameters(jnp.asarray(sa), jnp.asarray(ss), *(jnp.asarray(v) for v in (1.55, 0.25, 0.4, 1.0, 0.7)),
                              d_ref_um=20.0)  # fmt: skip
    geom = Geometry(incidence_deg=45.0, view_deg=0.0, spot_radius_mm=0.5)
    ms = [
        Measurement(wl, np.asarray(predict_spectrum(truth, geom, d, "hapke")), geometry=geom, grain_size_um=d)
        for d in (5.0, 20.0, 80.0)
    ]
    model = ModelOptions(grain_law="hapke", d_ref_um=20.0, scattering_basis="grid")
    r = fit_pigment(ms, model, FitOptions(wavelength_nm={"start": 400, "stop": 700, "step": 50}, weighting="none"))
    y = np.stack([m.values for m in ms])
    rel = np.sqrt(np.mean((r.model_spectra / y - 1.0) ** 2, axis=1))
    assert np.all(rel <= 1e-5), rel
    assert float(r.quantities["eta"].value) == pytest.approx(1.55, abs=1e-3)
    assert float(r.quantities["beta"].value) == pytest.approx(0.4, abs=1e-3)
    assert float(r.quantities["gamma"].value) == pytest.approx(0.7, abs=1e-3)
