"""Closed forms of the forward model (Eqs. 4-8, MODEL.md) against independent references.

References: mpmath at 50 digits in textbook form (tests/_mp_reference.py), scipy quadrature for the integrals,
physical laws (reciprocity, energy, normalisation, limits)."""

import functools
import itertools
import math
import warnings

import jax
import jax.numpy as jnp
import mpmath as mp
import numpy as np
import pytest
from scipy import integrate

from naraehon_fit import optics
from naraehon_fit.physics import dipole as _dipole
from tests.physics import _mp_reference as ref

RTOL = 1e-12


def assert_rel(got, want, rtol=RTOL, what=""):
    """Relative agreement elementwise; exact zeros of the reference must be exact zeros (or below 1e-300)."""
    got = np.asarray(got, dtype=np.float64).ravel()
    want = np.asarray([float(w) for w in np.ravel(want)])
    for g, w, k in zip(got, want, range(len(got))):
        if w == 0.0:
            assert abs(g) <= 1e-300, f"{what}[{k}]: got {g!r}, expected 0"
        else:
            assert abs(g - w) <= rtol * abs(w), f"{what}[{k}]: got {g!r}, expected {w!r}, rel {abs(g / w - 1):.2e}"


def _paper():
    warnings.simplefilter("ignore", UserWarning)


# ---------------------------------------------------------------------------------------------- Fresnel, Eq. 7
ETAS = [1.0, 1.0 + 2**-40, 1.0 + 1e-9, 1.000001, 1.0001, 1.05, 1.3, 1.5, 1.8, 2.5, 4.0]
COSINES = [1.0, 0.999999, 0.9, 0.5, 0.1, 1e-3, 1e-8, 0.0]


def test_fresnel_matches_mpmath_outside():
    c, e = map(np.array, zip(*itertools.product(COSINES, ETAS)))
    got = optics.fresnel_dielectric(c, e)
    want = [ref.fresnel(ci, ei) if not (ci == 0 and ei == 1) else 1 for ci, ei in zip(c, e)]
    assert_rel(got, want, what="F")


def test_fresnel_matches_mpmath_inside_away_from_critical_angle():
    # Incidence from the dense side (c < 0, index 1/eta); TIR (F = 1) below the critical cosine.
    rows = []
    for eta in (1.0001, 1.3, 1.5, 2.5, 4.0):
        c_crit = math.sqrt(1 - 1 / eta**2)
        for c in (1.0, 0.9, 0.5, 0.2, 0.05):
            if abs(c - c_crit) > 0.05:
                rows.append((-c, eta))
    c, e = map(np.array, zip(*rows))
    assert_rel(optics.fresnel_dielectric(c, e), [ref.fresnel(*r) for r in rows], rtol=1e-11, what="F inside")


def test_fresnel_normal_incidence_and_grazing():
    eta = np.array([1.0, 1.3, 1.5, 4.0])
    np.testing.assert_allclose(optics.fresnel_dielectric(1.0, eta), ((eta - 1) / (eta + 1)) ** 2, rtol=1e-14)
    np.testing.assert_allclose(optics.fresnel_dielectric(0.0, eta[1:]), 1.0, rtol=1e-15)


# --------------------------------------------------------------------------------------------- Beckmann, Eq. 8
@pytest.mark.parametrize("normalization", ["unit", "paper"])
def test_beckmann_matches_mpmath(normalization):
    _paper()
    cs = [1.0, 1 - 1e-12, 0.999999, 0.99, 0.9, 0.5, 0.2, 0.05, 1e-3]
    ms = [1e-4, 1e-2, 0.1, 0.5, 1.0, 3.0, 10.0]
    c, m = map(np.array, zip(*itertools.product(cs, ms)))
    got = np.asarray(optics.beckmann(c, m, normalization))
    want = [ref.beckmann(ci, mi, normalization) for ci, mi in zip(c, m)]
    # Values that underflow float64 are compared as zeros.
    want = [w if w > mp.mpf("1e-290") else 0 for w in want]
    ok = [float(w) == 0 or g > 1e-290 for g, w in zip(got, want)]
    assert all(ok)
    assert_rel(np.where([float(w) == 0 for w in want], 0.0, got), want, rtol=1e-12, what="D")
    np.testing.assert_array_equal(optics.beckmann(np.array([0.0, -0.5]), 0.3, normalization), 0.0)


