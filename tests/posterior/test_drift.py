"""The chain's drift between its first and last thirds (naraehon_fit.posterior.drift), against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from naraehon_fit.cli.summary import _drift_lines
from naraehon_fit.posterior.drift import chain_drift


def _names(k: int) -> list[str]:
    return [f"x{i}" for i in range(k)]


def test_independent_draws_do_not_drift():
    """iid N(0, 1) draws: |d| has sd sqrt(2 / (C N / 3)) = 0.0056 here; nothing is listed at the default 0.3 sd."""
    rng = np.random.default_rng(1)
    n, c, k = 6000, 32, 3
    x = rng.standard_normal((n, c, k))
    dr = chain_drift(x, -0.5 * np.sum(x * x, axis=-1), _names(k))
    assert dr.drifting == []
    assert np.all(np.abs(dr.drift_sd) < 8 * math.sqrt(2 / (c * n / 3)))
    assert abs(dr.log_prob_change) < 0.05


def test_a_linear_trend_drifts_by_its_closed_form():
    """x = T t / N + N(0, 1): the thirds' means differ by 2T/3 and the kept sd is sqrt(1 + T^2/12), so
    d = (2T/3) / sqrt(1 + T^2/12) (1.512 for T = 3); the untrended coordinates stay put."""
    rng = np.random.default_rng(2)
    n, c, trend = 9000, 16, 3.0
    x = rng.standard_normal((n, c, 3))
    x[:, :, 1] += trend * (np.arange(n) / n)[:, None]
    lp = np.linspace(-20.0, -10.0, n)[:, None] + np.zeros((n, c))  # ln p rising through the run
    dr = chain_drift(x, lp, ["a", "b", "c"])
    expected = (2 * trend / 3) / math.sqrt(1 + trend**2 / 12)
    assert dr.drift_sd[1] == pytest.approx(expected, abs=0.02)
    assert dr.drifting == ["b"]
    assert dr.log_prob_change == pytest.approx(20.0 / 3, abs=0.01)  # medians of the thirds: -50/3 and -10/3


def test_a_slowly_mixing_stationary_chain_is_not_listed():
    """AR(1) with rho = 0.98 (tau = 99 steps) started in its stationary law: |d| ~ sqrt(2 tau / (C N / 3)) = 0.04,
    far below the default 0.3 sd threshold, although such a chain needs many steps for the N > 50 tau rule."""
    rng = np.random.default_rng(3)
    n, c, rho = 20000, 16, 0.98
    x = np.empty((n, c, 1))
    x[0] = rng.standard_normal((c, 1))
    e = rng.standard_normal((n, c, 1)) * math.sqrt(1 - rho**2)
    for t in range(1, n):
        x[t] = rho * x[t - 1] + e[t]
    tau = (1 + rho) / (1 - rho)
    dr = chain_drift(x, np.zeros((n, c)), ["x"], tau=np.array([tau]))
    assert dr.stationary_sd[0] == pytest.approx(math.sqrt(2 * tau / (c * (n // 3))), rel=1e-12)
    assert abs(dr.drift_sd[0]) < 5 * dr.stationary_sd[0]
    assert dr.drifting == []
    assert dr.to_json()["stationary_sd"]["x"] == pytest.approx(dr.stationary_sd[0])


def test_a_chain_too_short_for_thirds_claims_nothing():
    dr = chain_drift(np.zeros((2, 4, 2)), np.zeros((2, 4)), ["a", "b"])
    assert np.all(np.isnan(dr.drift_sd)) and dr.drifting == []
    assert dr.to_json()["drift_sd"] == {"a": None, "b": None}


def test_a_constant_coordinate_has_no_drift():
    x = np.zeros((30, 4, 2))
    x[:, :, 0] = 1.5
    x[:, :, 1] = np.arange(30)[:, None]
    dr = chain_drift(x, np.zeros((30, 4)), ["const", "ramp"], threshold=0.5)
    assert dr.drift_sd[0] == 0.0 and dr.drifting == ["ramp"]


def test_the_screen_says_which_parameters_moved_and_what_to_do():
    rng = np.random.default_rng(4)
    x = rng.standard_normal((3000, 8, 2))
    x[:, :, 0] += np.linspace(0.0, 4.0, 3000)[:, None]
    lines = _drift_lines(chain_drift(x, np.zeros((3000, 8)), ["eta", "beta"]).to_json())
    assert len(lines) == 2
    assert "eta (+" in lines[0] and "beta" not in lines[0]
    assert "max_steps" in lines[1] and "--resume" in lines[1]
    quiet = chain_drift(rng.standard_normal((3000, 8, 2)), np.zeros((3000, 8)), ["eta", "beta"])
    assert _drift_lines(quiet.to_json()) == []
    assert _drift_lines(None) == []


class _Post:
    """A stand-in for a PosteriorResult: only its fit.json section is read."""

    def __init__(self, drifting: bool):
        x = np.random.default_rng(5).standard_normal((900, 8, 2))
        if drifting:
            x[:, :, 1] += np.linspace(0.0, 4.0, 900)[:, None]
        self._j = {
            "tau": {"eta": 120.0, "beta": 300.0},
            "discard": 600,
            "drift": chain_drift(x, np.zeros((900, 8)), ["eta", "beta"]).to_json(),
        }

    def to_json(self) -> dict:
        return self._j


def test_the_exit_message_says_whether_the_chain_was_travelling_and_how_long_it_needs():
    """50 x the largest tau after the burn-in: 50 x 300 + 600 = 15,600 steps in all."""
    from naraehon_fit.cli.summary import posterior_verdict

    moving = posterior_verdict(_Post(drifting=True))
    assert "still travelling (1 parameter(s)" in moving and "15,600 steps" in moving and "--resume" in moving
    still = posterior_verdict(_Post(drifting=False))
    assert "not travelling" in still and "15,600 steps" in still
