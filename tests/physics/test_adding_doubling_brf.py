"""The reflectance factor and the stacks of the adding-doubling solver (issue 15) against independent truth.

* reciprocity of the bidirectional output (incidence and view swapped), and its hemispherical integral against
  the solver's own directional-hemispherical total (two different outputs of the discretised field);
* closed forms: a Lambertian substrate seen through nothing (RF = its reflectance), energy conservation
  R + T + A = 1 with the rough boundary, the smooth boundary as the m -> 0 limit;
* stacks: a substrate layer of the pigment's own medium is the same as a thicker pigment layer, a substrate layer
  of zero thickness is its Lambertian backing;
* the dipole (the package's reflectance_factor, same rough boundary) as the high-albedo limit;
* Mitsuba 3 volumetric path tracing under the rough boundary (BENCHMARKS.md, "export": the table where the dipole
  misses by 60 %), and a low-spp render of our own (slow);
* float32, and finite values and gradients at the edges of the domain.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import naraehon_fit as nf
from naraehon_fit import optics
from naraehon_fit.optics import SubstrateLayer, adding_doubling_brf, adding_doubling_reflectance, rho_dt

ALBEDOS = np.array([0.5, 0.9, 0.99])


def test_public_names():
    for name in ("adding_doubling_brf", "adding_doubling_reflectance", "SubstrateLayer"):
        assert name in optics.__all__


@pytest.mark.parametrize("m", [0.2, None])
def test_reciprocity(m):
    """RF(i -> o) = RF(o -> i) to 1e-6 relative (the surface part is symmetric by construction; this is the
    subsurface part, whose incidence enters as a beam and whose view leaves through reciprocity)."""
    for inc, view in ((45.0, 10.0), (20.0, 60.0)):
        ab = adding_doubling_brf(ALBEDOS, math.inf, 0.3, 1.5, m, inc, view, include_surface=False)
        ba = adding_doubling_brf(ALBEDOS, math.inf, 0.3, 1.5, m, view, inc, include_surface=False)
        np.testing.assert_allclose(np.asarray(ab), np.asarray(ba), rtol=1e-6)


@pytest.mark.slow
def test_brf_integrates_to_the_total():
    """2 int RF_sub(mu_v) mu_v dmu_v = r_total - (1 - rho_dt(mu_i)) (the directional-hemispherical reflectance less
    the boundary's specular albedo), within 2e-3 (measured 5e-4), 24 Gauss points in mu_v."""
    x, w = np.polynomial.legendre.leggauss(24)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    view = np.degrees(np.arccos(x))
    a = np.array([0.8, 0.99])[:, None]
    rf = adding_doubling_brf(a, math.inf, 0.0, 1.73, 0.2, 45.0, view, include_surface=False)
    integral = np.sum(np.asarray(rf) * 2.0 * x * w, axis=-1)
    total = adding_doubling_reflectance(a[:, 0], math.inf, 0.0, 1.73, 0.2, math.cos(math.radians(45.0))).r_total
    specular = 1.0 - float(rho_dt(math.cos(math.radians(45.0)), 0.2, 1.73))
    np.testing.assert_allclose(integral, np.asarray(total) - specular, atol=2e-3)


def test_lambertian_substrate_through_nothing():
    """No medium (tau = 0) and no index step (eta = 1, smooth): the RF is the substrate's reflectance, 1e-9."""
    rf = adding_doubling_brf(0.0, 0.0, 0.0, 1.0, None, 30.0, np.array([0.0, 30.0, 60.0]), substrate=0.6)
    np.testing.assert_allclose(np.asarray(rf), 0.6, atol=1e-9)


@pytest.mark.slow
def test_energy_conservation_rough():
    """No absorption, the boundary of Eq. (3) (lossless): R + T = 1 (1e-6) for finite slabs and for a
    semi-infinite one; with absorption, A = 1 - R - T in [0, 1]; the lossy boundary loses light."""
    tau = np.array([0.1, 1.0, 10.0, math.inf])
    out = adding_doubling_reflectance(1.0, tau, 0.5, 1.5, 0.2, 0.6)
    np.testing.assert_allclose(np.asarray(out.r_total + out.t_total), 1.0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(out.r_diffuse + out.t_diffuse), 1.0, atol=1e-6)
    absorbing = adding_doubling_reflectance(0.7, tau, 0.5, 1.5, 0.2, 0.6)
    a = 1.0 - np.asarray(absorbing.r_total + absorbing.t_total)
    assert np.all((a > 0.0) & (a < 1.0))
    lossy = adding_doubling_reflectance(1.0, tau, 0.5, 1.5, 0.2, 0.6, boundary="smith")
    assert np.all(np.asarray(lossy.r_total + lossy.t_total) < 1.0)


def test_smooth_limit_of_the_totals():
    """m -> 0 tends to the smooth boundary: r_total within 1e-3 at m = 0.003 (measured 3e-4)."""
    a = np.array([0.5, 0.99])
    tau = np.array([1.0, math.inf])[:, None]
    rough = adding_doubling_reflectance(a, tau, 0.0, 1.5, 0.003, 0.7)
    smooth = adding_doubling_reflectance(a, tau, 0.0, 1.5, None, 0.7)
    np.testing.assert_allclose(np.asarray(rough.r_total), np.asarray(smooth.r_total), atol=1e-3)
    np.testing.assert_allclose(np.asarray(rough.t_total), np.asarray(smooth.t_total), atol=1e-3)


@pytest.mark.slow
def test_substrate_layer():
    """A substrate layer of the pigment's own medium is a thicker pigment layer (1e-6); one of zero thickness
    is its Lambertian backing (1e-9)."""
    a, g, eta, m = 0.9, 0.4, 1.5, 0.2
    stacked = adding_doubling_brf(a, 1.0, g, eta, m, 30.0, 0.0, substrate=SubstrateLayer(a, 2.0, g, 0.3))
    single = adding_doubling_brf(a, 3.0, g, eta, m, 30.0, 0.0, substrate=0.3)
    assert float(stacked) == pytest.approx(float(single), abs=1e-6)
    empty = adding_doubling_brf(a, 1.0, g, eta, m, 30.0, 0.0, substrate=SubstrateLayer(0.5, 0.0, 0.0, 0.3))
    assert float(empty) == pytest.approx(
        float(single_thin := adding_doubling_brf(a, 1.0, g, eta, m, 30.0, 0.0, substrate=0.3)), abs=1e-9
    )
    assert float(single_thin) != pytest.approx(float(single), abs=1e-3)


def test_dipole_high_albedo_limit():
    """The dipole (reflectance_factor's subsurface part, same rough boundary, 45/0 deg, eta 1.73, m 0.2) as the
    diffusion limit: for a' >= 0.995, AD x tbar / dipole within 1.5 % of 1 (measured 0.1 %, 1.0 %), tbar =
    2 int rho_dt mu dmu. The factor: in the diffusion limit the exitant radiance inside is isotropic and energy
    conservation normalises rho_dt(omega_o) by its hemispherical average, which Eq. (2)'s
    S_d = (1/pi) rho_dt R_d rho_dt leaves out (AD / dipole - 1 = +12 %, +14 % without it)."""
    a = np.array([0.995, 0.999])
    geom = nf.Geometry(45.0, 0.0, 180.0, None)
    _, dipole = nf.physics.reflectance_components(geom, 1.0 - a, a, 1.73, 0.2)
    ad = adding_doubling_brf(a, math.inf, 0.0, 1.73, 0.2, 45.0, 0.0, include_surface=False)
    tbar = float(optics.rho_dt_hemispherical_average(0.2, 1.73))
    np.testing.assert_allclose(np.asarray(ad) * tbar / np.asarray(dipole), 1.0, atol=0.015)


# BENCHMARKS.md, "## export": Mitsuba 3.9.1 volpath, gray slab 60 mfp thick, isotropic, roughdielectric (Beckmann
# alpha = m = 0.2, eta = 1.73), 45 deg incidence, 0 deg view, 16x16 px x 512 spp: (albedo, RF, 1 s.e.).
MITSUBA = [
    (0.3, 0.0264, 0.0004),
    (0.5, 0.0450, 0.0008),
    (0.7, 0.0765, 0.0011),
    (0.8, 0.1106, 0.0014),
    (0.9, 0.1837, 0.0022),
    (0.95, 0.2625, 0.0028),
    (0.98, 0.3782, 0.0034),
    (0.99, 0.4665, 0.0041),
    (0.995, 0.5519, 0.0045),
]


def test_against_mitsuba_table():
    """The solver with Mitsuba's boundary (boundary="smith": Smith shadowing, shadowed light lost) within 2 s.e. of
    the render + 0.01 at every albedo (measured: |dRF| <= 0.016, i.e. -2.1 % .. +3.1 %)."""
    a, ref, se = (np.array(c) for c in zip(*MITSUBA, strict=True))
    rf = np.asarray(adding_doubling_brf(a, 60.0, 0.0, 1.73, 0.2, 45.0, 0.0, boundary="smith"))
    assert np.all(np.abs(rf - ref) <= 2.0 * se + 0.01), np.c_[a, rf, ref, rf / ref - 1.0]


@pytest.mark.slow
def test_against_a_mitsuba_render():
    """A render of our own (8x8 px x 32 spp, two albedos) within 3 s.e. + 0.01 (benchmarks/mitsuba_slab.py)."""
    pytest.importorskip("mitsuba")
    import os
    import sys
    import tempfile

    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "benchmarks"))
    from bench_export import gray_materials  # pyright: ignore[reportMissingImports]
    from mitsuba_slab import render_reflectance_factor, slab_scene_xml  # pyright: ignore[reportMissingImports]

    with tempfile.TemporaryDirectory() as tmp:
        for a in (0.5, 0.95):
            path, mid = gray_materials(os.path.join(tmp, f"a{a}"), a, 0.2, 1.73)
            mean, se = render_reflectance_factor(slab_scene_xml(path, mid, spp=32, size=8), 45.0)
            rf = float(adding_doubling_brf(a, 60.0, 0.0, 1.73, 0.2, 45.0, 0.0, boundary="smith"))
            assert abs(rf - float(mean.mean())) <= 3.0 * float(se.mean()) / math.sqrt(3.0) + 0.01


