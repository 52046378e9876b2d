"""The library document as typed models: the document, its pigment entries and their grain entries.

The models are the one definition of the file: :func:`library_json_schema` generates the JSON Schema shipped in
``naraehon_fit/data/library.schema.json`` from them (:mod:`naraehon_fit.outputs.schemas` writes it), the export
builds a :class:`LibraryDocument` and writes its JSON, and :func:`load` validates a file against the shipped
schema and returns a :class:`Library` holding the typed document. Units: wavelengths nm, coefficients mm^-1,
lengths mm, grain sizes µm, angles degrees (the file's ``conventions`` state them in full).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
from importlib import resources
from typing import Annotated, Any, Literal

import jsonschema
import pydantic
from pydantic import Field
from pydantic.json_schema import SkipJsonSchema

from naraehon_fit.errors import InputError
from naraehon_fit.jsonio import read_json
from naraehon_fit.physics.grains import grain_size_um, law_names
from naraehon_fit.physics.transport import transport_names

__all__ = [
    "CONVENTIONS",
    "SCHEMA_ID",
    "SCHEMA_VERSION",
    "GrainEntry",
    "GrainRequest",
    "Library",
    "LibraryDocument",
    "PigmentEntry",
    "library_json_schema",
    "load",
    "schema",
    "validate",
]

SCHEMA_ID = "naraehon_fit.library"
SCHEMA_VERSION = 1

CONVENTIONS = {
    "wavelength": "nm",
    "coefficients": "mm^-1 (sigma_a, sigma_s, sigma_s_prime, sigma_t)",
    "lengths": "mm",
    "grain_size": "µm (mean particle size)",
    "angles": "degrees; polar angles from the surface normal (+z); azimuth 180 = mirror configuration",
    "reflectance_factor": "pi x BRDF, relative to a perfect Lambertian reflector (dimensionless)",
    "roughness": "Beckmann m (RMS slope); D = exp(-tan^2 d / m^2) / (pi m^2 cos^4 d) (unit-normalised)",
    "eta": "relative refractive index of the pigment layer (inside / outside)",
    "phase_function": "isotropic (g = 0): sigma_s of a renderer is the reduced sigma_s' here",
    "colour": "linear sRGB (IEC 61966-2-1 primaries, D65 white), sRGB-encoded values in [0,1] and 8-bit, "
    "CIELAB with the D65 white of the CIE 1931 2° observer",
    "uncertainty": "'sigma' is the least-squares 1 sigma (SVD pseudo-inverse of the Jacobian); null where the "
    "data do not determine a quantity ('determined' false). 'posterior' holds the fit's posterior percentiles "
    "(median, p16, p84, p2.5, p97.5, in the parameter's unit; ess) when it has them, and whether its chain "
    "met the convergence rule ('chain_converged')",
}

_SCHEMA_FILE = "data/library.schema.json"
_SCHEMA_HEADER = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": f"{SCHEMA_ID}/{SCHEMA_VERSION}",
    "title": f"naraehon_fit pigment parameter library, schema version {SCHEMA_VERSION}",
    "description": "Fitted mineral-pigment layers per grain size for renderers. Units: wavelengths nm, coefficients "
    "mm^-1, lengths mm, grain sizes µm, angles degrees; the file's 'conventions' object states them in full.",
}

# --- value types ---------------------------------------------------------------------------------------------

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Unit = Annotated[float, Field(ge=0, le=1)]
Spectrum = Annotated[list[float], Field(min_length=2)]
SpectrumPositive = Annotated[list[Positive], Field(min_length=2)]
SpectrumNonNegative = Annotated[list[NonNegative], Field(min_length=2)]
SpectrumUnit = Annotated[list[Unit], Field(min_length=2)]
Rgb = Annotated[list[float], Field(min_length=3, max_length=3)]
RgbPositive = Annotated[list[Positive], Field(min_length=3, max_length=3)]
RgbNonNegative = Annotated[list[NonNegative], Field(min_length=3, max_length=3)]
RgbUnit = Annotated[list[Unit], Field(min_length=3, max_length=3)]
Rgb8 = Annotated[list[Annotated[int, Field(ge=0, le=255)]], Field(min_length=3, max_length=3)]
Eta = Annotated[float, Field(ge=1)]
Values = float | None | list[float | None]


class _Entry(pydantic.BaseModel):
    """A block of the library: immutable; further keys are kept (a reader of this version ignores them)."""

    model_config = pydantic.ConfigDict(frozen=True, extra="allow")


class GeometryBlock(_Entry):
    """A measurement geometry (:class:`~naraehon_fit.Geometry`): polar angles from the normal, degrees."""

    incidence_deg: Annotated[float, Field(ge=0, lt=90)]
    view_deg: Annotated[float, Field(ge=0, lt=90)]
    azimuth_deg: Annotated[float, Field(ge=-360, le=360)]
    spot_radius_mm: Positive | None
    kind: Literal["bidirectional", "hemispherical"]


class ParameterEntry(_Entry):
    """A fitted quantity of a pigment with its uncertainty (arrays: per wavelength)."""

    value: Values
    sigma: Values
    unit: str
    determined: bool | list[bool]
    fixed: bool
    uncertainty_source: Literal["least_squares_1sigma", "posterior"]
    posterior: SkipJsonSchema[None] | dict[str, Any] = None


class SourceFit(_Entry):
    path: str
    sha256: Annotated[str, Field(pattern="^[0-9a-f]{64}$")]


class Identifiability(_Entry):
    undetermined: list[str]
    note: str


class RenderMedium(_Entry):
    """The medium as a renderer takes it: the darkening folded into the albedo, isotropic phase function."""

    albedo: SpectrumUnit
    sigma_t_mm: SpectrumPositive
    sigma_a_mm: SpectrumNonNegative
    sigma_s_mm: SpectrumNonNegative
    total_diffuse_reflectance: SpectrumUnit


class SpectralBlock(_Entry):
    """The model's coefficients at this grain size (mm^-1, on the pigment's wavelengths) and the render medium."""

    sigma_a_mm: SpectrumNonNegative
    sigma_s_prime_mm: SpectrumPositive
    render: RenderMedium


class RgbBlock(_Entry):
    """The linear-sRGB reduction of the medium (per channel, see :mod:`naraehon_fit.outputs.library.build`)."""

    albedo: RgbUnit
    sigma_t_mm: RgbPositive
    sigma_a_mm: RgbNonNegative
    sigma_s_mm: RgbNonNegative
    total_diffuse_reflectance: RgbUnit
    eta: Eta
    target_linear_srgb: Rgb
    reference_geometry: GeometryBlock
    out_of_range: bool
    method: str


class Swatch(_Entry):
    """The spectral reflectance factor at the fit's geometry and its colour (D65, CIE 1931 2°)."""

    geometry: GeometryBlock
    reflectance_factor: Spectrum
    linear_srgb: Rgb
    srgb: RgbUnit
    srgb8: Rgb8
    cielab_d65: Rgb
    out_of_gamut: bool


