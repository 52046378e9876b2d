"""The posterior (issue 5): priors, the log-density, emcee/NUTS against known posteriors, convergence, resume after
SIGKILL, and the identifiability report on SYNTHETIC data (wide illumination vs a small spot).

Independent truths used: the prior's density against its sampler (inverse transform vs the density, by
numerical integration); a Gaussian likelihood whose exact posterior is computed by quadrature (scipy); the scale
invariance of the wide-area dipole (MODEL.md), which makes the posterior of the length scale equal to its prior
exactly; truth parameters of generated data inside the credible intervals.
"""

from __future__ import annotations

import dataclasses
import math
import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import jax.numpy as jnp
import numpy as np
import pytest
from pydantic import ValidationError

from naraehon_fit.errors import InputError
from naraehon_fit.posterior.cases import TRUTH_SMALL, small_problem
from naraehon_fit.posterior.checkpoint import CheckpointBackend
from naraehon_fit.posterior.density import make_log_posterior
from naraehon_fit.posterior.drift import chain_drift
from naraehon_fit.posterior.emcee import run_emcee
from naraehon_fit.posterior.nuts import run_nuts
from naraehon_fit.posterior.options import PosteriorOptions
from naraehon_fit.posterior.priors import Prior, build_prior
from naraehon_fit.posterior.summary import summarise

REPO = pathlib.Path(__file__).resolve().parents[2]


# --- a Gaussian "problem" with an exact posterior --------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class GaussProblem:
    """residuals = (theta - mu) / sd: a Gaussian likelihood in theta (the posterior's shape is known)."""

    mu: np.ndarray
    sd: np.ndarray
    weighted: bool = True

    @property
    def y(self):
        return self.mu[None, :]

    @property
    def weight(self):
        return 1.0 / self.sd[None, :]

    def residuals(self, theta, y, w):
        return ((theta[None, :] - y) * w).ravel()


def flat_prior(n: int) -> Prior:
    """Uniform on the sigmoid's image in every coordinate (ln p = ln s(u) + ln s(-u))."""
    names = tuple(f"x{i}" for i in range(n))
    return Prior(names, np.zeros(0, dtype=int), 0.0, 1.0, 0.0, 1.0, {k: "uniform" for k in names})


def exact_moments(mu: float, sd: float) -> tuple[float, float]:
    """Mean and sd of p(u) ~ N(u; mu, sd) s(u) s(-u), by quadrature."""
    from scipy.integrate import quad

    def dens(u):
        return math.exp(-0.5 * ((u - mu) / sd) ** 2) / (math.cosh(u / 2) ** 2)

    lo, hi = mu - 12 * sd, mu + 12 * sd
    z = quad(dens, lo, hi, points=[mu])[0]
    m = quad(lambda u: u * dens(u), lo, hi, points=[mu])[0] / z
    v = quad(lambda u: (u - m) ** 2 * dens(u), lo, hi, points=[mu])[0] / z
    return m, math.sqrt(v)


def gauss_lp(n=3):
    mu = np.linspace(-0.5, 1.5, n)
    sd = np.linspace(0.3, 0.9, n)
    return make_log_posterior(GaussProblem(mu, sd), flat_prior(n)), mu, sd


# --- options and priors ---------------------------------------------------------------------------------------


def test_options_strict_and_walker_count():
    with pytest.raises(Exception, match="extra|not permitted|walkres"):
        PosteriorOptions.model_validate({"walkres": 10})
    with pytest.raises(ValidationError):
        PosteriorOptions(thin=0)
    lp, mu, _ = gauss_lp(3)
    with pytest.raises(InputError, match="2 \\* ndim"):
        run_emcee(lp, mu, PosteriorOptions(walkers=4), max_steps=10)


