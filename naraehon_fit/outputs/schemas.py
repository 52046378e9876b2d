"""The JSON Schemas shipped in ``naraehon_fit/data``, generated from the typed models.

* ``fit.schema.json``: fit.json (:class:`~naraehon_fit.outputs.fitfile.FitDocument`);
* ``library.schema.json``: the parameter library (:class:`~naraehon_fit.outputs.library.LibraryDocument`).

``python tools/write_schemas.py`` rewrites them after a change of the models; a test checks that the shipped
files equal :func:`generated_schemas`.
"""

from __future__ import annotations

import json
import pathlib
from typing import Any

from naraehon_fit.files import write_text_atomic
from naraehon_fit.outputs.fitfile import FIT_JSON_VERSION, FitDocument
from naraehon_fit.outputs.library import library_json_schema

__all__ = ["DATA_DIR", "fit_json_schema", "generated_schemas", "schema_text", "write_schemas"]

DATA_DIR = pathlib.Path(__file__).resolve().parent.parent / "data"


def fit_json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of fit.json version :data:`FIT_JSON_VERSION`, from :class:`FitDocument`."""
    generated = FitDocument.model_json_schema()
    generated.pop("title", None)
    generated.pop("description", None)
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"naraehon_fit.fit/{FIT_JSON_VERSION}",
        "title": f"naraehon_fit fit.json, version {FIT_JSON_VERSION}",
        "description": "A fit of one pigment's parameters to a series of spectra (fit-pigment). Units: wavelengths "
        "nm, coefficients mm^-1, grain sizes µm, angles degrees; reflectance factors relative to a perfect white "
        "diffuser. NaN and infinities are written as null.",
        **generated,
    }


def generated_schemas() -> dict[str, dict[str, Any]]:
    """File name in ``naraehon_fit/data`` -> the schema generated from the models."""
    return {"fit.schema.json": fit_json_schema(), "library.schema.json": library_json_schema()}


def schema_text(schema: dict[str, Any]) -> str:
    """A schema as it is shipped: indented JSON, keys in the generated order, a final newline."""
    return json.dumps(schema, indent=2, ensure_ascii=False) + "\n"


def write_schemas(directory: str | pathlib.Path = DATA_DIR) -> list[pathlib.Path]:
    """Write every generated schema into ``directory``; returns the files written."""
    return [
        write_text_atomic(pathlib.Path(directory) / name, schema_text(s)) for name, s in generated_schemas().items()
    ]
