"""Spectral image cubes: one reader per file kind, each reading a window of rows and columns on demand, so that
a page is never held in memory whole.

A reader is registered by its format name (:func:`register`): ``envi`` (``spectral``), ``tiff`` (``tifffile``,
multi-page or multi-channel), ``bands`` (one single-band image per wavelength, named by a ``{nm}`` pattern) and
``exr`` (a multi-channel OpenEXR whose channel names carry the wavelength in nm). Every reader yields a
:class:`CubeSource`: the cube's shape (rows, cols, bands), its wavelengths (nm) when the file carries them, and
``read(rows, cols)`` of a window as float64 (rows, cols, bands).
"""

from __future__ import annotations

import dataclasses
import glob
import pathlib
import re
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from naraehon_fit.errors import InputError

__all__ = ["CubeSource", "formats", "open_cube", "register"]


class CubeSource(Protocol):
    """A spectral image cube on disk, read a window at a time: ``file`` (its path), ``shape`` (rows, cols,
    bands) and ``wavelengths_nm`` (nm, when the file carries them)."""

    @property
    def file(self) -> str: ...

    @property
    def shape(self) -> tuple[int, int, int]: ...

    @property
    def wavelengths_nm(self) -> np.ndarray | None: ...

    def read(self, rows: slice, cols: slice) -> np.ndarray:
        """The window ``[rows, cols]`` as float64, shape (h, w, bands)."""
        ...


Opener = Callable[[pathlib.Path, str], CubeSource]
_READERS: dict[str, Opener] = {}


def register(name: str) -> Callable[[Opener], Opener]:
    """Register a reader under a format name (the config's ``format``)."""

    def deco(f: Opener) -> Opener:
        _READERS[name] = f
        return f

    return deco


def formats() -> tuple[str, ...]:
    return tuple(sorted(_READERS))


def open_cube(path: pathlib.Path, fmt: str, band_axis: str = "auto") -> CubeSource:
    """Open ``path`` with the reader of ``fmt``; ``band_axis`` (``auto``, ``first``, ``last``) places the band axis
    of a TIFF.

    **Raises:** :class:`InputError` naming the file for a missing file, an unreadable one or an unknown format.
    """
    if fmt not in _READERS:
        raise InputError(f"unknown cube format {fmt!r}: valid formats are {', '.join(formats())}", file=str(path))
    try:
        return _READERS[fmt](path, band_axis)
    except InputError:
        raise
    except FileNotFoundError:
        raise InputError("file not found", file=str(path)) from None
    except Exception as e:  # noqa: BLE001 (a reader's own error: a damaged or foreign file)
        raise InputError(f"cannot be read as {fmt}: {type(e).__name__}: {e}", file=str(path)) from None


def _require(path: pathlib.Path) -> None:
    if not path.is_file():
        raise InputError("file not found", file=str(path))


def _bands_first(a: Any, path: pathlib.Path, band_axis: str) -> bool:
    """Whether a 3-axis TIFF holds its bands first: as ``band_axis`` says, else as the file's own axes say
    (tifffile's series axes: samples ``S`` last means one page of interleaved bands, ``...YX`` a page per band)."""
    if len(a.shape) not in (2, 3):
        raise InputError(f"a cube must have 3 axes (rows, cols, bands); this one has shape {a.shape}", file=str(path))
    if len(a.shape) == 2 or band_axis == "last":
        return False
    if band_axis == "first":
        return True
    return not str(getattr(a, "axes", "YXS")).endswith("S")


@dataclasses.dataclass
class _ArraySource:
    """A cube backed by an array-like (a zarr view of a TIFF, a memmap, an array)."""

    file: str
    array: Any
    bands_first: bool
    wavelengths_nm: np.ndarray | None = None

    @property
    def shape(self) -> tuple[int, int, int]:
        s = tuple(self.array.shape)
        if len(s) == 2:
            return (int(s[0]), int(s[1]), 1)
        return (int(s[1]), int(s[2]), int(s[0])) if self.bands_first else (int(s[0]), int(s[1]), int(s[2]))

    def read(self, rows: slice, cols: slice) -> np.ndarray:
        if self.array.ndim == 2:
            return np.asarray(self.array[rows, cols], dtype=np.float64)[:, :, None]
        if self.bands_first:
            return np.moveaxis(np.asarray(self.array[:, rows, cols], dtype=np.float64), 0, -1)
        return np.asarray(self.array[rows, cols, :], dtype=np.float64)