@pytest.mark.parametrize("m", [0.01, 0.1, 0.5, 1.0, 3.0])
@pytest.mark.parametrize("normalization,expected", [("unit", 1.0), ("paper", math.pi)])
def test_beckmann_projected_area(m, normalization, expected):
    """int D(h) cos(theta_h) domega_h = 1 ("unit") or pi ("paper"), by adaptive quadrature over theta_h."""
    _paper()
    d = jax.jit(lambda c: optics.beckmann(c, m, normalization))

    def integrand(theta):
        return 2 * math.pi * float(d(math.cos(theta))) * math.cos(theta) * math.sin(theta)

    breaks = sorted({min(math.atan(m * k), 1.5) for k in (0.5, 1, 2, 4, 8)})
    val, err = integrate.quad(integrand, 0, math.pi / 2, points=breaks, limit=200, epsabs=1e-13, epsrel=1e-12)
    assert abs(val - expected) < 1e-9 * expected, (val, err)


def test_paper_normalization_warns():
    with pytest.warns(UserWarning, match="paper"):
        optics.beckmann(0.9, 0.3, "paper")
    with pytest.raises(ValueError, match="normalization"):
        optics.beckmann(0.9, 0.3, "Unit")


# ------------------------------------------------------------------------------------- V-cavity and f_r, Eq. 5-6
def _random_directions(rng, n, min_cos=1e-3):
    mu = rng.uniform(min_cos, 1.0, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    s = np.sqrt(1 - mu**2)
    return np.stack([s * np.cos(phi), s * np.sin(phi), mu], axis=-1)


def _pairs(rng, n=40):
    wi = _random_directions(rng, n)
    wo = _random_directions(rng, n)
    # Add the awkward ones: normal incidence and view, mirror pairs, grazing, back-scattering.
    extra_i = [[0, 0, 1], [0.6, 0, 0.8], [math.sin(1.5), 0, math.cos(1.5)], [0.6, 0, 0.8], [0.28, 0.0, 0.96]]
    extra_o = [[0, 0, 1], [-0.6, 0, 0.8], [-math.sin(1.5), 0, math.cos(1.5)], [0.6, 0, 0.8], [0.0, 0.28, 0.96]]
    return np.concatenate([wi, extra_i]), np.concatenate([wo, extra_o])


def test_vcavity_matches_mpmath():
    rng = np.random.default_rng(1)
    wi, wo = _pairs(rng)
    h = wi + wo
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    args = (h[:, 2], wo[:, 2], wi[:, 2], np.sum(wo * h, axis=-1))
    got = optics.vcavity_shadowing(*args)
    assert_rel(got, [ref.vcavity(*row) for row in zip(*args)], rtol=1e-15, what="G")
    assert np.all((np.asarray(got) >= 0) & (np.asarray(got) <= 1))


@pytest.mark.parametrize("normalization", ["unit", "paper"])
@pytest.mark.parametrize("m,eta", [(1e-2, 1.5), (0.1, 1.0), (0.3, 1.3), (0.7, 1.0001), (2.0, 4.0)])
def test_torrance_sparrow_matches_mpmath(m, eta, normalization):
    _paper()
    rng = np.random.default_rng(2)
    wi, wo = _pairs(rng)
    got = optics.torrance_sparrow(wi, wo, m, eta, normalization)
    want = [ref.torrance_sparrow(a, b, m, eta, normalization) for a, b in zip(wi, wo)]
    want = [w if w > mp.mpf("1e-290") else 0 for w in want]
    got = np.where([float(w) == 0 for w in want], np.where(np.asarray(got) < 1e-280, 0.0, got), got)
    assert_rel(got, want, rtol=1e-12, what="f_r")


def test_torrance_sparrow_below_horizon_is_zero():
    wi = np.array([[0.6, 0, 0.8], [0.6, 0, -0.8], [1.0, 0, 0.0]])
    wo = np.array([[0.0, 0.6, -0.8], [0.0, 0, 1.0], [0.0, 0, 1.0]])
    np.testing.assert_array_equal(optics.torrance_sparrow(wi, wo, 0.3, 1.5), 0.0)


def test_torrance_sparrow_reciprocity():
    rng = np.random.default_rng(3)
    wi, wo = _pairs(rng, 200)
    for m, eta in [(0.05, 1.5), (0.4, 1.3), (1.5, 3.0)]:
        a = np.asarray(optics.torrance_sparrow(wi, wo, m, eta))
        b = np.asarray(optics.torrance_sparrow(wo, wi, m, eta))
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=0)


