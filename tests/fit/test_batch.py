"""Many fits of one structure in one program (naraehon_fit/fit/batch.py, batching.py; issue 19 §3).

Second method: each series fitted on its own by fit_pigment. The batched program, as a loop inside the program
or vmapped, must give every series the same fit (the same arithmetic per series: to rounding for the loop, to the
solver's tolerance under vmap, where the held lanes change nothing)."""

from __future__ import annotations

import numpy as np
import pytest

from naraehon_fit.errors import FitFailed, InputError
from naraehon_fit.fit import FitOptions, fit_many, fit_pigment
from naraehon_fit.fit.batching import batch_mode, over_problems
from naraehon_fit.fit.folds import fit_folds
from naraehon_fit.fit.problem import prepare
from tests.fit.test_crossval import FIT, _fixed_model, _series


def _batch():
    """Three noisy SYNTHETIC series of one structure (other seeds), and one with other grain sizes."""
    same = [_series("power", 20.0, noise=0.01, seed=s) for s in (1, 2, 3)]
    other = _series("power", 20.0, noise=0.01, seed=4, sizes=(5.0, 15.0, 40.0, 90.0))
    return same, other


@pytest.mark.parametrize("mode", ["map", "vmap"])
def test_each_series_gets_its_own_fit(mode):
    same, _ = _batch()
    model = _fixed_model("power", 20.0)
    singles = [fit_pigment(s, model, FIT) for s in same]
    batched = fit_many(same, model, FIT, mode=mode)
    assert len(batched) == len(same)
    for one, many in zip(singles, batched, strict=True):
        assert not isinstance(many, FitFailed)
        assert many.report.status == one.report.status
        assert many.cost == pytest.approx(one.cost, rel=1e-9)
        np.testing.assert_allclose(many.model_spectra, one.model_spectra, rtol=0, atol=1e-8)
        for name in ("sigma_a", "k"):
            np.testing.assert_allclose(many.quantities[name].value, one.quantities[name].value, rtol=1e-6)
            np.testing.assert_allclose(many.quantities[name].sigma, one.quantities[name].sigma, rtol=1e-5)


def test_series_of_another_structure_are_refused_by_index():
    same, other = _batch()
    with pytest.raises(InputError, match=r"series 1 is not measured like series 0") as e:
        fit_many([same[0], other], _fixed_model("power", 20.0), FIT)
    assert e.value.key == "series[1]"
    with pytest.raises(InputError, match="at least one series"):
        fit_many([], _fixed_model("power", 20.0), FIT)


def test_a_series_that_fails_does_not_take_the_others_with_it():
    """One step allowed: the noisy series cannot converge; the returned FitFailed is fit_pigment's message."""
    same, _ = _batch()
    model = _fixed_model("power", 20.0)
    one_step = FitOptions.model_validate({**FIT.model_dump(), "max_steps": 1, "stationary_tol": 0.0})
    out = fit_many(same[:2], model, one_step)
    assert all(isinstance(r, FitFailed) for r in out)
    with pytest.raises(FitFailed) as e:
        fit_pigment(same[0], model, one_step)
    assert str(out[0]) == str(e.value)


def test_batch_modes_and_the_loop_equals_vmap_on_folds():
    """The fold fits (cross-validation's program) give the same folds looped inside the program or vmapped."""
    assert batch_mode("auto") in ("map", "vmap")
    with pytest.raises(ValueError, match="valid values"):
        batch_mode("pmap")  # type: ignore[arg-type]
    ms = _series("power", 20.0, noise=0.01, seed=5)
    model = _fixed_model("power", 20.0)
    full = fit_pigment(ms, model, FIT)
    problem = prepare(ms, model, FIT)
    n = len(ms)
    ws = np.stack([np.where(np.arange(n)[:, None] == j, 1e-8, 1.0) * problem.weight for j in range(n)])
    ys = np.stack([problem.y] * n)
    looped = fit_folds(problem, FIT, ys, ws, full.theta, mode="map")
    mapped = fit_folds(problem, FIT, ys, ws, full.theta, mode="vmap")
    assert looped.status == mapped.status
    np.testing.assert_allclose(looped.prediction, mapped.prediction, rtol=0, atol=1e-8)


def test_over_problems_shares_the_unbatched_arguments():
    import jax.numpy as jnp

    def one(a, b, c):
        return {"s": a + b * c}

    a, b = jnp.arange(3.0), jnp.arange(3.0) * 10
    for mode in ("map", "vmap"):
        out = over_problems(one, 2, mode)(a, b, jnp.asarray(2.0))
        np.testing.assert_allclose(np.asarray(out["s"]), np.asarray(a + 2 * b))
