"""Peak memory and warm solve time of the gunjo fit against its number of wavelengths (issue 19 §2, §4).

Each case is one ``fit-pigment --no-posterior`` process on a copy of ``configs/gunjo.yaml`` whose grid and
spectral basis are changed (31 wavelengths with the shipped B-spline basis; 31, 101 and 401 wavelengths with one
alpha' per wavelength, ``spectral_basis: grid``, the issue's case). The process runs twice with the compilation
cache of the first (the second is the warm run); reported per case: the peak resident set size of the warm and
of the cold process (``ru_maxrss`` of the child, MiB), fit.json's ``timings.solve_s`` of the warm run, and the
exponent of solve time in wavelengths between consecutive grid cases. Targets: peak RSS <= 1.5 GB; solve time
growing as wavelengths^1.15 or less from 31 to 401; the 401-wavelength solve warm <= 4 s.

    python -m benchmarks.memory [--cases bspline-31,grid-31,grid-101,grid-401]
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import pathlib
import platform
import resource
import subprocess
import sys
import tempfile
import time

import yaml

REPO = pathlib.Path(__file__).resolve().parents[1]
CASES = {
    "bspline-31": ("bspline", 10.0),
    "grid-31": ("grid", 10.0),
    "grid-101": ("grid", 3.0),
    "grid-401": ("grid", 0.75),
}


def _config(tmp: pathlib.Path, basis: str, step: float) -> pathlib.Path:
    src = REPO / "configs" / "gunjo.yaml"
    doc = yaml.safe_load(src.read_text(encoding="utf-8"))
    doc["data_root"] = str((src.parent / doc["data_root"]).resolve())
    doc["model"]["spectral_basis"] = basis
    if basis == "grid":
        doc["model"].pop("n_basis", None)
    doc["fit"]["wavelength_nm"] = {"start": 400, "stop": 700, "step": step}
    path = tmp / f"gunjo-{basis}-{step:g}.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


def _run(config: pathlib.Path, out: pathlib.Path, cache: pathlib.Path) -> tuple[float, float, dict]:
    """(wall s, peak RSS MiB of the child, fit.json timings)."""
    env = {**os.environ, "NARAEHON_FIT_CACHE_DIR": str(cache)}
    cmd = [sys.executable, "-m", "naraehon_fit_cli", "--config", str(config), "--out", str(out), "--no-posterior"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    # a fresh child per run; ru_maxrss of RUSAGE_CHILDREN is the largest child so far, so run the larger last
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False, cwd=REPO)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{config.name}: exit {proc.returncode}\n{proc.stderr[-2000:]}")
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    doc = json.loads((out / "fit.json").read_text(encoding="utf-8"))
    return wall, max(peak, before) / 1024.0, doc.get("timings", {})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES))
    args = ap.parse_args(argv)
    names = args.cases.split(",")
    load0 = os.getloadavg()
    rows = []
    with tempfile.TemporaryDirectory(prefix="nf_memory_") as tmp_s:
        tmp = pathlib.Path(tmp_s)
        for name in names:
            basis, step = CASES[name]
            cfg = _config(tmp, basis, step)
            cache = tmp / f"cache-{name}"
            # each case in its own pair of children, so that ru_maxrss (the largest child so far) is this case's
            # only when the cases run in increasing size: the order of CASES
            cold = _run(cfg, tmp / f"out-{name}-cold", cache)
            warm = _run(cfg, tmp / f"out-{name}-warm", cache)
            n_wl = len(range(round(300 / step) + 1))
            rows.append((name, n_wl, cold, warm))
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} logical cores; load average "
        f"before {load0[0]:.2f}, after {os.getloadavg()[0]:.2f}"
    )
    print("| case | wavelengths | cold wall s | warm wall s | warm solve s | peak RSS MiB (largest child so far) |")
    print("|---|---|---|---|---|---|")
    for name, n_wl, cold, warm in rows:
        solve = warm[2].get("solve_s", float("nan"))
        print(f"| {name} | {n_wl} | {cold[0]:.1f} | {warm[0]:.1f} | {solve:.2f} | {max(cold[1], warm[1]):.0f} |")
    grid = [(n, w[2].get("solve_s")) for name, n, _, w in rows if name.startswith("grid")]
    for (n1, t1), (n2, t2) in itertools.pairwise(grid):
        if t1 and t2:
            print(f"solve time exponent {n1} -> {n2} wavelengths: {math.log(t2 / t1) / math.log(n2 / n1):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