def test_moves_option_bad_values_are_clear_errors(tmp_path):
    """posterior.moves: unknown kinds, keys and parameters of another kind, non-positive weights and an empty
    list are refused, and a config file's error names the key and its line."""
    from naraehon_fit import load_config
    from naraehon_fit.posterior.options import MoveOptions

    ok = PosteriorOptions.model_validate({"moves": [{"kind": "stretch", "a": 3.0}, {"kind": "de", "weight": 2}]})
    assert [m.kind for m in ok.moves] == ["stretch", "de"] and ok.moves[0].params() == {"a": 3.0}
    for bad, match in (
        ({"kind": "hamiltonian"}, "stretch.*de.*de_snooker"),
        ({"kind": "de", "a": 2.0}, "takes gamma0, sigma.*not a"),
        ({"kind": "stretch", "a": 1.0}, "greater than 1"),
        ({"kind": "de", "weight": 0}, "greater than 0"),
        ({"kind": "de", "weight": float("nan")}, "finite"),
        ({"kind": "de_snooker", "gamma": 1.7}, "extra|not permitted"),
    ):
        with pytest.raises(Exception, match=match):
            MoveOptions.model_validate(bad)
    with pytest.raises(Exception, match="at least 1"):
        PosteriorOptions.model_validate({"moves": []})
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "pigment: t\nmeasurements:\n  - {file: a.csv, grain: 9}\nposterior:\n  moves:\n"
        "    - {kind: de, weight: 0.8}\n    - {kind: de_snooker, weight: -1}\n"
    )
    with pytest.raises(InputError) as e:
        load_config(cfg)
    assert e.value.key == "posterior.moves[1].weight" and e.value.line == 7, str(e.value)
    # too few walkers for the snooker move's three partners in the other half
    lp, mu, _ = gauss_lp(1)
    with pytest.raises(InputError, match="de_snooker need at least 6 walkers"):
        run_emcee(lp, mu, PosteriorOptions(walkers=4), max_steps=10)


@pytest.mark.parametrize(
    "moves",
    [
        None,  # the default mixture
        [{"kind": "de_snooker"}],
        [{"kind": "stretch", "weight": 1}, {"kind": "de", "weight": 1}],
    ],
)
def test_move_mixture_samples_a_correlated_gaussian(moves):
    """emcee with the configured moves on a correlated 5-d Gaussian: the sample mean and covariance match the
    analytic ones (independent truth) within their Monte-Carlo errors from the ESS. The snooker move alone is
    checked too (its Jacobian factor (|x'-z|/|x-z|)^(ndim-1) is what keeps the variance right; emcee 3.1.6's own
    version underestimates it by ~30% here)."""
    import emcee

    from naraehon_fit.posterior.autocorr import integrated_time as _tau
    from naraehon_fit.posterior.moves import emcee_moves as _emcee_moves

    opts = PosteriorOptions() if moves is None else PosteriorOptions(moves=moves)
    rng = np.random.default_rng(5)
    d = 5
    a = rng.standard_normal((d, d))
    cov = a @ a.T / d + 0.2 * np.eye(d)
    mu = 3.0 * rng.standard_normal(d)
    prec = np.linalg.inv(cov)

    def logp(x):
        z = x - mu
        return -0.5 * np.einsum("ij,jk,ik->i", z, prec, z)

    nw, n = 24, 5000
    sampler = emcee.EnsembleSampler(nw, d, logp, vectorize=True, moves=_emcee_moves(opts))
    sampler._random.seed(11)
    sampler.run_mcmc(mu + rng.standard_normal((nw, d)), n)
    x = sampler.get_chain()[500:]
    tau = _tau(x)
    ess = x.shape[0] * nw / tau
    assert np.all(x.shape[0] > 30 * tau), tau
    flat = x.reshape(-1, d)
    sd = np.sqrt(np.diag(cov))
    assert np.all(np.abs(flat.mean(0) - mu) < 5 * sd / np.sqrt(ess))
    c = np.cov(flat.T)
    # var of a sample covariance entry of a Gaussian: (S_ij^2 + S_ii S_jj) / n_eff
    err = np.sqrt((cov**2 + np.outer(np.diag(cov), np.diag(cov))) / ess.min())
    assert np.all(np.abs(c - cov) < 5 * err + 1e-12), np.max(np.abs(c - cov) / err)
    assert 0.1 < sampler.acceptance_fraction.mean() < 0.9


