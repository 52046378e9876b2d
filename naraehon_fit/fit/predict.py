"""A fitted pigment as a forward model: predict the spectrum of any grain size (measured or not), and load a fit
from its ``fit.json``."""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from typing import Any, Literal, cast

import jax.numpy as jnp
import numpy as np
from jaxtyping import Float

from naraehon_fit.errors import InputError
from naraehon_fit.jsonio import read_json
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.grains import law_names
from naraehon_fit.physics.pigment import PigmentParameters, predict_spectrum
from naraehon_fit.physics.transport import transport_names

__all__ = ["FittedModel", "load_fit", "predict"]


@dataclasses.dataclass(frozen=True, eq=False)
class FittedModel:
    """Fitted physical parameters on the fit grid, and the model options needed to predict.

    ``predict`` evaluates :func:`naraehon_fit.physics.pigment.predict_spectrum`; other wavelengths interpolate log sigma_a
    and log sigma_s' linearly inside the fit range (no extrapolation: outside is an error).
    """

    wavelength_nm: np.ndarray
    sigma_a: np.ndarray
    sigma_s_prime: np.ndarray
    eta: np.ndarray
    m_ref: float
    beta: float
    k: float
    gamma: float
    d_ref_um: float
    grain_law: str
    normalization: Literal["unit", "paper"]
    geometry: Geometry
    eta_cauchy: tuple[float, float] | None = None
    transport: str = "dipole"

    @classmethod
    def from_fit_json(cls, doc: Mapping[str, Any], *, file: str | None = None) -> FittedModel:
        """The :class:`FittedModel` of a parsed fit.json document (any version the package has written: its
        ``model``, ``parameters``, ``wavelength_nm`` and ``spectra[0].geometry`` keep their meaning).

        **Arguments:**
            doc: the document (``json.load`` of the file).
            file: the file's path, for error messages.

        **Raises:** :class:`~naraehon_fit.InputError` if the fit did not converge or a needed key is missing.
        """
        if not isinstance(doc, Mapping) or not isinstance(doc.get("model"), Mapping) or "parameters" not in doc:
            raise InputError("not a fit-pigment fit.json (no 'model'/'parameters')", file=file)
        if doc.get("converged", False) is not True:
            raise InputError("this fit did not converge; it cannot be used to predict", file=file, key="converged")
        try:
            fitted = cls._from_doc(doc, file)
        except (KeyError, IndexError, TypeError, ValueError, OverflowError) as e:
            raise InputError(f"fit.json cannot be used to predict: {e}", file=file) from None
        _check_domain(fitted, file)
        return fitted

    @classmethod
    def _from_doc(cls, doc: Mapping[str, Any], file: str | None) -> FittedModel:
        model = doc["model"]
        cauchy = None
        if model.get("eta_model") == "cauchy":
            cauchy = (float(_value(doc, "eta_A", file)), float(_value(doc, "eta_B", file)))
        normalization = str(model.get("beckmann_normalization", "unit"))
        if normalization not in ("unit", "paper"):
            raise InputError(
                f"beckmann_normalization {normalization!r}: valid values are 'unit', 'paper'",
                file=file,
                key="model.beckmann_normalization",
            )
        return cls(
            wavelength_nm=np.asarray(doc["wavelength_nm"], dtype=np.float64),
            sigma_a=np.asarray(_value(doc, "sigma_a", file), dtype=np.float64),
            sigma_s_prime=np.asarray(_value(doc, "sigma_s_prime", file), dtype=np.float64),
            eta=np.asarray(_value(doc, "eta", file), dtype=np.float64),
            m_ref=float(_value(doc, "m_ref", file)),
            beta=float(_value(doc, "beta", file)),
            k=_optional(doc, "k", 1.0, file),
            gamma=_optional(doc, "gamma", 0.0, file),
            d_ref_um=float(model["d_ref_um"]),
            grain_law=_law_name(model.get("grain_law"), file),
            normalization=cast(Literal["unit", "paper"], normalization),
            geometry=_fit_geometry(doc, file),
            eta_cauchy=cauchy,
            transport=_transport_name(model.get("transport", "dipole"), file),
        )

    def parameters(self, wavelength_nm: np.ndarray | None = None) -> PigmentParameters:
        wl = self.wavelength_nm if wavelength_nm is None else np.asarray(wavelength_nm, dtype=np.float64)
        if wavelength_nm is None:
            sa, ss = self.sigma_a, self.sigma_s_prime
        else:
            if wl.ndim != 1 or wl.size == 0:
                raise InputError("wavelengths must be a non-empty 1-D list of nm", key="wavelengths")
            lo, hi = float(self.wavelength_nm[0]), float(self.wavelength_nm[-1])
            if wl.min() < lo - 1e-9 or wl.max() > hi + 1e-9:
                raise InputError(
                    f"wavelengths {wl.min():g}-{wl.max():g} nm extend beyond the fit range {lo:g}-{hi:g} nm "
                    f"(no extrapolation)",
                    key="wavelengths",
                )
            sa = np.exp(np.interp(wl, self.wavelength_nm, np.log(self.sigma_a)))
            ss = np.exp(np.interp(wl, self.wavelength_nm, np.log(self.sigma_s_prime)))
        if self.eta_cauchy is not None:
            a, b = self.eta_cauchy
            eta = a + b / (wl * 1e-3) ** 2
        else:
            eta = np.asarray(self.eta, dtype=np.float64)
            if eta.ndim:
                eta = np.interp(wl, self.wavelength_nm, eta)
        return PigmentParameters(
            sigma_a=jnp.asarray(sa),
            sigma_s_prime=jnp.asarray(ss),
            eta=jnp.asarray(eta),
            m_ref=jnp.asarray(self.m_ref),
            beta=jnp.asarray(self.beta),
            k=jnp.asarray(self.k),
            gamma=jnp.asarray(self.gamma),
            d_ref_um=self.d_ref_um,
        )

    def predict(
        self,
        grain_size_um: float,
        geometry: Geometry | None = None,
        wavelength_nm: np.ndarray | None = None,
    ) -> Float[np.ndarray, " n_wl"]:
        """Reflectance factor of grain size ``grain_size_um`` (µm, > 0) under ``geometry`` (default: the fit's
        first measurement's) on ``wavelength_nm`` (default: the fit grid)."""
        d = float(grain_size_um)
        if not (math.isfinite(d) and d > 0):
            raise InputError(f"grain size {grain_size_um} µm: valid range is (0, inf)", key="grain_size_um")
        geom = self.geometry if geometry is None else geometry
        return np.asarray(
            predict_spectrum(
                self.parameters(wavelength_nm), geom, d, self.grain_law, self.normalization, "auto", self.transport
            )
        )

    def wavelengths(self, wavelength_nm=None) -> np.ndarray:
        return self.wavelength_nm if wavelength_nm is None else np.asarray(wavelength_nm, dtype=np.float64)


