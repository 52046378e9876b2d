"""The pigments that may be on a page: each a forward model of its grain size (:class:`naraehon_fit.FittedModel`),
from a fit.json, an exported library, the truth of a shipped SYNTHETIC example pigment, or the shipped library of
REAL pigments fitted to the USGS grain series (:data:`REAL_LIBRARY`, built by ``tools/build_real_pigment_library.py``)."""

from __future__ import annotations

import dataclasses
import importlib.resources
import pathlib
from typing import Any

import numpy as np

from naraehon_fit.errors import InputError
from naraehon_fit.files import sha256_file
from naraehon_fit.fit.predict import FittedModel, load_fit
from naraehon_fit.page.config import PageConfig
from naraehon_fit.physics.geometry import Geometry

__all__ = [
    "REAL_LIBRARY",
    "PagePigment",
    "library_file_models",
    "library_models",
    "model_from_dict",
    "model_to_dict",
    "real_library_path",
    "synthetic_model",
]

#: the shipped library of REAL pigments (package data): fitted by fit-pigment to the USGS Spectral Library 7 grain
#: series (malachite HS254, hematite GDS69, glauconite HS313, cuprite HS127); fitted parameters, not measurements
REAL_LIBRARY = "real_pigments.json"


@dataclasses.dataclass(frozen=True, eq=False)
class PagePigment:
    """A candidate pigment of a page.

    Attributes:
        name: its name (unique on the page).
        model: its forward model (grain size -> spectrum under any geometry).
        source: where it came from (a file and its SHA-256, or ``synthetic:<series>``).
        synthetic: True when the model is a SYNTHETIC truth, not a fit of measurements.
    """

    name: str
    model: FittedModel
    source: str
    synthetic: bool


def synthetic_model(series: str) -> FittedModel:
    """The truth of a shipped SYNTHETIC example pigment (:mod:`naraehon_fit.spectra.synth`) as a forward model on
    the generator's native grid."""
    from naraehon_fit.spectra import synth

    t = synth.truth_dict(series)
    wl = synth.native_wavelengths_nm()
    p = synth.truth_parameters(series, wl)
    return FittedModel(
        wavelength_nm=wl,
        sigma_a=np.asarray(p.sigma_a),
        sigma_s_prime=np.asarray(p.sigma_s_prime),
        eta=np.asarray(float(p.eta)),
        m_ref=float(p.m_ref),
        beta=float(p.beta),
        k=float(p.k),
        gamma=float(p.gamma),
        d_ref_um=float(p.d_ref_um),
        grain_law=str(t["grain_law"]),
        normalization=t["beckmann_normalization"],
        geometry=Geometry(**t["geometry"]),
    )


def _library_entry_model(entry: dict[str, Any], file: str) -> FittedModel:
    """A library pigment entry as a forward model (the same checks as a fit.json's)."""
    doc = {
        "converged": True,
        "model": {
            "grain_law": entry["grain_law"],
            "d_ref_um": entry["d_ref_um"],
            "beckmann_normalization": entry["beckmann_normalization"],
            "eta_model": entry.get("eta_model", "scalar"),
            "transport": entry.get("transport", "dipole"),
        },
        "parameters": entry["parameters"],
        "wavelength_nm": entry["wavelength_nm"],
        "spectra": [{"geometry": entry["measurement_geometry"]}],
    }
    return FittedModel.from_fit_json(doc, file=f"{file} (pigment {entry['name']!r})")


