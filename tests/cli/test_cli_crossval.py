"""``fit-pigment --cross-validate``: fit.json's ``cross_validation`` block and cv.png, the input error for a series
too short to cross-validate, and (slow) every shipped real-data config in its minimal form.

Independent truths: a fold's prediction error written to fit.json is checked against the forward model
evaluated from a separate fit of the series without that fraction (second method, on a SYNTHETIC series from the
package's generator); the real configs' fraction counts against the USGS README."""

from __future__ import annotations

import io
import json
import pathlib
import struct
import warnings
from contextlib import redirect_stderr

import numpy as np
import pytest
import yaml

from naraehon_fit import InputWarning, load_config
from naraehon_fit.cli.main import main
from naraehon_fit.fit import fit_pigment
from naraehon_fit.fit.auto import log_middle_um
from tests.fit.test_crossval import FIT, SIZES, _fixed_model, _series

REPO = pathlib.Path(__file__).resolve().parents[2]
REAL = {  # config -> number of grain fractions (../shared/data/usgs_splib07/README.md)
    "malachite_hs254_minimal.yaml": 4,
    "hematite_gds69.yaml": 7,
    "glauconite_hs313.yaml": 3,
    "cuprite_hs127.yaml": 3,
}


def _config(tmp_path: pathlib.Path, sizes=SIZES) -> pathlib.Path:
    """A config of a SYNTHETIC noisy (0.3 %) scattering-law series at ``sizes`` (µm), written as the package's
    JSON measurements (tests/fit/test_crossval.py's generator), the shared scalars fixed at the truth."""
    d_ref = log_middle_um(SIZES)
    entries = []
    for m in _series("scattering", d_ref, noise=0.003, seed=1, sizes=sizes):
        name = f"m{m.grain_size_um:g}.json"
        m.to_json(tmp_path / name)
        entries.append({"file": name, "grain_size_um": m.grain_size_um, "label": f"{m.grain_size_um:g} um"})
    model = _fixed_model("scattering", d_ref).model_dump(mode="json", exclude_defaults=True)
    doc = {
        "pigment": "cv-synthetic",
        "data_root": str(tmp_path),
        "measurements": entries,
        "model": model,
        "fit": FIT.model_dump(mode="json", exclude_defaults=True),
        "output": str(tmp_path / "out"),
    }
    p = tmp_path / "cfg.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def _png_size(path: pathlib.Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def test_cross_validate_writes_the_block_and_cv_png(tmp_path):
    cfg = _config(tmp_path)
    out = tmp_path / "out"
    assert main(["--config", str(cfg), "--out", str(out), "--quiet", "--no-posterior", "--cross-validate"]) == 0
    doc = json.loads((out / "fit.json").read_text())
    cv = doc["cross_validation"]
    assert cv["scheme"] == "leave-one-out" and len(cv["folds"]) == 4
    sizes = sorted(f["grain_size_um"] for f in cv["folds"])
    assert sizes == sorted(s["grain_size_um"] for s in doc["spectra"])
    assert cv["failed_folds"] == []
    assert cv["median_delta_e2000"] == pytest.approx(np.median([f["delta_e2000"] for f in cv["folds"]]))
    assert _png_size(out / "cv.png") == (800, 650)
    # second method: the 2nd fraction left out, predicted by a separate fit of the other three (d_ref fixed at
    # the full series' value, as every fold's); its RMS against the data is the fold's
    c = load_config(cfg)
    ms = c.load_measurements(include_held_out=False)
    order = np.argsort([m.grain_size_um or 0.0 for m in ms])
    i = int(order[1])
    rest = [m for j, m in enumerate(ms) if j != i]
    model = c.model.model_copy(update={"d_ref_um": cv["d_ref_um"]})
    separate = fit_pigment(rest, model, c.fit)
    fold = next(f for f in cv["folds"] if f["grain_size_um"] == doc["spectra"][i]["grain_size_um"])
    data = np.asarray(doc["spectra"][i]["data"])
    pred = separate.predict(doc["spectra"][i]["grain_size_um"], ms[i].geometry, np.asarray(doc["wavelength_nm"]))
    assert fold["rms"] == pytest.approx(float(np.sqrt(np.mean((pred - data) ** 2))), rel=1e-6)


def test_a_series_of_two_fractions_is_an_input_error(tmp_path):
    cfg = _config(tmp_path, sizes=SIZES[:2])
    err = io.StringIO()
    with redirect_stderr(err):
        rc = main(["--config", str(cfg), "--quiet", "--no-posterior", "--cross-validate"])
    assert rc == 2
    message = " ".join(err.getvalue().split())  # rich wraps long lines
    assert "at least 3 grain fractions" in message and "'measurements'" in message and "has 2" in message
    assert not (tmp_path / "out" / "fit.json").exists()


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_configs_load_in_minimal_form(name, shared_data):
    """Each real config has no model: block (the model is chosen automatically) and states a size per fraction."""
    cfg = load_config(REPO / "configs" / name, data_root=shared_data)
    assert not cfg.model_given
    with warnings.catch_warnings(record=True) as caught:  # the file's quirks, dropped with a warning each
        warnings.simplefilter("always")
        ms = cfg.load_measurements(include_held_out=False)
    assert any(issubclass(w.category, InputWarning) and "overlap" in str(w.message) for w in caught)
    assert len({m.grain_size_um for m in ms}) == REAL[name]
    assert all(m.grain_size_um is not None for m in ms)
    assert all(cfg.entry(i)["grain_size_note"] for i in range(len(cfg.measurements)))  # each size's assumption


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(REAL))
def test_real_series_fit_and_cross_validate(name, shared_data, tmp_path):
    """``fit-pigment --config X --cross-validate --no-posterior`` runs on every real series: the model chosen
    automatically, fit.json with its model_choice and cross_validation blocks."""
    out = tmp_path / "out"
    argv = ["--config", str(REPO / "configs" / name), "--data-root", str(shared_data), "--out", str(out)]
    with warnings.catch_warnings(record=True):  # the data's quirks (InputWarning), parameters at a bound
        warnings.simplefilter("always")
        assert main([*argv, "--quiet", "--no-posterior", "--cross-validate"]) == 0
    doc = json.loads((out / "fit.json").read_text())
    assert doc["model_choice"]["chosen"]["grain_law"] == doc["model"]["grain_law"]
    assert len(doc["cross_validation"]["folds"]) == len(doc["spectra"])
    assert (out / "cv.png").exists()
