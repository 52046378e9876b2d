"""Build the shipped library of REAL pigments, ``naraehon_fit/data/real_pigments.json``
(run: ``python -m tools.build_real_pigment_library [--data-root DIR] [--out PATH]``).

What it is: the parameter library (``fit-pigment export``, schema ``naraehon_fit.library``) of four pigments
fitted by ``fit-pigment --no-posterior`` to the real USGS Spectral Library 7 grain series in ``../shared/data``
with the shipped configs (:data:`CONFIGS`): malachite HS254 (the hand-tuned config), hematite GDS69, glauconite
HS313 and cuprite HS127 (minimal configs: law and eta model chosen by cross-validation). The parameters are
FITTED, not measured: each is a forward model of a real pigment's grain series (median ΔE2000 over the fitted
spectra 0.2-1.2, BENCHMARKS.md "real grain series"), good where its series was measured (400-700 nm, the
series' grain sizes) and an extrapolation elsewhere.

What uses it: the SYNTHETIC test page with real pigments (``fit-pigment synth-page --pigments real``,
:mod:`naraehon_fit.page.synthetic`) renders its regions from these models.

About 10-25 minutes on two CPU cores on a cold compilation cache (the automatic model choice of the three
minimal configs). A rebuild gives the same library to the fits' tolerance, not bit for bit.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import time

__all__ = ["CONFIGS", "DEFAULT_PATH", "build"]

ROOT = pathlib.Path(__file__).resolve().parent.parent
#: the shipped configs of the real grain series, fitted in this order
CONFIGS = ("malachite_usgs", "hematite_gds69", "glauconite_hs313", "cuprite_hs127")
DEFAULT_PATH = ROOT / "naraehon_fit" / "data" / "real_pigments.json"


def _run(args: list[str], log: pathlib.Path) -> None:
    """Run ``fit-pigment`` (its launcher, as a user runs it) with ``args`` in a child process; its output goes to
    ``log``."""
    cmd = [sys.executable, "-m", "naraehon_fit_cli", *args]
    with log.open("w") as f:
        proc = subprocess.run(cmd, cwd=ROOT, stdout=f, stderr=subprocess.STDOUT, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(args)} exited {proc.returncode}; see {log}")


def build(out: pathlib.Path = DEFAULT_PATH, data_root: str | None = None) -> pathlib.Path:
    """Fit every config of :data:`CONFIGS` (least squares only) and export their fit.json files as one library
    at ``out`` (written atomically by the exporter)."""
    with tempfile.TemporaryDirectory(prefix="real_pigments_") as tmp:
        work = pathlib.Path(tmp)
        fits = []
        for name in CONFIGS:
            t0 = time.perf_counter()
            args = ["--config", f"configs/{name}.yaml", "--out", str(work / name), "--no-posterior", "--quiet"]
            if data_root is not None:
                args += ["--data-root", data_root]
            _run(args, work / f"{name}.log")
            fits.append(str(work / name / "fit.json"))
            print(f"{name}: fitted in {time.perf_counter() - t0:.0f} s", flush=True)
        _run(["export", "--fit", *fits, "--format", "json", "--out", str(out), "--quiet"], work / "export.log")
    print(f"wrote {out}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--out", type=pathlib.Path, default=DEFAULT_PATH)
    ap.add_argument("--data-root", default=os.environ.get("NARAEHON_DATA"))
    args = ap.parse_args()
    build(args.out, args.data_root)


if __name__ == "__main__":
    main()
