"""The fit benchmarks run (smoke mode, tiny sizes): they must produce their numbers, and the SciPy baseline
must reach the same final cost as the package's fit on the same model and data."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.slow  # each runs full fits (compilation included)


def test_scipy_baseline_smoke():
    pytest.importorskip("scipy")
    from benchmarks import scipy_baseline

    out = scipy_baseline.run(smoke=True)
    # the NumPy model is the same model (an independent implementation of the same equations)
    assert out["numpy_vs_jax_residuals_rel"] < 1e-10
    # the same function from the same start: the package's fit ends no higher than SciPy's 'trf' as it comes
    # (measured 2026-12-13 with gunjo.yaml's sigma_s' bound of 1e4 mm^-1: both end at 93.576; trf with
    # x_scale='jac', also run, finds 15.05 here, and BENCHMARKS.md says so)
    assert out["jax_cost"] <= out["scipy_cost"] * (1 + 1e-6)
    assert out["scipy"][0]["options"] == {"method": "trf"} and out["scipy_cost"] == out["scipy"][0]["cost"]
    assert out["speedup"] > 0


def test_bench_fit_smoke():
    from benchmarks import bench_fit

    out = bench_fit.run(smoke=True)
    assert out["cold_s"]["median"] > 0 and out["warm_s"]["median"] > 0 and out["floor_import_jax_s"]["median"] > 0
