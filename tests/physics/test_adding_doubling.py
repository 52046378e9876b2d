"""The adding-doubling solver (issue 15, part 1) against independent truth.

* iadpython (Prahl's adding-doubling, PyPI) for smooth boundaries at normal incidence, at the same delta-M order
  (n Legendre terms, n the number of quadrature points of both solvers), so that the difference measures the
  two discretisations and not the truncation of the phase function;
* Chandrasekhar's H function for the semi-infinite isotropic slab at eta = 1: plane albedo
  A(mu0) = 1 - H(mu0) sqrt(1 - a) (Chandrasekhar 1960, Radiative Transfer, ch. IV; van de Hulst 1980, vol. 1),
  H computed here from its nonlinear integral equation;
* closed forms: a non-scattering slab over a Lambertian substrate, R = r_s e^{-tau} 2 E_3(tau) (normal
  incidence, eta = 1), and energy conservation without absorption;
* central differences for the gradients; float32 against float64.
"""

import itertools
import math
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import special

from naraehon_fit import optics
from naraehon_fit.physics import adding_doubling_reflectance as adr

iad = pytest.importorskip("iadpython")

ALBEDOS = [0.0, 0.3, 0.8, 0.99, 0.999]
THICKNESSES = [0.01, 1.0, 10.0, math.inf]
GS = [-0.5, 0.0, 0.9]
ETAS = [1.0, 1.4, 2.0]
N_QUAD = 16


def _iad_rt(a, b, g, eta, quad_pts):
    sample = iad.Sample(a=a, b=b, g=g, n=eta, quad_pts=quad_pts)
    ur1, ut1, _, _ = sample.rt()
    return float(ur1), float(ut1)


_STALL_SCRIPT = """
import numpy as np
import naraehon_fit
from naraehon_fit.physics import adding_doubling_reflectance as adr
rng = np.random.default_rng(2)
n = 300
a, tau = rng.uniform(0, 0.999, n), np.where(rng.uniform(size=n) < 0.2, np.inf, 10 ** rng.uniform(-2, 2, n))
g, eta = rng.uniform(-0.5, 0.9, n), rng.uniform(1, 2, n)
out = adr(a, tau, g, eta, n_quad=16)
np.save({path!r}, np.stack([a, tau, g, eta, np.asarray(out.r_total), np.asarray(out.t_total)]))
"""


