"""Renderer formats of the library: pbrt-v4, Mitsuba 3 and Blender Cycles, one module each, found by format.

Each writer takes the library document and a colour mode (``spectral`` or ``rgb``), writes one folder atomically
file by file, and states units and approximations inside each file (:mod:`.common` says what they share).
:data:`RENDERERS` maps the ``--format`` name to its :class:`Renderer`; adding a renderer is one module here and
one entry in that table.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from naraehon_fit.errors import InputError
from naraehon_fit.outputs.renderers.blender import (
    cycles_base_color as cycles_base_color,
    cycles_single_scatter_albedo as cycles_single_scatter_albedo,
    write_blender as write_blender,
)
from naraehon_fit.outputs.renderers.common import (
    RENDER_RANGE_NM as RENDER_RANGE_NM,
    LibraryLike,
    material_id as material_id,
)
from naraehon_fit.outputs.renderers.mitsuba import write_mitsuba as write_mitsuba
from naraehon_fit.outputs.renderers.pbrt import write_pbrt as write_pbrt

__all__ = [
    "RENDERERS",
    "RENDER_RANGE_NM",
    "Renderer",
    "cycles_base_color",
    "cycles_single_scatter_albedo",
    "get_renderer",
    "material_id",
    "write_blender",
    "write_mitsuba",
    "write_pbrt",
]


@dataclasses.dataclass(frozen=True)
class Renderer:
    """A renderer format of ``fit-pigment export``.

    Attributes:
        name: the ``--format`` value.
        title: what the progress display says while its files are written.
        default_colour: the library's colour mode when neither the scene nor ``--colour`` names one.
        colours: the colour modes its files can hold (the first is used when the library has no other).
        write: ``write(library, out_dir, colour) -> files written``.
    """

    name: str
    title: str
    default_colour: str
    colours: tuple[str, ...]
    write: Callable[[LibraryLike, str, str], list[str]]

    def library_colour(self, colour: str) -> str:
        """The library's colour mode for a requested one: a renderer that holds one mode only forces it."""
        return self.colours[0] if len(self.colours) == 1 else colour

    def file_colour(self, colour: str) -> str:
        """The colour mode of its files for the library's mode (``both`` -> the spectral medium)."""
        return colour if colour in self.colours else self.colours[0]


RENDERERS: dict[str, Renderer] = {
    r.name: r
    for r in (
        Renderer("pbrt", "pbrt-v4 materials", "spectral", ("spectral", "rgb"), write_pbrt),
        Renderer("mitsuba", "Mitsuba 3 materials", "spectral", ("spectral", "rgb"), write_mitsuba),
        Renderer("blender", "Blender Cycles materials", "rgb", ("rgb",), write_blender),
    )
}


def get_renderer(name: str) -> Renderer:
    """The renderer registered as ``name``. **Raises:** :class:`~naraehon_fit.InputError` naming the valid ones."""
    try:
        return RENDERERS[name]
    except KeyError:
        raise InputError(f"renderer {name!r}: valid values are {', '.join(RENDERERS)}", key="--format") from None
