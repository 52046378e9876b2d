"""The recovery battery (issue 18 §2, benchmarks/recovery.py): a fast subset of its fits, its own machinery.

The truth is independent of the fitter: benchmarks/recovery_box.py draws the physical parameters from a
documented box and generates the spectra with ``predict_spectrum``; the fit sees only the spectra and their
std. Checked here:

* recovery: noise-free truths of three small shapes fitted with default settings reproduce every spectrum to
  <= 1e-5 relative RMS (the battery's target). A case the search misses is kept, marked
  ``xfail(strict=True)`` with its cause (``XFAIL``), so that it flips when the search is fixed; the slow
  battery test asks the target of 10 truths (20 fits);
* the box sampler: every drawn shape and truth lies inside the documented box (the numbers, the sizes, d_ref
  within the series, every registered law and every geometry kind drawn);
* the classification of a miss: the truth projected into the fit's parametrisation reproduces the generated
  spectra (<= 1e-6 relative RMS: the fit's family holds the truth), a fit perturbed away from it has a higher
  cost and is called a local minimum, and the other causes follow their definitions;
* the chi^2 window probability against SciPy's incomplete gamma function.
"""

from __future__ import annotations

import json

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.special import gammainc

from benchmarks import recovery, recovery_box as box, recovery_metrics as rm
from benchmarks.recovery_report import _gamma_p, chi2_window_probability
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.grains import get_law, law_names

SPOT = Geometry(45.0, 0.0, 180.0, 0.5)
SHAPES = {
    "scattering-45/0-spot": box.Shape(900, "scattering", "45/0 spot", (SPOT,), (5.0, 20.0, 80.0), 20.0, 50.0),
    "power-hemispherical": box.Shape(
        901,
        "power",
        "hemispherical 8 wide",
        (Geometry(8.0, 0.0, 180.0, None, "hemispherical"),),
        (10.0, 25.0, 60.0),
        10.0,
        50.0,
    ),
    "paper-two-angles": box.Shape(
        902, "paper", "multi-angle spot", (SPOT, Geometry(0.0, 45.0, 180.0, 0.5)), (8.0, 30.0), 15.0, 50.0
    ),
}
LOCAL_MINIMUM = "the current search stops in a local minimum (the truth's cost is lower): issue 18 §1"


# name -> the reason it fails with the current fit (xfail, strict): none of the three does (2026-12-17, with the
# global search in the tree); LOCAL_MINIMUM is the reason to give a case that starts failing.
XFAIL: dict[str, str] = {}
# Too slow to compile for the default suite: 1219 s on the shared 2-core machine at load average ~25 (the other
# two: 95 s and 115 s at load 12-25).
SLOW = {"power-hemispherical"}


def _recovery_params():
    for name in SHAPES:
        marks = [pytest.mark.xfail(strict=True, reason=XFAIL[name])] if name in XFAIL else []
        marks += [pytest.mark.slow] if name in SLOW else []
        yield pytest.param(name, marks=marks, id=name)


@pytest.mark.parametrize("name", list(_recovery_params()))
def test_noise_free_truth_recovered(name):
    truth = box.draw_truth(SHAPES[name], 0, 7)
    row = recovery.run_case(box.Case(truth, noisy=False))
    assert row["error"] is None, row["message"]
    assert max(row["rel_rms"]) <= rm.RMS_TARGET, (row["cause"], max(row["rel_rms"]), row["cost"], row["cost_truth"])


# --- the box sampler -------------------------------------------------------------------------------------------


def _inside(name: str, value: float) -> bool:
    lo, hi = box.BOX[name]
    return lo <= value <= hi


def test_shapes_inside_the_box():
    n_laws, n_kinds = len(law_names()), len(box.GEOMETRY_KINDS)
    shapes = box.draw_shapes(2 * n_laws * n_kinds, seed=11, step_nm=50.0)
    assert {s.law for s in shapes} == set(law_names())
    assert {s.geometry_kind for s in shapes} == set(box.GEOMETRY_KINDS)
    for s in shapes:
        d = np.asarray(s.sizes_um)
        assert box.BOX["n_sizes"][0] <= d.size <= box.BOX["n_sizes"][1]
        assert all(_inside("grain_size_um", x) for x in d)
        assert np.all(d[1:] / d[:-1] >= box.MIN_SIZE_RATIO)
        assert d[0] <= s.d_ref_um <= d[-1]
        if get_law(s.law).acts_on == "darkening":
            assert d[-1] / d[0] <= box.DARKENING_MAX_SPAN
        for g in s.geometries:
            assert g.wide or _inside("spot_radius_mm", g.spot_radius_mm or 0.0)
            assert (g.kind == "hemispherical") == (s.geometry_kind == "hemispherical 8 wide")
        assert len(s.geometries) == (3 if s.geometry_kind == "multi-angle spot" else 1)


def _numbers_inside(n: dict, law: str) -> None:
    for name in ("a0_per_mm", "s0_per_mm", "b", "eta", "m_ref", "beta"):
        assert _inside(name, n[name]), (name, n[name])
    if n["sigma_a_shape"] == "edge":
        amp, edge, w, sign = n["edge"]
        assert _inside("amplitude_per_mm", amp) and _inside("edge_nm", edge) and _inside("edge_width_nm", w)
        assert sign in (-1.0, 1.0)
    elif n["sigma_a_shape"] == "band":
        assert 1 <= len(n["bands"]) <= 2
        for amp, c, w in n["bands"]:
            assert _inside("amplitude_per_mm", amp) and _inside("band_centre_nm", c) and _inside("band_width_nm", w)
    else:
        assert n["sigma_a_shape"] == "flat"
    exponent = get_law(law).exponent
    if exponent is not None:
        lo, hi = box.exponent_box(exponent)
        assert lo <= n[exponent] <= hi


