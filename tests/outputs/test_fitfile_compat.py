"""fit.json files written before the redesign still load (issue 14): tests/outputs/data/fit_v1_pre_redesign.json was
written by naraehon_fit 0.1.0 (commit 3b12d57, format version 1) from the SYNTHETIC gunjo example set.

Independent truth: the model spectra that the *old* code computed in its fit and wrote into the file. The
parameters loaded by today's reader, put through today's forward model, must reproduce them. Tolerance 1e-9
relative: the parameters are stored at full double precision, so only the forward model's own rounding differs
(measured ~4e-16 here; XLA builds differ by a few ulp); a misread parameter (a wrong grain law, d_ref, a swapped
coefficient) moves the spectra by far more than 1e-6.
"""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

import naraehon_fit as nf

OLD_FIT = pathlib.Path(__file__).resolve().parent / "data" / "fit_v1_pre_redesign.json"
REL_TOL = 1e-9


@pytest.fixture(scope="module")
def old_doc() -> dict:
    return json.loads(OLD_FIT.read_text())


def test_old_fit_json_loads_and_predicts_its_own_model_spectra(old_doc):
    fitted = nf.load_fit(OLD_FIT)
    assert len(old_doc["spectra"]) == 9
    for s in old_doc["spectra"]:
        geometry = nf.Geometry(**s["geometry"])
        got = np.asarray(nf.predict(fitted, grain_size_um=s["grain_size_um"], geometry=geometry))
        want = np.asarray(s["model"])
        np.testing.assert_allclose(got, want, rtol=REL_TOL, err_msg=f"grain #{s['grain']}")


def test_the_comparison_detects_a_misread_parameter(old_doc, tmp_path):
    """The check above can fail: the same file with the scattering exponent gamma changed by 1e-4 predicts spectra
    that miss the stored ones by more than the tolerance."""
    doc = json.loads(json.dumps(old_doc))
    doc["parameters"]["gamma"]["value"] = doc["parameters"]["gamma"]["value"] + 1e-4
    changed = tmp_path / "fit.json"
    changed.write_text(json.dumps(doc))
    s = doc["spectra"][0]
    got = np.asarray(
        nf.predict(nf.load_fit(changed), grain_size_um=s["grain_size_um"], geometry=nf.Geometry(**s["geometry"]))
    )
    assert np.max(np.abs(got / np.asarray(s["model"]) - 1.0)) > 10 * REL_TOL


def test_old_fit_json_exports(tmp_path):
    """The export chain reads the old file too (JSON library, validated against the shipped schema)."""
    written = nf.export(OLD_FIT, tmp_path / "lib.json", format="json")
    lib = nf.library.load(next(p for p in map(pathlib.Path, written) if p.suffix == ".json"))
    assert lib is not None
