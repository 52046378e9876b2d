"""The maps of a page in a chunked zarr store, written a tile at a time and resumable.

While a run is under way the store is ``<output>/maps.partial.zarr``; each finished tile sets its element of
``tiles_done``. A run that is killed leaves that store, and the next run with the same inputs (the same
fingerprint) continues from its finished tiles. When every tile is done the store is renamed to
``<output>/maps.zarr`` in one step; nothing else under that name is ever half-written.

Maps (rows, cols), one value per pixel; no fit (masked or not finite) is ``-1`` for indices and NaN otherwise:

============================ ======= ==============================================================
name                         dtype   meaning
============================ ======= ==============================================================
pigment, runner_up           int16   index into the store's ``pigments`` attribute
cost, runner_up_cost         float64 sum of squared residuals of the best and the runner-up pigment
grain_size_um                float64 grain size d, µm
grain_size_sigma_um          float64 its 1σ, µm (NaN where the cost has no curvature: undetermined)
scale                        float64 exposure scale s (data ≈ s × model)
rms                          float64 RMS residual, reflectance factor
delta_e2000                  float64 CIEDE2000 of the fit against the data, mean over the lights
roughness_m                  float64 Beckmann m at d (the pigment's grain law)
at_range_edge                uint8   1 where the best grid size is an end of the search range
============================ ======= ==============================================================

and per band (rows, cols, bands): ``sigma_a`` and ``sigma_s_prime`` (mm⁻¹), ``eta``.
"""

from __future__ import annotations

import contextlib
import math
import pathlib
import shutil
from collections.abc import Mapping
from typing import Any

import numpy as np

from naraehon_fit.errors import InputError

__all__ = ["BAND_MAPS", "PIXEL_MAPS", "PageStore", "final_path", "partial_path"]

#: the per-pixel maps: name -> (dtype, fill)
PIXEL_MAPS: dict[str, tuple[str, float | int]] = {
    "pigment": ("int16", -1),
    "runner_up": ("int16", -1),
    "cost": ("float64", math.nan),
    "runner_up_cost": ("float64", math.nan),
    "grain_size_um": ("float64", math.nan),
    "grain_size_sigma_um": ("float64", math.nan),
    "scale": ("float64", math.nan),
    "rms": ("float64", math.nan),
    "delta_e2000": ("float64", math.nan),
    "roughness_m": ("float64", math.nan),
    "at_range_edge": ("uint8", 0),
}
#: the per-band maps (rows, cols, bands)
BAND_MAPS = ("sigma_a", "sigma_s_prime", "eta")


def partial_path(output: pathlib.Path) -> pathlib.Path:
    return output / "maps.partial.zarr"


def final_path(output: pathlib.Path) -> pathlib.Path:
    return output / "maps.zarr"


class PageStore:
    """A page's zarr store (open for writing tiles, or finished and read-only)."""

    def __init__(self, path: pathlib.Path, group: Any):
        self.path = path
        self.group = group

    @property
    def attrs(self) -> dict[str, Any]:
        return dict(self.group.attrs)

    @classmethod
    def create_or_resume(
        cls,
        output: pathlib.Path,
        shape: tuple[int, int, int],
        tile: tuple[int, int],
        attrs: Mapping[str, Any],
        *,
        restart: bool = False,
    ) -> PageStore:
        """The partial store of ``output``: resumed when its fingerprint equals ``attrs["fingerprint"]``, else
        created (``restart`` discards an old one; without it a different one is an InputError saying so)."""
        import zarr

        path = partial_path(output)
        if path.exists() and not restart:
            group = zarr.open_group(str(path), mode="r+")
            if group.attrs.get("fingerprint") != attrs["fingerprint"]:
                raise InputError(
                    "an unfinished map of other inputs (config, library or captures changed) is in the way: "
                    "run with --restart to discard it",
                    file=str(path),
                )
            return cls(path, group)
        if path.exists():
            shutil.rmtree(path)
        group = zarr.open_group(str(path), mode="w")
        rows, cols, bands = shape
        for name, (dtype, fill) in PIXEL_MAPS.items():
            group.create_array(name, shape=(rows, cols), chunks=tile, dtype=dtype, fill_value=fill)
        for name in BAND_MAPS:
            group.create_array(
                name, shape=(rows, cols, bands), chunks=(*tile, bands), dtype="float64", fill_value=math.nan
            )
        n_tiles = (-(-rows // tile[0]), -(-cols // tile[1]))
        group.create_array("tiles_done", shape=n_tiles, chunks=(1, 1), dtype="uint8", fill_value=0)
        group.attrs.update(dict(attrs))
        return cls(path, group)

    @classmethod
    def open(cls, path: str | pathlib.Path) -> PageStore:
        """A finished store (``maps.zarr``) for reading; InputError naming it if it is not one."""
        import zarr

        p = pathlib.Path(path)
        if p.is_dir() and (p / "maps.zarr").is_dir():
            p = p / "maps.zarr"
        if not p.is_dir():
            raise InputError("no maps store here (give a map's output folder or its maps.zarr)", file=str(p))
        try:
            group = zarr.open_group(str(p), mode="r")
        except Exception as e:  # noqa: BLE001 (zarr's own error for a folder that is no store)
            raise InputError(f"not a zarr store: {e}", file=str(p)) from None
        missing = [n for n in (*PIXEL_MAPS, *BAND_MAPS) if n not in group]
        if missing or "pigments" not in group.attrs:
            raise InputError(f"not a fit-pigment map (missing {missing or ['pigments']})", file=str(p))
        return cls(p, group)

    def tiles_done(self) -> np.ndarray:
        return np.asarray(self.group["tiles_done"][...], dtype=bool)

    def write_tile(self, rows: slice, cols: slice, maps: Mapping[str, np.ndarray], index: tuple[int, int]) -> None:
        """Write a tile's maps, then mark it done (a tile killed half-way is redone on resume)."""
        for name, values in maps.items():
            self.group[name][rows, cols] = values
        self.group["tiles_done"][index] = 1

    def read(self, name: str, rows: slice | None = None, cols: slice | None = None) -> np.ndarray:
        r = slice(None) if rows is None else rows
        c = slice(None) if cols is None else cols
        return np.asarray(self.group[name][r, c])

    def finish(self, output: pathlib.Path) -> PageStore:
        """Rename the completed partial store to ``maps.zarr`` (an older one is moved aside, then removed)."""
        import zarr

        if not self.tiles_done().all():
            raise RuntimeError("finish() called before every tile was done")
        final = final_path(output)
        old = output / "maps.old.zarr"
        if old.exists():
            shutil.rmtree(old)
        if final.exists():
            final.rename(old)
        self.path.rename(final)
        with contextlib.suppress(OSError):
            shutil.rmtree(old)
        return PageStore(final, zarr.open_group(str(final), mode="r"))
