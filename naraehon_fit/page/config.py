"""The configuration of a whole-page map (``fit-pigment map --config page.yaml``): YAML read with the package's
strict loader (:func:`naraehon_fit.yamlio.load_yaml`), validated by pydantic; unknown keys are errors naming the
key path and line.

A page is captured once per light direction (as in RTI/PTM captures); every capture is a spectral image cube
(rows, columns, bands) of the same shape, with its own white (and optionally dark) reference, so that each is
calibrated to a reflectance factor (1 = a perfect white diffuser under the same light)::

    page: ehon-leaf-3
    wavelengths_nm: [420, 440, ...]        # when the files do not carry them (TIFF, EXR without numbers)
    view: {zenith_deg: 0, azimuth_deg: 0}
    captures:
      - file: light_045.tif                # format from the suffix or `format:`
        light: {azimuth_deg: 45, elevation_deg: 40}
        white: white_045.tif               # or `reference_region:` on the page itself
        dark: dark.tif                     # optional
    library:
      - fit: ../out/gunjo/fit.json         # a fit-pigment fit
      - library: ../out/library.json       # an exported library (all its pigments, or `pigments: [...]`)
      - synthetic: rokusho-natural         # the truth of a shipped SYNTHETIC example pigment
    grain_size_um: {min: 2, max: 300}      # the search range of the grain size

Paths are relative to ``data_root`` (itself relative to the config's folder; default the config's folder);
``output`` is relative to the config's folder (default ``out/<page>``).
"""

from __future__ import annotations

import itertools
import math
import os
import pathlib
from typing import Any, Literal

from pydantic import Field, PrivateAttr, ValidationError, field_validator, model_validator

from naraehon_fit.errors import InputError
from naraehon_fit.files import read_input, sha256_bytes
from naraehon_fit.strict import StrictModel
from naraehon_fit.yamlio import key_path, load_yaml, node_lines

__all__ = [
    "CaptureSpec",
    "FitSpec",
    "LibrarySpec",
    "LightSpec",
    "PageConfig",
    "ReferenceRegion",
    "load_page_config",
]

CubeFormat = Literal["envi", "tiff", "bands", "exr"]


class LightSpec(StrictModel):
    """A light direction: azimuth in the page's plane (degrees, counter-clockwise from the page's +x, i.e. its
    columns' direction) and elevation above the page (degrees, (0, 90]: 90 = straight above)."""

    azimuth_deg: float = Field(ge=-360.0, le=360.0)
    elevation_deg: float = Field(gt=0.0, le=90.0)

    @property
    def incidence_deg(self) -> float:
        """The polar angle of the light from the page's normal, degrees."""
        return 90.0 - self.elevation_deg


class ViewSpec(StrictModel):
    """The camera's direction: polar angle from the page's normal (degrees, [0, 90)) and azimuth (degrees)."""

    zenith_deg: float = Field(default=0.0, ge=0.0, lt=90.0)
    azimuth_deg: float = Field(default=0.0, ge=-360.0, le=360.0)


class ReferenceRegion(StrictModel):
    """A region of the capture itself that shows a white reference target of known reflectance factor
    (pixels: ``row``, ``col`` of its top-left corner, ``height`` and ``width``)."""

    row: int = Field(ge=0)
    col: int = Field(ge=0)
    height: int = Field(ge=1)
    width: int = Field(ge=1)


class CaptureSpec(StrictModel):
    """One capture: the page under one light.

    ``file`` is an ENVI header (``.hdr``), a TIFF (multi-page or multi-channel), a multi-channel OpenEXR, or for
    ``format: bands`` a pattern with ``{nm}`` that names one single-band image per wavelength (``b{nm}.tif``).
    ``white``/``dark`` are frames of the same kind and shape; ``reference_region`` takes the white from the
    capture instead of a white frame.
    """

    file: str = Field(min_length=1)
    format: CubeFormat | None = None
    light: LightSpec
    white: str | None = None
    dark: str | None = None
    reference_region: ReferenceRegion | None = None
    #: where a TIFF's bands are: ``auto`` reads the file's own layout (interleaved samples: last; a page per
    #: band: first)
    band_axis: Literal["auto", "first", "last"] = "auto"

    @model_validator(mode="after")
    def _one_white(self) -> CaptureSpec:
        if (self.white is None) == (self.reference_region is None):
            raise ValueError("give exactly one of 'white' (a white frame) and 'reference_region'")
        return self

    def cube_format(self) -> CubeFormat:
        """The format: ``format`` if given, else from ``file``'s suffix."""
        if self.format is not None:
            return self.format
        name = self.file.lower()
        if "{nm}" in self.file:
            return "bands"
        for suffix, fmt in ((".hdr", "envi"), (".tif", "tiff"), (".tiff", "tiff"), (".exr", "exr")):
            if name.endswith(suffix):
                return fmt  # type: ignore[return-value]
        raise ValueError(f"cannot tell the format of {self.file!r} from its suffix: give format: envi|tiff|bands|exr")


