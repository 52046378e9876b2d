"""``fit-pigment export``: fits -> the JSON library, renderer files and OpenEXR tables (issue 6).

``fit-pigment export --fit DIR/fit.json [...] [--format json|pbrt|mitsuba|blender|exr] [--scene scene.yaml]
--out PATH``. ``json`` (the default) writes one library file at PATH; the other formats write a folder PATH
holding their files and the library (``library.json``). A scene (:mod:`naraehon_fit.outputs.scene`) restricts what
is computed: its pigments and grains, one colour mode, the tables it names.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Callable, Sequence

from naraehon_fit.errors import InputError
from naraehon_fit.outputs import exr
from naraehon_fit.outputs.fitfile import FitFile, read_fit
from naraehon_fit.outputs.library import LibraryDocument, build_document, write_library
from naraehon_fit.outputs.renderers import RENDERERS, material_id
from naraehon_fit.outputs.renderers.common import transport_warnings
from naraehon_fit.outputs.scene import FORMATS, TABLES, Scene
from naraehon_fit.physics.geometry import Geometry

__all__ = ["export"]

#: where the export's warnings go (a fit made with the dipole, exported to a path tracer); the command line
#: prints them on stderr (logging's last-resort handler, or the application's own)
LOGGER = logging.getLogger(__name__)

#: the library's colour mode of the formats that are not renderers, when neither scene nor caller names one
_DEFAULT_COLOUR = {"json": "both", "exr": "rgb"}

Task = tuple[str, Callable[[], list[str]]]  # (progress message, writer returning the files it wrote)


@dataclasses.dataclass(frozen=True)
class _Plan:
    """What one export writes: the format, the library's colour mode, the EXR tables and where files go."""

    fmt: str
    colour: str
    tables: tuple[str, ...]
    out_dir: str
    library_path: str


def _plan(out: str, fmt: str | None, scene: Scene, colour: str | None) -> _Plan:
    fmt = fmt or scene.renderer or "json"
    if fmt not in FORMATS:
        raise InputError(f"format {fmt!r}: valid values are {', '.join(FORMATS)}", key="--format")
    renderer = RENDERERS.get(fmt)
    colour = colour or scene.colour or (renderer.default_colour if renderer else _DEFAULT_COLOUR[fmt])
    if renderer is not None:
        colour = renderer.library_colour(colour)  # e.g. Cycles is RGB
    tables = tuple(scene.tables) if scene.tables is not None else (TABLES if fmt == "exr" else ())
    if "profile" in tables and colour == "spectral":
        colour = "both"  # the profile is per RGB channel
    if fmt == "json":
        return _Plan(fmt, colour, tables, os.path.dirname(os.path.abspath(out)), out)
    return _Plan(fmt, colour, tables, out, os.path.join(out, "library.json"))


def _read_fits(fit_paths: Sequence[str], scene: Scene) -> list[FitFile]:
    """Each fit read once; checks that the scene's pigments are among them."""
    if not fit_paths:
        raise InputError("give at least one --fit DIR/fit.json", key="--fit")
    fits = [read_fit(p) for p in fit_paths]
    names = [f.pigment_name for f in fits]
    if scene.pigments is not None:
        missing = sorted(set(scene.pigments) - set(names))
        if missing:
            raise InputError(
                f"the scene names pigment(s) {', '.join(missing)} that no --fit provides "
                f"(fits: {', '.join(sorted(names))})",
                key="pigments",
            )
    return fits


def _renderer_tasks(plan: _Plan, doc: LibraryDocument) -> list[Task]:
    renderer = RENDERERS.get(plan.fmt)
    if renderer is None:
        return []
    mode = renderer.file_colour(plan.colour)
    for line in transport_warnings(doc, mode):
        LOGGER.warning("%s export: %s", renderer.name, line)
    return [(renderer.title, lambda: renderer.write(doc, plan.out_dir, mode))]


def _rho_dt_tasks(tdir: str, doc: LibraryDocument) -> list[Task]:
    """One rho_dt table per distinct (eta, Beckmann normalisation) of the library's grains."""
    tasks: list[Task] = []
    done = set()
    for p in doc.pigments:
        for g in p.grains:
            eta = g.rgb.eta if g.rgb is not None else g.eta
            eta = float(sum(eta) / len(eta)) if isinstance(eta, list) else float(eta)
            key = (round(eta, 12), p.beckmann_normalization)
            if key in done:
                continue
            done.add(key)
            path = os.path.join(tdir, f"rho_dt_eta{eta:.4f}.exr")

            def write(path=path, eta=eta, n=p.beckmann_normalization) -> list[str]:
                return [exr.write_rho_dt_lut(path, eta, normalization=n)]

            tasks.append((f"rho_dt table, eta {eta:.4f}", write))
    return tasks


