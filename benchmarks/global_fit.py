"""The global search of the fit (issue 18, section 1): noise-free truths of the package's own model, fitted with
default settings, with the search on and off.

Each case is drawn from :func:`naraehon_fit.physics.pigment.predict_spectrum` at stated parameters (smooth
sigma_a(lambda) bands, power-law sigma_s'(lambda)) and fitted by :func:`naraehon_fit.fit.fit_pigment` from the
spectra alone. Reported per case and setting: the status (or the FitFailed message), the worst relative error and
the worst per-spectrum relative RMS of the fitted spectra, the recovered scalars against the truth, the cost, and
the process CPU time of the first fit (tracing + compiling + running) and the median wall time of warm repeats
(the persistent compilation cache and the program cache on, in a temporary folder, as on the command line).

``--alternatives`` measures the design stage alone on every case: how many of the design points' short solves
end in the global basin (relative RMS <= 1e-5) for profile-only, mixed and free short solves.

``--configs`` times the command line (``python -m naraehon_fit_cli --config X --no-posterior``) on the shipped
gunjo and malachite configs with the search off and on, side by side: one cold run (empty caches) and
``--repeats`` warm runs each, and reads the fit's cost back from fit.json.

    python -m benchmarks.global_fit [--cases issue,power-wide,...] [--repeats 3] [--alternatives] [--configs]
        [--off] [--json PATH]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from typing import Any

import numpy as np
import yaml

os.environ.setdefault("NARAEHON_FIT_CACHE_DIR", tempfile.mkdtemp(prefix="global_fit_cache_"))

import jax
import jax.numpy as jnp

from naraehon_fit.errors import FitFailed, FitWarning
from naraehon_fit.fit import fit_pigment, prepare
from naraehon_fit.fit.global_search import _design_theta, design_box, halton, profile_solver
from naraehon_fit.fit.options import FitOptions, GlobalSearch, ModelOptions
from naraehon_fit.fit.start import start_theta
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.pigment import PigmentParameters, predict_spectrum
from naraehon_fit.spectra.measurement import Measurement
from naraehon_fit.startup.jax_cache import enable_compilation_cache

WL = np.arange(400.0, 701.0, 10.0)
REPO = pathlib.Path(__file__).resolve().parents[1]


@dataclasses.dataclass(frozen=True)
class Case:
    """A noise-free truth: grain law, sizes (µm), geometry, scalars and the spectral shapes."""

    name: str
    law: str
    sizes_um: tuple[float, ...]
    geometry: Geometry
    scalars: dict[str, float]
    bands: tuple[tuple[float, float, float], ...]  # sigma_a = a0 + sum A exp(-((lambda - c)/w)^2 / 2), mm^-1
    a0: float
    s0: float  # sigma_s' = s0 (lambda / 550 nm)^-b at d_ref, mm^-1
    b: float
    eta_model: str = "scalar"

    def model(self) -> ModelOptions:
        return ModelOptions(grain_law=self.law, eta_model=self.eta_model)  # pyright: ignore[reportArgumentType]

    def params(self) -> PigmentParameters:
        sa = self.a0 + sum(amp * np.exp(-0.5 * ((WL - c) / w) ** 2) for amp, c, w in self.bands)
        ss = self.s0 * (WL / 550.0) ** -self.b
        sc = self.scalars
        if self.eta_model == "cauchy":
            eta = jnp.asarray(sc["eta_A"] + sc["eta_B"] / (WL * 1e-3) ** 2)
        else:
            eta = jnp.asarray(sc["eta"])
        return PigmentParameters(
            sigma_a=jnp.asarray(sa),
            sigma_s_prime=jnp.asarray(ss),
            eta=eta,
            m_ref=jnp.asarray(sc["m_ref"]),
            beta=jnp.asarray(sc["beta"]),
            k=jnp.asarray(sc.get("k", 1.0)),
            gamma=jnp.asarray(sc.get("gamma", 0.0)),
            d_ref_um=min(self.sizes_um),
        )

    def measurements(self) -> list[Measurement]:
        p = self.params()
        return [
            Measurement(WL, np.asarray(predict_spectrum(p, self.geometry, d, self.law)), self.geometry, grain_size_um=d)
            for d in self.sizes_um
        ]


CASES = {
    "issue": Case(  # issue 18 section 1: the case reported converged 3 % away from its data
        "issue",
        "scattering",
        (5.0, 10.0, 25.0, 50.0, 100.0),
        Geometry(incidence_deg=45.0, view_deg=0.0, spot_radius_mm=0.5),
        {"eta": 1.6, "m_ref": 0.3, "beta": 0.4, "gamma": 1.0},
        ((12.0, 620.0, 50.0), (5.0, 420.0, 30.0)),
        0.05,
        80.0,
        0.7,
    ),
    "power-wide": Case(
        "power-wide",
        "power",
        (3.0, 20.0, 130.0, 500.0),
        Geometry(incidence_deg=30.0, view_deg=0.0, spot_radius_mm=None),
        {"eta": 1.8, "m_ref": 0.15, "beta": -0.8, "k": 0.7},
        ((20.0, 450.0, 45.0), (30.0, 690.0, 70.0)),
        0.03,
        150.0,
        0.5,
    ),
    "paper-hemispherical": Case(
        "paper-hemispherical",
        "paper",
        (5.0, 10.0, 20.0, 40.0, 80.0, 160.0),
        Geometry(incidence_deg=8.0, view_deg=0.0, kind="hemispherical"),
        {"eta": 1.5, "m_ref": 0.5, "beta": 0.2},
        ((8.0, 405.0, 40.0), (40.0, 610.0, 45.0)),
        0.02,
        60.0,
        0.3,
    ),
    "cauchy-spot": Case(
        "cauchy-spot",
        "scattering",
        (2.5, 19.2, 136.0, 548.0),
        Geometry(incidence_deg=30.0, view_deg=0.0, spot_radius_mm=1.0),
        {"eta_A": 1.7, "eta_B": 0.012, "m_ref": 0.1, "beta": -1.0, "gamma": 1.3},
        ((18.0, 445.0, 40.0), (40.0, 640.0, 45.0)),
        0.04,
        300.0,
        0.8,
        "cauchy",
    ),
}


def _scalars_of(result) -> dict[str, float]:
    return {
        k: float(result.quantities[k].value)
        for k in ("eta", "eta_A", "eta_B", "m_ref", "beta", "k", "gamma")
        if k in result.quantities
    }


def fit_case(case: Case, fit: FitOptions, repeats: int) -> dict[str, Any]:
    """Fit ``case`` with ``fit``: status, accuracy, scalars, first-fit CPU time and warm wall times."""
    ms = case.measurements()
    row: dict[str, Any] = {"case": case.name, "global_search": fit.global_search.model_dump()}
    cpu = time.process_time()
    wall = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", FitWarning)
            result = fit_pigment(ms, case.model(), fit)
    except FitFailed as e:
        row.update(status=f"FitFailed ({e.status})", message=str(e)[:300])
        return row
    row["first_cpu_s"] = time.process_time() - cpu
    row["first_wall_s"] = time.perf_counter() - wall
    warm = []
    for _ in range(repeats):
        t = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FitWarning)
            fit_pigment(ms, case.model(), fit)
        warm.append(time.perf_counter() - t)
    y = result.problem.y
    rel = result.model_spectra / y - 1.0
    row.update(
        status=result.report.status,
        best_start=result.report.best_run.origin,
        cost=result.cost,
        max_rel_error=float(np.max(np.abs(rel))),
        max_rel_rms=float(np.max(np.sqrt(np.mean(rel**2, axis=1)))),
        scalars=_scalars_of(result),
        truth=case.scalars,
        warm_wall_s={"median": statistics.median(warm), "min": min(warm), "max": max(warm), "runs": len(warm)}
        if warm
        else None,
        warnings=[str(w.message)[:120] for w in caught],
    )
    return row


def design_alternatives(case: Case, points: int = 64, steps: int = 20) -> dict[str, Any]:
    """How many design points' short solves reach the global basin, for several profile/free splits."""
    fit = FitOptions()
    prob = prepare(case.measurements(), case.model(), fit)
    y, w = jnp.asarray(prob.y), jnp.asarray(prob.weight)
    names, lo, hi = design_box(prob)
    u = jnp.asarray(lo + (hi - lo) * halton(points, len(names)))
    out: dict[str, Any] = {"case": case.name, "points": points, "steps": steps}
    for profile_steps in (steps, steps // 2, 0):
        run = profile_solver(prob, steps, profile_steps)

        def batch(y, w, u, run=run):
            template = start_theta(prob, fit, y)
            return jax.vmap(lambda ui: run(_design_theta(prob, fit, y, template, names, ui), y, w))(u)

        f = jax.jit(batch)
        cpu = time.process_time()
        _, costs = jax.block_until_ready(f(y, w, u))
        first = time.process_time() - cpu
        t = time.perf_counter()
        jax.block_until_ready(f(y, w, u))
        again = time.perf_counter() - t
        rms = np.sqrt(2.0 * np.asarray(costs) / prob.n_data) / float(np.mean(prob.y))
        out[f"profile_{profile_steps}_of_{steps}"] = {
            "in_global_basin": int(np.sum(rms <= 1e-5)),
            "best_rel_rms": float(np.min(rms)),
            "first_cpu_s": first,
            "run_s": again,
        }
    return out


def _config_copy(config: pathlib.Path, where: pathlib.Path, search: dict[str, Any]) -> pathlib.Path:
    """``config`` with an absolute data root, its output in ``where`` and ``fit.global_search`` set."""
    doc = yaml.safe_load(config.read_text())
    doc["data_root"] = str((config.parent / doc["data_root"]).resolve())
    doc["output"] = str(where / "out")
    doc.setdefault("fit", {})["global_search"] = search
    path = where / config.name
    path.write_text(yaml.safe_dump(doc))
    return path


def time_config(config: pathlib.Path, search: dict[str, Any], repeats: int) -> dict[str, Any]:
    """Cold and warm wall times of the command-line fit of ``config`` with ``fit.global_search = search``."""
    with tempfile.TemporaryDirectory(prefix="global_fit_cli_") as tmp:
        where = pathlib.Path(tmp)
        path = _config_copy(config, where, search)
        env = {**os.environ, "NARAEHON_FIT_CACHE_DIR": str(where / "cache")}
        cmd = [sys.executable, "-m", "naraehon_fit_cli", "--config", str(path), "--no-posterior", "--quiet"]
        times = []
        for _ in range(repeats + 1):
            t = time.perf_counter()
            run = subprocess.run(cmd, env=env, check=False, capture_output=True, text=True, cwd=REPO)
            times.append(time.perf_counter() - t)
            if run.returncode != 0:  # a failed fit (FitFailed: exit 1) is a result too
                return {
                    "config": config.name,
                    "global_search": search,
                    "exit": run.returncode,
                    "cold_s": times[0],
                    "stderr": " ".join(run.stderr.split())[-400:],
                }
        doc = json.loads((where / "out" / "fit.json").read_text())
    warm = times[1:]
    return {
        "config": config.name,
        "global_search": search,
        "cold_s": times[0],
        "warm_s": {"median": statistics.median(warm), "min": min(warm), "max": max(warm), "runs": len(warm)},
        "cost": doc["statistics"]["cost"],
        "median_delta_e2000": doc["statistics"]["median_delta_e2000"],
        "best_start": next(
            (
                run.get("origin")
                for run in doc["solver"]["per_start"]
                if run["start"] == doc["solver"]["best_start"] and run["solver"] == doc["solver"]["solver"]
            ),
            None,
        ),
        "warnings": doc.get("warnings", []),
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--alternatives", action="store_true")
    ap.add_argument("--off", action="store_true", help="also fit with fit.global_search.points = 0")
    ap.add_argument("--configs", action="store_true", help="time the command line on gunjo and malachite")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    enable_compilation_cache()
    report: dict[str, Any] = {"machine": f"{os.cpu_count()} cores (shared)", "fits": [], "alternatives": []}
    if args.configs:
        report["configs"] = []
        for name in ("gunjo.yaml", "malachite_usgs.yaml"):
            for search in ({"points": 0}, {}):
                report["configs"].append(time_config(REPO / "configs" / name, search, args.repeats))
                print(json.dumps(report["configs"][-1]), flush=True)
        args.cases = ""
    for name in filter(None, args.cases.split(",")):
        case = CASES[name]
        if args.alternatives:
            report["alternatives"].append(design_alternatives(case))
            print(json.dumps(report["alternatives"][-1]), flush=True)
            continue
        settings = [FitOptions()] + ([FitOptions(global_search=GlobalSearch(points=0))] if args.off else [])
        for fit in settings:
            report["fits"].append(fit_case(case, fit, args.repeats))
            print(json.dumps(report["fits"][-1]), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(report, fh, indent=1)
    return report


if __name__ == "__main__":
    main()
