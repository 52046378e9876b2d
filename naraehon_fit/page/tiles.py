# pyright: reportUnknownMemberType=false
"""One tile of a page: calibrate its pixels, fit them (:func:`naraehon_fit.page.pixels.fit_pixels`), and derive
the per-pixel maps (:data:`naraehon_fit.page.store.PIXEL_MAPS`, :data:`~naraehon_fit.page.store.BAND_MAPS`).

A tile is the unit of work everywhere: in this process, on a Dask worker, or sharded over several JAX devices
(the pixel axis split across them). Every tile is padded to the full tile size, so one compiled program serves
the whole page.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from naraehon_fit.page.captures import CaptureSet, open_captures
from naraehon_fit.page.config import PageConfig
from naraehon_fit.page.pixels import fit_pixels, pigment_rows
from naraehon_fit.page.store import BAND_MAPS, PIXEL_MAPS
from naraehon_fit.page.tables import PageTables

__all__ = ["Tile", "TileWork", "compute_tile", "tile_grid"]


@dataclasses.dataclass(frozen=True)
class Tile:
    """A tile: its index in the tile grid and its window of rows and columns."""

    index: tuple[int, int]
    rows: slice
    cols: slice


def tile_grid(rows: int, cols: int, tile_rows: int, tile_cols: int) -> list[Tile]:
    """The tiles covering a rows x cols image, row-major."""
    return [
        Tile((i, j), slice(r, min(r + tile_rows, rows)), slice(c, min(c + tile_cols, cols)))
        for i, r in enumerate(range(0, rows, tile_rows))
        for j, c in enumerate(range(0, cols, tile_cols))
    ]


@dataclasses.dataclass(frozen=True, eq=False)
class TileWork:
    """What a worker needs to fit any tile of a page: the config (captures are opened from it, once per
    process) and the page's tables. Picklable, for Dask."""

    config: PageConfig
    tables: PageTables

    @property
    def pad_to(self) -> int:
        return self.config.chunk.rows * self.config.chunk.cols


_CAPTURES: dict[str, CaptureSet] = {}


def _captures(cfg: PageConfig) -> CaptureSet:
    """The captures of ``cfg``, opened once per process (a Dask worker reuses them across tiles)."""
    key = cfg.sha256 + str(cfg.data_dir)
    if key not in _CAPTURES:
        _CAPTURES.clear()
        _CAPTURES[key] = open_captures(cfg)
    return _CAPTURES[key]


@functools.lru_cache(maxsize=4)
def _device_tables(tables: PageTables, sharded: bool) -> tuple[jax.Array, jax.Array, jax.Array]:
    arrays = (tables.values, tables.slopes, tables.log_d)
    if not sharded:
        return tuple(jnp.asarray(a) for a in arrays)  # type: ignore[return-value]
    rep = jax.sharding.NamedSharding(_mesh(), jax.sharding.PartitionSpec())
    return tuple(jax.device_put(a, rep) for a in arrays)  # type: ignore[return-value]


@functools.lru_cache(maxsize=1)
def _mesh() -> jax.sharding.Mesh:
    return jax.sharding.Mesh(np.array(jax.devices()), ("pixels",))


