"""The adding-doubling level's Chebyshev interpolant (what a fit evaluates) and the shipped dipole-vs-AD table
(what an export of a dipole fit quotes), each against the adding-doubling solver itself (independent truth:
:func:`~naraehon_fit.physics.transport.adding_doubling.adding_doubling_level` runs the solver)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from naraehon_fit.physics.dipole import total_from_albedo
from naraehon_fit.physics.transport.difference import dipole_vs_path_tracer, table_axes
from naraehon_fit.physics.transport.level_table import tabulated_level
from naraehon_fit.physics.transport.solver_level import exact_level

CHUNK = 30  # one shape for every solver call (one compilation)


def _exact(a: np.ndarray, e: np.ndarray, mu: float) -> np.ndarray:
    out = [
        np.asarray(exact_level(jnp.asarray(a[i : i + CHUNK]), jnp.asarray(e[i : i + CHUNK]), mu))
        for i in range(0, a.size, CHUNK)
    ]
    return np.concatenate(out)


def test_interpolant_against_the_solver():
    """Random points over alpha' in [0, 1) (a third of them within 1e-6..1e-1 of 1) and eta in [1, 3], at
    45 deg incidence: within 1e-4 relative everywhere and 3e-5 for eta >= 1.05 (the Fresnel averages are not
    analytic at eta = 1, which slows the series there)."""
    rng = np.random.default_rng(1)
    a = np.concatenate([rng.uniform(0.0, 1.0, 60), 1.0 - 10.0 ** rng.uniform(-6.0, -1.0, 30)])
    e = rng.uniform(1.0, 3.0, a.size)
    mu = math.cos(math.radians(45.0))
    ref = _exact(a, e, mu)
    got = np.asarray(tabulated_level(a, e, mu))
    rel = np.abs(got / ref - 1.0)
    assert rel.max() < 1e-4, (rel.max(), a[rel.argmax()], e[rel.argmax()])
    assert rel[e >= 1.05].max() < 3e-5


def test_interpolant_gradients_finite_and_right():
    """d level / d alpha' of the interpolant against a central difference of the solver (1e-3 relative) at an
    interior point, and finite at alpha' = 0 and 1 and eta = 1 and 3."""
    mu = 1.0
    f = jax.grad(lambda a, e: tabulated_level(a, e, mu), argnums=(0, 1))
    a0, e0, h = 0.8, 1.6, 1e-5
    fd = (
        _exact(np.full(CHUNK, a0 + h), np.full(CHUNK, e0), mu)[0]
        - _exact(np.full(CHUNK, a0 - h), np.full(CHUNK, e0), mu)[0]
    ) / (2 * h)
    ga, _ = f(jnp.asarray(a0), jnp.asarray(e0))
    assert abs(float(ga) / fd - 1.0) < 1e-3
    for a in (0.0, 1.0):
        for e in (1.0, 3.0):
            assert all(np.isfinite(float(x)) for x in f(jnp.asarray(a), jnp.asarray(e)))


def test_shipped_difference_table_against_the_solver():
    """The shipped q = R_AD / R_d - 1 (tools/build_transport_table.py) at its nodes (to its 6 decimals plus the
    interpolant's 1e-4) and between them (trilinear: within 0.02 absolute at these points), against the solver and
    the dipole's closed-form total."""
    axes = table_axes()
    rng = np.random.default_rng(2)
    idx_a = rng.integers(0, axes["albedo"].size, CHUNK)
    idx_e = rng.integers(0, axes["eta"].size, CHUNK)
    theta = 45.0
    a, e = axes["albedo"][idx_a], axes["eta"][idx_e]
    mu = math.cos(math.radians(theta))
    truth = _exact(a, e, mu) / np.asarray(total_from_albedo(a, e)) - 1.0
    assert np.all(np.abs(dipole_vs_path_tracer(a, e, theta) - truth) <= 2e-6 + 1e-4 * np.abs(truth + 1.0))
    a = rng.uniform(0.3, 0.98, CHUNK)
    e = rng.uniform(1.3, 2.5, CHUNK)
    truth = _exact(a, e, mu) / np.asarray(total_from_albedo(a, e)) - 1.0
    np.testing.assert_allclose(dipole_vs_path_tracer(a, e, theta), truth, atol=0.02)
    # the sign that the export reports: a path tracer renders a dark dipole medium darker, a bright one brighter
    assert dipole_vs_path_tracer(0.5, 1.73, 45.0) < -0.3 and dipole_vs_path_tracer(0.995, 1.73, 45.0) > 0.0
