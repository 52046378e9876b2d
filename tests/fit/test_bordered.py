"""The bordered block elimination of the fit's linear solves (``naraehon_fit.fit.bordered``).

Truth: NumPy's dense least squares (``lstsq``, ``solve``, ``svd``) of the same matrices; for the fit's own
Jacobian, the dense Jacobian of :func:`residuals_and_jacobian` (a second assembly of the same JVPs) and the fit
with ``linear_solver: dense`` (optimistix's QR and SVD)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import pytest

from naraehon_fit import synth
from naraehon_fit.fit import fit_pigment
from naraehon_fit.fit.bordered import (
    BorderedLayout,
    bordered_layout,
    compress,
    make_bordered_solver,
    pieces_of_dense,
)
from naraehon_fit.fit.global_search import profile_solver
from naraehon_fit.fit.jacobian import residuals_and_jacobian, residuals_and_pieces
from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.fit.problem import prepare
from naraehon_fit.fit.solve import gauss_newton_decrease
from naraehon_fit.fit.start import start_theta

N_MEAS, N_WL = 5, 12

# (local block starts, border indices) for n_wl = 12: alpha' per wavelength with 6 scalars after it; both
# blocks per wavelength; alpha' on a 4-coefficient basis (border) before a per-wavelength sigma_s'
LAYOUTS = {
    "alpha grid": ((0,), tuple(range(12, 18))),
    "both grid": ((0, 12), tuple(range(24, 29))),
    "sigma grid after a basis": ((4,), (0, 1, 2, 3, 16, 17, 18)),
}


def _jacobian(layout: BorderedLayout, rng) -> np.ndarray:
    """A random Jacobian with the layout's sparsity (rows (spectrum, wavelength), spectrum-major)."""
    jac = np.zeros((layout.n_meas * layout.n_wl, layout.size))
    rows = np.arange(layout.n_meas * layout.n_wl)
    for start in layout.local:
        jac[rows, start + rows % layout.n_wl] = rng.normal(size=rows.size)
    jac[:, list(layout.border)] = rng.normal(size=(rows.size, len(layout.border)))
    return jac


def _operator(jac, damping=None):
    j = jnp.asarray(jac)
    struct = jax.ShapeDtypeStruct((jac.shape[1],), j.dtype)
    if damping is None:
        return lx.FunctionLinearOperator(lambda x: j @ x, struct)
    return lx.FunctionLinearOperator(lambda x: (j @ x, jnp.sqrt(damping) * x), struct)


@pytest.mark.parametrize("name", LAYOUTS)
def test_solver_equals_dense_least_squares(name):
    """Dogleg's undamped step and Levenberg--Marquardt's damped one, against lstsq and the damped normal
    equations."""
    layout = BorderedLayout(N_MEAS, N_WL, *LAYOUTS[name])
    rng = np.random.default_rng(len(name))
    jac, r = _jacobian(layout, rng), rng.normal(size=N_MEAS * N_WL)
    solver = make_bordered_solver(layout)
    x = lx.linear_solve(_operator(jac), jnp.asarray(r), solver).value
    expect = np.linalg.lstsq(jac, r, rcond=None)[0]
    np.testing.assert_allclose(x, expect, rtol=0, atol=1e-12 * np.abs(expect).max())
    for lam in (1e-6, 0.37, 1e4):
        x = lx.linear_solve(_operator(jac, lam), (jnp.asarray(r), jnp.zeros(layout.size)), solver).value
        expect = np.linalg.solve(jac.T @ jac + lam * np.eye(layout.size), jac.T @ r)
        np.testing.assert_allclose(x, expect, rtol=0, atol=1e-11 * np.abs(expect).max())


def test_solver_rank_deficient_gives_a_least_squares_solution():
    """A wavelength whose local column is zero (alpha' saturated) and two equal border columns: the step
    reaches lstsq's residual norm and solves the normal equations; nothing is NaN."""
    layout = BorderedLayout(N_MEAS, N_WL, *LAYOUTS["both grid"])
    rng = np.random.default_rng(7)
    jac, r = _jacobian(layout, rng), rng.normal(size=N_MEAS * N_WL)
    jac[:, 3] = 0.0
    jac[:, -1] = jac[:, -2]
    x = np.asarray(lx.linear_solve(_operator(jac), jnp.asarray(r), make_bordered_solver(layout)).value)
    best = np.linalg.lstsq(jac, r, rcond=None)[0]
    assert np.all(np.isfinite(x))
    assert np.linalg.norm(jac @ x - r) == pytest.approx(np.linalg.norm(jac @ best - r), rel=1e-10)
    np.testing.assert_allclose(jac.T @ (jac @ x - r), 0.0, atol=1e-9 * np.abs(jac.T @ r).max())


def test_solver_vanishing_step_size_gives_a_zero_step():
    """optimistix damps by finfo.max where its step size is below eps: the step is 0, not NaN."""
    layout = BorderedLayout(N_MEAS, N_WL, *LAYOUTS["alpha grid"])
    rng = np.random.default_rng(2)
    jac, r = _jacobian(layout, rng), rng.normal(size=N_MEAS * N_WL)
    big = float(np.finfo(np.float64).max)
    sol = lx.linear_solve(_operator(jac, big), (jnp.asarray(r), jnp.zeros(layout.size)), make_bordered_solver(layout))
    assert np.all(np.isfinite(sol.value)) and np.abs(sol.value).max() < 1e-100


