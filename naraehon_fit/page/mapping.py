"""``fit-pigment map``: a whole page, tile by tile, into a resumable store, then its exports.

:func:`prepare` opens and checks everything (captures, library, tables) before a single tile is fitted;
:func:`map_page` runs the tiles (here, or as tasks on Dask), shows progress, and when every tile is done renames
the store to ``maps.zarr`` and writes ``maps.exr``, ``maps.png`` and ``page.json`` (each atomically).
"""

from __future__ import annotations

import dataclasses
import hashlib
import pathlib
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from naraehon_fit.page.captures import CaptureSet, open_captures
from naraehon_fit.page.config import PageConfig
from naraehon_fit.page.pigments import PagePigment, library_models, model_to_dict
from naraehon_fit.page.store import PageStore
from naraehon_fit.page.tables import PageTables, build_tables, camera_geometry
from naraehon_fit.page.tiles import Tile, TileWork, compute_tile, tile_grid
from naraehon_fit.version import __version__

__all__ = ["MapResult", "PreparedPage", "map_page", "prepare"]


@dataclasses.dataclass(frozen=True, eq=False)
class PreparedPage:
    """A page ready to fit: its config, captures, pigments, tables and tiles."""

    config: PageConfig
    captures: CaptureSet
    pigments: list[PagePigment]
    tables: PageTables
    tiles: list[Tile]

    @property
    def work(self) -> TileWork:
        return TileWork(self.config, self.tables)


@dataclasses.dataclass(frozen=True)
class MapResult:
    """What a finished map wrote, and how long it took (s)."""

    store: pathlib.Path
    summary: dict[str, Any]
    files: list[pathlib.Path]


def prepare(cfg: PageConfig) -> PreparedPage:
    """Open the captures, load the library and tabulate every pigment under every light; InputErrors name what to
    fix before any tile runs."""
    caps = open_captures(cfg)
    pigments = library_models(cfg)
    geoms = [
        camera_geometry(c.light.azimuth_deg, c.light.elevation_deg, cfg.view.zenith_deg, cfg.view.azimuth_deg)
        for c in cfg.captures
    ]
    g = cfg.grain_size_um
    tables = build_tables(pigments, geoms, caps.wavelength_nm, g.min, g.max, cfg.fit.grid_points)
    tiles = tile_grid(caps.rows, caps.cols, cfg.chunk.rows, cfg.chunk.cols)
    return PreparedPage(cfg, caps, pigments, tables, tiles)


def _input_files(cfg: PageConfig) -> list[pathlib.Path]:
    names: list[str] = []
    for c in cfg.captures:
        names += [n for n in (c.file, c.white, c.dark) if n]
    if cfg.mask:
        names.append(cfg.mask)
    files: list[pathlib.Path] = []
    for n in names:
        p = cfg.resolve(n)
        files += sorted(p.parent.glob(p.name.replace("{nm}", "*"))) if "{nm}" in n else [p]
    return files


def fingerprint(page: PreparedPage) -> str:
    """SHA-256 over what a map depends on: the config's bytes, the pigments' sources, the input files' sizes and
    modification times, the package's version."""
    h = hashlib.sha256(page.config.sha256.encode())
    for p in page.pigments:
        h.update(p.source.encode())
    for f in _input_files(page.config):
        st = f.stat()
        h.update(f"{f}:{st.st_size}:{st.st_mtime_ns}".encode())
    h.update(__version__.encode())
    return h.hexdigest()


def _attrs(page: PreparedPage) -> dict[str, Any]:
    cfg = page.config
    return {
        "fingerprint": fingerprint(page),
        "generator": f"naraehon_fit {__version__} (fit-pigment map)",
        "page": cfg.page,
        "config": str(cfg.path) if cfg.path else None,
        "config_sha256": cfg.sha256,
        "pigments": [
            {"name": p.name, "source": p.source, "synthetic": p.synthetic, "model": model_to_dict(p.model)}
            for p in page.pigments
        ],
        "grid_points": cfg.fit.grid_points,
        "synthetic_library": any(p.synthetic for p in page.pigments),
        "wavelength_nm": page.captures.wavelength_nm.tolist(),
        "lights": [c.light.model_dump() for c in cfg.captures],
        "view": cfg.view.model_dump(),
        "grain_size_range_um": [cfg.grain_size_um.min, cfg.grain_size_um.max],
        "units": {"grain_size_um": "µm", "sigma_a": "mm^-1", "sigma_s_prime": "mm^-1", "wavelength_nm": "nm"},
    }


def _run_local(work: TileWork, todo: list[Tile], done: Callable[[Tile, dict[str, np.ndarray]], None]) -> None:
    for tile in todo:
        done(tile, compute_tile(work, tile))


def _run_dask(
    work: TileWork, todo: list[Tile], done: Callable[[Tile, dict[str, np.ndarray]], None], scheduler: str
) -> None:
    """Each tile a task; results are written here as they complete (in any order)."""
    from naraehon_fit.page.cluster import client_for

    with client_for(scheduler) as client:
        shared = client.scatter(work, broadcast=True)
        futures = {client.submit(compute_tile, shared, t, pure=False): t for t in todo}
        from distributed import as_completed

        for fut in as_completed(futures):
            done(futures[fut], fut.result())


def map_page(
    cfg: PageConfig,
    *,
    restart: bool = False,
    scheduler: str | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> MapResult:
    """Fit every tile of ``cfg``'s page and write its outputs (see the module's doc).

    **Arguments:**

    - ``restart``: discard an unfinished store of other inputs instead of refusing.
    - ``scheduler``: a Dask scheduler address or ``local:N`` (default: ``cfg.dask``, else this process).
    - ``progress``: called as ``progress(step, done, total)`` (tiles stored so far, of all); an exception it
      raises stops the run, leaving a resumable store.
    """
    report = progress or (lambda *_: None)
    t0 = time.perf_counter()
    report("tabulating pigments", 0, 0)
    page = prepare(cfg)
    t_prep = time.perf_counter() - t0
    out = cfg.output_dir
    shape = (page.captures.rows, page.captures.cols, page.captures.wavelength_nm.size)
    store = PageStore.create_or_resume(out, shape, (cfg.chunk.rows, cfg.chunk.cols), _attrs(page), restart=restart)
    finished = store.tiles_done()
    todo = [t for t in page.tiles if not finished[t.index]]
    count = [len(page.tiles) - len(todo)]
    report("tiles", count[0], len(page.tiles))

    def done(tile: Tile, maps: dict[str, np.ndarray]) -> None:
        store.write_tile(tile.rows, tile.cols, maps, tile.index)
        count[0] += 1
        report("tiles", count[0], len(page.tiles))

    t1 = time.perf_counter()
    sched = scheduler or (cfg.dask.scheduler if cfg.dask else None)
    if sched:
        _run_dask(page.work, todo, done, sched)
    else:
        _run_local(page.work, todo, done)
    t_fit = time.perf_counter() - t1
    report("writing outputs", count[0], len(page.tiles))
    final = store.finish(out)
    from naraehon_fit.page.exports import write_outputs

    timings = {
        "prepare_s": t_prep,
        "tiles_s": t_fit,
        "tiles_run": len(todo),
        "tiles_resumed": len(page.tiles) - len(todo),
        "scheduler": sched or "in-process",
    }
    summary, files = write_outputs(final, page, timings)
    return MapResult(final.path, summary, files)
