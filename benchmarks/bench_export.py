"""Benchmarks of the export (issue 6): scene-driven vs export-everything, and the Mitsuba-vs-model tables.

    python benchmarks/bench_export.py                 # export timings, medians of 5 runs (in-process, warm)
    python benchmarks/bench_export.py --mitsuba-table # Mitsuba 3 path tracing vs the dipole across albedo
    python benchmarks/bench_export.py --roughplastic-table --spp 4 --size 4
                                                      # the roughplastic export vs the model over albedo and m
    python benchmarks/bench_export.py --smoke         # one quick scene-driven export (run by the tests)

Data: fit.json-shaped files holding the SYNTHETIC truth of naraehon_fit.spectra.synth (tests/_export_fixtures.py) for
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
sys.path.insert(0, os.path.join(HERE, "..", "tests", "outputs"))
sys.path.insert(0, HERE)

PIGMENTS = ("gunjo-artificial", "gunjo-natural", "gunryoku", "rokusho")


def _fits(tmp):
    import _export_fixtures as fx

    return [fx.write_truth_fit(os.path.join(tmp, p), pigment=p) for p in PIGMENTS]


def _everything(fits, out):
    from naraehon_fit.outputs.export import export

    n = 0
    n += len(export(fits, os.path.join(out, "lib.json"), fmt="json"))
    for fmt in ("pbrt", "mitsuba", "blender", "exr"):
        n += len(export(fits, os.path.join(out, fmt), fmt=fmt))
    return n


def _scene_driven(fits, out, pigments=None):
    from naraehon_fit.outputs.export import export
    from naraehon_fit.outputs.library import GrainRequest
    from naraehon_fit.outputs.scene import Scene

    if pigments is None:
        pigments = {
            "gunjo-artificial-synthetic": (GrainRequest(9), GrainRequest(14)),
            "rokusho-natural-synthetic": (GrainRequest(14),),
        }
    scene = Scene(renderer="mitsuba", colour="spectral", pigments=pigments, tables=("swatches",))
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


def gray_materials(directory: str, albedo: float, m: float, eta: float) -> tuple[str, str]:
    """A gray medium (sigma_t = 1 per scene unit, reduced albedo ``albedo``) under a Beckmann-m boundary of index
    ``eta``, written by the exporter itself (``naraehon_fit.outputs.renderers``, RGB mode): its ``_medium``,
    ``_boundary`` and ``_plastic`` (roughplastic: diffuse_reflectance = R(albedo) x tbar). R and tbar come from
    the same functions the library uses (dipole_total, rho_dt_hemispherical_average). Returns (xml, id)."""
    from naraehon_fit.optics import dipole_total, rho_dt_hemispherical_average
    from naraehon_fit.outputs.library import SCHEMA_ID, SCHEMA_VERSION
    from naraehon_fit.outputs.renderers import material_id, write_mitsuba

    total = float(dipole_total(1.0 - albedo, albedo, eta))
    tbar = float(rho_dt_hemispherical_average(m, eta, "unit"))
    rgb = {"albedo": [albedo] * 3, "sigma_t_mm": [1.0] * 3, "total_diffuse_reflectance": [total] * 3, "eta": eta}
    grain = {
        "grain": None,
        "grain_size_um": 1.0,
        "roughness_m": m,
        "eta": eta,
        "hemispherical_transmittance": tbar,
        "rgb": rgb,
    }
    doc = {
        "schema": SCHEMA_ID,
        "schema_version": SCHEMA_VERSION,
        "colour_mode": "rgb",
        "generator": {"version": "benchmark", "created_utc": "-"},
        "pigments": [
            {
                "name": "gray",
                "grains": [grain],
                "measurement_geometry": {
                    "incidence_deg": 45.0,
                    "view_deg": 0.0,
                    "azimuth_deg": 180.0,
                    "spot_radius_mm": None,
                    "kind": "bidirectional",
                },
            }
        ],
    }
    os.makedirs(directory, exist_ok=True)
    (path,) = write_mitsuba(doc, directory, "rgb")
    return path, material_id("gray", grain)


#: the sweep of both tables: reduced albedo a' (the tests' channels fall in 0.3-0.995)
ALBEDOS = (0.3, 0.5, 0.7, 0.8, 0.9, 0.95, 0.98, 0.99, 0.995)


def mitsuba_table(spp: int, size: int, eta: float = 1.73, m: float = 0.2) -> None:
    """Gray slab (sigma_t = 1 per scene unit, thickness 60 mfp) at 45 deg in / 0 deg view, vs reflectance_factor."""
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    from mitsuba_slab import render_reflectance_factor, slab_scene_xml

    import naraehon_fit as nf

    geom = nf.Geometry(45.0, 0.0, 180.0, None)
    print(
        f"Mitsuba {mi.__version__} scalar_rgb volpath, {size}x{size} px x {spp} spp; eta={eta}, Beckmann m={m}, "
        f"45 deg incidence, 0 deg view, wide illumination"
    )
    print("| albedo a' | Mitsuba RF | +-1 s.e. | dipole RF | dipole/Mitsuba - 1 |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for a in ALBEDOS:
            path, mid = gray_materials(os.path.join(tmp, f"a{a}"), a, m, eta)
            t = time.perf_counter()
            mean, se = render_reflectance_factor(slab_scene_xml(path, mid, spp=spp, size=size, thickness_mm=60.0), 45.0)
            model = float(nf.reflectance_factor(geom, 1.0 - a, a, eta, m))
            r = float(mean.mean())
            s = float(se.mean()) / math.sqrt(3.0)
            print(
                f"| {a} | {r:.4f} | {s:.4f} | {model:.4f} | {model / r - 1:+.3f} |   ({time.perf_counter() - t:.0f} s)"
            )


#: roughness sweep of the roughplastic table (the tested grain has m = 0.2)
PLASTIC_ROUGHNESS = (0.05, 0.1, 0.2, 0.3, 0.5)


def roughplastic_table(
    spp: int, size: int, eta: float = 1.73, incidence_deg: float = 45.0, view_deg: float = 0.0
) -> None:
    """The exported ``roughplastic`` surface (nonlinear=false, diffuse_reflectance = R tbar) rendered by Mitsuba
    on a flat slab under a distant light vs the model's reflectance_factor (rough boundary + dipole, wide
    illumination), over albedo a' and Beckmann m, at the measurement geometry. A flat surface under a delta light
    has no Monte Carlo noise beyond float rounding (each sample evaluates the same BSDF value): the s.e. column
    shows it. Prints roughplastic/model - 1 per (m, a') and its maximum |.| per m."""
    import mitsuba as mi
    import numpy as np

    mi.set_variant("scalar_rgb")
    from mitsuba_slab import render_reflectance_factor, slab_scene_xml

    import naraehon_fit as nf

    geom = nf.Geometry(incidence_deg, view_deg, 180.0, None)
    print(
        f"Mitsuba {mi.__version__} scalar_rgb, roughplastic (Beckmann, nonlinear=false), {size}x{size} px x "
        f"{spp} spp; eta={eta}, {incidence_deg:g} deg incidence, {view_deg:g} deg view; model: reflectance_factor, "
        "wide illumination"
    )
    print("| Beckmann m | albedo a' | Mitsuba RF | +-1 s.e. | model RF | roughplastic/model - 1 |")
    print("|---|---|---|---|---|---|")
    worst = {}
    with tempfile.TemporaryDirectory() as tmp:
        for m in PLASTIC_ROUGHNESS:
            for a in ALBEDOS:
                path, mid = gray_materials(os.path.join(tmp, f"m{m}a{a}"), a, m, eta)
                xml = slab_scene_xml(
                    path, mid, kind="plastic", incidence_deg=incidence_deg, view_deg=view_deg, spp=spp, size=size
                )
                mean, se = render_reflectance_factor(xml, incidence_deg)
                model = float(nf.reflectance_factor(geom, 1.0 - a, a, eta, m))
                r = float(mean.mean())
                s = float(np.sqrt(np.sum(se**2))) / 3.0
                rel = r / model - 1.0
                worst[m] = max(worst.get(m, 0.0), abs(rel))
                print(f"| {m} | {a} | {r:.5f} | {s:.1e} | {model:.5f} | {rel:+.4f} |")
    print()
    print("| Beckmann m | max over a' of abs(roughplastic/model - 1) |")
    print("|---|---|")
    for m, w in worst.items():
        print(f"| {m} | {w:.4f} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--mitsuba-table", action="store_true")
    ap.add_argument("--roughplastic-table", action="store_true")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--spp", type=int, default=1024)
    ap.add_argument("--size", type=int, default=16)
    args = ap.parse_args(argv)
    if args.mitsuba_table:
        mitsuba_table(args.spp, args.size)
        return 0
    if args.roughplastic_table:
        roughplastic_table(args.spp, args.size)
        return 0
    if args.smoke:
        with tempfile.TemporaryDirectory() as tmp:
            import _export_fixtures as fx

            from naraehon_fit.outputs.library import GrainRequest

            # one pigment (the scene of the benchmark, less rokusho): the pipeline, not a figure
            fit = fx.write_truth_fit(os.path.join(tmp, PIGMENTS[0]), pigment=PIGMENTS[0])
            n = _scene_driven(
                [fit], os.path.join(tmp, "s"), {"gunjo-artificial-synthetic": (GrainRequest(9), GrainRequest(14))}
            )
            print(f"smoke: scene-driven export wrote {n} files")
        return 0
    bench_export(args.runs)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