def test_solver_in_float32():
    """float32: the same step as float64 lstsq to float32's accuracy on a well-conditioned system."""
    layout = BorderedLayout(N_MEAS, N_WL, *LAYOUTS["both grid"])
    rng = np.random.default_rng(5)
    jac, r = _jacobian(layout, rng), rng.normal(size=N_MEAS * N_WL)
    x = lx.linear_solve(
        _operator(jac.astype(np.float32), np.float32(0.1)),
        (jnp.asarray(r, jnp.float32), jnp.zeros(layout.size, jnp.float32)),
        make_bordered_solver(layout),
    ).value
    assert x.dtype == jnp.float32
    expect = np.linalg.solve(jac.T @ jac + 0.1 * np.eye(layout.size), jac.T @ r)
    np.testing.assert_allclose(x, expect, rtol=0, atol=1e-4 * np.abs(expect).max())


@pytest.mark.parametrize("name", LAYOUTS)
def test_compress_keeps_singular_values_and_projections(name):
    """R of the compression: J's singular values, J^T J and J^T r (so the Gauss--Newton decrease) unchanged."""
    layout = BorderedLayout(N_MEAS, N_WL, *LAYOUTS[name])
    rng = np.random.default_rng(11)
    jac, r = _jacobian(layout, rng), rng.normal(size=N_MEAS * N_WL)
    big, c = (np.asarray(a) for a in compress(layout, *pieces_of_dense(layout, jnp.asarray(jac)), jnp.asarray(r)))
    s_j = np.linalg.svd(jac, compute_uv=False)
    np.testing.assert_allclose(np.linalg.svd(big, compute_uv=False), s_j, rtol=0, atol=1e-13 * s_j[0])
    np.testing.assert_allclose(big.T @ big, jac.T @ jac, rtol=0, atol=1e-12 * s_j[0] ** 2)
    np.testing.assert_allclose(big.T @ c, jac.T @ r, rtol=0, atol=1e-12 * np.abs(jac.T @ r).max())
    for limit in (np.inf, 0.3):
        expect = float(gauss_newton_decrease(jnp.asarray(jac), jnp.asarray(r), 1e-10, limit))
        assert float(gauss_newton_decrease(jnp.asarray(big), jnp.asarray(c), 1e-10, limit)) == pytest.approx(
            expect, rel=1e-10
        )


MODEL = ModelOptions(grain_law="scattering", spectral_basis="grid")
FIT = FitOptions(wavelength_nm={"start": 400, "stop": 700, "step": 20})


@pytest.fixture(scope="module")
def grid_problem():
    ms, _ = synth.make_series("gunjo-artificial", noise=True, seed=0)
    return ms[::2], prepare(ms[::2], MODEL, FIT)


def test_layout_of_the_fit(grid_problem):
    """alpha' per wavelength is local; the sigma_s' coefficients and the scalars are the border; a B-spline
    alpha' (with a B-spline sigma_s') leaves nothing local."""
    ms, problem = grid_problem
    layout = bordered_layout(problem)
    assert layout is not None and layout.local == (0,)
    assert layout.size == problem.param.size and layout.n_meas == len(ms)
    assert layout.border == tuple(range(problem.wavelength_nm.size, problem.param.size))
    assert bordered_layout(prepare(ms, ModelOptions(grain_law="scattering", spectral_basis="bspline"), FIT)) is None


def test_pieces_of_the_fit_equal_its_dense_jacobian(grid_problem):
    """The bordered pieces of the model's batched JVP are the entries of the dense Jacobian, and that Jacobian
    is zero outside the layout's sparsity."""
    _, problem = grid_problem
    layout = bordered_layout(problem)
    assert layout is not None
    y, w = jnp.asarray(problem.y), jnp.asarray(problem.weight)
    theta = start_theta(problem, FIT, y)
    r_d, jac = residuals_and_jacobian(problem)(theta, y, w)
    r_p, loc, bord = residuals_and_pieces(problem)(theta, y, w)
    np.testing.assert_allclose(r_p, r_d, rtol=1e-14, atol=0)
    loc_d, bord_d = pieces_of_dense(layout, jac)
    np.testing.assert_allclose(loc, loc_d, rtol=1e-13, atol=0)
    np.testing.assert_allclose(bord, bord_d, rtol=1e-13, atol=0)
    mask = np.zeros(jac.shape, bool)
    rows = np.arange(jac.shape[0])
    mask[rows, rows % layout.n_wl] = True
    mask[:, list(layout.border)] = True
    assert np.all(np.asarray(jac)[~mask] == 0.0)


def test_short_solves_bordered_equal_dense(grid_problem):
    """The global search's short solves: the same end point through either linear algebra."""
    _, problem = grid_problem
    y, w = jnp.asarray(problem.y), jnp.asarray(problem.weight)
    theta = start_theta(problem, FIT, y)
    dense = jax.jit(profile_solver(problem, 8, 2))(theta, y, w)
    bordered = jax.jit(profile_solver(problem, 8, 2, bordered_layout(problem)))(theta, y, w)
    np.testing.assert_allclose(bordered[0], dense[0], rtol=0, atol=1e-7)
    assert float(bordered[1]) == pytest.approx(float(dense[1]), rel=1e-9)


@pytest.mark.slow
def test_fit_bordered_equals_dense(grid_problem):
    """The whole fit (both solvers, the global search) with the bordered and with optimistix's dense linear
    algebra: the same minimum, cost and spectra."""
    ms, _ = grid_problem
    a = fit_pigment(ms, MODEL, FIT)
    b = fit_pigment(ms, MODEL, FIT.model_copy(update={"linear_solver": "dense"}))
    assert a.cost == pytest.approx(b.cost, rel=1e-7)
    np.testing.assert_allclose(a.model_spectra, b.model_spectra, rtol=1e-6, atol=0)