def _fit(y: np.ndarray, work: TileWork) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Fit rows of ``y`` (n, J), padded to the tile size (and split over the devices when there are several);
    returns the fit (:class:`PixelFit`'s fields as arrays of n) and the fitted spectra (n, J)."""
    n = y.shape[0]
    n_dev = jax.device_count()
    size = -(-max(work.pad_to, n) // n_dev) * n_dev
    padded = np.concatenate([y, np.broadcast_to(y[:1], (size - n, y.shape[1]))]) if size > n else y
    values, slopes, log_d = _device_tables(work.tables, n_dev > 1)
    if n_dev > 1:
        yj = jax.device_put(padded, jax.sharding.NamedSharding(_mesh(), jax.sharding.PartitionSpec("pixels")))
    else:
        yj = jnp.asarray(padded)
    noise = jnp.asarray(work.config.fit.noise_std or 0.0)
    fit = fit_pixels(
        yj, values, slopes, log_d, noise, steps=work.config.fit.newton_steps, candidates=work.config.fit.candidates
    )
    spectra = _model_spectra(values, slopes, log_d, fit.pigment, fit.log_d, fit.scale)
    fields = {k: np.asarray(v)[:n] for k, v in fit._asdict().items()}
    return fields, np.asarray(spectra)[:n]


@jax.jit
def _model_spectra(values, slopes, log_d, pigment, u, scale):
    return scale[:, None] * pigment_rows(values, slopes, log_d, pigment, u)


def _log_linear(table: np.ndarray, log_d: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Rows of ``table`` (n, K, ...) interpolated linearly in ln(value) at u (n,) on the even grid ``log_d``."""
    h = log_d[1] - log_d[0]
    x = np.clip((u - log_d[0]) / h, 0.0, log_d.size - 1.0)
    i = np.minimum(np.floor(x).astype(int), log_d.size - 2)
    t = (x - i).reshape((-1,) + (1,) * (table.ndim - 2))
    n = np.arange(u.size)
    return np.exp((1 - t) * np.log(table[n, i]) + t * np.log(table[n, i + 1]))


def _delta_e(wl: np.ndarray, data: np.ndarray, model: np.ndarray, n_lights: int) -> np.ndarray:
    """CIEDE2000 of model against data (n, L·B), averaged over the lights."""
    from naraehon_fit.outputs.colour import colour_delta_e2000

    b = wl.size
    de = [colour_delta_e2000(wl, data[:, l * b : (l + 1) * b], model[:, l * b : (l + 1) * b]) for l in range(n_lights)]
    return np.mean(np.stack(de), axis=0)


def _derived(fit: dict[str, np.ndarray], tables: PageTables) -> dict[str, np.ndarray]:
    p, u = fit["pigment"], fit["log_d"]
    d = np.exp(u)
    sigma = np.where(np.isfinite(fit["log_d_sigma"]), d * fit["log_d_sigma"], np.nan)
    return {
        "pigment": p.astype(np.int16),
        "runner_up": fit["runner_up"].astype(np.int16),
        "cost": fit["cost"],
        "runner_up_cost": fit["runner_up_cost"],
        "grain_size_um": d,
        "grain_size_sigma_um": sigma,
        "scale": fit["scale"],
        "roughness_m": _log_linear(tables.roughness[p], tables.log_d, u),
        "at_range_edge": fit["at_range_edge"].astype(np.uint8),
        "sigma_a": _log_linear(tables.sigma_a[p], tables.log_d, u),
        "sigma_s_prime": _log_linear(tables.sigma_s_prime[p], tables.log_d, u),
        "eta": tables.eta[p],
    }


def compute_tile(work: TileWork, tile: Tile) -> dict[str, np.ndarray]:
    """The maps of one tile: arrays (h, w) and (h, w, bands), filled (-1, NaN) where a pixel is not fitted."""
    caps = _captures(work.config)
    refl, valid = caps.reflectance(tile.rows, tile.cols)
    h, w, n_l, b = refl.shape
    out: dict[str, np.ndarray] = {n: np.full((h, w), f, dtype=dt) for n, (dt, f) in PIXEL_MAPS.items()}
    out.update({n: np.full((h, w, b), np.nan) for n in BAND_MAPS})
    idx = np.flatnonzero(valid.ravel())
    if idx.size == 0:
        return out
    y = refl.reshape(h * w, n_l * b)[idx]
    fit, model = _fit(y, work)
    values: dict[str, Any] = _derived(fit, work.tables)
    values["rms"] = np.sqrt(np.maximum(fit["cost"], 0.0) / y.shape[1])
    values["delta_e2000"] = _delta_e(caps.wavelength_nm, y, model, n_l)
    r, c = np.unravel_index(idx, (h, w))
    for name, v in values.items():
        out[name][r, c] = v
    return out
