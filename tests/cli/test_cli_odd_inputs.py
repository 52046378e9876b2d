"""Odd but valid inputs through the real fit (slow): a config with a BOM and Windows line ends, measurement files in
UTF-16, columns aligned with spaces. Its own module, so that the fit stub of tests/cli/test_fuzz_cli.py (a
module-scoped fixture there) is not active."""

from __future__ import annotations

import json
import pathlib

import pytest

from naraehon_fit.cli.main import main
from tests.cli.test_fuzz_cli import _write, base_config


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["bom_crlf", "utf16_exports", "aligned_columns"])
def test_odd_but_valid_inputs_fit_and_pass_the_schema(tmp_path, variant):
    """A config with a BOM and Windows line ends; the measurement files re-encoded in UTF-16 with a BOM; their
    columns aligned with runs of spaces: each fits (exit 0) to a fit.json that passes the shipped JSON Schema."""
    import jsonschema

    from naraehon_fit.outputs.schemas import fit_json_schema

    doc = base_config()
    case = {"doc": doc, "files": {}, "bom": variant == "bom_crlf", "newline": "\r\n", "args": []}
    if variant != "bom_crlf":
        src = pathlib.Path(doc["data_root"])
        for m in doc["measurements"]:
            text = (src / m["file"]).read_text()
            if variant == "utf16_exports":
                case["files"][m["file"]] = text.encode("utf-16")
            else:
                case["files"][m["file"]] = text.replace("\t", "   ").encode()
    config, _ = _write(tmp_path, case)
    out = tmp_path / "out"
    assert main(["--config", str(config), "--quiet", "--no-posterior", "--out", str(out)]) == 0
    jsonschema.Draft202012Validator(fit_json_schema()).validate(json.loads((out / "fit.json").read_text()))
