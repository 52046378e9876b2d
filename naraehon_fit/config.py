"""The configuration file of a pigment fit: YAML (:func:`naraehon_fit.yamlio.load_yaml`: ``yaml.safe_load``
refusing duplicate keys and alias bombs) validated by a pydantic schema.

Unknown keys are errors whose message gives the key path (``measurements[2].colum``) and the YAML line.
Paths are relative to the config file: ``data_root`` to the config's folder, measurement files (and their
dark, white and white-reflectance files) to the data root. The data root is, in order of precedence, the
``data_root`` argument (the command line's ``--data-root``), the environment variable ``NARAEHON_DATA``, the
config's ``data_root``, the config's folder. ``output`` is relative to the config's folder.

A ``defaults:`` section holds any measurement key (format, dark, white, geometry, noise...) shared by all
measurements; a key given in a measurement wins.

The ``model:`` block is optional: a config without one (measurements, sizes, geometry) gets its model chosen
by ``fit-pigment`` (:attr:`Config.model_given`, :func:`naraehon_fit.fit.choose_model`).
"""

from __future__ import annotations

import os
import pathlib
import re
import typing
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, Field, PrivateAttr, ValidationError, field_validator

from naraehon_fit.errors import InputError
from naraehon_fit.files import read_input, safe_name, sha256_bytes
from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.grains import grain_size_table
from naraehon_fit.posterior.options import PosteriorOptions
from naraehon_fit.spectra.counts import CountsNoise
from naraehon_fit.spectra.measurement import Measurement
from naraehon_fit.spectra.readers import FORMATS, read_measurement
from naraehon_fit.strict import StrictModel
from naraehon_fit.yamlio import key_path, load_yaml, node_lines

__all__ = ["ENV_DATA_ROOT", "Config", "GeometrySpec", "MeasurementEntry", "NoiseSpec", "load_config"]

ENV_DATA_ROOT = "NARAEHON_DATA"


def _folder_name(pigment: str) -> str:
    """The default output folder's name for ``pigment``: the name itself when it is a plain file name (letters,
    digits, ``_``, ``-``, ``.``, not starting with a dot, at most 64 characters), else
    :func:`naraehon_fit.files.safe_name` of it, so that no pigment name can lead outside ``out/``."""
    if re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}", pigment) and ".." not in pigment:
        return pigment
    return safe_name(pigment) or "pigment"


def _no_nul(value: Any) -> Any:
    """A name that becomes a path holds no NUL character (the operating system refuses one)."""
    if isinstance(value, str) and "\x00" in value:
        raise ValueError("a NUL character (\\0) cannot be part of a file name")
    return value


class GeometrySpec(StrictModel):
    """Geometry as written in a config (degrees, mm); see :class:`naraehon_fit.Geometry`."""

    incidence_deg: float = Field(ge=0.0, lt=90.0)
    view_deg: float = Field(0.0, ge=0.0, lt=90.0)
    azimuth_deg: float = Field(180.0, ge=-360.0, le=360.0)
    spot_radius_mm: float | None = Field(None, gt=0.0)
    kind: Literal["bidirectional", "hemispherical"] = "bidirectional"

    def to_geometry(self) -> Geometry:
        return Geometry(**self.model_dump())


class NoiseSpec(StrictModel):
    """Counts noise model of the spectrometer (see :class:`naraehon_fit.spectra.counts.CountsNoise`)."""

    gain_e_per_count: float = Field(gt=0.0)
    read_noise_counts: float = Field(ge=0.0)
    bias_counts: float = 0.0


_FORMAT = Literal["csv", "tsv", "oceanview", "spectrasuite", "json"]
assert set(typing.get_args(_FORMAT)) == set(FORMATS)  # the config accepts what the readers read


class _EntryFields(StrictModel):
    file: str | None = None
    format: _FORMAT | None = None
    column: str | None = None
    wavelength_column: str | None = None
    std_column: str | None = None
    unit: Literal["fraction", "percent"] | None = None
    wavelength_unit: Literal["nm", "um", "angstrom"] | None = None
    wavelength_overlap: Literal["error", "drop"] | None = None
    dark: str | None = None
    white: str | None = None
    white_reflectance: float | str | None = None
    white_reflectance_column: str | None = None
    noise: NoiseSpec | None = None
    geometry: GeometrySpec | None = None
    sample: dict[str, Any] | None = None

    @field_validator("file", "dark", "white", "white_reflectance")
    @classmethod
    def _paths(cls, v: Any) -> Any:
        return _no_nul(v)


class MeasurementDefaults(_EntryFields):
    """Keys shared by every measurement of the config."""


class MeasurementEntry(_EntryFields):
    """One measured file of the series."""

    label: str | None = None
    grain: int | None = Field(None, ge=1, le=20)
    grain_size_um: float | None = Field(None, gt=0.0)
    grain_size_note: str | None = None
    hold_out: bool = False

    @field_validator("file")
    @classmethod
    def _nonempty(cls, v: str | None) -> str | None:
        if v is not None and not v.strip():
            raise ValueError("file must not be empty")
        return v