def _gauss_hemisphere(n_mu, n_phi):
    """Product Gauss--Legendre rule over the hemisphere in (mu, phi): points and weights (sum = 2 pi)."""
    x, w = np.polynomial.legendre.leggauss(n_mu)
    mu, wmu = 0.5 * (x + 1), 0.5 * w
    y, v = np.polynomial.legendre.leggauss(n_phi)
    phi, wphi = math.pi * (y + 1), math.pi * v
    mu, phi = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1 - mu**2)
    dirs = np.stack([s * np.cos(phi), s * np.sin(phi), mu], axis=-1).reshape(-1, 3)
    return dirs, (wmu[:, None] * wphi[None, :]).ravel()


@functools.lru_cache(maxsize=1)
def _albedo_fn():
    dirs, w = _gauss_hemisphere(500, 300)

    @jax.jit
    def albedo(wo, m, eta):
        fr = optics.torrance_sparrow(jnp.asarray(dirs), wo[None, :], m, eta)
        return jnp.sum(fr * dirs[:, 2] * w)

    return albedo


@pytest.mark.parametrize(
    "theta_deg,m,eta", [(0.0, 0.3, 4.0), (80.0, 0.3, 4.0), (89.0, 1.0, 4.0), (45.0, 3.0, 2.5), (60.0, 0.5, 1.5)]
)
def test_energy_bound(theta_deg, m, eta):
    """int f_r(wo, wi) cos(theta_i) dwi <= 1 ("unit"): the boundary reflects at most what reaches it."""
    t = math.radians(theta_deg)
    wo = np.array([math.sin(t), 0.0, math.cos(t)])
    albedo = float(_albedo_fn()(wo, m, eta))
    assert albedo <= 1.0 + 2e-3, albedo
    # Not vacuous: at least the normal-incidence Fresnel reflectance times the visible fraction is reflected.
    assert albedo > 0.03 * ((eta - 1) / (eta + 1)) ** 2


# ------------------------------------------------------------------------------------------- Dipole, Eq. 4
COEFFS = [  # (sigma_a, sigma_s') in mm^-1
    (0.0, 1.0),
    (1e-12, 1.0),
    (0.0021, 2.19),
    (0.032, 0.74),
    (1.0, 1.0),
    (1.0, 1e-3),
    (50.0, 0.5),
    (1e-3, 1e3),
]
DIPOLE_ETAS = [1.0, 1.3, 1.5, 1.98, 2.5, 4.0]


def test_dipole_profile_matches_mpmath():
    rows = [
        (r, sa, ss, eta)
        for (sa, ss), eta in itertools.product(COEFFS, DIPOLE_ETAS)
        for r in (0.0, 1e-6, 1e-3, 0.1, 1.0, 5.0)
    ]
    r, sa, ss, eta = map(np.array, zip(*rows))
    got = optics.dipole_profile(r, sa, ss, eta)
    want = [ref.dipole_profile(*row) for row in rows]
    assert_rel(got, [w if w > mp.mpf("1e-280") else 0 for w in want], what="R_d")