def _profile_tasks(tdir: str, doc: LibraryDocument) -> list[Task]:
    """One R_d(r) profile per grain (of its RGB set)."""
    tasks: list[Task] = []
    for p in doc.to_json()["pigments"]:
        for g in p["grains"]:
            mid = material_id(p["name"], g)
            path = os.path.join(tdir, f"profile_{mid}.exr")

            def write(path=path, rgb=g["rgb"]) -> list[str]:
                return [exr.write_profile(path, rgb)]

            tasks.append((f"R_d(r) profile, {mid}", write))
    return tasks


def _swatch_tasks(tdir: str, doc: LibraryDocument, scene: Scene) -> list[Task]:
    if not doc.pigments:
        return []
    gd = scene.swatch_geometry
    geom = Geometry(**gd) if gd is not None else Geometry(**doc.pigments[0].measurement_geometry.model_dump())
    exr_path, png_path = os.path.join(tdir, "swatches.exr"), os.path.join(tdir, "swatches.png")
    return [("swatches", lambda: list(exr.write_swatches(exr_path, png_path, doc, geom)))]


def _tasks(plan: _Plan, doc: LibraryDocument, scene: Scene) -> list[Task]:
    """The plan as (message, writer) per file or group of files, so that the progress total is exact."""
    tasks: list[Task] = [("library", lambda: [write_library(doc, plan.library_path)])]
    tasks += _renderer_tasks(plan, doc)
    tdir = plan.out_dir if plan.fmt != "json" else os.path.join(plan.out_dir, "tables")
    if "rho_dt_lut" in plan.tables:
        tasks += _rho_dt_tasks(tdir, doc)
    if "profile" in plan.tables:
        tasks += _profile_tasks(tdir, doc)
    if "swatches" in plan.tables:
        tasks += _swatch_tasks(tdir, doc, scene)
    return tasks


class _Steps:
    """Counts the export's steps for a ``progress(message, done, total)`` callback."""

    def __init__(self, progress: Callable[[str, int, int], None] | None, total: int):
        self.progress, self.done, self.total = progress, 0, total

    def say(self, msg: str) -> None:
        if self.progress is not None:
            self.progress(msg, self.done, self.total)
        self.done += 1


def export(
    fit_paths: Sequence[str],
    out: str,
    *,
    fmt: str | None = None,
    scene: Scene | None = None,
    colour: str | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    remap: bool = False,
) -> list[str]:
    """Export fits to the library and a format's files (:func:`naraehon_fit.export` is the public form).

    **Arguments:**
        fit_paths: ``fit.json`` files, one pigment each (each is read once).
        out: the library file (json) or the output folder (other formats).
        fmt: one of :data:`~naraehon_fit.outputs.scene.FORMATS`; default the scene's renderer, else json.
        scene: what to compute (pigments, grains, colour mode, tables), or None for everything: all pigments,
            their measured grains, both colour modes for json, all tables for exr.
        colour: a colour mode overriding the scene's and the format's.
        progress: ``progress(message, done, total)``, called before each step (one per pigment computed, one
            per file written); ``total`` is first the number of pigments plus the files known before the library
            exists, and grows to the exact count once it does.
        remap: for a fit made with the dipole, re-fit the render medium's albedo per wavelength so that
            adding-doubling, the transport a path tracer solves, reproduces the fit's subsurface level (sigma_t'
            kept); without it such a fit's volumetric parameters are the dipole's, and each renderer file and
            a logged warning (:data:`LOGGER`) say by how much a path tracer will differ.

    **Returns:** the files written.
    """
    scene = scene or Scene()
    plan = _plan(out, fmt, scene, colour)
    fits = _read_fits(fit_paths, scene)
    n_pigments = len(fits) if scene.pigments is None else sum(1 for f in fits if f.pigment_name in scene.pigments)
    steps = _Steps(progress, n_pigments + 1 + (plan.fmt in RENDERERS))
    doc = build_document(fits, grains=scene.pigments, colour=plan.colour, progress=steps.say, remap=remap)
    if plan.fmt != "json" and os.path.exists(plan.out_dir) and not os.path.isdir(plan.out_dir):
        raise InputError(f"--out must be a folder for --format {plan.fmt}", key="--out", file=plan.out_dir)
    tasks = _tasks(plan, doc, scene)
    steps.total = n_pigments + len(tasks)
    if plan.fmt != "json":
        os.makedirs(plan.out_dir, exist_ok=True)
    written: list[str] = []
    for msg, run in tasks:
        steps.say(msg)
        written += run()
    if progress is not None:
        progress("done", steps.done, steps.total)
    return written