class Config(StrictModel):
    """A pigment's fit: what was measured, the model's options and the fit's."""

    pigment: str
    description: str | None = None
    data_root: str | None = None
    defaults: MeasurementDefaults = MeasurementDefaults()
    measurements: list[MeasurementEntry] = Field(min_length=1)
    model: ModelOptions = ModelOptions()
    fit: FitOptions = FitOptions()
    posterior: PosteriorOptions = PosteriorOptions()
    output: str | None = None

    @field_validator("pigment", "data_root", "output")
    @classmethod
    def _paths(cls, v: Any) -> Any:
        return _no_nul(v)

    _path: pathlib.Path | None = PrivateAttr(None)
    _sha256: str | None = PrivateAttr(None)
    _root: pathlib.Path | None = PrivateAttr(None)
    _lines: dict = PrivateAttr(default_factory=dict)

    # ---------------------------------------------------------------------------------------------------------
    @property
    def model_given(self) -> bool:
        """Whether the config has a ``model:`` block; without one ``fit-pigment`` chooses the model itself
        (:func:`naraehon_fit.fit.choose_model`: grain law and eta model by cross-validation)."""
        return "model" in self.model_fields_set

    @property
    def path(self) -> pathlib.Path | None:
        """The config file (resolved), None for a config built in memory."""
        return self._path

    @property
    def sha256(self) -> str | None:
        """sha256 of the config file's bytes."""
        return self._sha256

    @property
    def base_dir(self) -> pathlib.Path:
        return self._path.parent if self._path is not None else pathlib.Path.cwd()

    @property
    def data_root_dir(self) -> pathlib.Path:
        """The folder measurement files are relative to (see the module docstring for precedence)."""
        if self._root is not None:
            return self._root
        if self.data_root is not None:
            return (self.base_dir / self.data_root).resolve()
        return self.base_dir

    @property
    def output_dir(self) -> pathlib.Path:
        """Where the fit writes its results (``output``, relative to the config's folder; default out/<pigment>)."""
        out = self.output if self.output is not None else f"out/{_folder_name(self.pigment)}"
        return (self.base_dir / out).resolve()

    def fit_wavelengths_nm(self) -> np.ndarray:
        """The fit grid, nm: start to stop inclusive in steps of step (colour's SpectralShape semantics)."""
        g = self.fit.wavelength_nm
        n = int(np.floor((g.stop - g.start) / g.step + 1e-9)) + 1
        return g.start + g.step * np.arange(n)

    def fit_range_nm(self) -> tuple[float, float]:
        wl = self.fit_wavelengths_nm()
        return float(wl[0]), float(wl[-1])

    def resolve(self, p: str) -> pathlib.Path:
        q = pathlib.Path(os.path.expanduser(p))
        return q if q.is_absolute() else self.data_root_dir / q

    def _where(self, *loc) -> dict:
        key = key_path(loc)
        return {"file": str(self._path) if self._path else None, "line": self._lines.get(tuple(loc)), "key": key}

    def entry(self, i: int) -> dict[str, Any]:
        """Measurement ``i``'s keys with the defaults filled in."""
        e = self.measurements[i]
        out = {k: getattr(self.defaults, k) for k in _EntryFields.model_fields}
        for k in e.model_fields_set:
            out[k] = getattr(e, k)
        for k in MeasurementEntry.model_fields:
            if k not in out:
                out[k] = getattr(e, k)
        return out

    def load_measurements(self, *, resample: bool = False, include_held_out: bool = True) -> list[Measurement]:
        """Read every measurement with its geometry, grain and grain size (Table 1 where not given).

        ``resample=True`` puts each on the fit grid (linear interpolation, never extrapolating). Held-out
        measurements (``hold_out: true``, for checking a prediction) are left out unless ``include_held_out``."""
        out = []
        for i in range(len(self.measurements)):
            if self.entry(i)["hold_out"] and not include_held_out:
                continue
            m = self._read(i)
            out.append(m.resample(self.fit_wavelengths_nm()) if resample else m)
        return out

    def _read(self, i: int) -> Measurement:
        """Measurement ``i``, read; its reader's InputError names the config and the measurement too."""
        e = self.entry(i)
        if e["file"] is None:
            raise InputError("no file: give file here or under defaults", **self._where("measurements", i))
        is_json = e["format"] == "json" or (e["format"] is None and str(e["file"]).lower().endswith(".json"))
        if e["geometry"] is None and not is_json:
            raise InputError(
                "no geometry: give geometry (incidence_deg, view_deg, azimuth_deg, spot_radius_mm, kind) "
                "here or under defaults",
                **self._where("measurements", i),
            )
        size = self._grain_size_um(i, e)
        wr = e["white_reflectance"]
        try:
            return read_measurement(
                self.resolve(e["file"]),
                e["format"],
                column=e["column"],
                wavelength_column=e["wavelength_column"],
                std_column=e["std_column"],
                unit=e["unit"],
                wavelength_unit=e["wavelength_unit"],
                wavelength_overlap=e["wavelength_overlap"] or "error",
                dark=None if e["dark"] is None else self.resolve(e["dark"]),
                white=None if e["white"] is None else self.resolve(e["white"]),
                white_reflectance=str(self.resolve(wr)) if isinstance(wr, str) else wr,
                white_reflectance_column=e["white_reflectance_column"],
                noise=None if e["noise"] is None else CountsNoise(**e["noise"].model_dump()),
                geometry=None if e["geometry"] is None else e["geometry"].to_geometry(),
                grain=e["grain"],
                grain_size_um=size,
                sample=self._sample(i, e),
                fit_range_nm=self.fit_range_nm(),
            )
        except InputError as err:
            new = InputError(f"{err} [measurement {i} of config {self._path}]")
            new.file, new.line, new.key = err.file, err.line, err.key
            raise new from None

    def _grain_size_um(self, i: int, e: dict[str, Any]) -> float:
        """The entry's grain size, µm: given, else Table 1's for its grain number."""
        if e["grain_size_um"] is not None:
            return float(e["grain_size_um"])
        if e["grain"] is None:
            raise InputError(
                "give grain (a Table 1 grain number) or grain_size_um (µm)", **self._where("measurements", i)
            )
        table = grain_size_table()
        if e["grain"] not in table:
            known = ", ".join(f"#{g}" for g in sorted(table))
            raise InputError(
                f"grain #{e['grain']} has no mean size in Table 1 (known: {known}); give grain_size_um "
                f"(µm) for measurement {i} ({e['file']})",
                **self._where("measurements", i, "grain"),
            )
        return float(table[e["grain"]])

    def _sample(self, i: int, e: dict[str, Any]) -> dict[str, Any]:
        """The sample metadata a measurement records: the pigment, the entry's sample, label, note, index."""
        sample = {"pigment": self.pigment, **(e["sample"] or {})}
        if e["label"]:
            sample["label"] = e["label"]
        if e["grain_size_note"]:
            sample["grain_size_note"] = e["grain_size_note"]
        sample["hold_out"] = bool(e["hold_out"])
        sample["config_index"] = i
        return sample


