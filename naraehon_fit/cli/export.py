"""``fit-pigment export``: fits -> the JSON library, renderer files and OpenEXR tables.

``fit-pigment export --fit DIR/fit.json [...] [--format json|pbrt|mitsuba|blender|exr] [--scene scene.yaml]
--out PATH``. ``json`` (the default) writes one library file at PATH; the other formats write a folder PATH
holding their files and the library (``library.json``); :func:`naraehon_fit.outputs.export.export` does the work.

Exit status 0, or 2 for usage and input errors (printed on stderr, also with ``--quiet``).
"""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Callable, Iterator, Sequence

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

from naraehon_fit.cli.messages import print_error
from naraehon_fit.errors import InputError
from naraehon_fit.outputs.export import export
from naraehon_fit.outputs.scene import load_scene

__all__ = ["main"]

PROG = "fit-pigment export"


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=PROG, description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument(
        "--fit",
        nargs="+",
        action="extend",
        required=True,
        metavar="FIT_JSON",
        help="fit.json file(s) written by fit-pigment (one pigment each)",
    )
    ap.add_argument(
        "--format",
        choices=("json", "pbrt", "mitsuba", "blender", "exr"),
        default=None,
        help="json (default: one library file) or a renderer / EXR folder",
    )
    ap.add_argument("--scene", default=None, help="scene YAML: pigments/grains used, renderer, colour, tables")
    ap.add_argument("--colour", choices=("spectral", "rgb", "both"), default=None, help="override the colour mode")
    ap.add_argument("--out", required=True, help="output file (json) or folder (other formats)")
    ap.add_argument("--quiet", action="store_true", help="no progress display and no list of the files written")
    ap.add_argument(
        "--remap",
        action="store_true",
        help="a dipole fit: re-fit the render albedo so that adding-doubling (a path tracer's transport) renders it",
    )
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``fit-pigment export`` with ``argv``; returns the exit status (0, or 2 on usage or input errors)."""
    try:
        args = _parser().parse_args(argv)
    except SystemExit as e:
        return 0 if e.code == 0 else 2
    try:
        scene = load_scene(args.scene) if args.scene else None
        with _progress_display(args.quiet) as progress:
            written = export(
                args.fit,
                args.out,
                fmt=args.format,
                scene=scene,
                colour=args.colour,
                progress=progress,
                remap=args.remap,
            )
    except InputError as e:
        print_error(PROG, "error", e, rich=False)
        return 2
    if not args.quiet:
        for w in written:
            print(w)
    return 0


@contextlib.contextmanager
def _progress_display(quiet: bool) -> Iterator[Callable[[str, int, int], None] | None]:
    """A rich progress bar on stderr (step message, done/total, elapsed) for :func:`export`'s ``progress``
    callback; yields None (no display) when ``quiet``. The bar stays on screen when the export ends."""
    if quiet:
        yield None
        return
    with Progress(
        SpinnerColumn(),
        TextColumn("export: {task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=Console(stderr=True),
    ) as bar:
        task = bar.add_task("reading fits", total=None)

        def progress(msg: str, done: int, total: int) -> None:
            bar.update(task, description=msg, completed=done, total=total)

        yield progress
