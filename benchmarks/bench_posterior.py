"""Posterior speed (issue 5, section 5): the default gunjo posterior, vectorized vs one-walker-at-a-time emcee,
and ESS per second of emcee and NUTS on the same problem.

    python benchmarks/bench_posterior.py [--repeats 5] [--out bench_posterior.json]
    python benchmarks/bench_posterior.py --smoke      # a few seconds: the small SYNTHETIC problem, tiny chains

Measurements (each repeated ``--repeats`` times; medians with min/max reported):

0. ``cli``: ``fit-pigment --config configs/gunjo.yaml`` in fresh processes (after one cache-warming run): the
   posterior step's time from fit.json, converged, steps, tau, min ESS.
1. ``gunjo``: configs/gunjo.yaml (SYNTHETIC data), least-squares fit, then the posterior with the config's
   default posterior options (emcee, ``parametrisation: auto``), in this process (the persistent compilation
   cache is not turned on here, so every repeat compiles): wall time of the posterior step, converged, min ESS
   over the sampled parameters and the reported physical quantities.
2. ``vectorize``: the same log-density, moves, walkers, start and number of steps (``--steps``), emcee with
   ``vectorize=True`` (one vmapped call per half-ensemble) and with one jitted call per walker, both warmed up;
   the time per step split into the log-probability calls and the rest; the ratio of the times per step.
3. ``nuts``: NUTS (blackjax) on the same log-density as 1: ESS (min over the sampled parameters) per second,
   compilation included; emcee's ESS per second is in 1 (``emcee_ess_per_s``: min ESS over the sampled
   parameters / (start + sampling) seconds, i.e. without the refit and the summary).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import statistics
import sys
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]


def _stats(xs):
    xs = [float(x) for x in xs]
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs), "n": len(xs), "values": xs}


def _machine():
    import jax

    cpu = ""
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next(ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {
        "platform": platform.platform(),
        "processor": cpu or platform.processor(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "load_average_start": os.getloadavg(),
    }


def _problem(smoke: bool):
    """(log-posterior, theta0, label) of the benchmark problem."""
    from naraehon_fit.posterior import make_log_posterior, posterior_problem
    from naraehon_fit.posterior.options import PosteriorOptions
    from naraehon_fit.posterior.priors import build_prior

    opts = PosteriorOptions()
    if smoke:
        from naraehon_fit.posterior.cases import small_problem

        problem, theta, _ = small_problem(0.05)
        lp = make_log_posterior(problem, build_prior(problem.param, opts.priors))
        return lp, theta, "small SYNTHETIC problem (4 wavelengths, 3 grains, 8 parameters)", None
    from naraehon_fit.config import load_config
    from naraehon_fit.fit import fit_pigment

    cfg = load_config(REPO / "configs" / "gunjo.yaml")
    ms = cfg.load_measurements(include_held_out=False)
    res = fit_pigment(ms, cfg.model, cfg.fit)
    problem, theta0, noise, note, _used = posterior_problem(res, cfg.posterior, fit_options=cfg.fit)
    lp = make_log_posterior(problem, build_prior(problem.param, cfg.posterior.priors), noise)
    return lp, theta0, f"configs/gunjo.yaml posterior problem ({problem.param.size} parameters; {note})", (cfg, res)


def bench_gunjo(repeats: int, out_root: pathlib.Path, fitted) -> dict:
    """The posterior step of ``fit-pigment --config configs/gunjo.yaml`` (sample_posterior: the B-spline refit,
    the start, emcee to convergence with the HDF5 chain, the summary), repeated."""
    from naraehon_fit.posterior import sample_posterior

    cfg, res = fitted
    rows = []
    for r in range(repeats):
        t = time.perf_counter()
        post = sample_posterior(res, cfg.posterior, out_dir=out_root / f"gunjo{r}", fit_options=cfg.fit)
        wall = time.perf_counter() - t
        c = post.chain
        sampler_s = c.timings["setup_s"] + c.timings["sampling_s"]
        rows.append(
            {
                "wall_s": wall,
                "refit_s": wall - sampler_s - post.timings["summary_s"],
                "start_s": c.timings["setup_s"],
                "sampling_s": c.timings["sampling_s"],
                "summary_s": post.timings["summary_s"],
                "ms_per_step": 1e3 * c.timings["sampling_s"] / c.samples.shape[0],
                "min_ess_reported": post.min_ess,
                "min_ess_theta": float(np.min(post.ess)),
                "max_tau": float(np.max(post.tau)),
                "converged": bool(post.converged),
                "steps": int(c.samples.shape[0]),
                "walkers": int(c.samples.shape[1]),
                "ndim": int(c.samples.shape[2]),
                "acceptance": float(np.mean(c.acceptance)),
                "emcee_ess_per_s": float(np.min(post.ess)) / sampler_s,
                "tau_checks_s": c.timings.get("tau_checks_s", float("nan")),
            }
        )
    keys = [k for k in rows[0] if isinstance(rows[0][k], float)]
    return {
        "runs": rows,
        "summary": {k: _stats([r[k] for r in rows]) for k in keys},
        "moves": [m.model_dump(exclude_none=True) for m in cfg.posterior.moves],
        "target": "ESS >= 1000 for every reported parameter in <= 60 s",
    }


def bench_cli(repeats: int, out_root: pathlib.Path) -> dict:
    """``fit-pigment --config configs/gunjo.yaml`` end to end, each repeat a fresh process (the persistent
    compilation cache on, as the CLI has it, and warmed by a first run that is not counted): the posterior's
    share of the wall time from fit.json's timings (``posterior_s``: start, sampling and summary), and the
    convergence and ESS it reports."""
    import subprocess

    rows = []
    for r in range(repeats + 1):
        out = out_root / f"cli{r}"
        t = time.perf_counter()
        p = subprocess.run(
            [
                sys.executable,
                "-m",
                "naraehon_fit.cli.main",
                "--config",
                str(REPO / "configs" / "gunjo.yaml"),
                "--out",
                str(out),
                "--quiet",
            ],
            cwd=REPO,
            capture_output=True,
            text=True,
            check=False,
        )
        wall = time.perf_counter() - t
        if p.returncode not in (0, 3):
            raise RuntimeError(p.stderr[-2000:])
        doc = json.loads((out / "fit.json").read_text())
        post = doc["posterior"]
        tm = post["timings"]
        row = {
            "process_wall_s": wall,
            "posterior_s": doc["timings"]["posterior_s"],
            "start_s": tm["setup_s"],
            "sampling_s": tm["sampling_s"],
            "summary_s": tm["summary_s"],
            "tau_checks_s": tm.get("tau_checks_s"),
            "steps": post["steps"],
            "max_tau": max(post["tau"].values()),
            "min_ess_reported": post["min_ess"],
            "converged": post["converged"],
            "ms_per_step": 1e3 * tm["sampling_s"] / post["steps"],
            "load_average_1min": os.getloadavg()[0],
        }
        if r:  # the first run warms the compilation cache
            rows.append(row)
    keys = [k for k in rows[0] if isinstance(rows[0][k], float)]
    return {
        "runs": rows,
        "summary": {k: _stats([r[k] for r in rows]) for k in keys},
        "target": "ESS >= 1000 for every reported parameter in <= 60 s",
    }


def bench_vectorize(lp, theta0, steps: int, repeats: int, opts=None) -> dict:
    """emcee for a fixed number of steps, walkers in one vmapped call per half-ensemble vs one jitted call per
    walker: the same log-density, moves (the options' ``moves``), walkers, start (the last state of a short
    run from the posterior mode) and number of steps, both compiled and warmed up before timing, no chain file
    and no convergence checks. The log-probability calls are timed apart from the rest of the step (emcee's
    proposals, acceptance and bookkeeping), which vectorizing cannot speed up."""
    import emcee

    from naraehon_fit.posterior.emcee import run_emcee
    from naraehon_fit.posterior.moves import (
        emcee_moves as _emcee_moves,
        split_sizes as _split_sizes,
        walker_count as _walkers,
    )
    from naraehon_fit.posterior.options import PosteriorOptions

    opts = opts or PosteriorOptions()
    nw = _walkers(opts, lp.ndim)
    p0 = run_emcee(lp, theta0, opts, max_steps=100).samples[-1]
    sizes = _split_sizes(nw)
    y, w = np.asarray(lp.problem.y), np.asarray(lp.problem.weight)
    import jax.numpy as jnp

    yj, wj = jnp.asarray(y), jnp.asarray(w)
    batched = lp.numpy_batched(max(sizes), sizes=sizes)

    def single(x):
        return float(lp.single(np.asarray(x, dtype=np.float64), yj, wj))

    out = {}
    for vec in (True, False):
        fn = batched if vec else single
        clock = {"t": 0.0, "calls": 0}

        def timed(x, fn=fn, clock=clock):
            t = time.perf_counter()
            r = fn(x)
            clock["t"] += time.perf_counter() - t
            clock["calls"] += 1
            return r

        def run(n, seed):
            sampler = emcee.EnsembleSampler(nw, lp.ndim, timed, vectorize=vec, moves=_emcee_moves(opts))  # noqa: B023 (used within this iteration)
            sampler._random.seed(seed)
            clock["t"], clock["calls"] = 0.0, 0  # noqa: B023 (used within this iteration)
            t = time.perf_counter()
            sampler.run_mcmc(p0, n, skip_initial_state_check=True)
            return time.perf_counter() - t

        run(20, 0)  # compile and warm up
        ts, tl, calls = [], [], []
        for r in range(repeats):
            total = run(steps, r)
            ts.append(total / steps)
            tl.append(clock["t"] / steps)
            calls.append(clock["calls"] / steps)
        out["vectorized" if vec else "one_walker_at_a_time"] = {
            "s_per_step": _stats(ts),
            "log_prob_s_per_step": _stats(tl),
            "other_s_per_step": _stats([a - b for a, b in zip(ts, tl)]),
            "log_prob_calls_per_step": statistics.median(calls),
            "walkers": nw,
        }
    out["speedup"] = out["one_walker_at_a_time"]["s_per_step"]["median"] / out["vectorized"]["s_per_step"]["median"]
    out["speedup_log_prob_only"] = (
        out["one_walker_at_a_time"]["log_prob_s_per_step"]["median"]
        / out["vectorized"]["log_prob_s_per_step"]["median"]
    )
    out["moves"] = [m.model_dump(exclude_none=True) for m in opts.moves]
    out["steps"] = steps
    out["target"] = ">= 10x"
    return out


def bench_nuts(lp, theta0, repeats: int, smoke: bool) -> dict:
    """NUTS (blackjax) on the same log-density: wall time (compilation included: run_nuts traces a new programme
    per call), min ESS over the sampled parameters, R-hat."""
    from naraehon_fit.posterior.autocorr import integrated_time as _tau
    from naraehon_fit.posterior.nuts import run_nuts
    from naraehon_fit.posterior.options import PosteriorOptions

    opts = (
        PosteriorOptions(sampler="nuts", nuts={"chains": 2, "warmup": 30, "samples": 30})
        if smoke
        else PosteriorOptions(sampler="nuts")
    )
    rows = []
    for r in range(repeats):
        t = time.perf_counter()
        chn = run_nuts(lp, theta0, opts.model_copy(update={"seed": r}))
        wall = time.perf_counter() - t
        essn = float(np.min(chn.samples.shape[0] * chn.samples.shape[1] / _tau(chn.samples)))
        rows.append(
            {
                "wall_s": wall,
                "min_ess": essn,
                "ess_per_s": essn / wall,
                "converged": chn.converged,
                "rhat_max": chn.extra["rhat_max"],
                "divergences": chn.extra["divergences"],
                "mean_integration_steps": chn.extra["mean_integration_steps"],
            }
        )
    return {
        "runs": rows,
        "summary": {f: _stats([r[f] for r in rows]) for f in ("wall_s", "min_ess", "ess_per_s")},
        "settings": opts.nuts.model_dump(),
    }


def bench_emcee_small(lp, theta0, repeats: int) -> dict:
    """--smoke only: emcee to a tiny cap on the small problem (the gunjo rows give emcee's ESS/s otherwise)."""
    from naraehon_fit.posterior.autocorr import integrated_time as _tau
    from naraehon_fit.posterior.emcee import run_emcee
    from naraehon_fit.posterior.options import PosteriorOptions

    o = PosteriorOptions(convergence={"check_every": 50, "max_steps": 100})
    rows = []
    for r in range(repeats):
        t = time.perf_counter()
        ch = run_emcee(lp, theta0, o.model_copy(update={"seed": r}))
        wall = time.perf_counter() - t
        x = ch.samples[int(ch.extra["burn_in"]) :]
        ess = float(np.min(x.shape[0] * x.shape[1] / _tau(x)))
        rows.append({"wall_s": wall, "min_ess": ess, "ess_per_s": ess / wall, "converged": ch.converged})
    return {"runs": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="tiny problem and chains (a test runs this)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=500, help="steps of the vectorize comparison")
    ap.add_argument("--skip", nargs="*", default=[], choices=["cli", "gunjo", "vectorize", "ess"])
    ap.add_argument(
        "--problem",
        choices=["gunjo", "small"],
        default="gunjo",
        help="problem of the vectorize and ESS/s comparisons (small: the 8-parameter SYNTHETIC case)",
    )
    ap.add_argument("--out", default=None, help="write the full result (every run) to this JSON file")
    ap.add_argument(
        "--compact",
        action="store_true",
        help="print only the summaries (medians, spreads), not every run (what BENCHMARKS.md shows)",
    )
    a = ap.parse_args(argv)
    import tempfile

    repeats = 1 if a.smoke else a.repeats
    result = {"machine": _machine(), "smoke": a.smoke}
    lp, theta0, label, fitted = _problem(a.smoke or a.problem == "small")
    result["problem"] = label
    with tempfile.TemporaryDirectory() as tmp:
        if "cli" not in a.skip and not a.smoke:
            result["cli"] = bench_cli(repeats, pathlib.Path(tmp))
        if "gunjo" not in a.skip and not a.smoke:
            result["gunjo"] = bench_gunjo(repeats, pathlib.Path(tmp), fitted)
        if "vectorize" not in a.skip:
            result["vectorize"] = bench_vectorize(
                lp, theta0, 20 if a.smoke else a.steps, repeats, None if fitted is None else fitted[0].posterior
            )
        if "ess" not in a.skip:
            result["nuts"] = bench_nuts(lp, theta0, repeats, a.smoke)
            if a.smoke:
                result["emcee_smoke"] = bench_emcee_small(lp, theta0, repeats)
    result["machine"]["load_average_end"] = os.getloadavg()
    text = json.dumps(result, indent=1)
    if a.out:
        with open(a.out + ".tmp", "w") as f:
            f.write(text)
        os.replace(a.out + ".tmp", a.out)
    print(json.dumps(_compact(result), indent=1) if a.compact else text)
    return 0


def _compact(x):
    """The result without its per-run rows and per-statistic value lists (the summaries stay)."""
    if isinstance(x, dict):
        return {k: _compact(v) for k, v in x.items() if k not in ("runs", "values")}
    if isinstance(x, list):
        return [_compact(v) for v in x]
    return x


if __name__ == "__main__":
    sys.exit(main())
