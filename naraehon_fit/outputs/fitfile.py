"""``fit.json``: its versioned schema (typed models), the writer of the document and the reader.

The document holds the fitted quantities in physical units (sigma_a, sigma_s' in mm^-1, grain sizes in µm,
wavelengths in nm) with their 1 sigma, the data and model spectra (reflectance factor, 1 = perfect white
diffuser), the CIEDE2000 colour difference per spectrum, the identifiability report and provenance.

* :data:`FIT_JSON_VERSION` is the version this code writes (key ``fit_json_version``); :data:`READABLE_VERSIONS`
  the versions :func:`read_fit` reads (a change of the document bumps the version and adds an upgrade of the
  older documents to :func:`read_fit`).
* :class:`FitDocument` is the document as typed models; ``naraehon_fit/data/fit.schema.json`` is its JSON Schema,
  generated from them (:func:`naraehon_fit.outputs.schemas.write_schemas`). Its required keys are those a reader
  needs (what ``fit-pigment export`` and :func:`naraehon_fit.load_fit` use); the writer writes them all.
* :func:`read_fit` reads a file once into a :class:`FitFile`: the typed document, its SHA-256 and the
  :class:`~naraehon_fit.FittedModel` that predicts from it.

Every file is written atomically (:mod:`naraehon_fit.files`): a reader never sees half a file and a failed run
leaves the previous complete output in place.
"""

from __future__ import annotations

import dataclasses
import datetime
import functools
import json
import math
import os
import pathlib
from collections.abc import Sequence
from importlib import metadata
from typing import Any, Literal, cast

import numpy as np
import pydantic

from naraehon_fit.errors import InputError
from naraehon_fit.files import read_input, sha256_bytes, sha256_file, write_bytes_atomic
from naraehon_fit.fit import FittedModel
from naraehon_fit.jsonio import parse_json
from naraehon_fit.outputs.colour import delta_e2000

__all__ = [
    "FIT_JSON_VERSION",
    "READABLE_VERSIONS",
    "FitDocument",
    "FitFile",
    "fit_document",
    "read_fit",
    "write_outputs",
]

FIT_JSON_VERSION = 1
READABLE_VERSIONS = (1,)

_VERSIONED_PACKAGES = ("naraehon_fit", "jax", "jaxlib", "optimistix", "equinox", "numpy", "colour-science")

# --- the schema ----------------------------------------------------------------------------------------------

_Number = float | None  # NaN and infinities are written as null
_Values = _Number | list[_Number]


class _Section(pydantic.BaseModel):
    """A section of fit.json: further keys are allowed (a reader of version 1 ignores what it does not know)."""

    model_config = pydantic.ConfigDict(extra="allow", frozen=True)


class GeometryEntry(_Section):
    incidence_deg: float
    view_deg: float
    azimuth_deg: float
    spot_radius_mm: float | None
    kind: Literal["bidirectional", "hemispherical"]


class Quantity(_Section):
    """A fitted quantity in physical units; arrays are per wavelength of ``wavelength_nm``."""

    value: _Values
    sigma: _Values = None
    determined: bool | list[bool] = True
    unit: str = "1"
    fixed: bool = False
    description: str | None = None


class SpectrumEntry(_Section):
    """One measurement: its data, the model at the fit and the residuals (a reader needs only the grain and
    the geometry)."""

    file: str | None = None
    sha256: str | None = None
    label: str | None = None
    grain: int | None = None
    grain_size_um: float | None = None
    geometry: GeometryEntry
    data: list[_Number] | None = None
    std: list[_Number] | None = None
    model: list[_Number] | None = None
    rms: _Number = None
    max_abs_residual: _Number = None
    delta_e2000: _Number = None


class ModelEntry(_Section):
    """The model options of the fit (:class:`~naraehon_fit.ModelOptions`), its reference size and a description
    of the parametrisation."""

    grain_law: str
    beckmann_normalization: Literal["unit", "paper"] = "unit"
    eta_model: Literal["scalar", "cauchy"] = "scalar"
    d_ref_um: float
    transport: Literal["dipole", "adding_doubling"] = "dipole"


class Provenance(_Section):
    config: str | None = None
    config_sha256: str | None = None
    data: list[dict[str, Any]] = []
    versions: dict[str, str] = {}
    created_utc: str | None = None
    synthetic: bool = False