def test_prior_sampler_matches_its_density():
    """Draws of the prior (inverse transform / rejection) against the CDF of exp(log_prob) integrated numerically,
    for a uniform-image coordinate and for the mean-free-path (log-normal) coordinate."""
    from scipy.stats import kstest

    problem, _, _ = small_problem(None)
    prior = build_prior(problem.param, PosteriorOptions().priors)
    i_alb = problem.param.names.index("logit_albedo[500nm]")
    i_sc = int(prior.gauss_index[1])
    draws = prior.sample(np.random.default_rng(3), 4000)
    import jax

    logp = jax.jit(jax.vmap(prior.log_prob))
    base = float(logp(jnp.zeros((1, prior.size)))[0])
    for i in (i_alb, i_sc):
        lo, hi = -40.0, 40.0
        grid = np.linspace(lo, hi, 4001)
        th = np.zeros((grid.size, prior.size))
        th[:, i] = grid
        pdf = np.exp(np.asarray(logp(jnp.asarray(th))) - base)
        cdf = np.concatenate([[0.0], np.cumsum(0.5 * (pdf[1:] + pdf[:-1]) * np.diff(grid))])
        if i == i_alb:  # uniform alpha': p(u) = s(u) s(-u) exactly, normalised
            np.testing.assert_allclose(pdf / cdf[-1], 0.25 / np.cosh(grid / 2) ** 2, rtol=1e-6, atol=1e-12)
        res = kstest(draws[:, i], lambda x, grid=grid, cdf=cdf: np.interp(x, grid, cdf / cdf[-1]))
        assert res.pvalue > 1e-3, (problem.param.names[i], res)
    # the mean-free-path prior: ln(1/sigma_s') ~ N(ln(3 d_ref), ln 3) (truncation negligible)
    L = prior.L_lo + (prior.L_hi - prior.L_lo) / (1 + np.exp(-draws[:, i_sc]))
    d_ref_mm = problem.param.d_ref_um * 1e-3
    assert abs(np.mean(-L) - math.log(3 * d_ref_mm)) < 4 * math.log(3) / math.sqrt(4000)
    assert abs(np.std(-L) / math.log(3) - 1) < 0.05


def test_log_density_finite_never_nan():
    """Far outside any sensible region (|u| up to 1e3) the log-density is finite or -inf, never NaN, and the
    vmapped value equals the single one; its gradient (used by NUTS) is finite at moderate |u|."""
    import jax

    problem, theta, _ = small_problem(0.05)
    lp = make_log_posterior(problem, build_prior(problem.param, PosteriorOptions().priors))
    rng = np.random.default_rng(0)
    pts = np.concatenate([theta[None] + s * rng.standard_normal((4, theta.size)) for s in (0.0, 3.0, 30.0, 1e3)])
    y, w = jnp.asarray(problem.y), jnp.asarray(problem.weight)
    vals = np.asarray(lp.batched(jnp.asarray(pts), y, w))
    assert not np.any(np.isnan(vals))
    assert np.all(np.isfinite(vals[:12]))
    single = np.array([float(lp.single(jnp.asarray(p), y, w)) for p in pts[:4]])
    np.testing.assert_allclose(vals[:4], single, rtol=1e-12)
    grad = jax.jit(jax.grad(lambda t: lp.fn(t, y, w)))
    for p in pts[[0, 4]]:
        assert np.all(np.isfinite(np.asarray(grad(jnp.asarray(p)))))


def test_tau_estimator_matches_emcee_and_ar1():
    """_tau is emcee's estimator (same numbers as emcee.autocorr.integrated_time, vectorised, without its warning),
    and on long AR(1) chains it approaches the closed form tau = (1 + phi) / (1 - phi); a chain that never moved
    is left out, and a parameter with only constant chains gets inf (emcee: NaN with a RuntimeWarning)."""
    import warnings

    import emcee

    from naraehon_fit.posterior.autocorr import integrated_time as _tau

    rng = np.random.default_rng(2)
    phi = np.array([0.3, 0.8])
    n, nw = 20000, 8
    e = rng.standard_normal((n, nw, 2))
    x = np.empty_like(e)
    x[0] = e[0] / np.sqrt(1 - phi**2)
    for t in range(1, n):
        x[t] = phi * x[t - 1] + e[t]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tau = _tau(x)
        np.testing.assert_allclose(tau, emcee.autocorr.integrated_time(x, c=5, tol=0, quiet=True), rtol=1e-10)
    np.testing.assert_allclose(tau, (1 + phi) / (1 - phi), rtol=0.1)
    # the convergence checks' float32 FFTs: within 1e-5 of float64, far below the 1% the stopping rule resolves
    np.testing.assert_allclose(_tau(x + 5.0, dtype=np.float32), tau, rtol=1e-5)
    # short, strongly correlated chains (random walks, AR(0.999)): the window lies beyond the n/4 lags computed
    # first, so the full autocorrelation is used; still emcee's numbers
    for short in (np.cumsum(e[:300], axis=0), x[:300] + np.cumsum(e[:300], axis=0) * [0.0, 1.0]):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref = emcee.autocorr.integrated_time(short, c=5, tol=0, quiet=True)
        np.testing.assert_allclose(_tau(short), ref, rtol=1e-10)
    y = x.copy()
    y[:, 0, 0] = 1.0  # a stuck chain
    y[:, :, 1] = 2.0  # a parameter that never moved
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        t2 = _tau(y)
    np.testing.assert_allclose(t2[0], emcee.autocorr.integrated_time(x[:, 1:, :1], c=5, tol=0, quiet=True)[0])
    assert t2[1] == np.inf


