"""Benchmarks of the export (issue 6): scene-driven vs export-everything, and the Mitsuba-vs-dipole table.

    python benchmarks/bench_export.py                 # export timings, medians of 5 runs (in-process, warm)
    python benchmarks/bench_export.py --mitsuba-table # Mitsuba 3 path tracing vs the dipole across albedo
    python benchmarks/bench_export.py --smoke         # one quick run of each export path (run by the tests)

Data: fit.json-shaped files holding the SYNTHETIC truth of naraehon_fit.synth (tests/_export_fixtures.py) for
the four synthetic series, 16 wavelengths (400-700 nm, 20 nm): a library of 4 pigments, 19 grains.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))
sys.path.insert(0, HERE)

PIGMENTS = ("gunjo-artificial", "gunjo-natural", "gunryoku", "rokusho")


def _fits(tmp):
    import _export_fixtures as fx

    return [fx.write_truth_fit(os.path.join(tmp, p), pigment=p) for p in PIGMENTS]


def _everything(fits, out):
    from naraehon_fit._export import export

    n = 0
    n += len(export(fits, os.path.join(out, "lib.json"), fmt="json"))
    for fmt in ("pbrt", "mitsuba", "blender", "exr"):
        n += len(export(fits, os.path.join(out, fmt), fmt=fmt))
    return n


def _scene_driven(fits, out):
    from naraehon_fit._export import export
    from naraehon_fit._library import GrainRequest
    from naraehon_fit._scene import Scene

    scene = Scene(renderer="mitsuba", colour="spectral",
                  pigments={"gunjo-artificial-synthetic": (GrainRequest(9), GrainRequest(14)),
                            "rokusho-natural-synthetic": (GrainRequest(14),)},
                  tables=("swatches",))
    return len(export(fits, os.path.join(out, "scene"), scene=scene))


def bench_export(runs: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        fits = _fits(tmp)
        # warm-up: compile every jitted path once (the timings below are warm, in-process)
        _everything(fits, os.path.join(tmp, "w"))
        _scene_driven(fits, os.path.join(tmp, "w"))
        res = {}
        for name, fn in (("everything", _everything), ("scene-driven", _scene_driven)):
            ts = []
            for i in range(runs):
                t = time.perf_counter()
                nfiles = fn(fits, os.path.join(tmp, f"{name}{i}"))
                ts.append(time.perf_counter() - t)
            res[name] = (statistics.median(ts), min(ts), max(ts), nfiles)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    print("| export | files | median s | min-max s |")
    print("|---|---|---|---|")
    for name, (med, lo, hi, n) in res.items():
        print(f"| {name} | {n} | {med:.3f} | {lo:.3f}-{hi:.3f} |")
    print(f"saving: {res['everything'][0] / res['scene-driven'][0]:.1f}x")


GRAY_XML = """<scene version="3.0.0">
  <medium type="homogeneous" id="gray_medium"><rgb name="albedo" value="{a}"/><rgb name="sigma_t" value="1"/>
    <phase type="isotropic"/></medium>
  <bsdf type="roughdielectric" id="gray_boundary"><string name="distribution" value="beckmann"/>
    <float name="alpha" value="{m}"/><float name="int_ior" value="{eta}"/><float name="ext_ior" value="1"/></bsdf>
</scene>
"""


def mitsuba_table(spp: int, size: int, eta: float = 1.73, m: float = 0.2) -> None:
    """Gray slab (sigma_t = 1 per scene unit, thickness 60 mfp) at 45 deg in / 0 deg view, vs reflectance_factor."""
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    import naraehon_fit as nf
    from mitsuba_slab import render_reflectance_factor, slab_scene_xml

    geom = nf.Geometry(45.0, 0.0, 180.0, None)
    print(f"Mitsuba {mi.__version__} scalar_rgb volpath, {size}x{size} px x {spp} spp; eta={eta}, Beckmann m={m}, "
          f"45 deg incidence, 0 deg view, wide illumination")
    print("| albedo a' | Mitsuba RF | +-1 s.e. | dipole RF | dipole/Mitsuba - 1 |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for a in (0.3, 0.5, 0.7, 0.8, 0.9, 0.95, 0.98, 0.99, 0.995):
            path = os.path.join(tmp, f"gray{a}.xml")
            with open(path, "w") as fh:
                fh.write(GRAY_XML.format(a=a, m=m, eta=eta))
            t = time.perf_counter()
            mean, se = render_reflectance_factor(slab_scene_xml(path, "gray", spp=spp, size=size, thickness_mm=60.0), 45.0)
            model = float(nf.reflectance_factor(geom, 1.0 - a, a, eta, m))
            r = float(mean.mean())
            s = float(se.mean()) / math.sqrt(3.0)
            print(f"| {a} | {r:.4f} | {s:.4f} | {model:.4f} | {model / r - 1:+.3f} |   ({time.perf_counter() - t:.0f} s)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--mitsuba-table", action="store_true")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--spp", type=int, default=1024)
    ap.add_argument("--size", type=int, default=16)
    args = ap.parse_args(argv)
    if args.mitsuba_table:
        mitsuba_table(args.spp, args.size)
        return 0
    if args.smoke:
        with tempfile.TemporaryDirectory() as tmp:
            fits = _fits(tmp)[:2]
            n = _scene_driven(fits[:1] + [f for f in _fits(tmp) if "rokusho" in f], os.path.join(tmp, "s"))
            print(f"smoke: scene-driven export wrote {n} files")
        return 0
    bench_export(args.runs)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