class GrainEntry(_Entry):
    """One grain size of a pigment: boundary, darkening, and the spectral and/or RGB medium."""

    grain: int | None
    grain_size_um: Positive
    measured: bool
    eta: Eta | list[Eta]
    roughness_m: Positive
    darkening: Positive
    render_saturated: bool
    hemispherical_transmittance: Unit
    spectral: SkipJsonSchema[None] | SpectralBlock = None
    rgb: SkipJsonSchema[None] | RgbBlock = None
    swatch: Swatch


class PigmentEntry(_Entry):
    """One fitted pigment (one fit.json): its parameters with uncertainties and its grains."""

    name: Annotated[str, Field(min_length=1)]
    source_fit: SourceFit
    fit_provenance: dict[str, Any]
    synthetic: bool
    grain_law: Annotated[str, Field(json_schema_extra={"enum": list(law_names())})]
    d_ref_um: Positive
    beckmann_normalization: Literal["unit", "paper"]
    eta_model: Literal["scalar", "cauchy"]
    measurement_geometry: GeometryBlock
    wavelength_nm: SpectrumPositive
    parameters: dict[str, ParameterEntry]
    identifiability: Identifiability
    grains: list[GrainEntry]
    #: the fit's transport (fit.json ``model.transport``) and the one the render media are made for: the same,
    #: or ``adding_doubling`` for a dipole fit re-mapped (``fit-pigment export --remap``)
    transport: Annotated[str, Field(json_schema_extra={"enum": list(transport_names())})] = "dipole"
    render_transport: Annotated[str, Field(json_schema_extra={"enum": list(transport_names())})] = "dipole"

    @pydantic.field_validator("grain_law")
    @classmethod
    def _known_law(cls, v: str) -> str:
        if v not in law_names():
            raise ValueError(f"grain law {v!r}: valid values are {', '.join(law_names())}")
        return v


class Generator(pydantic.BaseModel):
    model_config = pydantic.ConfigDict(frozen=True)

    package: str
    version: str
    created_utc: str


class Conventions(pydantic.BaseModel):
    """Units and conventions of the file, as sentences (further keys: more sentences)."""

    model_config = pydantic.ConfigDict(frozen=True, extra="allow")
    __pydantic_extra__: dict[str, str]  # pyright: ignore[reportIncompatibleVariableOverride]

    wavelength: str
    coefficients: str
    lengths: str
    grain_size: str
    angles: str
    reflectance_factor: str
    roughness: str
    eta: str
    phase_function: str
    colour: str
    uncertainty: str


