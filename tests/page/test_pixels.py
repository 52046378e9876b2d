"""The page tables and the per-pixel fit against independent truths: the model evaluated directly (not through
the tables), a central finite difference, noise-free recovery, and the calibration of the stated 1σ on noisy
data (the fraction of |error| < 1σ of a normal variable is 0.683)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from naraehon_fit.page.pigments import PagePigment, synthetic_model
from naraehon_fit.page.pixels import fit_pixels
from naraehon_fit.page.tables import build_tables, camera_geometry, hermite

NAMES = ("gunjo-artificial", "gunjo-natural", "rokusho-natural")
WL = np.linspace(420.0, 680.0, 12)
LIGHTS = ((0.0, 35.0), (120.0, 55.0))


@pytest.fixture(scope="module")
def pigments():
    return [PagePigment(n, synthetic_model(n), f"synthetic:{n}", True) for n in NAMES]


@pytest.fixture(scope="module")
def geometries():
    return [camera_geometry(a, e) for a, e in LIGHTS]


@pytest.fixture(scope="module")
def tables(pigments, geometries):
    return build_tables(pigments, geometries, WL, 2.0, 300.0, 64)


def _direct(pigment, geometries, d):
    return np.concatenate([pigment.model.predict(d, g, WL) for g in geometries])


def test_camera_geometry_is_the_light_and_view_it_names():
    g = camera_geometry(30.0, 50.0, 20.0, 100.0)
    assert (g.incidence_deg, g.view_deg, g.azimuth_deg, g.spot_radius_mm) == (40.0, 20.0, 70.0, None)


@pytest.mark.parametrize("d", [2.9, 17.3, 151.0])
def test_hermite_table_matches_the_model_between_nodes(tables, pigments, geometries, d):
    for i, p in enumerate(pigments):
        r = np.asarray(
            hermite(
                *(jnp.asarray(a) for a in (tables.values[i], tables.slopes[i], tables.log_d)), jnp.asarray(np.log(d))
            )
        )
        direct = _direct(p, geometries, d)
        assert np.max(np.abs(r / direct - 1)) < 1e-6  # 64 nodes over a factor 150: Δu = 0.08


def test_slopes_are_the_derivative_in_log_size(tables, pigments, geometries):
    k, h = 20, 1e-5
    d = np.exp(tables.log_d[k])
    fd = (_direct(pigments[1], geometries, d * np.exp(h)) - _direct(pigments[1], geometries, d * np.exp(-h))) / (2 * h)
    assert tables.slopes[1, k] == pytest.approx(fd, rel=1e-6, abs=1e-9)


def _pixels(pigments, geometries, n, noise, seed):
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(pigments), n)
    d = np.exp(rng.uniform(np.log(3.0), np.log(200.0), n))
    s = rng.uniform(0.8, 1.2, n)
    y = np.stack([s[i] * _direct(pigments[idx[i]], geometries, d[i]) for i in range(n)])
    return y * (1 + noise * rng.standard_normal(y.shape)), idx, d, s


def _fit(y, tables, noise=0.0, dtype=np.float64):
    arrays = (tables.values, tables.slopes, tables.log_d)
    return fit_pixels(jnp.asarray(y, dtype), *(jnp.asarray(a, dtype) for a in arrays), jnp.asarray(noise, dtype))


def test_noise_free_pixels_are_recovered(tables, pigments, geometries):
    y, idx, d, s = _pixels(pigments, geometries, 60, 0.0, 0)
    f = _fit(y, tables)
    assert np.array_equal(np.asarray(f.pigment), idx)
    assert np.max(np.abs(np.exp(np.asarray(f.log_d)) / d - 1)) < 1e-5
    assert np.max(np.abs(np.asarray(f.scale) / s - 1)) < 1e-5
    assert np.all(np.asarray(f.runner_up) != idx)
    assert np.all(np.asarray(f.runner_up_cost) > np.asarray(f.cost))


def test_stated_sigma_is_calibrated_on_noisy_pixels(tables, pigments, geometries):
    y, idx, d, _ = _pixels(pigments, geometries, 600, 0.01, 1)
    f = _fit(y, tables)
    assert np.mean(np.asarray(f.pigment) == idx) >= 0.99
    pull = (np.asarray(f.log_d) - np.log(d)) / np.asarray(f.log_d_sigma)
    ok = np.asarray(f.pigment) == idx
    inside = np.mean(np.abs(pull[ok]) < 1)
    # binomial 1σ of the fraction at n = 600 is 0.019; the noise is relative, the fit unweighted: allow 0.08
    assert 0.60 < inside < 0.76


def test_float32_gives_the_same_answer(tables, pigments, geometries):
    y, *_ = _pixels(pigments, geometries, 40, 0.003, 2)
    f64, f32 = _fit(y, tables), _fit(y, tables, dtype=np.float32)
    assert np.asarray(f32.log_d).dtype == np.float32
    assert np.array_equal(np.asarray(f32.pigment), np.asarray(f64.pigment))
    assert np.all(np.isfinite(np.asarray(f32.log_d_sigma)))
    # float32 resolves u to well below its 1σ (~0.01 at 0.3% noise)
    assert np.max(np.abs(np.asarray(f32.log_d) - np.asarray(f64.log_d)) / np.asarray(f64.log_d_sigma)) < 0.1


def test_a_size_beyond_the_range_is_flagged_at_its_edge(tables, pigments, geometries):
    """1.5x beyond the range's end (farther out, a neighbouring pigment may fit better: gunjo-natural at 600 µm)."""
    y = _direct(pigments[0], geometries, 450.0)[None, :]
    f = _fit(y, tables)
    assert bool(np.asarray(f.at_range_edge)[0]) and int(np.asarray(f.pigment)[0]) == 0
    assert np.exp(float(np.asarray(f.log_d)[0])) == pytest.approx(300.0, rel=1e-3)


def test_bands_outside_a_pigments_range_are_refused(pigments, geometries):
    from naraehon_fit.errors import InputError

    with pytest.raises(InputError, match=r"beyond pigment 'gunjo-artificial'.s fitted range 350-1000 nm"):
        build_tables(pigments, geometries, np.array([300.0, 400.0]), 2.0, 300.0, 16)
