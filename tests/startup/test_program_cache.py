"""The traced-program cache of the fit (``naraehon_fit.startup.programs``) and the stationarity test of a solver run.

Truth for the cache is the uncached fit, traced afresh in this process: a cached program must give the same
numbers, also for new data of the same structure (the data are arguments of the program, never baked in).
Truth for the predicted Gauss--Newton decrease is NumPy's least-squares solution."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from naraehon_fit import synth
from naraehon_fit.fit import FitFailed, fit_pigment
from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.fit.solve import gauss_newton_decrease as _gauss_newton_decrease
from naraehon_fit.startup import programs as _program_cache
from naraehon_fit.startup.jax_cache import CacheWarning

MODEL = ModelOptions(grain_law="scattering")
FIT = FitOptions(solver="lm", wavelength_nm={"start": 400, "stop": 700, "step": 50})


@pytest.fixture(scope="module")
def series():
    ms, _ = synth.make_series("gunjo-artificial", noise=True, seed=0)
    return ms[::3]


def _same(a, b):
    np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=1e-10)
    assert a.cost == pytest.approx(b.cost, rel=1e-12)
    np.testing.assert_allclose(a.model_spectra, b.model_spectra, rtol=1e-12, atol=0)


def test_cached_program_reproduces_a_fresh_trace(series, tmp_path, monkeypatch):
    _program_cache.clear_memory()
    monkeypatch.setattr(_program_cache, "program_cache_dir", lambda: None)
    fresh = fit_pigment(series, MODEL, FIT)
    assert fresh.solver["program_cache"] == "off"
    monkeypatch.setattr(_program_cache, "program_cache_dir", lambda: tmp_path)
    stored = fit_pigment(series, MODEL, FIT)
    assert stored.solver["program_cache"] == "stored"
    assert len(list(tmp_path.glob("*.jaxexport"))) == 1
    _program_cache.clear_memory()  # as a new process: the program read back from its file
    hit = fit_pigment(series, MODEL, FIT)
    assert hit.solver["program_cache"] == "hit"
    _same(fresh, stored)
    _same(fresh, hit)

    # New data of the same structure: the same program (kept in memory now), and the numbers of a fresh fit of
    # those data.
    other = [dataclasses.replace(m, values=m.values * 0.97) for m in series]
    hit2 = fit_pigment(other, MODEL, FIT)
    assert hit2.solver["program_cache"] == "memory"
    _program_cache.clear_memory()
    monkeypatch.setattr(_program_cache, "program_cache_dir", lambda: None)
    _same(fit_pigment(other, MODEL, FIT), hit2)
    assert abs(hit2.cost - hit.cost) > 1e-6  # the data did change the fit

    # A broken file is not trusted: it is traced again and replaced.
    _program_cache.clear_memory()
    monkeypatch.setattr(_program_cache, "program_cache_dir", lambda: tmp_path)
    (path,) = tmp_path.glob("*.jaxexport")
    path.write_bytes(b"not a program")
    with pytest.warns(CacheWarning, match="damaged"):
        again = fit_pigment(series, MODEL, FIT)
    assert again.solver["program_cache"] == "stored"
    _same(fresh, again)


def test_program_key_covers_options_and_shapes():
    import jax.numpy as jnp

    a = jnp.zeros((3, 4))
    k = _program_cache.program_key(["x", FIT.model_dump_json()], (a,))
    assert k == _program_cache.program_key(["x", FIT.model_dump_json()], (a,))
    assert k != _program_cache.program_key(["x", FIT.model_copy(update={"rtol": 1e-7}).model_dump_json()], (a,))
    assert k != _program_cache.program_key(["x", FIT.model_dump_json()], (jnp.zeros((3, 5)),))
    assert k != _program_cache.program_key(["x", FIT.model_dump_json()], (jnp.zeros((3, 4), jnp.float32),))


@pytest.mark.parametrize("rank", [5, 3])
def test_gauss_newton_decrease_against_lstsq(rank):
    """Unlimited step: the decrease of NumPy's least-squares step (rank-deficient Jacobians included)."""
    rng = np.random.default_rng(rank)
    jac = rng.normal(size=(40, rank)) @ rng.normal(size=(rank, 5))  # rank-deficient when rank < 5
    r = rng.normal(size=40)
    step, *_ = np.linalg.lstsq(jac, -r, rcond=None)
    expect = 0.5 * (r @ r) - 0.5 * np.sum((r + jac @ step) ** 2)
    got = float(_gauss_newton_decrease(jac, r, rcond=1e-10, max_step=np.inf))
    assert got == pytest.approx(expect, rel=1e-10)
    # at a least-squares solution nothing is left to gain
    assert float(_gauss_newton_decrease(jac, r + jac @ step, rcond=1e-10)) < 1e-20


def test_gauss_newton_decrease_limited_step_against_bounded_lsq():
    """Step limited per singular direction: the decrease of SciPy's bounded linear least squares in the
    singular basis (|t_k| <= T), with one nearly undetermined direction whose free step would be huge."""
    from scipy.optimize import lsq_linear

    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(30, 4)))
    v, _ = np.linalg.qr(rng.normal(size=(4, 4)))
    sv = np.array([50.0, 5.0, 0.5, 0.004])
    jac = (q * sv) @ v.T
    r = rng.normal(size=30)
    for limit in (1.0, 0.3):
        a = q * sv  # J in the singular basis: J v_k = s_k q_k
        sol = lsq_linear(a, -r, bounds=(-limit, limit), method="bvls", tol=1e-14)
        expect = 0.5 * (r @ r) - 0.5 * np.sum((r + a @ sol.x) ** 2)
        got = float(_gauss_newton_decrease(jac, r, rcond=1e-10, max_step=limit))
        assert got == pytest.approx(expect, rel=1e-9, abs=1e-14)
        assert got < float(_gauss_newton_decrease(jac, r, rcond=1e-10, max_step=np.inf))


def test_stopped_early_is_not_stationary(series):
    """Two steps from the data-driven start (the global search off: its design points are solved too) are far
    from a minimum: the predicted decrease is large, so the run is a failure, never reported as a result, and the
    message gives the decrease."""
    fit = FitOptions.model_validate({**FIT.model_dump(), "max_steps": 2, "global_search": {"points": 0}})
    with pytest.raises(FitFailed, match="would lower the cost by"):
        fit_pigment(series, MODEL, fit)


def test_stationary_tol_must_be_non_negative():
    with pytest.raises(ValueError, match="stationary_tol"):
        FitOptions(stationary_tol=-1)


def test_prune_keeps_the_most_recently_used(tmp_path):
    import os

    for i in range(5):
        f = tmp_path / f"p{i}.jaxexport"
        f.write_bytes(b"x")
        os.utime(f, ns=(10**18 + i, 10**18 + i))  # p4 the newest
    other = tmp_path / "notes.txt"
    other.write_text("kept")
    _program_cache._prune(tmp_path, keep=2)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt", "p3.jaxexport", "p4.jaxexport"]