def load_config(path: str | os.PathLike, data_root: str | os.PathLike | None = None) -> Config:
    """Read and validate a config file.

    **Arguments:**

    - ``path``: the YAML file.
    - ``data_root``: the folder measurement files are relative to (the command line's ``--data-root``); it
      overrides ``NARAEHON_DATA``, which overrides the config's ``data_root``.

    **Returns:** the validated :class:`Config`. Problems are :class:`InputError` naming the file, line and key
    path.
    """
    raw = read_input(path, "config file")
    data, lines = _parse_yaml(raw, str(path))
    try:
        cfg = Config.model_validate(data)
    except ValidationError as e:
        raise _validation_error(e, str(path), lines) from None
    cfg._path = pathlib.Path(path).resolve()
    cfg._sha256 = sha256_bytes(raw)
    cfg._lines = lines
    root = data_root if data_root is not None else os.environ.get(ENV_DATA_ROOT) or None
    if root is not None:
        cfg._root = pathlib.Path(root).expanduser().resolve()
        if not cfg._root.is_dir():
            src = "--data-root" if data_root is not None else ENV_DATA_ROOT
            raise InputError(f"data root {cfg._root} (from {src}) is not a folder", file=str(path))
    return cfg


def _parse_yaml(raw: bytes, file: str) -> tuple[dict, dict]:
    """The YAML mapping of a config file's bytes, and the line of every key path."""
    text = raw.decode("utf-8-sig", errors="replace")
    if not text.strip():
        raise InputError("config file is empty", file=file)
    data, node = load_yaml(text, file)
    if not isinstance(data, dict):
        raise InputError("a config must be a YAML mapping (key: value)", file=file)
    return data, (node_lines(node) if node is not None else {})


def _validation_error(e: ValidationError, file: str, lines: dict) -> InputError:
    """The first problem pydantic found (unknown keys first), with its key path and line."""
    errors = sorted(e.errors(), key=lambda x: x["type"] != "extra_forbidden")
    err = errors[0]
    loc = tuple(err["loc"])
    line = next((lines[loc[:n]] for n in range(len(loc), 0, -1) if loc[:n] in lines), None)
    if err["type"] == "extra_forbidden":
        valid = _valid_keys(loc[:-1])
        msg = "unknown key" + (f"; valid keys here are {', '.join(valid)}" if valid else "")
    else:
        msg = err["msg"]
        if "input" in err and err["type"] != "missing":
            msg += f" (got {err['input']!r})"
    more = len(e.errors()) - 1
    if more:
        msg += f" (and {more} more problem{'s' if more > 1 else ''})"
    return InputError(msg, file=file, line=line, key=key_path(loc))


def _valid_keys(parent: tuple) -> list[str]:
    """The keys a mapping at ``parent`` accepts (for the unknown-key message)."""
    model: Any = Config
    for part in parent:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part)
        if field is None:
            return []
        ann = field.annotation
        model = _model_of(ann)
        if model is None:
            return []
    return sorted(model.model_fields)


def _model_of(ann):
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for a in typing.get_args(ann):
        m = _model_of(a)
        if m is not None:
            return m
    return None
