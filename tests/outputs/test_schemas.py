"""The JSON Schemas shipped in naraehon_fit/data are the ones generated from the typed models, and real files
validate against them (checked with jsonschema itself, independently of the models that generated them)."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import jsonschema
import pytest

from naraehon_fit.outputs.schemas import DATA_DIR, generated_schemas, schema_text

OLD_FIT = pathlib.Path(__file__).resolve().parent / "data" / "fit_v1_pre_redesign.json"


@pytest.mark.parametrize("name", sorted(generated_schemas()))
def test_shipped_schema_equals_the_generated_one(name):
    shipped = (DATA_DIR / name).read_text(encoding="utf-8")
    assert shipped == schema_text(generated_schemas()[name]), f"run tools/write_schemas.py to regenerate {name}"
    jsonschema.Draft202012Validator.check_schema(json.loads(shipped))


def test_fit_json_of_the_previous_version_validates():
    schema = json.loads((DATA_DIR / "fit.schema.json").read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator(schema).validate(json.loads(OLD_FIT.read_text()))


def test_a_fit_json_written_now_validates(real_export):
    schema = json.loads((DATA_DIR / "fit.schema.json").read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator(schema).validate(json.loads(pathlib.Path(real_export["fit"]).read_text()))


def test_a_bad_fit_json_is_rejected():
    schema = json.loads((DATA_DIR / "fit.schema.json").read_text(encoding="utf-8"))
    doc = json.loads(OLD_FIT.read_text())
    doc["spectra"][0]["geometry"]["kind"] = "sideways"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.Draft202012Validator(schema).validate(doc)


def test_helper_modules_do_not_import_jax():
    """The helper process runs functions of outputs.colour and outputs.plots (startup.helper.ALLOWED_MODULES)
    with naraehon_fit as a bare package: importing them must not import JAX."""
    code = (
        "import importlib.util, sys, types\n"
        "spec = importlib.util.find_spec('naraehon_fit')\n"
        "pkg = types.ModuleType('naraehon_fit'); pkg.__path__ = list(spec.submodule_search_locations)\n"
        "sys.modules['naraehon_fit'] = pkg\n"
        "import naraehon_fit.outputs.colour, naraehon_fit.outputs.plots\n"
        "print(','.join(m for m in ('jax', 'jaxlib', 'equinox') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