def test_start_is_the_posterior_mode():
    """The walkers' start is the posterior mode: for the Gaussian likelihood times the logistic prior each
    coordinate's mode solves (u - mu)/sd^2 = -tanh(u/2) (d/du ln s(u)s(-u)), found here by scipy's brentq; the
    search starts from a point far out (|u| ~ 8) where the prior alone decides."""
    from scipy.optimize import brentq

    from naraehon_fit.posterior.density import start_point as _start_point

    lp, mu, sd = gauss_lp(3)
    start, info = _start_point(lp, mu + np.array([8.0, -8.0, 6.0]))
    for i in range(3):
        mode = brentq(lambda u, i=i: (u - mu[i]) / sd[i] ** 2 + math.tanh(u / 2), mu[i] - 10, mu[i] + 10)
        assert abs(start[i] - mode) < 1e-6, (i, start[i], mode)
    assert info[info["chosen"]]["log_prob_mode"] >= info[info["chosen"]]["log_prob_start"]


# --- samplers against an exact posterior ---------------------------------------------------------------------


def test_emcee_converges_to_exact_posterior():
    lp, mu, sd = gauss_lp(3)
    opts = PosteriorOptions(walkers=16, convergence={"check_every": 100, "max_steps": 20000})
    chain = run_emcee(lp, mu + 0.05, opts)
    assert chain.converged, chain.reason
    res = summarise_gauss(lp, chain, opts)
    n = chain.samples.shape[0] - res["discard"]
    assert n > 50 * np.max(res["tau"])
    for i in range(3):
        m, s = exact_moments(mu[i], sd[i])
        err = s / math.sqrt(res["ess"][i])
        assert abs(res["mean"][i] - m) < 5 * err, (i, res["mean"][i], m, err)
        assert abs(res["sd"][i] / s - 1) < 5 / math.sqrt(res["ess"][i]) + 0.02
    assert 0.2 < np.mean(chain.acceptance) < 0.9
    # a converged chain has stopped travelling: its drift stays at the stationary level (posterior/drift.py)
    d = int(res["discard"])
    drift = chain_drift(chain.samples[d:], chain.log_prob[d:], ["a", "b", "c"], tau=res["tau"])
    assert drift.drifting == [], drift.to_json()
    assert np.all(np.abs(drift.drift_sd) < 5 * drift.stationary_sd), drift.to_json()


def summarise_gauss(lp, chain, opts):
    from naraehon_fit.posterior.autocorr import integrated_time as _tau

    d = int(chain.extra["burn_in"])
    x = chain.samples[d:]
    tau = _tau(x)
    flat = x.reshape(-1, x.shape[-1])
    return {"discard": d, "tau": tau, "ess": x.shape[0] * x.shape[1] / tau, "mean": flat.mean(0), "sd": flat.std(0)}


def test_step_cap_reported_as_not_converged():
    lp, mu, _ = gauss_lp(3)
    chain = run_emcee(lp, mu, PosteriorOptions(walkers=16), max_steps=200)
    assert not chain.converged
    assert "NOT CONVERGED" in chain.reason and "step cap" in chain.reason
    assert chain.samples.shape[0] == 200