def test_dipole_disk_matches_mpmath_including_small_radii():
    rows = [
        (a, sa, ss, eta)
        for (sa, ss), eta in itertools.product(COEFFS, DIPOLE_ETAS)
        for a in (1e-6, 1e-4, 1e-2, 0.5, 3.0, 100.0)
    ]
    a, sa, ss, eta = map(np.array, zip(*rows))
    got = optics.dipole_disk(a, sa, ss, eta)
    assert_rel(got, [ref.dipole_disk(*row) for row in rows], what="disk")


def test_textbook_disk_form_cancels_at_small_radius():
    """Shows why the library needs its rewritten form: the printed one loses ~all digits at a = 1e-6 mm."""
    a, sa, ss, eta = 1e-6, 0.1, 1.0, 1.3
    alpha, s_tr, z_r, z_v = (float(x) for x in ref.dipole_parts(sa, ss, eta))
    naive = (
        0.5
        * alpha
        * sum(math.exp(-s_tr * z) - z * math.exp(-s_tr * math.hypot(a, z)) / math.hypot(a, z) for z in (z_r, z_v))
    )
    want = float(ref.dipole_disk(a, sa, ss, eta))
    assert abs(naive / want - 1) > 1e-6
    assert abs(float(optics.dipole_disk(a, sa, ss, eta)) / want - 1) < 1e-13


def test_dipole_total_matches_mpmath():
    rows = [(sa, ss, eta) for (sa, ss), eta in itertools.product(COEFFS + [(1e6, 1e-9), (0, 1e-9)], DIPOLE_ETAS)]
    sa, ss, eta = map(np.array, zip(*rows))
    assert_rel(optics.dipole_total(sa, ss, eta), [ref.dipole_total(*row) for row in rows], what="total")
    np.testing.assert_array_equal(optics.dipole_disk(np.inf, sa, ss, eta), optics.dipole_total(sa, ss, eta))


@pytest.mark.parametrize("sa,ss,eta", [(0.0021, 2.19, 1.5), (0.5, 1.0, 1.3), (0.0, 1.0, 1.0), (2.0, 0.3, 3.0)])
@pytest.mark.parametrize("a", [1e-6, 0.01, 0.3, 2.0, 20.0])
def test_dipole_disk_equals_quadrature_of_profile(a, sa, ss, eta):
    profile = jax.jit(lambda r: optics.dipole_profile(r, sa, ss, eta))
    z_r = 1 / (sa + ss)
    pts = [p for p in (0.1 * z_r, z_r, 3 * z_r, 10 * z_r) if p < a]
    val, err = integrate.quad(
        lambda r: 2 * math.pi * r * float(profile(r)), 0, a, points=pts or None, limit=400, epsabs=0, epsrel=1e-13
    )
    got = float(optics.dipole_disk(a, sa, ss, eta))
    assert abs(got - val) <= 1e-10 * val, (got, val, err)


def test_dipole_disk_tends_to_total():
    sa, ss, eta = np.array([0.0021, 0.032, 0.5]), np.array([2.19, 0.74, 1.0]), 1.3
    total = np.asarray(optics.dipole_total(sa, ss, eta))
    radii = np.array([0.1, 1.0, 10.0, 100.0, 1e3, 1e6])
    disks = np.stack([np.asarray(optics.dipole_disk(a, sa, ss, eta)) for a in radii])
    assert np.all(np.diff(disks, axis=0) >= 0), "the disk integral must grow with the radius"
    gap = total - disks
    assert np.all(gap >= -1e-15)
    assert np.all(np.diff(gap, axis=0) <= 0)
    np.testing.assert_allclose(disks[-1], total, rtol=1e-12)


def test_dipole_total_depends_on_albedo_only():
    alpha = np.array([0.1, 0.6, 0.99])
    for scale in (1e-3, 1.0, 1e4):
        sa, ss = (1 - alpha) * scale, alpha * scale
        np.testing.assert_allclose(optics.dipole_total(sa, ss, 1.3), optics.total_from_albedo(alpha, 1.3), rtol=1e-14)


