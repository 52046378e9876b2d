"""Posterior speed (issue 5, section 5): the default gunjo posterior, vectorized vs one-walker-at-a-time emcee,
and ESS per second of emcee and NUTS on the same problem.

    python benchmarks/bench_posterior.py [--repeats 5] [--out bench_posterior.json]
    python benchmarks/bench_posterior.py --smoke      # a few seconds: the small SYNTHETIC problem, tiny chains

Measurements (each repeated ``--repeats`` times; medians with min/max reported):

1. ``gunjo``: configs/gunjo.yaml (SYNTHETIC data), least-squares fit, then the posterior with the config's
   default posterior options (emcee, ``parametrisation: auto``): wall time of the posterior step (compilation
   included), converged, min ESS over the sampled parameters and the reported physical quantities.
2. ``vectorize``: the same log-density, emcee for a fixed number of steps with ``vectorize=True`` (one vmapped
   call per half-ensemble) and with one jitted call per walker; the ratio of the times per step.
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
        cpu = next(ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {"platform": platform.platform(), "processor": cpu or platform.processor(), "cpus": os.cpu_count(),
            "python": platform.python_version(), "jax": jax.__version__, "load_average_start": os.getloadavg()}


def _problem(smoke: bool):
    """(log-posterior, theta0, label) of the benchmark problem."""
    from naraehon_fit._posterior import make_log_posterior, posterior_problem
    from naraehon_fit._posterior_options import PosteriorOptions
    from naraehon_fit._priors import build_prior

    opts = PosteriorOptions()
    if smoke:
        from naraehon_fit._posterior_cases import small_problem

        problem, theta, _ = small_problem(0.05)
        lp = make_log_posterior(problem, build_prior(problem.param, opts.priors))
        return lp, theta, "small SYNTHETIC problem (4 wavelengths, 3 grains, 8 parameters)", None
    from naraehon_fit._config import load_config
    from naraehon_fit._fit import fit_pigment

    cfg = load_config(REPO / "configs" / "gunjo.yaml")
    ms = cfg.load_measurements(include_held_out=False)
    res = fit_pigment(ms, cfg.model, cfg.fit)
    problem, theta0, noise, note, used = posterior_problem(res, cfg.posterior, fit_options=cfg.fit)
    lp = make_log_posterior(problem, build_prior(problem.param, cfg.posterior.priors), noise)
    return lp, theta0, f"configs/gunjo.yaml posterior problem ({problem.param.size} parameters; {note})", (cfg, res)


def bench_gunjo(repeats: int, out_root: pathlib.Path, fitted) -> dict:
    """The posterior step of ``fit-pigment --config configs/gunjo.yaml`` (sample_posterior: the B-spline refit,
    the start, emcee to convergence with the HDF5 chain, the summary), repeated."""
    from naraehon_fit._posterior import sample_posterior

    cfg, res = fitted
    rows = []
    for r in range(repeats):
        t = time.perf_counter()
        post = sample_posterior(res, cfg.posterior, out_dir=out_root / f"gunjo{r}", fit_options=cfg.fit)
        wall = time.perf_counter() - t
        c = post.chain
        sampler_s = c.timings["setup_s"] + c.timings["sampling_s"]
        rows.append({
            "wall_s": wall, "refit_s": wall - sampler_s - post.timings["summary_s"], "start_s": c.timings["setup_s"],
            "sampling_s": c.timings["sampling_s"], "summary_s": post.timings["summary_s"],
            "ms_per_step": 1e3 * c.timings["sampling_s"] / c.samples.shape[0],
            "min_ess_reported": post.min_ess, "min_ess_theta": float(np.min(post.ess)), "max_tau": float(np.max(post.tau)),
            "converged": bool(post.converged), "steps": int(c.samples.shape[0]), "walkers": int(c.samples.shape[1]),
            "ndim": int(c.samples.shape[2]), "acceptance": float(np.mean(c.acceptance)),
            "emcee_ess_per_s": float(np.min(post.ess)) / sampler_s,
        })
    keys = [k for k in rows[0] if isinstance(rows[0][k], float)]
    return {"runs": rows, "summary": {k: _stats([r[k] for r in rows]) for k in keys},
            "target": "ESS >= 1000 for every reported parameter in <= 60 s"}


def bench_vectorize(lp, theta0, steps: int, repeats: int) -> dict:
    """emcee for a fixed number of steps, walkers in one vmapped call per half-ensemble vs one jitted call per
    walker, on the same log-density (compiled before timing)."""
    from naraehon_fit._posterior import run_emcee
    from naraehon_fit._posterior_options import PosteriorOptions

    opts = PosteriorOptions(convergence={"check_every": max(10, steps), "max_steps": steps})
    out = {}
    for vec in (True, False):
        run_emcee(lp, theta0, opts, vectorize=vec, max_steps=10)  # compile
        ts = []
        for _ in range(repeats):
            ch = run_emcee(lp, theta0, opts, vectorize=vec, max_steps=steps)
            ts.append(ch.timings["sampling_s"] / steps)
        out["vectorized" if vec else "one_walker_at_a_time"] = {"s_per_step": _stats(ts), "walkers": ch.extra["walkers"]}
    out["speedup"] = out["one_walker_at_a_time"]["s_per_step"]["median"] / out["vectorized"]["s_per_step"]["median"]
    out["target"] = ">= 10x"
    return out


def bench_nuts(lp, theta0, repeats: int, smoke: bool) -> dict:
    """NUTS (blackjax) on the same log-density: wall time (compilation included: run_nuts traces a new programme
    per call), min ESS over the sampled parameters, R-hat."""
    from naraehon_fit._posterior import _tau, run_nuts
    from naraehon_fit._posterior_options import PosteriorOptions

    opts = PosteriorOptions(sampler="nuts", nuts={"chains": 2, "warmup": 30, "samples": 30}) if smoke else \
        PosteriorOptions(sampler="nuts")
    rows = []
    for r in range(repeats):
        t = time.perf_counter()
        chn = run_nuts(lp, theta0, opts.model_copy(update={"seed": r}))
        wall = time.perf_counter() - t
        essn = float(np.min(chn.samples.shape[0] * chn.samples.shape[1] / _tau(chn.samples)))
        rows.append({"wall_s": wall, "min_ess": essn, "ess_per_s": essn / wall, "converged": chn.converged,
                     "rhat_max": chn.extra["rhat_max"], "divergences": chn.extra["divergences"],
                     "mean_integration_steps": chn.extra["mean_integration_steps"]})
    return {"runs": rows, "summary": {f: _stats([r[f] for r in rows]) for f in ("wall_s", "min_ess", "ess_per_s")},
            "settings": opts.nuts.model_dump()}


def bench_emcee_small(lp, theta0, repeats: int) -> dict:
    """--smoke only: emcee to a tiny cap on the small problem (the gunjo rows give emcee's ESS/s otherwise)."""
    from naraehon_fit._posterior import _tau, run_emcee
    from naraehon_fit._posterior_options import PosteriorOptions

    o = PosteriorOptions(convergence={"check_every": 50, "max_steps": 100})
    rows = []
    for r in range(repeats):
        t = time.perf_counter()
        ch = run_emcee(lp, theta0, o.model_copy(update={"seed": r}))
        wall = time.perf_counter() - t
        x = ch.samples[int(ch.extra["burn_in"]):]
        ess = float(np.min(x.shape[0] * x.shape[1] / _tau(x)))
        rows.append({"wall_s": wall, "min_ess": ess, "ess_per_s": ess / wall, "converged": ch.converged})
    return {"runs": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="tiny problem and chains (a test runs this)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=200, help="steps of the vectorize comparison")
    ap.add_argument("--skip", nargs="*", default=[], choices=["gunjo", "vectorize", "ess"])
    ap.add_argument("--problem", choices=["gunjo", "small"], default="gunjo",
                    help="problem of the vectorize and ESS/s comparisons (small: the 8-parameter SYNTHETIC case)")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    import tempfile

    repeats = 1 if a.smoke else a.repeats
    result = {"machine": _machine(), "smoke": a.smoke}
    lp, theta0, label, fitted = _problem(a.smoke or a.problem == "small")
    result["problem"] = label
    with tempfile.TemporaryDirectory() as tmp:
        if "gunjo" not in a.skip and not a.smoke:
            result["gunjo"] = bench_gunjo(repeats, pathlib.Path(tmp), fitted)
        if "vectorize" not in a.skip:
            result["vectorize"] = bench_vectorize(lp, theta0, 20 if a.smoke else a.steps, repeats)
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
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