def test_large_batches_do_not_stall(tmp_path):
    """A batch of 300 slabs in one call returns (in a child process with a time limit, so that a deadlock fails the
    test instead of hanging the suite), and agrees with the same slabs solved a few at a time to 1e-12.

    Before the solver chunked its batch (.core.BATCH_CHUNK), one vmapped batch of 112 slabs or more deadlocked
    XLA's CPU runtime on the first call, every thread idle (jaxlib 0.10.2); 300 random slabs did so every time."""
    import subprocess
    import sys

    path = tmp_path / "batch.npy"
    script = _STALL_SCRIPT.format(path=str(path))
    proc = subprocess.run([sys.executable, "-c", script], check=False, capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stderr[-2000:]
    a, tau, g, eta, r_big, t_big = np.load(path)
    pick = np.arange(0, a.size, 23)
    small = adr(a[pick], tau[pick], g[pick], eta[pick], n_quad=16)
    np.testing.assert_allclose(r_big[pick], np.asarray(small.r_total), rtol=0, atol=1e-12)
    np.testing.assert_allclose(t_big[pick], np.asarray(small.t_total), rtol=0, atol=1e-12)


def test_public_names():
    assert optics.adding_doubling_reflectance is adr
    assert "adding_doubling_reflectance" in optics.__all__


def test_against_iadpython_grid():
    """|R - UR1| and |T - UT1| <= 1e-4 over the grid of the issue (180 slabs, normal incidence)."""
    grid = list(itertools.product(ALBEDOS, THICKNESSES, GS, ETAS))
    a, b, g, eta = (np.array(col) for col in zip(*grid, strict=True))
    t0 = time.perf_counter()
    ours = adr(a, b, g, eta, n_quad=N_QUAD)  # one call of 180 slabs (chunked inside: .core.BATCH_CHUNK)
    r_total, t_total = np.asarray(ours.r_total), np.asarray(ours.t_total)
    ours_time = time.perf_counter() - t0
    ref = np.array([_iad_rt(*case, N_QUAD) for case in grid])
    err_r = np.abs(r_total - ref[:, 0])
    err_t = np.abs(t_total - ref[:, 1])
    worst = int(np.argmax(np.maximum(err_r, err_t)))
    msg = f"max |dR| {err_r.max():.2e}, max |dT| {err_t.max():.2e}, worst at {grid[worst]} ({ours_time:.1f} s)"
    assert err_r.max() <= 1e-4 and err_t.max() <= 1e-4, msg


@pytest.mark.slow
def test_against_iadpython_32_points():
    """The same at 32 points, eta > 1 (iadpython's 32-point Radau rule on [0, 1], used at eta = 1, is off by up to
    1.4e-3 at a = 0.999: its 16-point result, ours and the H function agree)."""
    grid = list(itertools.product(ALBEDOS, THICKNESSES, GS, [1.4, 2.0]))
    a, b, g, eta = (np.array(col) for col in zip(*grid, strict=True))
    ours = adr(a, b, g, eta, n_quad=32)
    ref = np.array([_iad_rt(*case, 32) for case in grid])
    assert np.abs(np.asarray(ours.r_total) - ref[:, 0]).max() <= 1e-4
    assert np.abs(np.asarray(ours.t_total) - ref[:, 1]).max() <= 1e-4


# --- Chandrasekhar's H function ------------------------------------------------------------------------------


def h_function(a, mu, n=400, iterations=2000):
    """H(mu) for isotropic scattering of albedo a < 1, from 1/H(mu) = sqrt(1 - a) + (a/2) int_0^1 mu' H(mu') /
    (mu + mu') dmu' (Chandrasekhar 1960, eq. IV.(8)'s alternative form), iterated on n Gauss points."""
    x, w = np.polynomial.legendre.leggauss(n)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    root = math.sqrt(1.0 - a)
    h = np.ones_like(x)
    for _ in range(iterations):
        new = 1.0 / (root + 0.5 * a * (w * x * h / (x[:, None] + x[None, :])).sum(axis=1))
        if np.abs(new - h).max() < 1e-15:
            break
        h = new
    mu = np.atleast_1d(np.asarray(mu, float))
    out = 1.0 / (root + 0.5 * a * (w * x * h / (mu[:, None] + x[None, :])).sum(axis=1))
    # Check: the zeroth moment is (2/a)(1 - sqrt(1 - a)) (Chandrasekhar 1960, eq. V.(11)).
    assert abs((w * h).sum() - 2.0 / a * (1.0 - root)) < 1e-10
    return out


@pytest.mark.parametrize("a", [0.5, 0.9, 0.99, 0.999])
@pytest.mark.parametrize("mu0", [1.0, 0.5, 0.2])
def test_semi_infinite_isotropic_h_function(a, mu0):
    expected = 1.0 - h_function(a, mu0)[0] * math.sqrt(1.0 - a)
    got = float(adr(a, math.inf, 0.0, 1.0, mu_i=mu0).r_total)
    assert abs(got - expected) <= 1e-7, (got, expected)


# --- closed forms -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("g", [-0.5, 0.0, 0.9])
@pytest.mark.parametrize("eta", [1.0, 1.5])
def test_energy_conservation(g, eta):
    """No absorption: R + T = 1 for collimated and for diffuse light, and R = 1 over a white substrate."""
    tau = np.array([0.01, 0.3, 1.0, 10.0, 100.0])
    out = adr(1.0, tau, g, eta, mu_i=np.array([[1.0], [0.4]]))
    np.testing.assert_allclose(out.r_total + out.t_total, 1.0, atol=1e-10)
    np.testing.assert_allclose(out.r_diffuse + out.t_diffuse, 1.0, atol=1e-10)
    white = adr(1.0, tau, g, eta, substrate_reflectance=1.0)
    np.testing.assert_allclose(white.r_total, 1.0, atol=1e-9)
    np.testing.assert_allclose(white.t_total, 0.0, atol=1e-9)


@pytest.mark.parametrize("tau", [0.0, 0.1, 1.0, 3.0])
def test_non_scattering_slab_over_substrate(tau):
    """a = 0, eta = 1, normal incidence: R = r_s e^{-tau} 2 E_3(tau), T (absorbed by the substrate) = (1 - r_s)
    e^{-tau}, and without a substrate T = e^{-tau}."""
    r_s = 0.6
    out = adr(0.0, tau, 0.0, 1.0, substrate_reflectance=r_s)
    assert float(out.r_total) == pytest.approx(r_s * math.exp(-tau) * 2.0 * special.expn(3, tau), abs=2e-5)
    assert float(out.t_total) == pytest.approx((1.0 - r_s) * math.exp(-tau), abs=1e-8)
    assert float(adr(0.0, tau).t_total) == pytest.approx(math.exp(-tau), abs=1e-8)


def test_specular_only():
    """tau = 0: two smooth surfaces, R = F + (1 - F)^2 F / (1 - F^2) = 2F / (1 + F) at normal incidence."""
    eta = 1.5
    f = ((eta - 1.0) / (eta + 1.0)) ** 2
    out = adr(0.3, 0.0, 0.0, eta)
    assert float(out.r_total) == pytest.approx(2.0 * f / (1.0 + f), abs=1e-10)
    assert float(out.t_total) == pytest.approx((1.0 - f) / (1.0 + f), abs=1e-10)


def test_broadcasting():
    out = adr(np.array([0.2, 0.5, 0.9]), np.array([[1.0], [math.inf]]), 0.3, 1.4)
    assert out.r_total.shape == out.t_total.shape == out.r_diffuse.shape == (2, 3)
    one = adr(0.5, math.inf, 0.3, 1.4)
    assert float(out.r_total[1, 1]) == pytest.approx(float(one.r_total), abs=1e-12)


# --- errors -------------------------------------------------------------------------------------------------


def test_rough_boundary_domain():
    """m (the Beckmann roughness) must be > 0 and finite (m=None is the smooth boundary)."""
    for bad in (0.0, -0.1, math.inf):
        with pytest.raises(ValueError, match="m="):
            adr(0.5, 1.0, m=bad)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"albedo": 1.2}, "albedo"),
        ({"optical_thickness": -1.0}, "optical_thickness"),
        ({"g": 1.0}, "g"),
        ({"eta": 0.9}, "eta"),
        ({"mu_i": 0.0}, "mu_i"),
        ({"substrate_reflectance": 1.5}, "substrate_reflectance"),
        ({"n_quad": 7}, "n_quad"),
    ],
)
def test_domain_errors(kwargs, name):
    args = {"albedo": 0.5, "optical_thickness": 1.0} | kwargs
    with pytest.raises(ValueError, match=name):
        adr(**args)