def test_truths_inside_the_box():
    shapes = box.draw_shapes(len(law_names()), seed=5, step_nm=50.0)
    rng = np.random.default_rng(0)
    kinds = set()
    for s in shapes:
        for _ in range(300):
            n = box._draw_numbers(s, rng)
            kinds.add(n["sigma_a_shape"])
            _numbers_inside(n, s.law)
    assert kinds == set(box.SIGMA_A_SHAPES)
    truth = box.draw_truth(shapes[0], 0, 5)  # one full draw: accepted spectra in range, measurements synthetic
    _numbers_inside(truth.numbers, shapes[0].law)
    ms = box.measurements(box.Case(truth, noisy=True))
    lo, hi = box.SPECTRUM_RANGE
    clean = np.stack([y for _, _, y in box.spectra(truth)])
    assert clean.min() >= lo and clean.max() <= hi
    assert all(m.sample["synthetic"] and m.provenance is not None for m in ms)
    assert all(m.std is not None and np.allclose(m.std, box.NOISE_REL * y) for m, y in zip(ms, clean, strict=True))


def test_unknown_exponent_gets_a_default_box():
    assert box.exponent_box("k") == box.EXPONENT_BOX["k"]
    assert box.exponent_box("no_such_exponent") == (0.5, 1.5)


# --- the classification of a miss ------------------------------------------------------------------------------


def test_perturbed_fit_is_a_local_minimum():
    shape = SHAPES["scattering-45/0-spot"]
    truth = box.draw_truth(shape, 0, 3)
    ms = box.measurements(box.Case(truth, noisy=False))
    problem = rm.prepared(ms, shape.model_options(), shape.fit_options())
    tq = box.truth_quantities(truth)
    cost_truth, pred = rm.truth_cost(problem, tq)
    truth_rms = float(np.max(rm.relative_rms(pred, problem.y)))
    assert truth_rms <= 1e-6, truth_rms  # the fit's family holds the generated truth
    theta = rm.truth_theta(problem, tq)
    bumped = theta.copy()
    bumped[problem.param.slices["m_ref"]] += 0.5
    r = np.asarray(problem.residuals(jnp.asarray(bumped)))
    cost_bumped = 0.5 * float(r @ r)
    assert cost_bumped > 1e3 * max(cost_truth, 1e-9)
    n = problem.param.size
    common = {"noisy": False, "at_bounds": [], "rank": n, "n_parameters": n, "truth_rms": truth_rms}
    assert rm.classify(failed=False, cost_fit=cost_bumped, cost_truth=cost_truth, **common) == "local minimum"
    assert rm.classify(failed=True, cost_fit=cost_bumped, cost_truth=cost_truth, **common) == "solver failure"
    assert rm.classify(failed=False, cost_fit=cost_truth, cost_truth=cost_truth, **common) == "other"


def test_causes_other_than_a_local_minimum():
    base = {"failed": False, "cost_fit": 10.0, "cost_truth": 12.0, "n_parameters": 9, "truth_rms": 1e-9}
    assert rm.classify(noisy=False, at_bounds=["eta"], rank=9, **base) == "bound"
    assert rm.classify(noisy=False, at_bounds=[], rank=8, **base) == "unidentifiable"
    assert rm.classify(noisy=True, at_bounds=[], rank=9, **base) == "statistical"
    assert rm.classify(noisy=False, at_bounds=[], rank=9, **{**base, "truth_rms": 1e-4}) == "representation"
    assert not rm.missed({"chi2_dof": 1.0}, noisy=True) and rm.missed({"chi2_dof": 1.3}, noisy=True)
    assert rm.missed({"rel_rms": [1e-6, 2e-5]}, noisy=False) and not rm.missed({"rel_rms": [1e-6]}, noisy=False)


def test_chi2_window_probability_matches_scipy():
    for a, x in ((0.5, 3.0), (1.0, 0.5), (27.0, 20.0), (100.0, 130.0), (250.0, 240.0)):
        assert _gamma_p(a, x) == pytest.approx(float(gammainc(a, x)), rel=1e-10, abs=1e-14)
    dof = 52
    expect = float(gammainc(dof / 2, 1.25 * dof / 2) - gammainc(dof / 2, 0.8 * dof / 2))
    assert chi2_window_probability(dof) == pytest.approx(expect, rel=1e-10)


# --- the battery end to end ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def battery(tmp_path_factory):
    out = tmp_path_factory.mktemp("recovery")
    assert recovery.main(["--n", "10", "--truths-per-shape", "5", "--step", "30", "--out", str(out)]) == 0
    return json.loads((out / "recovery.json").read_text()), out


@pytest.mark.slow
def test_battery_records_every_case(battery):
    data, out = battery
    cases = data["cases"]
    assert len(cases) == 20 and (out / "recovery.png").is_file()
    causes = {"solver failure", "local minimum", "bound", "unidentifiable", "representation", "statistical", "other"}
    for c in cases:
        assert c["truth"]["law"] == c["law"] and "time_s" in c
        assert (c["cause"] is not None) == c["miss"]
        if c["miss"]:
            assert c["cause"] in causes or c["cause"].startswith("error"), c["cause"]
        if c["cause"] == "local minimum":
            assert c["cost"] > c["cost_truth"]
        if c["error"] is None and not c["noisy"]:
            assert c["miss"] == (max(c["rel_rms"]) > rm.RMS_TARGET)


@pytest.mark.slow
def test_battery_meets_the_noise_free_target(battery):
    data, _ = battery
    assert data["summary"]["noise_free"]["within_1e-5"] >= 0.99
    assert data["summary"]["noise_free"]["converged_above_1e-3"] == 0