# ---------------------------------------------------------------------------------- F_dr and its switch point
def test_fdr_switch_is_where_fit_and_exact_agree():
    assert abs(ref.fdr_fit(ref.ETA_FDR_SWITCH) - ref.fdr_exact(ref.ETA_FDR_SWITCH)) < 1e-15
    assert float(ref.ETA_FDR_SWITCH) == _dipole._ETA_FDR_SWITCH
    eps = 1e-9
    lo = float(optics.diffuse_fresnel_reflectance(_dipole._ETA_FDR_SWITCH - eps))
    hi = float(optics.diffuse_fresnel_reflectance(_dipole._ETA_FDR_SWITCH + eps))
    assert abs(hi - lo) < 1e-9


def test_fdr_matches_fit_below_and_exact_above():
    etas = [1.0, 1.1, 1.3, 1.5, 1.9, 1.99, 2.2, 3.0, 3.848, 4.0, 10.0]
    got = optics.diffuse_fresnel_reflectance(np.array(etas))
    assert_rel(got, [ref.fdr(e) if e > 1 else ref.fdr_fit(e) for e in etas], rtol=1e-12, what="F_dr")
    # The reason for the switch: the fit passes 1 (A < 0) inside the domain eta <= 4.
    assert ref.fdr_fit(4.0) > 1 and np.all(np.asarray(got) < 1)


# ------------------------------------------------------------------------------------------ inverse in alpha'
ALPHAS = [0.0, 1e-6, 0.1, 0.5, 0.9, 0.99, 0.999, 0.999999, 1 - 1e-10, 1.0]


@pytest.mark.parametrize("eta", [1.0, 1.3, 1.5, 2.5, 4.0])
def test_albedo_from_total_round_trip(eta):
    totals = [ref.total_from_albedo(mp.mpf(a), eta) for a in ALPHAS]
    t = np.array([float(x) for x in totals])
    ok = t < 1
    got = np.asarray(optics.albedo_from_total(t[ok], eta))
    want = np.array([float(ref.albedo_from_total(mp.mpf(float(x)), eta)) for x in t[ok]])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    # and back: total(alpha(total)) = total
    back = np.asarray(optics.total_from_albedo(got, eta))
    np.testing.assert_allclose(back, t[ok], rtol=1e-12, atol=1e-30)


def test_albedo_from_total_one_minus_alpha_is_accurate():
    """Where 1 - alpha' is small, its relative accuracy is what matters (the inverse is sqrt-like near 1)."""
    for eta in (1.0, 1.3, 1.5):
        for total in (0.5, 0.9, 0.95, 0.99, 0.999):
            want = 1 - ref.albedo_from_total(mp.mpf(total), eta)
            got = 1 - float(optics.albedo_from_total(total, eta))
            # Conditioning: d(1-alpha)/(1-alpha) ~ 2 dR/(1-R), allow 50 ulps of that, plus the rounding of
            # alpha' itself to a float near 1 (eps/(1-alpha') relative in 1-alpha').
            tol = 50 * 2.2e-16 * 2 / (1 - total) + 2 * 2.2e-16 / float(want)
            assert abs(got / float(want) - 1) < tol, (eta, total, got, want)


def test_albedo_from_total_gradient_is_implicit_derivative():
    for total, eta in [(0.2, 1.3), (0.83, 1.5), (0.95, 1.3), (0.5, 3.0), (0.99, 1.0)]:
        g_t, g_e = jax.grad(optics.albedo_from_total, argnums=(0, 1))(total, eta)
        alpha = ref.albedo_from_total(mp.mpf(total), eta)
        dr_dalpha = mp.diff(lambda al: ref.total_from_albedo(al, eta), alpha)  # noqa: B023 (used within this iteration)
        dr_deta = mp.diff(lambda e: ref.total_from_albedo(alpha, e), mp.mpf(eta))  # noqa: B023 (used within this iteration)
        assert abs(float(g_t) * float(dr_dalpha) - 1) < 1e-10
        assert abs(float(g_e) - float(-dr_deta / dr_dalpha)) < 1e-10 * abs(float(dr_deta / dr_dalpha))
        # and a central finite difference of the library itself
        h = 1e-6
        fd = (float(optics.albedo_from_total(total + h, eta)) - float(optics.albedo_from_total(total - h, eta))) / (
            2 * h
        )
        assert abs(fd / float(g_t) - 1) < 1e-6


