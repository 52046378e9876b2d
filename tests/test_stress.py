"""A reduced version of the stress test (benchmarks/stress.py, `make stress`; issue 7 section 3).

1. The sweep: every public optics function and reflectance_factor (three of the stress geometries) with its
   gradient with respect to every continuous input, at random points of the domain of issue 2 section 5 with the
   edges mixed in, in float32 and float64: no value and no gradient may be NaN or Inf, and float32 inputs must
   give float32 outputs. A failure names the function, the dtype, which derivative and the points.
2. The adversarial fits: each must end with a clear status (a converged result with finite parameters, a
   FitFailed with the solver's status, or an InputError) and never report NaN parameters as a success; the input
   problems that prepare() can see must be InputErrors.
"""

import functools

import numpy as np
import pytest

import naraehon_fit  # noqa: F401  (float64)
from benchmarks import stress

N_POINTS = 96  # per case and dtype
CASES = {c.name: c for c in stress.optics_cases()}
GEOMS = {c.name: c for c in stress.reflectance_cases()}
REFLECTANCE = [
    n
    for n in GEOMS
    if any(
        k in n for k in ("89.9/0/180", "hemis 89.999999", "bidir 0/0/180 deg, spot wide", "(rho_dt table) bidir 45/0")
    )
]


def _assert_finite(result):
    bad = {d: {k: v for k, v in c.items() if v} for d, c in result.nonfinite.items()}
    bad = {d: c for d, c in bad.items() if c}
    assert not bad, f"{result.name}: non-finite outputs {bad} (counts per output) at, e.g., " + "; ".join(
        f"[{d}] {p}" for d, ps in result.bad_points.items() for p in ps
    )
    assert result.dtype_ok, f"{result.name}: float32 inputs did not give float32 outputs"


@pytest.mark.parametrize("name", list(CASES))
def test_sweep_optics_is_finite(name):
    _assert_finite(stress.run_case(CASES[name], N_POINTS, seed=1))


@pytest.mark.parametrize("name", REFLECTANCE)
def test_sweep_reflectance_factor_is_finite(name):
    _assert_finite(stress.run_case(GEOMS[name], 32, seed=1))


def test_sweep_covers_the_domain_edges():
    """The sampler really hits the exact edges of the domain (0 and 90 deg, eta = 1 and 4, sigma_a = 0, r = 0,
    infinite radius...), so that the sweep above tests them."""
    rng = np.random.default_rng(0)
    for kind, must in [
        ("theta_deg", (0.0, 90.0)),
        ("eta", (1.0, 4.0)),
        ("sigma_a", (0.0, 1e6)),
        ("sigma_s", (1e-9, 1e6)),
        ("r", (0.0, 1e6)),
        ("radius", (1e-6, np.inf)),
        ("m", (1e-4, 10.0)),
        ("cos", (0.0, 1.0)),
        ("cos_table", (stress.COS_75, 1.0)),
        ("eta_table", (1.0, 3.0)),
        ("m_table", (1e-6, 1e4)),
    ]:
        x = stress.sample(kind, N_POINTS, rng)
        for v in must:
            assert np.any(x == v), (kind, v)
    d = stress.direction(np.array([0.0, 90.0]), np.array([0.0, 0.0]))
    assert d[0].tolist() == [0.0, 0.0, 1.0] and d[1].tolist() == [1.0, 0.0, 0.0]


@functools.cache
def _adversarial():
    return {c[0]: c for c in stress.adversarial_cases()}


MUST_BE_INPUT_ERROR = {"single wavelength (default basis)", "one grain only, law 'scattering'", "NaN in the data"}


@pytest.mark.slow
@pytest.mark.parametrize("name", stress.ADVERSARIAL_NAMES)
def test_adversarial_fit_ends_with_a_clear_status(name):
    out = stress.run_fit_case(*_adversarial()[name])
    assert out.clear, f"{name}: {out.outcome}: {out.detail}"
    if name in MUST_BE_INPUT_ERROR:
        assert out.outcome == "InputError", f"{name}: expected an InputError, got {out.outcome}: {out.detail}"
    assert out.outcome in ("converged", "FitFailed", "InputError"), out.outcome


def test_check_result_rejects_nan_parameters():
    """The success check itself: a converged result with a NaN parameter, or a NaN 1 sigma on a quantity flagged
    determined, is not a clear success."""
    import dataclasses

    from naraehon_fit.fit import Quantity

    @dataclasses.dataclass
    class Fake:
        converged: bool = True
        cost: float = 1.0
        model_spectra: np.ndarray = dataclasses.field(default_factory=lambda: np.ones(3))
        theta: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
        quantities: dict = dataclasses.field(default_factory=dict)

    good = Quantity("eta", np.asarray(1.5), np.asarray(0.1), np.asarray(True), "1")
    undetermined = Quantity("sigma_a", np.ones(3), np.full(3, np.nan), np.zeros(3, bool), "mm^-1")
    assert stress.check_result(Fake(quantities={"eta": good, "sigma_a": undetermined}))[0]
    nan_value = Quantity("eta", np.asarray(np.nan), np.asarray(0.1), np.asarray(True), "1")
    assert not stress.check_result(Fake(quantities={"eta": nan_value}))[0]
    nan_sigma = Quantity("eta", np.asarray(1.5), np.asarray(np.nan), np.asarray(True), "1")
    assert not stress.check_result(Fake(quantities={"eta": nan_sigma}))[0]
    assert not stress.check_result(Fake(cost=float("nan"), quantities={"eta": good}))[0]
