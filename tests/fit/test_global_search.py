"""The global search of the fit and its honesty rule (issue 18, section 1).

Independent truths: the Halton sequence's definition (radical inverses), the package's own generator
(:func:`naraehon_fit.physics.pigment.predict_spectrum` at stated parameters; the fitter sees only the spectra), and
constructed solver outcomes for the rule that a fit is converged only if no point it tried has a lower cost.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from benchmarks.global_fit import CASES
from naraehon_fit.errors import FitFailed, FitWarning
from naraehon_fit.fit import fit_pigment, prepare
from naraehon_fit.fit.global_search import DESIGN_BOX, LENGTH_SCALE, design_box, halton
from naraehon_fit.fit.options import Bounds, FitOptions, GlobalSearch, ModelOptions
from naraehon_fit.fit.pipeline import bound_warnings, lower_cost_elsewhere, raise_unless_lowest, run_reports
from naraehon_fit.fit.result import Quantity
from naraehon_fit.fit.solve import SolveOutput
from naraehon_fit.fit.transforms import bounded, log_bounded
from naraehon_fit.spectra.measurement import Measurement

ISSUE = CASES["issue"]


def _flat_series() -> list[Measurement]:
    """A series whose values do not matter (for what depends on the options and the sizes only)."""
    wl = np.arange(400.0, 701.0, 10.0)
    return [Measurement(wl, np.full(wl.shape, 0.3), ISSUE.geometry, grain_size_um=d) for d in ISSUE.sizes_um]


def test_halton_is_the_radical_inverse_sequence():
    """Halton points are the radical inverses of 1, 2, 3, ... in bases 2, 3, 5 (by definition)."""
    pts = halton(5, 3)
    np.testing.assert_allclose(pts[:, 0], [1 / 2, 1 / 4, 3 / 4, 1 / 8, 5 / 8], rtol=0, atol=1e-15)
    np.testing.assert_allclose(pts[:, 1], [1 / 3, 2 / 3, 1 / 9, 4 / 9, 7 / 9], rtol=0, atol=1e-15)
    np.testing.assert_allclose(pts[:, 2], [1 / 5, 2 / 5, 3 / 5, 4 / 5, 1 / 25], rtol=0, atol=1e-15)
    # space filling: 64 points in 4-D put points in every half of every axis, none twice
    p = halton(64, 4)
    assert len({tuple(r) for r in p.round(12)}) == 64
    assert np.all((p > 0) & (p < 1))


def test_design_box_maps_into_the_plausible_box_and_the_bounds():
    """The design's corners, mapped through the fit's reparametrisations, lie in DESIGN_BOX and inside the
    fit's bounds (kept 1 % of the interval inside), for a law with an exponent and the Cauchy eta model."""
    ms = _flat_series()
    model = ModelOptions(grain_law="scattering", eta_model="cauchy", m_ref_bounds=Bounds(lo=0.05, hi=2.0))
    prob = prepare(ms, model, FitOptions())
    names, lo, hi = design_box(prob)
    # the series has a finite spot: the length scale (a factor on the start's sigma_s', its log) is searched too
    assert names == ["eta_A", "eta_B", "m_ref", "beta", "gamma", LENGTH_SCALE]
    assert (lo[-1], hi[-1]) == pytest.approx((math.log(1.0 / 30.0), math.log(30.0)), rel=1e-12)
    for name, a, b in zip(names[:-1], lo, hi, strict=False):
        if name == "m_ref":
            va, vb = (float(log_bounded(u, 0.05, 2.0)) for u in (a, b))
            assert va == pytest.approx(0.05 * math.exp(0.01 * math.log(40.0)), rel=1e-9)  # 0.03 raised inside
        else:
            blo, bhi = {"eta_A": (1.0, 3.0), "eta_B": (0.0, 0.1), "beta": (-3.0, 3.0), "gamma": (-3.0, 3.0)}[name]
            va, vb = (float(bounded(u, blo, bhi)) for u in (a, b))
            margin = 0.01 * (bhi - blo)
            assert blo + margin - 1e-12 <= va < vb <= bhi - margin + 1e-12
            assert DESIGN_BOX[name][0] - 1e-9 <= va and vb <= DESIGN_BOX[name][1] + 1e-9


