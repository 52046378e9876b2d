"""Peak memory and warm solve time of the gunjo fit against its number of wavelengths (issue 19 §2, §4).

Each case is one ``fit-pigment --no-posterior`` process on a copy of ``configs/gunjo.yaml`` whose grid and
spectral basis are changed (31 wavelengths with the shipped B-spline basis; 31, 101 and 401 wavelengths with one
alpha' per wavelength, ``spectral_basis: grid``, the issue's case), with the default linear solves (``auto``: the
bordered block elimination of :mod:`naraehon_fit.fit.bordered` where the problem has per-wavelength blocks) and,
side by side, with ``fit.linear_solver: dense`` (optimistix's QR and SVD). Each case runs once
cold (a fresh compilation cache) and ``--repeats`` times warm on that cache; reported per case: the peak resident
set size of the cold and of the warm processes (``ru_maxrss`` of each child, from ``wait4``, MiB), the median (and
range) of fit.json's ``timings.solve_s`` over the warm runs, the solver steps of all runs and the time per step,
and the exponent of solve time in wavelengths between consecutive grid cases. Targets: peak RSS <= 1.5 GB; solve time
growing as wavelengths^1.15 or less from 31 to 401; the 401-wavelength solve warm <= 4 s.

    python -m benchmarks.memory [--cases bspline-31,grid-31,grid-101,grid-401,grid-31-dense,grid-101-dense]
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import pathlib
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import yaml

REPO = pathlib.Path(__file__).resolve().parents[1]
CASES = {
    "bspline-31": ("bspline", 10.0, "auto"),
    "grid-31": ("grid", 10.0, "auto"),
    "grid-101": ("grid", 3.0, "auto"),
    "grid-401": ("grid", 0.75, "auto"),
    "grid-31-dense": ("grid", 10.0, "dense"),
    "grid-101-dense": ("grid", 3.0, "dense"),
    "grid-401-dense": ("grid", 0.75, "dense"),
}
#: the cases run by default (the dense 401-wavelength case takes minutes: ask for it by name)
DEFAULT_CASES = ("bspline-31", "grid-31", "grid-101", "grid-401", "grid-31-dense", "grid-101-dense")


def _config(tmp: pathlib.Path, basis: str, step: float, linear_solver: str) -> pathlib.Path:
    src = REPO / "configs" / "gunjo.yaml"
    doc = yaml.safe_load(src.read_text(encoding="utf-8"))
    doc["data_root"] = str((src.parent / doc["data_root"]).resolve())
    doc["model"]["spectral_basis"] = basis
    if basis == "grid":
        doc["model"].pop("n_basis", None)
    doc["fit"]["wavelength_nm"] = {"start": 400, "stop": 700, "step": step}
    doc["fit"]["linear_solver"] = linear_solver
    path = tmp / f"gunjo-{basis}-{step:g}-{linear_solver}.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


def _run(config: pathlib.Path, out: pathlib.Path, cache: pathlib.Path) -> tuple[float, float, dict]:
    """(wall s, peak RSS MiB of the child, fit.json timings)."""
    env = {**os.environ, "NARAEHON_FIT_CACHE_DIR": str(cache)}
    cmd = [sys.executable, "-m", "naraehon_fit_cli", "--config", str(config), "--out", str(out), "--no-posterior"]
    t0 = time.perf_counter()
    with tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=err, cwd=REPO)
        # this child's own resource usage (wait4), not the largest child so far
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        code = os.waitstatus_to_exitcode(status)
        if code != 0:
            err.seek(0)
            raise RuntimeError(f"{config.name}: exit {code}\n{err.read().decode(errors='replace')[-2000:]}")
    doc = json.loads((out / "fit.json").read_text(encoding="utf-8"))
    return wall, usage.ru_maxrss / 1024.0, doc.get("timings", {})


def _case(tmp: pathlib.Path, name: str, repeats: int) -> dict:
    """One case: a cold run, then ``repeats`` warm runs on its compilation cache."""
    basis, step, linear_solver = CASES[name]
    cfg = _config(tmp, basis, step, linear_solver)
    cache = tmp / f"cache-{name}"
    cold = _run(cfg, tmp / f"out-{name}-cold", cache)
    warm = [_run(cfg, tmp / f"out-{name}-warm{i}", cache) for i in range(repeats)]
    doc = json.loads((tmp / f"out-{name}-warm0" / "fit.json").read_text(encoding="utf-8"))
    steps = sum(run["steps"] for run in doc["solver"]["per_start"])
    solve = [w[2].get("solve_s", float("nan")) for w in warm]
    return {
        "name": name,
        "n_wl": len(range(round(300 / step) + 1)),
        "cold": cold,
        "warm_wall": statistics.median(w[0] for w in warm),
        "solve": statistics.median(solve),
        "solve_range": (min(solve), max(solve)),
        "steps": steps,
        "rss": (cold[1], max(w[1] for w in warm)),
    }


def _report(rows: list[dict], load0) -> None:
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} logical cores; load average "
        f"before {load0[0]:.2f}, after {os.getloadavg()[0]:.2f}"
    )
    print(
        "| case | wavelengths | cold wall s | warm wall s (median) | warm solve s (median, min-max) | solver steps "
        "| ms per step | peak RSS MiB (cold, warm) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for c in rows:
        lo, hi = c["solve_range"]
        per_step = 1e3 * c["solve"] / max(c["steps"], 1)
        print(
            f"| {c['name']} | {c['n_wl']} | {c['cold'][0]:.1f} | {c['warm_wall']:.1f} | {c['solve']:.2f} "
            f"({lo:.2f}-{hi:.2f}) | {c['steps']} | {per_step:.1f} | {c['rss'][0]:.0f}, {c['rss'][1]:.0f} |"
        )
    for suffix in ("", "-dense"):
        grid = [(c["n_wl"], c["solve"]) for c in rows if c["name"] == f"grid-{c['n_wl']}{suffix}"]
        for (n1, t1), (n2, t2) in itertools.pairwise(grid):
            exponent = math.log(t2 / t1) / math.log(n2 / n1)
            print(f"solve time exponent{suffix or ' (auto)'} {n1} -> {n2} wavelengths: {exponent:.2f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--cases", default=",".join(DEFAULT_CASES), help=f"comma-separated, of {', '.join(CASES)}")
    ap.add_argument("--repeats", type=int, default=3, help="warm runs per case (their median is reported)")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="nf_memory_") as tmp_s:
        rows = [_case(pathlib.Path(tmp_s), name, args.repeats) for name in args.cases.split(",")]
    _report(rows, load0)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
