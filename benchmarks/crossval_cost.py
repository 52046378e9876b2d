"""Cost of cross-validation against one fit (issue 18 §6), in one process, side by side.

For a config (default: the 4-fraction malachite series, ``configs/malachite_usgs.yaml``): one warm fit
(``fit_pigment``), the batched cross-validation (all folds in one program from the fit's solution,
``cross_validate``'s default) and the looped one (one fit per fold, global search included, ``batched=False``),
each compiled first, then timed ``--runs`` times in turn. Reported: medians with min-max, and the ratio
(fit + cross-validation) / fit, whose target is <= 3.

    python -m benchmarks.crossval_cost [--config configs/malachite_usgs.yaml] [--runs 3]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

import numpy as np

import naraehon_fit  # noqa: F401  (float64)
from naraehon_fit.config import load_config
from naraehon_fit.fit import fit_pigment
from naraehon_fit.fit.crossval import cross_validate


def _spread(xs: list[float]) -> str:
    return f"{statistics.median(xs):.2f} s ({min(xs):.2f}-{max(xs):.2f})"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--config", default="configs/malachite_usgs.yaml")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--json", help="write the raw times here")
    args = ap.parse_args(argv)
    cfg = load_config(args.config)
    ms = cfg.load_measurements(include_held_out=False)
    model, fit = cfg.model, cfg.fit
    load0 = os.getloadavg()

    def one_fit():
        return fit_pigment(ms, model, fit)

    ref = one_fit()  # compiles the fit
    cross_validate(ms, model, fit, reference=ref)  # compiles the folds' program
    cross_validate(ms, model, fit, reference=ref, batched=False)
    times: dict[str, list[float]] = {"fit": [], "cv_batched": [], "cv_looped": []}
    medians: dict[str, list[float]] = {"cv_batched": [], "cv_looped": []}
    for _ in range(args.runs):
        t = time.perf_counter()
        ref = one_fit()
        times["fit"].append(time.perf_counter() - t)
        for key, batched in (("cv_batched", True), ("cv_looped", False)):
            t = time.perf_counter()
            cv = cross_validate(ms, model, fit, reference=ref, batched=batched)
            times[key].append(time.perf_counter() - t)
            medians[key].append(cv.median_delta_e2000)
    ratio = {k: [(f + c) / f for f, c in zip(times["fit"], times[k], strict=True)] for k in medians}
    print(f"{args.config}: {len(ms)} spectra, {args.runs} runs each, in one process")
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} logical cores, Python "
        f"{sys.version.split()[0]}; load average before {load0[0]:.2f}, after {os.getloadavg()[0]:.2f}"
    )
    print("| what | warm s (median, min-max) | (fit + CV) / fit | median ΔE2000 left out |")
    print("|---|---|---|---|")
    print(f"| one fit | {_spread(times['fit'])} | 1 | |")
    for key, name in (("cv_batched", "CV, batched folds (default)"), ("cv_looped", "CV, one fit per fold")):
        r = ratio[key]
        print(
            f"| {name} | {_spread(times[key])} | {statistics.median(r):.2f} ({min(r):.2f}-{max(r):.2f}) | "
            f"{np.median(medians[key]):.3f} |"
        )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"times": times, "ratio": ratio, "median_delta_e2000": medians}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