# --- the honesty rule, on constructed solver outcomes --------------------------------------------------------


def _outcome(costs, codes, stationary, profile_costs, problem):
    n = len(costs)
    p = problem.param.size
    z = np.zeros((n, p))
    return SolveOutput(
        theta0=np.zeros(p),
        thetas=z,
        codes=np.asarray(codes),
        steps=np.full(n, 10),
        costs=np.asarray(costs, dtype=float),
        best=int(np.argmin(np.where(np.asarray(codes) == 0, costs, np.inf))),
        r=np.zeros(problem.n_data),
        jac_factor=np.zeros((problem.n_data, p)),
        jac_released=np.zeros((problem.n_data, p)),
        r_released=np.zeros(problem.n_data),
        jq_released=np.zeros((0, p)),
        decrease=np.zeros(n),
        stationary=np.asarray(stationary),
        succeeded=np.asarray(codes) == 0,
        q=np.zeros(0),
        jq=np.zeros((0, p)),
        pred=problem.y,
        profile_costs=np.asarray(profile_costs, dtype=float),
        program_cache="off",
    )


@pytest.fixture(scope="module")
def unweighted_problem():
    ms = _flat_series()
    fit = FitOptions(weighting="none")
    return prepare(ms, ModelOptions(grain_law="scattering"), fit), fit


def test_lower_cost_elsewhere_finds_the_lowest_other_point():
    assert lower_cost_elsewhere(1.0, np.array([1.0, 0.5, np.nan]), np.array([2.0]), 1e-3) == ("run", 1, 0.5)
    assert lower_cost_elsewhere(1.0, np.array([1.0, np.inf]), np.array([3.0, 0.2]), 1e-3) == ("design point", 1, 0.2)
    assert lower_cost_elsewhere(1.0, np.array([1.0, 0.9995]), np.array([1.2]), 1e-3) is None  # within tol


def test_a_non_converged_run_with_a_lower_cost_is_not_reported_converged(unweighted_problem):
    """Run 0 converged at cost 1.0; run 1 (from another start) failed at max_steps at cost 0.4: the best
    converged run is not the lowest point tried, so the fit must not say converged."""
    problem, fit = unweighted_problem
    out = _outcome([1.0, 0.4, 1.2, 0.9], [0, 1, 0, 0], [False] * 4, [], problem)
    runs = run_reports(out, fit, 2, ("data-driven", "given 0"))
    assert runs[out.best].converged and runs[out.best].cost == 0.9
    with pytest.raises(FitFailed, match="not the lowest cost found") as e:
        raise_unless_lowest(out, runs, problem, fit)
    assert e.value.status == "not_lowest"
    assert "LevenbergMarquardt from start 1" in str(e.value)


def test_a_design_point_with_a_lower_cost_is_not_reported_converged(unweighted_problem):
    problem, fit = unweighted_problem
    out = _outcome([1.0, 1.1], [0, 0], [False, False], [3.0, 0.5, 2.0], problem)
    runs = run_reports(out, fit, 1)
    with pytest.raises(FitFailed, match="design point 1 reached 0.5"):
        raise_unless_lowest(out, runs, problem, fit)
    # the same with every design point above the best run: converged
    out = _outcome([1.0, 1.1], [0, 0], [False, False], [3.0, 1.0, 2.0], problem)
    raise_unless_lowest(out, run_reports(out, fit, 1), problem, fit)


# --- the bound warning ---------------------------------------------------------------------------------------


def _q(name, value, at_bound):
    v = np.asarray(value, dtype=float)
    return Quantity(name, v, np.full(v.shape, np.nan), np.zeros(v.shape, bool), "1", False, np.asarray(at_bound))