def _law_name(name: Any, path: str | None) -> str:
    """A registered grain law's name (InputError naming the valid ones otherwise)."""
    names = law_names()
    if name not in names:
        raise InputError(
            f"grain_law {name!r}: valid values are {', '.join(map(repr, names))}", file=path, key="model.grain_law"
        )
    return str(name)


def _transport_name(name: Any, path: str | None) -> str:
    """A registered transport's name (InputError naming the valid ones otherwise)."""
    names = transport_names()
    if name not in names:
        raise InputError(
            f"transport {name!r}: valid values are {', '.join(map(repr, names))}", file=path, key="model.transport"
        )
    return str(name)


def _check_domain(f: FittedModel, path: str | None) -> None:
    """The fitted values a prediction needs, each inside the model's domain (InputError naming the key)."""
    wl = f.wavelength_nm
    if wl.ndim != 1 or wl.size < 1 or not np.all(np.isfinite(wl) & (wl > 0)) or np.any(np.diff(wl) <= 0):
        raise InputError("wavelength_nm must be increasing finite wavelengths > 0 nm", file=path, key="wavelength_nm")
    for name in ("sigma_a", "sigma_s_prime"):
        v = getattr(f, name)
        if v.shape != wl.shape or not np.all(np.isfinite(v) & (v > 0)):
            raise InputError(
                f"{name} must be {wl.size} finite values > 0 mm^-1, one per wavelength",
                file=path,
                key=f"parameters.{name}.value",
            )
    eta = f.eta if f.eta_cauchy is None else np.asarray(f.eta_cauchy[0] + f.eta_cauchy[1] / (wl * 1e-3) ** 2)
    if eta.shape not in ((), wl.shape) or not np.all(np.isfinite(eta) & (eta >= 1.0)):
        raise InputError(
            "eta must be finite and >= 1 (one value or one per wavelength)", file=path, key="parameters.eta"
        )
    scalars = {"m_ref": f.m_ref, "d_ref_um": f.d_ref_um}
    for name, v in scalars.items():
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{name} = {v}: valid range is (0, inf)", file=path, key=name)
    for name, v in {"beta": f.beta, "k": f.k, "gamma": f.gamma}.items():
        if not math.isfinite(v):
            raise InputError(f"{name} = {v}: must be finite", file=path, key=f"parameters.{name}.value")


def _value(doc: Mapping[str, Any], name: str, path: str | None) -> Any:
    try:
        return doc["parameters"][name]["value"]
    except (KeyError, TypeError):
        raise InputError(f"fit.json has no parameters.{name}.value", file=path, key=f"parameters.{name}") from None


def _optional(doc: Mapping[str, Any], name: str, default: float, path: str | None) -> float:
    return float(_value(doc, name, path)) if name in doc["parameters"] else default


def _fit_geometry(doc: Mapping[str, Any], path: str | None) -> Geometry:
    try:
        return Geometry(**doc["spectra"][0]["geometry"])
    except (KeyError, IndexError, TypeError, ValueError) as e:
        raise InputError(f"fit.json spectra[0].geometry is missing or invalid ({e})", file=path) from None


def load_fit(path: str | os.PathLike[str]) -> FittedModel:
    """Read a ``fit.json`` written by ``fit-pigment`` into a :class:`FittedModel`.

    (:func:`naraehon_fit.outputs.fitfile.read_fit` reads the whole document, typed, with the same model.)

    **Raises:** :class:`~naraehon_fit.InputError` for a missing file, invalid JSON or a fit that cannot predict.
    """
    path = os.fspath(path)
    return FittedModel.from_fit_json(read_json(path, "fit file"), file=path)


def predict(
    fit: str | os.PathLike | FittedModel | Any,
    grain_size_um: float,
    geometry: Geometry | None = None,
    wavelength_nm: np.ndarray | None = None,
) -> np.ndarray:
    """Predict the spectrum of a grain size from a fit (a fit.json path, a :class:`FittedModel` or a FitResult)."""
    if isinstance(fit, (str, os.PathLike)):
        fit = load_fit(fit)
    return np.asarray(fit.predict(grain_size_um, geometry, wavelength_nm))