class _TiffArray:
    """The first series of a TIFF as a lazily read array. An uncompressed, contiguous series is memory-mapped
    (a window reads only its own bytes); otherwise each window read opens the file, decodes only the strips or
    tiles it needs (zarr over the TIFF) and closes it again. No file stays open between reads."""

    def __init__(self, path: pathlib.Path):
        import tifffile

        _require(path)
        self.path = path
        with tifffile.TiffFile(path) as tf:
            if not tf.series:
                raise InputError("a TIFF with no image", file=str(path))
            self.shape = tuple(int(n) for n in tf.series[0].shape)
            self.axes = str(tf.series[0].axes)
            self.contiguous = tf.series[0].dataoffset is not None
        self.ndim = len(self.shape)

    def __getitem__(self, key: Any) -> np.ndarray:
        import tifffile
        import zarr

        if self.contiguous:
            # a copy of the window; the map is released when ``mm`` goes out of scope here
            mm = tifffile.memmap(self.path, mode="r")
            return np.array(mm[key])
        with tifffile.TiffFile(self.path) as tf, tf.series[0].aszarr() as store:
            return np.asarray(zarr.open_array(store, mode="r")[key])


def _tiff_array(path: pathlib.Path) -> Any:
    return _TiffArray(path)


@register("tiff")
def _open_tiff(path: pathlib.Path, band_axis: str) -> CubeSource:
    arr = _tiff_array(path)
    return _ArraySource(str(path), arr, _bands_first(arr, path, band_axis))


@register("envi")
def _open_envi(path: pathlib.Path, band_axis: str) -> CubeSource:
    from spectral.io import envi

    _require(path)
    img: Any = envi.open(str(path))
    mm = img.open_memmap(interleave="bip")  # (rows, cols, bands), read lazily from the file
    wl = _envi_wavelengths(img.metadata, path)
    return _ArraySource(str(path), mm, False, wl)


def _envi_wavelengths(meta: dict[str, Any], path: pathlib.Path) -> np.ndarray | None:
    """The header's ``wavelength`` list in nm (``wavelength units`` nm, µm or micrometers; nm if not given)."""
    if "wavelength" not in meta:
        return None
    wl = np.asarray([float(x) for x in meta["wavelength"]], dtype=np.float64)
    unit = str(meta.get("wavelength units", "nm")).strip().lower()
    scale = {"nm": 1.0, "nanometers": 1.0, "um": 1e3, "µm": 1e3, "micrometers": 1e3, "microns": 1e3}.get(unit)
    if scale is None:
        raise InputError(f"wavelength units {unit!r}: valid units are nm and micrometers", file=str(path))
    return wl * scale


@dataclasses.dataclass
class _BandsSource:
    """One single-band image per wavelength (TIFF), named by a ``{nm}`` pattern."""

    file: str
    bands: list[Any]
    wavelengths_nm: np.ndarray | None

    @property
    def shape(self) -> tuple[int, int, int]:
        r, c = self.bands[0].shape[:2]
        return (int(r), int(c), len(self.bands))

    def read(self, rows: slice, cols: slice) -> np.ndarray:
        return np.stack([np.asarray(b[rows, cols], dtype=np.float64) for b in self.bands], axis=-1)


@register("bands")
def _open_bands(path: pathlib.Path, band_axis: str) -> CubeSource:
    """``path`` holds ``{nm}``; each match's number is its wavelength (nm), sorted increasing."""
    pattern = str(path)
    if "{nm}" not in pattern:
        raise InputError("a 'bands' capture names its files with a {nm} pattern (e.g. b{nm}.tif)", file=pattern)
    head, tail = pattern.split("{nm}", 1)
    rx = re.compile(re.escape(head) + r"([0-9]+(?:\.[0-9]+)?)" + re.escape(tail) + "$")
    found = sorted(
        (float(m.group(1)), f) for f in glob.glob(glob.escape(head) + "*" + glob.escape(tail)) if (m := rx.match(f))
    )
    if len(found) < 2:
        raise InputError(f"{len(found)} band file(s) match the pattern: at least 2 are needed", file=pattern)
    bands = [_tiff_array(pathlib.Path(f)) for _, f in found]
    shapes = {tuple(b.shape) for b in bands}
    if len(shapes) != 1 or len(next(iter(shapes))) != 2:
        raise InputError(f"band files must be 2-D images of one shape; found shapes {sorted(shapes)}", file=pattern)
    return _BandsSource(pattern, bands, np.array([w for w, _ in found]))


@register("exr")
def _open_exr(path: pathlib.Path, band_axis: str) -> CubeSource:
    """Channels whose names hold a number (``450``, ``b450nm``, ``S0.450``...): that number is the wavelength,
    nm; the whole file is read (OpenEXR reads whole parts)."""
    from naraehon_fit.outputs.exr import read_exr

    _require(path)
    _, channels = read_exr(str(path))
    numbered = []
    for name, values in channels.items():
        m = re.search(r"([0-9]+(?:\.[0-9]+)?)", name)
        if m is not None:
            numbered.append((float(m.group(1)), name, values))
    if len(numbered) < 2:
        raise InputError(
            f"an EXR cube needs >= 2 channels named by their wavelength in nm (found {sorted(channels)})",
            file=str(path),
        )
    numbered.sort()
    cube = np.stack([np.asarray(v, dtype=np.float64) for _, _, v in numbered], axis=-1)
    return _ArraySource(str(path), cube, False, np.array([w for w, _, _ in numbered]))