# --- float32, gradients -------------------------------------------------------------------------------------

EDGES = list(itertools.product([0.0, 1.0], [0.0, math.inf], [1.0, 1.5]))


def _total(a, b, g, eta, mu, rs):
    out = adr(a, b, g, eta, mu_i=mu, substrate_reflectance=rs)
    return out.r_total + 0.5 * out.t_total + 0.25 * out.r_diffuse


_GRAD = jax.jit(jax.vmap(jax.grad(_total, argnums=(0, 1, 2, 3, 4, 5))))


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_finite_at_the_edges(dtype):
    """Albedo 0 and 1, thickness 0 and inf, eta 1 and 1.5: finite values and gradients, in the input dtype."""
    a, b, eta = (np.array(col, dtype=dtype) for col in zip(*EDGES, strict=True))
    g = np.full_like(a, 0.3)
    mu = np.full_like(a, 0.8)
    rs = np.full_like(a, 0.2)
    out = adr(a, b, g, eta, mu_i=mu, substrate_reflectance=rs)
    for x in out:
        assert x.dtype == dtype
        assert np.isfinite(np.asarray(x)).all()
    for x in _GRAD(a, b, g, eta, mu, rs):
        assert x.dtype == dtype
        assert np.isfinite(np.asarray(x)).all()


def test_float32_close_to_float64():
    """float32 within 2e-5 of float64 (measured: 6e-6), and within 1e-2 (measured: 5e-3) for the semi-infinite
    slab without absorption, where rounding acts as an absorption that the conservative medium amplifies (see the
    docstring of adding_doubling_reflectance)."""
    a = np.array([0.0, 0.5, 0.9, 0.99, 0.999, 1.0])[:, None]
    b = np.array([0.01, 1.0, 10.0, math.inf])[None, :]
    for g, eta in [(0.0, 1.0), (0.9, 1.5)]:
        r64 = adr(a, b, g, eta)
        r32 = adr(a.astype(np.float32), b.astype(np.float32), np.float32(g), np.float32(eta))
        assert r32.r_total.dtype == np.float32
        err = np.abs(np.asarray(r32.r_total, np.float64) - np.asarray(r64.r_total))
        assert err[-1, -1] <= 1e-2
        err[-1, -1] = 0.0
        assert err.max() <= 2e-5
        np.testing.assert_allclose(r32.t_total, r64.t_total, atol=2e-5)


@pytest.mark.parametrize(
    "point",
    [(0.5, 1.0, 0.3, 1.4, 0.8, 0.0), (0.9, 5.0, -0.4, 1.7, 0.6, 0.3), (0.99, math.inf, 0.8, 1.2, 1.0, 0.0)],
)
def test_gradients_match_central_differences(point):
    grads = _GRAD(*(jnp.array([x]) for x in point))
    f = jax.jit(_total)
    for i, gi in enumerate(grads):
        if not math.isfinite(point[i]):
            assert float(gi[0]) == 0.0
            continue
        h = 1e-5
        up, down = list(point), list(point)
        up[i] += h
        down[i] -= h
        fd = (float(f(*up)) - float(f(*down))) / (2 * h)
        assert float(gi[0]) == pytest.approx(fd, rel=1e-4, abs=1e-7), (i, float(gi[0]), fd)
