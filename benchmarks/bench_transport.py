"""Warm fit time with ``model.transport: adding_doubling`` against the dipole (issue 15 §4), side by side.

``configs/gunjo.yaml`` has a finite spot (0.5 mm radius), which adding-doubling does not model (wide illumination
only). The case here is therefore the gunjo example under wide illumination: its 9 grains, its model options
(grain law ``scattering``, alpha' on a 12-coefficient B-spline, sigma_s' bounds) and fit grid (400-700 nm every
10 nm), with SYNTHETIC noise-free spectra made by each transport from the synthetic truth (the std of the noise
model as weights), so that each fit recovers its own truth.

"warm": a fresh process that calls :func:`naraehon_fit.fit_pigment` with JAX's persistent compilation cache and the
traced-program cache filled by a previous process (as the command line runs); the time is that of the call,
which for adding-doubling includes building the level's interpolant (24 solver calls, once per process and
incidence). Medians of ``--repeats`` processes with min-max.

    python -m benchmarks.bench_transport [--repeats N]
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile

REPO = pathlib.Path(__file__).resolve().parents[1]

_CHILD = r"""
import dataclasses, json, sys, time
import numpy as np
from naraehon_fit.startup.jax_cache import enable_compilation_cache
enable_compilation_cache()
from naraehon_fit import synth
from naraehon_fit.config import load_config
from naraehon_fit.fit import fit_pigment
from naraehon_fit.physics.pigment import predict_spectrum

transport = sys.argv[1]
cfg = load_config("configs/gunjo.yaml")
wl = np.arange(400.0, 700.1, 10.0)
ms, _ = synth.make_series("gunjo-artificial", noise=False, seed=0, wavelength_nm=wl)
params = synth.truth_parameters("gunjo-artificial", wl)
data = json.load(open(sys.argv[2]))
ms = [dataclasses.replace(m, geometry=dataclasses.replace(m.geometry, spot_radius_mm=None),
                          values=np.asarray(data[str(i)])) for i, m in enumerate(ms)]
model = cfg.model.model_copy(update={"transport": transport})
t = time.perf_counter()
r = fit_pigment(ms, model, cfg.fit)
dt = time.perf_counter() - t
rel = r.model_spectra / r.problem.y - 1.0
print(json.dumps({"seconds": dt, "converged": bool(r.converged), "rel_rms": float(np.sqrt(np.mean(rel ** 2)))}))
"""

_DATA = r"""
import dataclasses, json, sys
import numpy as np
from naraehon_fit import synth
from naraehon_fit.physics.pigment import predict_spectrum
wl = np.arange(400.0, 700.1, 10.0)
ms, _ = synth.make_series("gunjo-artificial", noise=False, seed=0, wavelength_nm=wl)
params = synth.truth_parameters("gunjo-artificial", wl)
out = {}
for i, m in enumerate(ms):
    g = dataclasses.replace(m.geometry, spot_radius_mm=None)
    out[str(i)] = np.asarray(predict_spectrum(params, g, m.grain_size_um, "scattering", transport=sys.argv[1])).tolist()
json.dump(out, open(sys.argv[2], "w"))
"""


def _run(code: str, args: list[str], env: dict) -> str:
    r = subprocess.run(
        [sys.executable, "-c", code, *args], check=False, env=env, cwd=REPO, capture_output=True, text=True
    )
    if r.returncode != 0:
        raise RuntimeError(r.stderr[-3000:])
    return r.stdout.strip().splitlines()[-1] if r.stdout.strip() else ""


def measure(transport: str, repeats: int, tmp: pathlib.Path) -> dict:
    """Cold run (fills the caches), then ``repeats`` warm runs of ``transport``."""
    env = {**os.environ, "NARAEHON_FIT_CACHE_DIR": str(tmp / f"cache-{transport}"), "NARAEHON_FIT_HELPER": "0"}
    data = tmp / f"data-{transport}.json"
    _run(_DATA, [transport, str(data)], env)
    cold = json.loads(_run(_CHILD, [transport, str(data)], env))
    warm = [json.loads(_run(_CHILD, [transport, str(data)], env)) for _ in range(repeats)]
    secs = [w["seconds"] for w in warm]
    return {
        "transport": transport,
        "cold_s": cold["seconds"],
        "warm_median_s": statistics.median(secs),
        "warm_min_s": min(secs),
        "warm_max_s": max(secs),
        "runs": repeats,
        "converged": all(w["converged"] for w in [cold, *warm]),
        "rel_rms": max(w["rel_rms"] for w in [cold, *warm]),
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--transports", nargs="+", default=["dipole", "adding_doubling"])
    args = ap.parse_args(argv)
    print("| transport | cold s | warm median s | warm min-max s | converged | residual rel. RMS |")
    print("|---|---|---|---|---|---|", flush=True)
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for t in args.transports:
            r = measure(t, args.repeats, pathlib.Path(d))
            rows.append(r)
            print(
                f"| {r['transport']} | {r['cold_s']:.2f} | {r['warm_median_s']:.2f} | {r['warm_min_s']:.2f}-"
                f"{r['warm_max_s']:.2f} | {r['converged']} | {r['rel_rms']:.1e} |",
                flush=True,
            )
    if len(rows) == 2:
        print(
            f"ratio {rows[1]['transport']} / {rows[0]['transport']} (warm medians): "
            f"{rows[1]['warm_median_s'] / rows[0]['warm_median_s']:.2f}"
        )


if __name__ == "__main__":
    main()
