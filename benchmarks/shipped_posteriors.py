"""The posterior of every shipped config, run as a user would (issue 19 §5).

    python -m benchmarks.shipped_posteriors [--only gunjo,rokusho] [--timeout 900] [--out DIR]

Per config: ``fit-pigment --config configs/X.yaml --out DIR/X --quiet`` in its own process (the posterior is on by
default in every shipped config), with the compilation cache the command line keeps. The table gives the exit
status (3: the posterior stopped at its step cap), the process wall time, the posterior's own time, its steps,
acceptance, largest tau and smallest ESS, ESS per second of the posterior step, and the parameters the chain was
still moving (``posterior.drift``, :mod:`naraehon_fit.posterior.drift`). Target: every config converges by default
in <= 60 s of posterior.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
CONFIGS = (
    "gunjo",
    "gunjo-natural",
    "rokusho",
    "gunryoku",
    "malachite_usgs",
    "malachite_hs254_minimal",
    "hematite_gds69",
    "glauconite_hs313",
    "cuprite_hs127",
)
HEADER = (
    "| config | exit | process s | posterior s | sampler, dims | steps x chains | acceptance | max tau | min ESS "
    "| ESS/s | still moving (drift, sd) |\n|---|---|---|---|---|---|---|---|---|---|---|"
)


def _run(name: str, out: pathlib.Path, timeout: float) -> tuple[int | None, float]:
    cmd = [sys.executable, "-m", "naraehon_fit_cli", "--config", f"configs/{name}.yaml", "--out", str(out), "--quiet"]
    t0 = time.perf_counter()
    try:
        rc: int | None = subprocess.run(cmd, cwd=REPO, capture_output=True, timeout=timeout, check=False).returncode
    except subprocess.TimeoutExpired:
        rc = None
    return rc, time.perf_counter() - t0


def _moving(drift: dict | None) -> str:
    if not drift:
        return "—"
    names = drift["drifting"]
    shown = ", ".join(f"{n} {drift['drift_sd'][n]:+.2f}" for n in names[:3])
    return (shown + (f" (+{len(names) - 3} more)" if len(names) > 3 else "")) or "none"


def _row(name: str, rc: int | None, wall: float, fit: dict | None) -> str:
    if rc is None or fit is None or not fit.get("posterior"):
        status = "timed out" if rc is None else f"{rc} (no posterior written)"
        return f"| {name} | {status} | {wall:.1f} | — | — | — | — | — | — | — | — |"
    p = fit["posterior"]
    post_s = fit["timings"].get("posterior_s")
    tau = max(v for v in p["tau"].values() if v is not None)
    ess_s = p["min_ess"] / post_s if post_s and p["min_ess"] is not None else None
    dims = p["parametrisation"]["n_parameters"]
    return (
        f"| {name} | {rc} | {wall:.1f} | {post_s:.1f} | {p['sampler']}, {dims} | {p['steps']} x {p['chains']} | "
        f"{p['acceptance_fraction']:.3f} | {tau:.0f} | {p['min_ess']:.0f} | "
        f"{'—' if ess_s is None else format(ess_s, '.1f')} | {_moving(p.get('drift'))} |"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=None, help="comma-separated config names (default: every shipped config)")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per config before it is stopped")
    ap.add_argument("--out", default=None, help="folder of the runs' outputs (default: a temporary one)")
    args = ap.parse_args(argv)
    names = args.only.split(",") if args.only else list(CONFIGS)
    root = pathlib.Path(args.out or tempfile.mkdtemp(prefix="shipped-posteriors-"))
    print(f"load average before: {os.getloadavg()}", flush=True)
    print(HEADER, flush=True)
    for name in names:
        out = root / name
        rc, wall = _run(name, out, args.timeout)
        path = out / "fit.json"
        fit = json.loads(path.read_text()) if path.is_file() else None
        print(_row(name, rc, wall, fit), flush=True)
    print(f"load average after: {os.getloadavg()}; outputs in {root}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