def test_nuts_matches_exact_posterior():
    lp, mu, sd = gauss_lp(3)
    opts = PosteriorOptions(sampler="nuts", nuts={"chains": 2, "warmup": 150, "samples": 500})
    chain = run_nuts(lp, mu, opts)
    assert chain.converged, chain.reason
    flat = chain.samples.reshape(-1, 3)
    for i in range(3):
        m, s = exact_moments(mu[i], sd[i])
        assert abs(flat[:, i].mean() - m) < 5 * s / math.sqrt(flat.shape[0] / 2)
        assert abs(flat[:, i].std() / s - 1) < 0.15


# --- HDF5 chain, SIGKILL and resume ---------------------------------------------------------------------------

_KILL_SCRIPT = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, {repo!r})
    from tests.posterior.test_posterior import gauss_lp, KILL_OPTS
    from naraehon_fit.posterior.emcee import run_emcee
    lp, mu, sd = gauss_lp(3)
    run_emcee(lp, mu, KILL_OPTS, chain_path=sys.argv[1], resume=len(sys.argv) > 2,
              progress=lambda m: print(m, flush=True))
    print("done", flush=True)
    """
)
# never converges (N > 1e9 tau), so every run goes to the cap: the resumed chain must end at the same length
KILL_OPTS = PosteriorOptions(
    walkers=16, seed=7, convergence={"check_every": 50, "max_steps": 2000, "min_tau_multiple": 1e9}
)


@pytest.mark.slow
def test_sigkill_then_resume(tmp_path):
    script = tmp_path / "run.py"
    script.write_text(_KILL_SCRIPT.format(repo=str(REPO)))
    chain_file = tmp_path / "chain.h5"
    proc = subprocess.Popen([sys.executable, str(script), str(chain_file)], stdout=subprocess.PIPE, text=True, cwd=REPO)
    killed_at = None
    t0 = time.time()
    for line in proc.stdout:
        if line.startswith("emcee step"):
            step = int(line.split()[2].split("/")[0])
            if step >= 300:
                os.kill(proc.pid, signal.SIGKILL)
                killed_at = step
                break
        assert time.time() - t0 < 120
    proc.wait()
    proc.stdout.close()
    assert killed_at is not None and proc.returncode == -signal.SIGKILL
    # what the file holds after the kill: a prefix of the run, at least the steps reported before the kill
    backend = CheckpointBackend(chain_file)
    backend.load_file()
    stored = backend.iteration
    before = backend.chain[:stored].copy()
    assert killed_at <= stored < 2000
    # resume (in this process) and the uninterrupted reference
    lp, mu, sd = gauss_lp(3)
    resumed = run_emcee(lp, mu, KILL_OPTS, chain_path=chain_file, resume=True)
    assert resumed.resumed_from == stored
    assert resumed.samples.shape[0] == 2000
    np.testing.assert_array_equal(resumed.samples[:stored], before)  # grown from where it stopped
    ref = run_emcee(lp, mu, KILL_OPTS)
    a = resumed.samples[500:].reshape(-1, 3)
    b = ref.samples[500:].reshape(-1, 3)
    from naraehon_fit.posterior.autocorr import integrated_time as _tau

    ess = 1500 * 16 / np.max(_tau(ref.samples[500:]))
    for i in range(3):
        assert abs(a[:, i].mean() - b[:, i].mean()) < 5 * sd[i] * math.sqrt(2 / ess)
        assert abs(a[:, i].std() / b[:, i].std() - 1) < 5 * math.sqrt(1 / ess) + 0.02
    # with the random state stored at every step, the continuation is the uninterrupted run itself
    np.testing.assert_array_equal(resumed.samples, ref.samples)
    # the file is in emcee's own layout
    import emcee

    hb = emcee.backends.HDFBackend(str(chain_file), read_only=True)
    assert hb.iteration == 2000
    np.testing.assert_array_equal(hb.get_chain(), ref.samples)


def test_resume_refuses_another_problem(tmp_path):
    lp, mu, _ = gauss_lp(3)
    f = tmp_path / "c.h5"
    run_emcee(lp, mu, PosteriorOptions(walkers=16), chain_path=f, max_steps=100)
    with pytest.raises(InputError, match="another problem"):
        run_emcee(lp, mu, PosteriorOptions(walkers=16, seed=5), chain_path=f, resume=True, max_steps=200)
    f.write_bytes(b"not an hdf5 file")
    with pytest.raises(InputError, match="unreadable"):
        run_emcee(lp, mu, PosteriorOptions(walkers=16), chain_path=f, resume=True, max_steps=200)


# --- identifiability on the real model ------------------------------------------------------------------------

ID_OPTS = PosteriorOptions(walkers=32, seed=1, prior_draws=3000, convergence={"check_every": 100, "max_steps": 1200})


@pytest.fixture(scope="module")
def wide_and_spot():
    """emcee on the wide-area and the small-spot versions of the same SYNTHETIC series (short chains)."""
    out = {}
    for label, spot in (("wide", None), ("spot", 0.02)):
        problem, theta, _ = small_problem(spot, seed=2)
        lp = make_log_posterior(problem, build_prior(problem.param, ID_OPTS.priors))
        chain = run_emcee(lp, theta, ID_OPTS)
        out[label] = (problem, theta, lp, summarise(lp, chain, ID_OPTS))
    return out


@pytest.mark.slow
def test_wide_area_scale_set_by_prior(wide_and_spot):
    """Wide illumination: the reflectance depends on sigma_a, sigma_s' only through alpha' (MODEL.md), so the
    posterior of the length scale is its prior (exactly: the likelihood does not depend on it) while alpha'
    is determined; the report says so, and the Fisher information has the scale's directions singular."""
    _, _, lp, res = wide_and_spot["wide"]
    ident = res.identifiability
    text = " ".join(ident["set_by_prior"])
    assert "sigma_a in its scale" in text and "sigma_s_prime in its scale" in text
    assert ident["common_scale"]["set_by_prior"]
    assert not any(s.startswith("albedo") for s in ident["set_by_prior"])
    assert max(ident["width_ratio"]["albedo"]["posterior_over_prior_width"]) < 0.05
    # posterior of each ln sigma_s' coefficient = its prior N(mu, sd) (independent truth: the scale invariance)
    idx = lp.prior.gauss_index
    L = lp.prior.L_lo + (lp.prior.L_hi - lp.prior.L_lo) / (1 + np.exp(-res.flat_theta[:, idx]))
    ess = np.min(res.ess[idx])
    assert np.all(np.abs(L.mean(0) - lp.prior.mu) < 5 * lp.prior.sd / math.sqrt(ess))
    assert np.all(np.abs(L.std(0) / lp.prior.sd - 1) < 0.15)
    sing = ident["fisher"]["singular_directions"]
    assert len(sing) == 4  # one per coefficient of ln sigma_s'
    for d in sing:
        assert all(k.startswith("log_sigma_s") for k in d["direction"])