class LibraryDocument(pydantic.BaseModel):
    """The library file (schema :data:`SCHEMA_ID`, version :data:`SCHEMA_VERSION`)."""

    model_config = pydantic.ConfigDict(frozen=True, extra="forbid", populate_by_name=True)

    schema_id: Literal["naraehon_fit.library"] = Field(alias="schema")
    schema_version: Literal[1]
    generator: Generator
    conventions: Conventions
    colour_mode: Literal["spectral", "rgb", "both"]
    pigments: list[PigmentEntry]

    def to_json(self) -> dict[str, Any]:
        """The document as JSON values (the optional blocks a grain was built without are left out)."""
        return self.model_dump(mode="json", by_alias=True, exclude_unset=True)


# --- the schema ----------------------------------------------------------------------------------------------


def library_json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of the library, generated from :class:`LibraryDocument`."""
    generated = LibraryDocument.model_json_schema(by_alias=True)
    generated.pop("title", None)
    generated.pop("description", None)
    return {**_SCHEMA_HEADER, **generated}


@functools.lru_cache(maxsize=1)
def schema() -> dict[str, Any]:
    """The library's JSON Schema as shipped in the package (equal to :func:`library_json_schema`, by a test)."""
    return json.loads(resources.files("naraehon_fit").joinpath(_SCHEMA_FILE).read_text("utf-8"))


def validate(doc: Any, *, file: str | None = None) -> None:
    """Validate a library document (JSON values) against the shipped schema.

    **Raises:** :class:`~naraehon_fit.InputError` naming the first bad key (``pigments/0/grains/1/rgb/albedo/0``).
    """
    validator = jsonschema.Draft202012Validator(schema())
    errors = sorted(validator.iter_errors(doc), key=lambda e: list(e.absolute_path))
    if errors:
        e = errors[0]
        where = "/".join(str(p) for p in e.absolute_path) or "(top level)"
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise InputError(
            f"does not match the library schema v{SCHEMA_VERSION}: {e.message}{more}", file=file, key=where
        )


# --- requests and reading ------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class GrainRequest:
    """A grain to export: a grain number (size from Table 1 unless given) and/or a size in µm."""

    grain: int | None = None
    grain_size_um: float | None = None

    def size(self) -> float:
        """The grain size, µm. **Raises:** :class:`~naraehon_fit.InputError` for an unknown grain number."""
        try:
            return grain_size_um(self.grain, self.grain_size_um)
        except ValueError as e:
            raise InputError(str(e), key="grains") from None


@dataclasses.dataclass(frozen=True)
class Library:
    """A validated library file: ``doc`` is its JSON, ``document`` the typed :class:`LibraryDocument`."""

    doc: dict[str, Any]
    path: str | None = None

    @functools.cached_property
    def document(self) -> LibraryDocument:
        return LibraryDocument.model_validate(self.doc)

    @property
    def pigments(self) -> list[str]:
        return [p["name"] for p in self.doc["pigments"]]

    def pigment(self, name: str) -> dict[str, Any]:
        """The pigment entry named ``name``. **Raises:** ``KeyError``."""
        for p in self.doc["pigments"]:
            if p["name"] == name:
                return p
        raise KeyError(f"no pigment {name!r} in the library (has: {', '.join(self.pigments)})")

    def grain(self, pigment: str, grain: int | None = None, grain_size_um: float | None = None) -> dict[str, Any]:
        """The grain entry of ``pigment`` with grain number ``grain`` or size ``grain_size_um`` (µm)."""
        p = self.pigment(pigment)
        for g in p["grains"]:
            if (grain is not None and g["grain"] == grain) or (
                grain_size_um is not None and math.isclose(g["grain_size_um"], grain_size_um, rel_tol=1e-9)
            ):
                return g
        raise KeyError(f"pigment {pigment!r} has no grain {grain if grain is not None else grain_size_um}")


def load(path: str | os.PathLike[str]) -> Library:
    """Read and validate a library file written by ``fit-pigment export``.

    **Raises:** :class:`~naraehon_fit.InputError` for a missing file, another schema or version, or a document
    that does not match the schema (naming the first bad key).
    """
    path = os.fspath(path)
    doc = read_json(path, "library file")
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA_ID:
        raise InputError(f"not a naraehon_fit library (key 'schema' must be {SCHEMA_ID!r})", file=path, key="schema")
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise InputError(
            f"library schema version {doc.get('schema_version')!r}; this version of naraehon_fit reads "
            f"version {SCHEMA_VERSION}",
            file=path,
            key="schema_version",
        )
    validate(doc, file=path)
    return Library(doc, path)