class CrossValidationFold(_Section):
    """One left-out measurement of ``cross_validation``: its prediction by the fit of the other fractions."""

    label: str | None = None
    grain_size_um: float
    delta_e2000: _Number = None
    rms: _Number = None


class CrossValidationEntry(_Section):
    """``cross_validation`` (:meth:`naraehon_fit.fit.CrossValidation.to_json`): each fraction left out in turn."""

    scheme: Literal["leave-one-out", "k-fold"]
    folds: list[CrossValidationFold]
    median_delta_e2000: _Number = None


class ModelChoiceEntry(_Section):
    """``model_choice`` (:meth:`naraehon_fit.fit.ModelChoice.to_json`): what the automatic choice chose, why."""

    chosen: dict[str, Any]
    rule: str
    candidates: list[dict[str, Any]] = []


class FitDocument(_Section):
    """The fit.json document (version :data:`FIT_JSON_VERSION`)."""

    fit_json_version: int = FIT_JSON_VERSION
    converged: bool
    pigment: str | None = None
    wavelength_nm: list[float]
    model: ModelEntry
    parameters: dict[str, Quantity]
    spectra: list[SpectrumEntry]
    statistics: dict[str, Any] = {}
    solver: dict[str, Any] = {}
    identifiability: dict[str, Any] = {}
    law_comparison: list[dict[str, Any]] | None = None
    cross_validation: CrossValidationEntry | None = None
    model_choice: ModelChoiceEntry | None = None
    posterior: dict[str, Any] | None = None
    timings: dict[str, Any] = {}
    provenance: Provenance = Provenance()
    notes: list[str] = []
    #: one line per parameter that ended at a bound where no physical limit lies (FitResult.warnings)
    warnings: list[str] = []


# --- reading -------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class FitFile:
    """A fit.json read once: everything an export needs from it.

    Attributes:
        path: the file as given.
        sha256: SHA-256 of its bytes.
        raw: the JSON as read (dicts and lists).
        document: the typed document (checked when first asked for).
        model: the fitted forward model (what :func:`naraehon_fit.load_fit` gives for the same file; built when
            first asked for, so that a fit the export skips need not be able to predict).
    """

    path: str
    sha256: str
    raw: dict[str, Any]

    @functools.cached_property
    def document(self) -> FitDocument:
        """The typed document. **Raises:** :class:`~naraehon_fit.InputError` naming the first key that does not fit."""
        return _typed(self.raw, self.path)

    @functools.cached_property
    def model(self) -> FittedModel:
        """The fitted forward model. **Raises:** :class:`~naraehon_fit.InputError` for a fit that cannot predict."""
        return FittedModel.from_fit_json(self.raw, file=self.path)

    @property
    def pigment_name(self) -> str:
        """The pigment's name: ``pigment`` (or ``name``, ``provenance.pigment``), else the file's folder name."""
        for key in ("pigment", "name"):
            v = self.raw.get(key)
            if isinstance(v, str) and v:
                return v
            if isinstance(v, dict) and isinstance(v.get("name"), str):
                return v["name"]
        prov = self.raw.get("provenance")
        if isinstance(prov, dict) and isinstance(prov.get("pigment"), str):
            return prov["pigment"]
        return os.path.basename(os.path.dirname(os.path.abspath(self.path))) or "pigment"


def _parse_json(data: bytes, path: str) -> dict[str, Any]:
    doc = parse_json(data, path)
    if not isinstance(doc, dict) or "model" not in doc or "parameters" not in doc:
        raise InputError("not a fit-pigment fit.json (no 'model'/'parameters')", file=path)
    version = doc.get("fit_json_version", 1)
    if version not in READABLE_VERSIONS:
        raise InputError(
            f"fit.json version {version!r}; this version of naraehon_fit reads version(s) "
            f"{', '.join(map(str, READABLE_VERSIONS))}",
            file=path,
            key="fit_json_version",
        )
    return doc


def _typed(doc: dict[str, Any], path: str) -> FitDocument:
    try:
        return FitDocument.model_validate(doc)
    except pydantic.ValidationError as e:
        err = e.errors()[0]
        where = ".".join(str(p) for p in err["loc"]) or "(top level)"
        raise InputError(f"does not match the fit.json schema: {err['msg']}", file=path, key=where) from None