class LibrarySpec(StrictModel):
    """One source of pigments: exactly one of ``fit`` (a fit.json), ``library`` (an exported library JSON, all
    its pigments or those in ``pigments``), ``synthetic`` (a shipped SYNTHETIC example pigment's truth)."""

    fit: str | None = None
    library: str | None = None
    pigments: list[str] | None = None
    synthetic: str | None = None
    name: str | None = None

    @model_validator(mode="after")
    def _exactly_one(self) -> LibrarySpec:
        given = [k for k in ("fit", "library", "synthetic") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of 'fit', 'library', 'synthetic'")
        if self.pigments is not None and self.library is None:
            raise ValueError("'pigments' selects pigments of a 'library' file")
        return self


class GrainRange(StrictModel):
    """The search range of the grain size, µm (``min`` < ``max``, both > 0)."""

    min: float = Field(default=2.0, gt=0.0)
    max: float = Field(default=300.0, gt=0.0)

    @model_validator(mode="after")
    def _ordered(self) -> GrainRange:
        if not self.max > self.min:
            raise ValueError(f"max ({self.max}) must exceed min ({self.min})")
        return self


class FitSpec(StrictModel):
    """How each pixel is fitted (:mod:`naraehon_fit.page.pixels`).

    ``grid_points``: grain sizes tabulated log-evenly over the range (the search grid; the refinement between
    them uses cubic Hermite interpolation with the model's exact derivative). ``candidates``: how many pigments,
    best on the grid first, are refined per pixel (0: all). ``noise_std``: the reflectance
    noise (1 sigma, absolute) if known; else it is estimated per pixel from its residual.
    """

    grid_points: int = Field(default=96, ge=8, le=1024)
    newton_steps: int = Field(default=6, ge=0, le=50)
    #: pigments refined per pixel, best on the grid first (the rest keep their grid cost); 0: all
    candidates: int = Field(default=2, ge=0, le=64)
    noise_std: float | None = Field(default=None, gt=0.0)


class ChunkSpec(StrictModel):
    """The image is fitted in tiles of ``rows`` x ``cols`` pixels: the unit of work, of storage and of resuming."""

    rows: int = Field(default=128, ge=1, le=8192)
    cols: int = Field(default=128, ge=1, le=8192)


class DaskSpec(StrictModel):
    """Run the tiles as tasks on Dask: ``scheduler`` is a scheduler address (``tcp://host:8786``) or
    ``local:N`` (a LocalCluster of N single-threaded worker processes)."""

    scheduler: str = Field(min_length=1)


class PageConfig(StrictModel):
    """A page to map: its captures, the pigments that may be on it, and how to fit."""

    page: str = Field(min_length=1)
    description: str | None = None
    data_root: str | None = None
    wavelengths_nm: list[float] | None = None
    view: ViewSpec = ViewSpec()
    captures: list[CaptureSpec] = Field(min_length=1)
    white_reflectance: float = Field(default=1.0, gt=0.0, le=2.0)
    mask: str | None = None
    library: list[LibrarySpec] = Field(min_length=1)
    grain_size_um: GrainRange = GrainRange()
    fit: FitSpec = FitSpec()
    chunk: ChunkSpec = ChunkSpec()
    dask: DaskSpec | None = None
    output: str | None = None

    _path: pathlib.Path | None = PrivateAttr(None)
    _sha256: str | None = PrivateAttr(None)
    _lines: dict[Any, int] = PrivateAttr(default_factory=dict)

    @field_validator("wavelengths_nm")
    @classmethod
    def _increasing(cls, v: list[float] | None) -> list[float] | None:
        if v is not None:
            if len(v) < 2 or any(not (math.isfinite(x) and x > 0) for x in v):
                raise ValueError("wavelengths_nm must be at least 2 finite wavelengths > 0 nm")
            if any(b <= a for a, b in itertools.pairwise(v)):
                raise ValueError("wavelengths_nm must be strictly increasing")
        return v

    @property
    def path(self) -> pathlib.Path | None:
        """The config file (None for a config built in Python)."""
        return self._path

    @property
    def sha256(self) -> str:
        """SHA-256 of the config file's bytes (of its JSON dump for a config built in Python)."""
        return self._sha256 or sha256_bytes(self.model_dump_json().encode())

    @property
    def base_dir(self) -> pathlib.Path:
        return self._path.parent if self._path is not None else pathlib.Path.cwd()

    @property
    def data_dir(self) -> pathlib.Path:
        """The folder capture, reference, mask and library paths are relative to."""
        return (self.base_dir / self.data_root).resolve() if self.data_root else self.base_dir

    @property
    def output_dir(self) -> pathlib.Path:
        return (self.base_dir / (self.output or f"out/{self.page}")).resolve()

    def resolve(self, p: str) -> pathlib.Path:
        """A path of the config, relative to :attr:`data_dir`."""
        return (self.data_dir / os.path.expanduser(p)).resolve()

    def line_of(self, *loc: str | int) -> int | None:
        """The YAML line of a key path (None when unknown)."""
        return self._lines.get(tuple(loc))

    def error(self, message: str, *loc: str | int) -> InputError:
        """An :class:`InputError` naming this config's file, the line of ``loc`` and its key path."""
        key = "".join(f"[{p}]" if isinstance(p, int) else (f".{p}" if i else p) for i, p in enumerate(loc))
        return InputError(message, file=str(self._path) if self._path else None, line=self.line_of(*loc), key=key)


def load_page_config(path: str | os.PathLike[str]) -> PageConfig:
    """Read and validate a page config (YAML); problems are :class:`InputError` naming the file, line and key."""
    raw = read_input(path, "page config")
    text = raw.decode("utf-8-sig", errors="replace")
    if not text.strip():
        raise InputError("page config is empty", file=str(path))
    data, node = load_yaml(text, str(path))
    if not isinstance(data, dict):
        raise InputError("a page config must be a YAML mapping (key: value)", file=str(path))
    lines = node_lines(node) if node is not None else {}
    try:
        cfg = PageConfig.model_validate(data)
    except ValidationError as e:
        raise _page_validation_error(e, str(path), lines) from None
    cfg._path = pathlib.Path(path).resolve()
    cfg._sha256 = sha256_bytes(raw)
    cfg._lines = lines
    return cfg


def _page_validation_error(e: ValidationError, file: str, lines: dict[Any, int]) -> InputError:
    """The first problem pydantic found (unknown keys first), with its key path, line, and for an unknown key the
    valid keys at that place."""
    first = min(e.errors(), key=lambda x: x["type"] != "extra_forbidden")
    loc = tuple(first["loc"])
    line = next((lines[loc[:n]] for n in range(len(loc), 0, -1) if loc[:n] in lines), None)
    if first["type"] == "extra_forbidden":
        model = _model_at(loc[:-1])
        msg = "unknown key" + (f"; valid keys here are {', '.join(sorted(model.model_fields))}" if model else "")
    else:
        msg = first["msg"] + (f" (got {first['input']!r})" if "input" in first and first["type"] != "missing" else "")
    more = len(e.errors()) - 1
    if more:
        msg += f" (and {more} more problem{'s' if more > 1 else ''})"
    return InputError(msg, file=file, line=line, key=key_path(loc))


def _model_at(parent: tuple[Any, ...]) -> type[StrictModel] | None:
    """The config model of the mapping at key path ``parent`` (None where it is not one)."""
    model: Any = PageConfig
    for part in parent:
        if isinstance(part, int):
            continue
        ann = getattr(model.model_fields.get(part), "annotation", None)
        args = (ann, *getattr(ann, "__args__", ()))
        model = next((a for a in args if isinstance(a, type) and issubclass(a, StrictModel)), None)
        if model is None:
            return None
    return model
