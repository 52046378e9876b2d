"""Wall time of the command line fit (issue 4, section 6), measured side by side with its floor.

* floor: ``python -c "import jax"`` (starting Python and importing JAX), the least a command-line run costs;
* cold: ``fit-pigment --config configs/gunjo.yaml --no-posterior`` with an empty persistent compilation cache
  (compilation included);
* warm: the same with the cache filled by a previous run;
* warm, one process: the same with ``NARAEHON_FIT_HELPER=0`` (no colour helper process: colour-science and
  matplotlib imported after JAX, in the same process), side by side with the warm runs.

The command is the installed ``fit-pigment`` (``python -m naraehon_fit_cli``, the launcher that starts the colour
helper process), as a user runs it.

Medians of ``--repeats`` runs with min/max. ``--smoke`` runs one of each on a reduced config (5 grains, 50 nm
grid) for the test suite.

    python -m benchmarks.bench_fit [--smoke] [--repeats N] [--config PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import yaml

REPO = pathlib.Path(__file__).resolve().parents[1]


def _timed(cmd: list[str], env: dict) -> float:
    t = time.perf_counter()
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=REPO, check=False)
    dt = time.perf_counter() - t
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return dt


def _stats(xs: list[float]) -> dict:
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs), "runs": len(xs)}


def _smoke_config(tmp: pathlib.Path, config: pathlib.Path) -> pathlib.Path:
    doc = yaml.safe_load(config.read_text())
    doc["data_root"] = str((config.parent / doc["data_root"]).resolve())
    doc["measurements"] = doc["measurements"][::2]  # 5 grains on a 50 nm grid: small, and the fit converges
    doc["fit"] = {"wavelength_nm": {"start": 400, "stop": 700, "step": 50}}
    # alpha' per wavelength: 7 wavelengths are too few for the config's B-spline
    doc["model"] = {k: v for k, v in doc.get("model", {}).items() if k not in ("spectral_basis", "n_basis")}
    p = tmp / "smoke.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def run(smoke: bool = False, repeats: int = 5, config: str = "configs/gunjo.yaml") -> dict:
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bench_fit_"))
    try:
        cfg = REPO / config
        if smoke:
            cfg = _smoke_config(tmp, cfg)
            repeats = 1
        exe = [sys.executable, "-m", "naraehon_fit_cli"]
        fit_cmd = exe + ["--config", str(cfg), "--no-posterior", "--quiet", "--out", str(tmp / "out")]
        env = dict(os.environ)
        floor, cold, warm, warm_single = [], [], [], []
        load_start = "/".join(f"{x:.1f}" for x in os.getloadavg())
        for i in range(repeats):
            floor.append(_timed([sys.executable, "-c", "import jax"], env))
            cache = tmp / f"cache{i}"
            env_c = {**env, "NARAEHON_FIT_CACHE_DIR": str(cache)}
            cold.append(_timed(fit_cmd, env_c))
            warm.append(_timed(fit_cmd, env_c))
            warm_single.append(_timed(fit_cmd, {**env_c, "NARAEHON_FIT_HELPER": "0"}))
            warm_doc = json.loads((tmp / "out" / "fit.json").read_text())
            warm.append(_timed(fit_cmd, env_c))  # again, so that fit.json below is a helper run's
            shutil.rmtree(cache, ignore_errors=True)
        doc = json.loads((tmp / "out" / "fit.json").read_text())
        out = {
            "config": config,
            "smoke": smoke,
            "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, {platform.python_version()}",
            "load_average_start": load_start,
            "floor_import_jax_s": _stats(floor),
            "cold_s": _stats(cold),
            "warm_s": _stats(warm),
            "warm_one_process_s": _stats(warm_single),
            "warm_over_floor": statistics.median(warm) / statistics.median(floor),
            "warm_one_process_over_floor": statistics.median(warm_single) / statistics.median(floor),
            "cold_over_floor": statistics.median(cold) / statistics.median(floor),
            "targets": "cold <= 6 s wall; warm <= 2x floor (issue 4 section 6)",
            "cold_target_met": statistics.median(cold) <= 6.0,
            "warm_target_met": statistics.median(warm) <= 2.0 * statistics.median(floor),
            "load_average_end": "/".join(f"{x:.1f}" for x in os.getloadavg()),
            "converged": doc.get("converged"),
            "solver": {k: doc["solver"].get(k) for k in ("solver", "solvers_run", "rho_dt", "steps", "status")},
            "solver_steps": doc["solver"]["steps"],
            "fit_timings_last_warm": doc["timings"],
            "fit_timings_last_warm_one_process": warm_doc["timings"],
        }
        return out
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--config", default="configs/gunjo.yaml")
    args = ap.parse_args(argv)
    print(json.dumps(run(args.smoke, args.repeats, args.config), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