def read_fit(path: str | os.PathLike[str]) -> FitFile:
    """Read a ``fit.json`` written by ``fit-pigment`` (this version or an older one) once.

    **Arguments:** ``path``: the file.

    **Returns:** a :class:`FitFile` (typed document, SHA-256, fitted model).

    **Raises:** :class:`~naraehon_fit.InputError` for a missing, unreadable, non-converged or malformed file.
    """
    path = os.fspath(path)
    data = read_input(path, "fit file")
    return FitFile(path=path, sha256=sha256_bytes(data), raw=_parse_json(data, path))


# --- writing -------------------------------------------------------------------------------------------------


def _finite(x):
    """JSON-safe: NaN/Inf -> None, numpy -> Python."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, np.ndarray):
        return _finite(x.tolist())
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _sha256_or_none(path: str) -> str | None:
    try:
        return sha256_file(path)
    except OSError:
        return None


def _versions() -> dict[str, str]:
    out = {}
    for pkg in _VERSIONED_PACKAGES:
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "unknown"
    return out


def _spectrum_entries(result, delta_e: np.ndarray) -> list[dict[str, Any]]:
    prob = result.problem
    out = []
    for i, m in enumerate(prob.measurements):
        resid = result.model_spectra[i] - prob.y[i]
        prov = m.provenance
        out.append(
            {
                "file": prov.path if prov is not None else None,
                "sha256": (prov.sha256 or None) if prov is not None else None,
                "label": (m.sample or {}).get("label"),
                "grain": m.grain,
                "grain_size_um": float(prob.d_um[i]),
                "geometry": m.geometry.to_dict(),
                "data": prob.y[i],
                "std": None if not prob.weighted else 1.0 / prob.weight[i],
                "model": result.model_spectra[i],
                "rms": float(np.sqrt(np.mean(resid**2))),
                "max_abs_residual": float(np.max(np.abs(resid))),
                "delta_e2000": float(delta_e[i]),
            }
        )
    return out


_IDENTIFIABILITY_NOTE = (
    "A quantity is 'undetermined' (sigma null) when its gradient lies on a singular direction of the "
    "Jacobian, it sits at a bound of its range (at_bound: the data push it against the bound), or it is "
    "correlated (|r| > 0.5) with a value at a bound (sigma_s' at its upper bound, the limit where the length "
    "scale drops out, excepted): the data do not fix it and the reported value is only where the solver "
    "stopped. Under "
    "illumination much wider than the diffusion length only alpha' is determined, not sigma_a and "
    "sigma_s' separately (MODEL.md). 'poorly determined': 1 sigma above half the value."
)


def _identifiability(result) -> dict[str, Any]:
    names = result.problem.param.names
    dirs = []
    v = result.null_directions
    for j in range(v.shape[1] if v.ndim == 2 else 0):
        col = v[:, j]
        top = np.argsort(-np.abs(col))[:4]
        dirs.append({names[i]: float(col[i]) for i in top if abs(col[i]) > 1e-3})
    sv = result.singular_values
    return {
        "rank": int(result.solver["rank"]),
        "n_parameters": int(result.n_params),
        "rcond": float(result.solver.get("rcond", 0.0)),
        "singular_values": sv,
        "condition_number": float(sv[0] / sv[result.solver["rank"] - 1]) if result.solver["rank"] else None,
        "singular_directions": dirs,
        "undetermined": result.undetermined(),
        "at_bound": result.at_bounds(),
        "poorly_determined": result.poorly_determined(),
        "note": _IDENTIFIABILITY_NOTE,
    }


def _parametrisation(model) -> str:
    """A sentence describing the fit's parametrisation (fit.json's ``model.parametrisation``)."""
    alb = (
        "per wavelength"
        if model.spectral_basis == "grid"
        else f"cubic B-spline in log lambda, {model.n_basis} coefficients"
    )
    sca = (
        "per wavelength"
        if model.scattering_basis == "grid"
        else f"cubic B-spline in log lambda, {model.n_scattering_basis} coefficients"
    )
    b = model.sigma_s_bounds_per_mm
    return (
        f"alpha'(lambda) = sigmoid(a) ({alb}); sigma_s'(lambda) log-sigmoid in ({b.lo}, {b.hi}) mm^-1 ({sca}); "
        "sigma_a = sigma_s' (1 - alpha')/alpha'"
    )


def _data_files(measurements) -> list[dict[str, Any]]:
    """The provenance's ``data``: each input file once (measurement files, then dark/white references)."""
    files: list[dict[str, Any]] = []
    seen: set[str] = set()

    def add(path, sha):
        if path and path not in seen:
            seen.add(path)
            files.append({"path": path, "sha256": sha})

    for m in measurements:
        p = m.provenance
        if p is None:
            continue
        if p.path and p.path not in seen:
            add(p.path, p.sha256 or _sha256_or_none(p.path))
        for key in ("dark", "white", "white_reflectance"):
            ref = (p.extra or {}).get(key)
            if isinstance(ref, dict):
                add(ref.get("path"), ref.get("sha256"))
    return files