def _bisection_16(total, eta):
    """pbrt-v2's approach, from its description: bisect alpha' in [0, 1] for 16 steps on the total, return the
    midpoint of the final bracket (numpy float64, so only the method is at fault)."""
    fdr = float(ref.fdr(eta))
    a_ = (1 + fdr) / (1 - fdr)

    def r_of(al):
        u = np.sqrt(3 * (1 - al))
        return 0.5 * al * (np.exp(-u) + np.exp(-(1 + 4 * a_ / 3) * u))

    lo, hi = 0.0, 1.0
    for _ in range(16):
        mid = 0.5 * (lo + hi)
        if r_of(mid) < total:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def test_sixteen_step_bisection_is_not_good_enough_but_ours_is():
    total = 0.95
    errors = {}
    for eta in (1.0, 1.3, 1.5):
        exact = 1 - ref.albedo_from_total(mp.mpf(total), eta)
        bis = 1 - _bisection_16(total, eta)
        ours = 1 - float(optics.albedo_from_total(total, eta))
        errors[eta] = abs(bis / float(exact) - 1)
        assert abs(ours / float(exact) - 1) < 1e-11
    assert max(errors.values()) > 0.02, errors


# ------------------------------------------------------------------------------------------- float32 vs float64
def test_float32_agrees_with_float64():
    f32, f64 = np.float32, np.float64
    rng = np.random.default_rng(4)
    wi, wo = _pairs(rng, 20)
    c = np.array([1.0, 0.8, 0.5, 0.2])
    cases = {
        "fresnel": (optics.fresnel_dielectric, (c, np.array([1.3, 1.5, 2.0, 1.1]))),
        "beckmann": (optics.beckmann, (c, np.array([0.3, 0.5, 1.0, 2.0]))),
        "vcavity": (optics.vcavity_shadowing, (c, c[::-1], np.array([0.9, 0.3, 0.6, 0.7]), np.array([0.9] * 4))),
        "torrance_sparrow": (optics.torrance_sparrow, (wi, wo, np.float64(0.4), np.float64(1.5))),
        "profile": (optics.dipole_profile, (np.array([0.0, 0.1, 1.0, 3.0]), np.full(4, 0.05), np.full(4, 1.5), 1.4)),
        "disk": (optics.dipole_disk, (np.array([1e-3, 0.1, 1.0, 10.0]), np.full(4, 0.05), np.full(4, 1.5), 1.4)),
        "total": (optics.dipole_total, (np.array([0.0, 0.01, 0.3, 3.0]), np.full(4, 1.5), 1.4)),
        "albedo": (optics.albedo_from_total, (np.array([0.05, 0.3, 0.7, 0.9]), np.float64(1.4))),
        "rho_dt": (optics.rho_dt, (c, np.array([0.1, 0.3, 0.5, 1.0]), np.float64(1.5))),
    }
    for name, (fn, args) in cases.items():
        fn = jax.jit(fn)  # one compilation per dtype instead of op-by-op dispatch
        v64 = np.asarray(fn(*(np.asarray(a, f64) for a in args)))
        v32 = fn(*(np.asarray(a, f32) for a in args))
        assert v32.dtype == jnp.float32, name
        big = np.abs(v64) > 1e-6 * np.max(np.abs(v64))
        np.testing.assert_allclose(np.asarray(v32, f64)[big], v64[big], rtol=1e-4, err_msg=name)