def test_float32():
    """float32 stays float32 and is within 2e-3 of float64 (measured below 5e-4)."""
    a = np.array([0.3, 0.9, 0.99])
    r64 = adding_doubling_brf(a, math.inf, 0.0, 1.73, 0.2, 45.0, 0.0)
    r32 = adding_doubling_brf(
        a.astype(np.float32),
        np.float32(math.inf),
        np.float32(0.0),
        np.float32(1.73),
        np.float32(0.2),
        np.float32(45.0),
        np.float32(0.0),
    )
    assert r32.dtype == np.float32
    np.testing.assert_allclose(np.asarray(r32, np.float64), np.asarray(r64), atol=2e-3)


@pytest.mark.slow
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_finite_at_the_edges(dtype):
    """Albedo 0 and 1, thickness 0 and inf, eta 1, m from 1e-4 to 1: finite values and gradients."""
    cases = np.array(
        [
            (0.0, 1.0, 1.5, 0.2),
            (1.0, math.inf, 1.5, 0.2),
            (0.5, 0.0, 1.5, 0.2),
            (0.5, 1.0, 1.0, 0.2),
            (0.9, math.inf, 1.5, 1e-2),
            (0.9, math.inf, 1.5, 1e-3),
            (0.7, math.inf, 1.5, 1e-4),
            (0.9, math.inf, 1.5, 1.0),
            (1.0, 0.0, 1.0, 0.5),
        ],
        dtype=dtype,
    )

    def f(a, tau, eta, m):
        return adding_doubling_brf(a, tau, 0.2, eta, m, 30.0, 10.0)

    values = jax.vmap(f)(*(jnp.asarray(c) for c in cases.T))
    grads = jax.vmap(jax.grad(f, argnums=(0, 1, 2, 3)))(*(jnp.asarray(c) for c in cases.T))
    assert values.dtype == dtype
    assert np.isfinite(np.asarray(values)).all()
    for gr in grads:
        assert np.isfinite(np.asarray(gr)).all()


@pytest.mark.parametrize("m", [1e-4, 1e-3, 3e-3])
def test_gradients_near_the_smooth_limit(m):
    """Gradients in albedo, eta and m of the 45/0 reflectance factor at nearly smooth boundaries are finite and
    agree with central differences (relative 1e-4 of the largest, steps 1e-6 in albedo and eta, 1e-3 m in m).
    Before a double-where in the rough operators' closure ratio, m = 1e-3 gave NaN in eta and m (float64)."""

    def f(a, eta, mm):
        return adding_doubling_brf(a, math.inf, 0.0, eta, mm, 45.0, 0.0)

    x = (0.7, 1.5, m)
    grads = [float(g) for g in jax.grad(f, argnums=(0, 1, 2))(*x)]
    steps = (1e-6, 1e-6, 1e-3 * m)
    for i, (g, h) in enumerate(zip(grads, steps, strict=True)):
        up = list(x)
        down = list(x)
        up[i] += h
        down[i] -= h
        fd = (float(f(*up)) - float(f(*down))) / (2.0 * h)
        assert math.isfinite(g)
        assert abs(g - fd) <= 1e-4 * max(abs(v) for v in grads) + 1e-3 * abs(fd), (i, g, fd)