@pytest.mark.slow
def test_small_spot_determines_the_scale(wide_and_spot):
    """A spot (0.02 mm) small against the diffusion length (~0.1 mm here): sigma_a and sigma_s' are determined
    by the data, not the prior; no singular Fisher direction; the truth lies inside the 95% intervals."""
    problem, _, _, res = wide_and_spot["spot"]
    ident = res.identifiability
    assert not ident["common_scale"]["set_by_prior"]
    assert ident["common_scale"]["posterior_over_prior_width"] < 0.3
    assert not any(s.startswith(("sigma_a", "sigma_s_prime", "albedo")) for s in ident["set_by_prior"])
    assert ident["fisher"]["singular_directions"] == []
    q = res.quantities
    for name, truth in (("sigma_a", TRUTH_SMALL["sigma_a"]), ("sigma_s_prime", TRUTH_SMALL["sigma_s_prime"])):
        lo, hi = np.asarray(q[name]["p2.5"]), np.asarray(q[name]["p97.5"])
        inside = (lo <= np.asarray(truth)) & (np.asarray(truth) <= hi)
        assert inside.sum() >= 3, (name, lo, hi, truth)
    j = res.to_json()
    for key in ("converged", "sampler", "tau", "acceptance_fraction", "ess", "quantities", "identifiability"):
        assert key in j
    for k in ("median", "p16", "p84", "p2.5", "p97.5"):
        assert len(j["quantities"]["sigma_a"][k]) == 4
    band = res.predictive
    inside = (band["p2.5"] <= problem.y) & (problem.y <= band["p97.5"])
    assert inside.mean() > 0.75