def library_models(cfg: PageConfig) -> list[PagePigment]:
    """The pigments of ``cfg.library``, in order; names must be unique (InputError naming the entry otherwise)."""
    out: list[PagePigment] = []
    for i, spec in enumerate(cfg.library):
        if spec.fit is not None:
            path = cfg.resolve(spec.fit)
            model = load_fit(path)
            name = spec.name or path.parent.name
            out.append(PagePigment(name, model, f"{path} sha256:{sha256_file(path)}", False))
        elif spec.library is not None:
            out.extend(_from_library(cfg, i))
        else:
            series = str(spec.synthetic)
            try:
                model = synthetic_model(series)
            except ValueError as e:
                raise cfg.error(str(e), "library", i, "synthetic") from None
            out.append(PagePigment(spec.name or series, model, f"synthetic:{series}", True))
    names = [p.name for p in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise cfg.error(f"pigment names must be unique on a page; repeated: {dup} (set 'name:')", "library")
    return out


def real_library_path() -> pathlib.Path:
    """The shipped library of REAL pigments (:data:`REAL_LIBRARY`) on disk."""
    return pathlib.Path(str(importlib.resources.files("naraehon_fit").joinpath("data", REAL_LIBRARY)))


def library_file_models(path: pathlib.Path, wanted: list[str] | None = None) -> list[PagePigment]:
    """The pigments ``wanted`` (all by default, in the file's order) of an exported library file at ``path``.

    **Raises:** :class:`InputError` naming the file if it selects no pigment; ``KeyError`` (the name) if a wanted
    pigment is not in it.
    """
    from naraehon_fit.library import load

    return _library_pigments(load(path), path, wanted)


def _library_pigments(lib: Any, path: pathlib.Path, wanted: list[str] | None) -> list[PagePigment]:
    """The pigments ``wanted`` (all by default) of the library ``lib`` read from ``path``."""
    digest = sha256_file(path)
    out = []
    for n in lib.pigments if wanted is None else wanted:
        entry = lib.pigment(n)
        model = _library_entry_model(entry, str(path))
        out.append(PagePigment(n, model, f"{path} sha256:{digest}", bool(entry.get("synthetic", False))))
    if not out:
        raise InputError("the library selects no pigment", file=str(path))
    return out


def _from_library(cfg: PageConfig, i: int) -> list[PagePigment]:
    from naraehon_fit.library import load

    spec = cfg.library[i]
    path = cfg.resolve(str(spec.library))
    lib = load(path)
    wanted = spec.pigments if spec.pigments is not None else lib.pigments
    missing = [n for n in wanted if n not in lib.pigments]
    if missing:
        raise cfg.error(f"{missing} not in {path}; it holds {lib.pigments}", "library", i, "pigments")
    return _library_pigments(lib, path, list(wanted))


def model_to_dict(model: FittedModel) -> dict[str, Any]:
    """A forward model as plain JSON values (stored in a map's attributes, so that a map renders on its own)."""
    return {
        "wavelength_nm": model.wavelength_nm.tolist(),
        "sigma_a": model.sigma_a.tolist(),
        "sigma_s_prime": model.sigma_s_prime.tolist(),
        "eta": np.asarray(model.eta).tolist(),
        "m_ref": model.m_ref,
        "beta": model.beta,
        "k": model.k,
        "gamma": model.gamma,
        "d_ref_um": model.d_ref_um,
        "grain_law": model.grain_law,
        "normalization": model.normalization,
        "geometry": model.geometry.to_dict(),
        "eta_cauchy": None if model.eta_cauchy is None else list(model.eta_cauchy),
        "transport": model.transport,
    }


def model_from_dict(doc: dict[str, Any]) -> FittedModel:
    """The inverse of :func:`model_to_dict`."""

    def arr(k: str) -> np.ndarray:
        return np.asarray(doc[k], dtype=np.float64)

    cauchy = doc.get("eta_cauchy")
    return FittedModel(
        wavelength_nm=arr("wavelength_nm"),
        sigma_a=arr("sigma_a"),
        sigma_s_prime=arr("sigma_s_prime"),
        eta=arr("eta"),
        m_ref=float(doc["m_ref"]),
        beta=float(doc["beta"]),
        k=float(doc["k"]),
        gamma=float(doc["gamma"]),
        d_ref_um=float(doc["d_ref_um"]),
        grain_law=str(doc["grain_law"]),
        normalization=doc["normalization"],
        geometry=Geometry(**doc["geometry"]),
        eta_cauchy=None if cauchy is None else (float(cauchy[0]), float(cauchy[1])),
        transport=str(doc.get("transport", "dipole")),
    )