def _statistics(result, delta_e: np.ndarray) -> dict[str, Any]:
    prob = result.problem
    return {
        "cost": result.cost,
        "chi2": 2.0 * result.cost,
        "n_data": prob.n_data,
        "n_parameters": result.n_params,
        "bic": result.bic,
        "weighted": prob.weighted,
        "residual_scale": result.residual_scale,
        "median_delta_e2000": float(np.median(delta_e)),
        "max_delta_e2000": float(np.max(delta_e)),
    }


# long: the keyword per fit.json section or output file, each documented; the body is short
def fit_document(
    result,
    *,
    config_path: str | None = None,
    config_sha256: str | None = None,
    comparison: Sequence[dict[str, Any]] | None = None,
    timings: dict[str, float] | None = None,
    posterior: Any = None,
    delta_e: np.ndarray | None = None,
    notes: Sequence[str] = (),
    cross_validation: dict[str, Any] | None = None,
    model_choice: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The fit.json document of a converged fit, as JSON-safe values (NaN and infinities become null).

    **Arguments:**
        result: a converged :class:`~naraehon_fit.FitResult`.
        config_path, config_sha256: the config file the fit came from, for the provenance.
        comparison: rows of ``law_comparison`` (:func:`naraehon_fit.outputs.save.law_row`), or None.
        timings: extra timings (s) merged into ``timings``.
        posterior: ``PosteriorResult.to_json()`` or None.
        delta_e: CIEDE2000 per measurement, if already computed.
        notes: free-text notes.
        cross_validation: ``CrossValidation.to_json()`` or None; model_choice: ``ModelChoice.to_json()`` or None.

    **Returns:** the document (version :data:`FIT_JSON_VERSION`, described by :class:`FitDocument`).
    """
    prob = result.problem
    if delta_e is None:
        delta_e = delta_e2000(prob.wavelength_nm, result.model_spectra, prob.y)
    model = prob.param.model
    doc = {
        "fit_json_version": FIT_JSON_VERSION,
        "converged": bool(result.converged),
        "pigment": (prob.measurements[0].sample or {}).get("pigment"),
        "wavelength_nm": prob.wavelength_nm,
        "model": {
            **model.model_dump(mode="json"),
            "d_ref_um": prob.param.d_ref_um,
            "parametrisation": _parametrisation(model),
        },
        "parameters": {name: q.to_json() for name, q in result.quantities.items()},
        "spectra": _spectrum_entries(result, delta_e),
        "statistics": _statistics(result, delta_e),
        "solver": result.solver,
        "warnings": list(getattr(result, "warnings", ())),
        "identifiability": _identifiability(result),
        "law_comparison": list(comparison) if comparison else None,
        "cross_validation": cross_validation,
        "model_choice": model_choice,
        "posterior": posterior,
        "timings": {**result.timings, **(timings or {})},
        "provenance": {
            "config": config_path,
            "config_sha256": config_sha256,
            "data": _data_files(prob.measurements),
            "versions": _versions(),
            "created_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "synthetic": any(bool((m.sample or {}).get("synthetic")) for m in prob.measurements),
        },
        "notes": list(notes),
    }
    return cast(dict[str, Any], _finite(doc))


def write_outputs(out_dir: str | os.PathLike[str], doc: dict[str, Any], png: bytes | None) -> list[pathlib.Path]:
    """Write fit.json (and fit.png) into ``out_dir``, each atomically.

    Everything is rendered before the first file is replaced, so a failure leaves the previous outputs untouched.

    **Returns:** the files written (fit.png first when there is one, then fit.json).
    """
    out = pathlib.Path(out_dir)
    data = (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode()
    written = []
    out.mkdir(parents=True, exist_ok=True)
    if png is not None:
        written.append(write_bytes_atomic(out / "fit.png", png))
    written.append(write_bytes_atomic(out / "fit.json", data))
    return written
