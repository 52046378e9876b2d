"""``fit-pigment export``: fits -> the JSON library, renderer files and OpenEXR tables (issue 6).

``fit-pigment export --fit DIR/fit.json [...] [--format json|pbrt|mitsuba|blender|exr] [--scene scene.yaml]
--out PATH``. ``json`` (the default) writes one library file at PATH; the other formats write a folder PATH
holding their files and the library (``library.json``). A scene (:mod:`naraehon_fit.outputs.scene`) restricts what
is computed: its pigments and grains, one colour mode, the tables it names.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Callable, Sequence

from naraehon_fit.errors import InputError

__all__ = ["export", "export_main"]

_DEFAULT_COLOUR = {"json": "both", "pbrt": "spectral", "mitsuba": "spectral", "blender": "rgb", "exr": "rgb"}


def export(
    fit_paths: Sequence[str],
    out: str,
    *,
    fmt: str | None = None,
    scene=None,
    colour: str | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> list[str]:
    """Export fits; returns the files written. ``scene`` is a :class:`~naraehon_fit.outputs.scene.Scene` or None
    (everything: all pigments, their measured grains, both colour modes for json, all tables for exr).

    ``progress(message, done, total)`` is called before each step (one per pigment computed, one per file
    written; ``total`` is first the number of pigments plus the files known before the library exists, and
    grows to the exact count once it does)."""
    from naraehon_fit.physics.geometry import Geometry
    from naraehon_fit.outputs.library import _pigment_name, _read_fit_doc, build_library, write_library
    from naraehon_fit.outputs.scene import FORMATS, TABLES, Scene

    scene = scene or Scene()
    fmt = fmt or scene.renderer or "json"
    if fmt not in FORMATS:
        raise InputError(f"format {fmt!r}: valid values are {', '.join(FORMATS)}", key="--format")
    colour = colour or scene.colour or _DEFAULT_COLOUR[fmt]
    if fmt == "blender":
        colour = "rgb"  # Cycles is RGB
    tables = scene.tables if scene.tables is not None else (TABLES if fmt == "exr" else ())
    if "profile" in tables and colour == "spectral":
        colour = "both"  # the profile is per RGB channel
    if not fit_paths:
        raise InputError("give at least one --fit DIR/fit.json", key="--fit")
    names = [_pigment_name(_read_fit_doc(p), p) for p in fit_paths]
    if scene.pigments is not None:
        missing = sorted(set(scene.pigments) - set(names))
        if missing:
            raise InputError(f"the scene names pigment(s) {', '.join(missing)} that no --fit provides "
                             f"(fits: {', '.join(sorted(names))})", key="pigments")
    n_pigments = len(names) if scene.pigments is None else sum(1 for n in names if n in scene.pigments)
    step = [0]
    total = [n_pigments + 1 + (fmt in ("pbrt", "mitsuba", "blender"))]

    def say(msg: str) -> None:
        if progress is not None:
            progress(msg, step[0], total[0])
        step[0] += 1

    doc = build_library(list(fit_paths), grains=scene.pigments, colour=colour, progress=say)
    if fmt == "json":
        out_dir = os.path.dirname(os.path.abspath(out))
        lib_path = out
    else:
        out_dir = out
        if os.path.exists(out_dir) and not os.path.isdir(out_dir):
            raise InputError(f"--out must be a folder for --format {fmt}", key="--out", file=out_dir)
        lib_path = os.path.join(out_dir, "library.json")
    # the plan: (message, writer) per file or group of files, so that the progress total is exact
    from naraehon_fit.outputs import renderers as _renderers
    tasks: list[tuple[str, Callable[[], list[str]]]] = [("library", lambda: [write_library(doc, lib_path)])]
    if fmt == "pbrt":
        mode = "rgb" if colour == "rgb" else "spectral"
        tasks.append(("pbrt-v4 materials", lambda: _renderers.write_pbrt(doc, out_dir, mode)))
    elif fmt == "mitsuba":
        mode = "rgb" if colour == "rgb" else "spectral"
        tasks.append(("Mitsuba 3 materials", lambda: _renderers.write_mitsuba(doc, out_dir, mode)))
    elif fmt == "blender":
        tasks.append(("Blender Cycles materials", lambda: _renderers.write_blender(doc, out_dir)))
    if tables:
        from naraehon_fit.outputs import exr as _exr
        tdir = out_dir if fmt != "json" else os.path.join(out_dir, "tables")
        if "rho_dt_lut" in tables:
            done = set()
            for p in doc["pigments"]:
                for g in p["grains"]:
                    eta = g["rgb"]["eta"] if "rgb" in g else g["eta"]
                    eta = float(sum(eta) / len(eta)) if isinstance(eta, list) else float(eta)
                    key = (round(eta, 12), p["beckmann_normalization"])
                    if key in done:
                        continue
                    done.add(key)
                    path = os.path.join(tdir, f"rho_dt_eta{eta:.4f}.exr")
                    tasks.append((f"rho_dt table, eta {eta:.4f}",
                                  lambda path=path, eta=eta, n=p["beckmann_normalization"]:
                                  [_exr.write_rho_dt_lut(path, eta, normalization=n)]))
        if "profile" in tables:
            for p in doc["pigments"]:
                for g in p["grains"]:
                    mid = _renderers.material_id(p["name"], g)
                    tasks.append((f"R_d(r) profile, {mid}",
                                  lambda path=os.path.join(tdir, f"profile_{mid}.exr"), rgb=g["rgb"]:
                                  [_exr.write_profile(path, rgb)]))
        if "swatches" in tables and doc["pigments"]:
            gd = scene.swatch_geometry
            geom = Geometry(**gd) if gd is not None else Geometry(**doc["pigments"][0]["measurement_geometry"])
            tasks.append(("swatches", lambda: list(_exr.write_swatches(
                os.path.join(tdir, "swatches.exr"), os.path.join(tdir, "swatches.png"), doc, geom))))
    total[0] = n_pigments + len(tasks)
    if fmt != "json":
        os.makedirs(out_dir, exist_ok=True)
    written: list[str] = []
    for msg, run in tasks:
        say(msg)
        written += run()
    if progress is not None:
        progress("done", step[0], total[0])
    return written


def export_main(argv: Sequence[str] | None = None) -> int:
    """The ``fit-pigment export`` command. Exit 0 on success, 2 on usage or input errors."""
    ap = argparse.ArgumentParser(prog="fit-pigment export", description=__doc__.split("\n\n")[0])
    ap.add_argument("--fit", nargs="+", action="extend", required=True, metavar="FIT_JSON",
                    help="fit.json file(s) written by fit-pigment (one pigment each)")
    ap.add_argument("--format", choices=("json", "pbrt", "mitsuba", "blender", "exr"), default=None,
                    help="json (default: one library file) or a renderer / EXR folder")
    ap.add_argument("--scene", default=None, help="scene YAML: pigments/grains used, renderer, colour, tables")
    ap.add_argument("--colour", choices=("spectral", "rgb", "both"), default=None, help="override the colour mode")
    ap.add_argument("--out", required=True, help="output file (json) or folder (other formats)")
    ap.add_argument("--quiet", action="store_true", help="no progress display and no list of the files written")
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:
        return 0 if e.code == 0 else 2
    try:
        from naraehon_fit.outputs.scene import load_scene

        scene = load_scene(args.scene) if args.scene else None
        with _progress_display(args.quiet) as progress:
            written = export(args.fit, args.out, fmt=args.format, scene=scene, colour=args.colour, progress=progress)
    except InputError as e:
        print(f"fit-pigment export: error: {e}", file=sys.stderr)
        return 2
    if not args.quiet:
        for w in written:
            print(w)
    return 0


@contextlib.contextmanager
def _progress_display(quiet: bool):
    """A rich progress bar on stderr (step message, done/total, elapsed) for :func:`export`'s ``progress``
    callback; yields None (no display) when ``quiet``. The bar stays on screen when the export ends."""
    if quiet:
        yield None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    with Progress(SpinnerColumn(), TextColumn("export: {task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=Console(stderr=True)) as bar:
        task = bar.add_task("reading fits", total=None)

        def progress(msg: str, done: int, total: int) -> None:
            bar.update(task, description=msg, completed=done, total=total)

        yield progress
