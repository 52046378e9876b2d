"""Simulation-based calibration of the posterior (issue 5, section 4; Talts et al. 2018).

For each of N data sets (default 50): theta* is drawn from the prior, SYNTHETIC spectra are generated from it
(the small 4-wavelength, 3-grain problem of naraehon_fit.posterior.cases, a 0.05 mm spot, Gaussian noise of
constant std), the posterior is sampled with emcee to convergence, and for every sampled parameter we record
whether theta* lies inside the central 68% and 95% credible intervals, and its rank among the posterior draws.
A calibrated posterior covers 68% and 95% on average over the prior (target: within +-5 points).

The walkers start in a small ball around the posterior mode found from theta* (as fit-pigment starts from the
mode found from the least-squares solution); the burn-in is discarded. Chains that reach the step cap before the
convergence rule are kept and counted (``converged_fraction``). The log-density is compiled once: the data enter it as
arguments.

    python benchmarks/sbc.py [--datasets 50] [--seed 0] [--max-steps 8000] [--out sbc.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys
import time

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--datasets", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-steps", type=int, default=8000)
    ap.add_argument("--walkers", type=int, default=32)
    ap.add_argument("--spot-mm", type=float, default=0.05)
    ap.add_argument("--std", type=float, default=0.002, help="noise std of the synthetic reflectance factors")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)

    from naraehon_fit.posterior.autocorr import integrated_time as _tau
    from naraehon_fit.posterior.cases import small_problem, with_data
    from naraehon_fit.posterior.density import make_log_posterior
    from naraehon_fit.posterior.emcee import run_emcee
    from naraehon_fit.posterior.options import PosteriorOptions
    from naraehon_fit.posterior.priors import build_prior

    opts = PosteriorOptions(walkers=a.walkers, convergence={"max_steps": a.max_steps, "check_every": 100})
    base, _, _ = small_problem(a.spot_mm)
    base, _ = with_data(base, np.zeros(base.param.size), std=a.std)
    prior = build_prior(base.param, opts.priors)
    lp0 = make_log_posterior(base, prior)
    rng = np.random.default_rng(a.seed)
    truths = prior.sample(rng, a.datasets)
    rows = []
    t0 = time.perf_counter()
    for k, th in enumerate(truths):
        prob, _ = with_data(base, th, std=a.std, seed=a.seed * 100003 + k)
        lp = dataclasses.replace(lp0, problem=prob)  # same compiled functions, new data
        ch = run_emcee(lp, th, opts.model_copy(update={"seed": k}))
        d = int(ch.extra["burn_in"])
        x = ch.samples[d:]
        tau = _tau(x)
        thin = max(1, int(np.min(tau) / 2))
        flat = x[::thin].reshape(-1, x.shape[-1])
        lo68, hi68, lo95, hi95 = np.percentile(flat, [16, 84, 2.5, 97.5], axis=0)
        rank = (flat < th[None]).mean(axis=0)
        rows.append(
            {
                "converged": bool(ch.converged),
                "steps": int(ch.samples.shape[0]),
                "in68": ((lo68 <= th) & (th <= hi68)).tolist(),
                "in95": ((lo95 <= th) & (th <= hi95)).tolist(),
                "rank": rank.tolist(),
                "min_ess": float(np.min(x.shape[0] * x.shape[1] / tau)),
                "max_tau": float(np.max(tau)),
            }
        )
        print(
            f"[{k + 1}/{a.datasets}] converged={ch.converged} steps={ch.samples.shape[0]} "
            f"cov68={np.mean(rows[-1]['in68']):.2f} cov95={np.mean(rows[-1]['in95']):.2f} "
            f"({time.perf_counter() - t0:.0f} s)",
            file=sys.stderr,
            flush=True,
        )
    in68 = np.array([r["in68"] for r in rows])
    in95 = np.array([r["in95"] for r in rows])
    ranks = np.array([r["rank"] for r in rows])
    n = in68.size
    hist = [np.histogram(ranks[:, j], bins=5, range=(0, 1))[0].tolist() for j in range(ranks.shape[1])]
    out = {
        "what": "simulation-based calibration of the emcee posterior on SYNTHETIC data drawn from the prior",
        "problem": f"4 wavelengths x 3 grains, spot {a.spot_mm} mm, noise std {a.std}, {base.param.size} parameters",
        "parameters": list(base.param.names),
        "moves": [m.model_dump(exclude_none=True) for m in opts.moves],
        "walkers": a.walkers,
        "max_steps": a.max_steps,
        "datasets": a.datasets,
        "converged_fraction": float(np.mean([r["converged"] for r in rows])),
        "coverage68": float(in68.mean()),
        "coverage95": float(in95.mean()),
        "coverage68_binomial_se": float(np.sqrt(0.68 * 0.32 / n)),
        "coverage95_binomial_se": float(np.sqrt(0.95 * 0.05 / n)),
        "coverage68_per_parameter": in68.mean(axis=0).tolist(),
        "coverage95_per_parameter": in95.mean(axis=0).tolist(),
        "rank_histograms_5_bins": hist,
        "wall_s": time.perf_counter() - t0,
        "machine": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "load_average_end": os.getloadavg(),
        },
        "rows": rows,
    }
    text = json.dumps(out, indent=1)
    if a.out:
        with open(a.out + ".tmp", "w") as f:
            f.write(text)
        os.replace(a.out + ".tmp", a.out)
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