def test_bound_warnings_name_the_bound_unless_it_is_a_physical_limit(unweighted_problem):
    problem, _ = unweighted_problem
    quantities = {
        "eta": _q("eta", 1.0001, -1),  # eta -> 1 is a physical limit (no index contrast): no warning
        "m_ref": _q("m_ref", 1.49, 1),
        "beta": _q("beta", 0.1, 0),
        "sigma_s_prime": _q("sigma_s_prime", [10.0, 9.9e4, 9.95e4], [0, 1, 1]),
        "sigma_a": _q("sigma_a", [1.0, 1.0, 1.0], [0, 1, 1]),  # follows sigma_s': not a line of its own
    }
    lines = bound_warnings(problem, quantities)
    assert len(lines) == 2, lines
    assert lines[0].startswith("m_ref ended at its upper bound 1.5 (model.m_ref_bounds)")
    assert lines[1].startswith("sigma_s_prime ended at its upper bound 100000 at 2/3 wavelengths")
    # the same eta at a lower bound set by hand above 1 is a warning
    model = ModelOptions(grain_law="scattering", eta_bounds=Bounds(lo=1.3, hi=3.0))
    prob2 = prepare(_flat_series(), model, FitOptions())
    assert any(line.startswith("eta ended at its lower bound 1.3") for line in bound_warnings(prob2, quantities))


# --- recovery of the issue's case ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def issue_fit():
    """The issue's case, default settings, plus one deliberately bad given start (every scalar at an extreme of
    its odds, the spectral blocks at 0)."""
    ms = ISSUE.measurements()
    prob = prepare(ms, ISSUE.model(), FitOptions())
    bad = np.zeros(prob.param.size)
    for name, u in (("eta", 5.0), ("m_ref", -5.0), ("beta", -5.0), ("gamma", 5.0)):
        bad[prob.param.slices[name]] = u
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return fit_pigment(ms, ISSUE.model(), FitOptions(), starts=bad[None])


@pytest.mark.slow
def test_issue_case_reproduced_and_truth_recovered(issue_fit):
    """Every spectrum to <= 1e-5 relative RMS; the scalars to 1e-5 relative (eta, m_ref, gamma) and 1e-5
    absolute (beta). Without the search the same fit stops at a local minimum 4 % RMS away (BENCHMARKS.md)."""
    r = issue_fit
    assert r.converged and r.report.status == "successful"
    rel = r.model_spectra / r.problem.y - 1.0
    assert np.sqrt(np.mean(rel**2, axis=1)).max() <= 1e-5
    for name in ("eta", "m_ref", "gamma"):
        assert float(r.quantities[name].value) == pytest.approx(ISSUE.scalars[name], rel=1e-5)
    assert float(r.quantities["beta"].value) == pytest.approx(ISSUE.scalars["beta"], abs=1e-5)
    assert r.report.best_run.origin.startswith("design point")
    assert not r.warnings


@pytest.mark.slow
def test_a_bad_start_is_run_and_does_not_win(issue_fit):
    """The bad given start is one of the runs (start 1, after the data-driven one) and ends far above the best."""
    runs = [run for run in issue_fit.report.runs if run.origin == "given 0"]
    assert len(runs) == 2  # LM and Dogleg
    assert all(run.cost > 1e3 * issue_fit.cost + 1e-12 for run in runs)
    assert issue_fit.solver["global_search"]["points"] == 64


def test_global_search_options_are_checked():
    with pytest.raises(ValueError, match="keep"):
        GlobalSearch(points=2, keep=3)
    with pytest.raises(ValueError, match="profile_steps"):
        GlobalSearch(steps=5, profile_steps=6)
    assert GlobalSearch(points=0, keep=3).points == 0  # off: keep is not checked


def test_fit_warning_is_a_package_warning():
    assert issubclass(FitWarning, UserWarning)
    with pytest.warns(FitWarning):
        warnings.warn("x", FitWarning, stacklevel=1)
