"""The real grain series (issue 18 §5): every shipped minimal config fitted as a user would, and the cost of
cross-validation on the malachite series (§6).

    python -m benchmarks.real_series [--out DIR] [--only hematite,cuprite] [--runs 3] [--no-timing]

Per series: ``fit-pigment --config X --cross-validate --no-posterior --compare-laws`` (no ``model:`` block, so the
model is chosen automatically), in its own process; the table lists every candidate (law x eta model, on the
selection grid) with the median CIEDE2000 over its fitted spectra and over its left-out predictions, then the
chosen model refitted on the config's grid with its own cross-validation. Targets: <= 1.0 fitted, <= 2.0 left out.

Timing: ``configs/malachite_usgs.yaml`` (4 fractions, its model block) run warm (the same command once before, so
the traced-program and compilation caches are filled) without and with ``--cross-validate``; the figure is the
ratio of the process wall times, median of ``--runs`` pairs with its range (target <= 3).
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
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
CONFIGS = {
    "malachite": "configs/malachite_hs254_minimal.yaml",
    "hematite": "configs/hematite_gds69.yaml",
    "glauconite": "configs/glauconite_hs313.yaml",
    "cuprite": "configs/cuprite_hs127.yaml",
}
TIMED = "configs/malachite_usgs.yaml"


def _cli() -> list[str]:
    return [sys.executable, "-m", "naraehon_fit_cli"]


def _run(args: list[str]) -> tuple[int, float, str]:
    t0 = time.perf_counter()
    p = subprocess.run(_cli() + args, check=False, cwd=REPO, capture_output=True, text=True)
    return p.returncode, time.perf_counter() - t0, p.stderr[-2000:]


def _f(x, fmt=".2f") -> str:
    return "—" if x is None else format(x, fmt)


def _series_rows(name: str, doc: dict, wall_s: float) -> list[str]:
    rows = []
    chosen = doc["model_choice"]["chosen"]
    for c in doc["model_choice"]["candidates"]:
        mark = " **(chosen)**" if (c["law"], c["eta_model"]) == (chosen["grain_law"], chosen["eta_model"]) else ""
        rows.append(
            f"| {name} | {c['law']}{mark} | {c['eta_model']} | selection grid | {_f(c.get('median_delta_e2000'))} "
            f"| {_f(c.get('cv_median_delta_e2000'))} | {_f(c.get('bic'), '.1f')} | "
            f"{c.get('status', 'converged') if not c['converged'] else 'converged'} |"
        )
    st, cv = doc["statistics"], doc["cross_validation"]
    rows.append(
        f"| {name} | {doc['model']['grain_law']} (final) | {doc['model']['eta_model']} | fit grid | "
        f"{_f(st['median_delta_e2000'])} | {_f(cv['median_delta_e2000'])} | {_f(st['bic'], '.1f')} | "
        f"{'converged' if doc['converged'] else 'NOT converged'}, {wall_s:.0f} s |"
    )
    return rows


def real_series(names: list[str], out: pathlib.Path) -> tuple[list[str], dict]:
    """The table rows and the raw results of every series in ``names``."""
    rows, raw = [], {}
    for name in names:
        folder = out / name
        rc, wall, err = _run(
            ["--config", CONFIGS[name], "--out", str(folder), "--no-posterior", "--cross-validate", "--compare-laws"]
        )
        if rc != 0:
            rows.append(f"| {name} | (failed, exit {rc}) | | | | | | {err.strip().splitlines()[-1][:120]} |")
            raw[name] = {"rc": rc, "stderr": err, "wall_s": wall}
            continue
        doc = json.loads((folder / "fit.json").read_text())
        rows += _series_rows(name, doc, wall)
        raw[name] = {
            "rc": rc,
            "wall_s": wall,
            "model_choice": doc["model_choice"],
            "cross_validation": doc["cross_validation"],
            "statistics": doc["statistics"],
            "timings": doc["timings"],
        }
        print(f"{name}: {wall:.0f} s", file=sys.stderr, flush=True)
    return rows, raw


def cv_timing(runs: int, out: pathlib.Path) -> dict:
    """Warm process wall times of the malachite config without and with --cross-validate (``runs`` pairs)."""
    base = ["--config", TIMED, "--out", str(out / "timing"), "--no-posterior", "--quiet"]
    _run(base)
    _run([*base, "--cross-validate"])  # warm both programs
    plain, cv = [], []
    for _ in range(runs):
        plain.append(_run(base)[1])
        cv.append(_run([*base, "--cross-validate"])[1])
    ratios = [c / p for p, c in zip(plain, cv, strict=True)]
    return {"fit_s": plain, "fit_and_cv_s": cv, "ratio": ratios}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--out", help="folder for the fits (default: a temporary folder)")
    ap.add_argument("--only", help="comma-separated series: " + ",".join(CONFIGS))
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--no-timing", action="store_true")
    args = ap.parse_args(argv)
    out = pathlib.Path(args.out or tempfile.mkdtemp(prefix="real_series_"))
    names = args.only.split(",") if args.only else list(CONFIGS)
    load0 = os.getloadavg()
    rows, raw = real_series(names, out)
    print("| series | law | eta | grid | median ΔE2000 fitted | median ΔE2000 left out | BIC | status |")
    print("|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    if not args.no_timing:
        t = cv_timing(args.runs, out)
        raw["timing"] = t
        r = t["ratio"]
        print(
            f"\nmalachite_usgs.yaml, warm: one fit {statistics.median(t['fit_s']):.2f} s "
            f"({min(t['fit_s']):.2f}-{max(t['fit_s']):.2f}), fit + 4-fold leave-one-out "
            f"{statistics.median(t['fit_and_cv_s']):.2f} s ({min(t['fit_and_cv_s']):.2f}-{max(t['fit_and_cv_s']):.2f}); "
            f"ratio {statistics.median(r):.2f} ({min(r):.2f}-{max(r):.2f}), {len(r)} pairs"
        )
    print(f"\nload average before {load0[0]:.1f}, after {os.getloadavg()[0]:.1f} (2 cores, shared)")
    (out / "real_series.json").write_text(json.dumps(raw, indent=1))
    print(f"raw results: {out / 'real_series.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
