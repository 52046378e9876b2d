"""``fit-pigment --cross-validate``: fit.json's ``cross_validation`` block and cv.png, the input error for a series
too short to cross-validate, and (slow) every shipped real-data config in its minimal form.

Independent truths: the fold predictions written to fit.json are checked against the forward model evaluated
from a separate fit of the series without that fraction (second method; the synthetic gunjo set, whose truth
generated the data); the real configs' fraction counts against the USGS README."""

from __future__ import annotations

import io
import json
import pathlib
import struct
from contextlib import redirect_stderr

import numpy as np
import pytest
import yaml

from naraehon_fit import load_config
from naraehon_fit.cli.main import main
from naraehon_fit.fit import fit_pigment

REPO = pathlib.Path(__file__).resolve().parents[2]
GUNJO = REPO / "configs" / "gunjo.yaml"
REAL = {  # config -> number of grain fractions (../shared/data/usgs_splib07/README.md)
    "malachite_hs254_minimal.yaml": 4,
    "hematite_gds69.yaml": 7,
    "glauconite_hs313.yaml": 3,
    "cuprite_hs127.yaml": 3,
}


def _config(tmp_path: pathlib.Path, grains=(7, 9, 11, 14)) -> pathlib.Path:
    """gunjo.yaml with the given grains and a coarse grid (the same SYNTHETIC files), in tmp_path."""
    doc = yaml.safe_load(GUNJO.read_text())
    doc["data_root"] = str((GUNJO.parent / doc["data_root"]).resolve())
    doc["measurements"] = [m for m in doc["measurements"] if m["grain"] in grains]
    doc["fit"] = {"wavelength_nm": {"start": 400, "stop": 700, "step": 20}}
    doc["output"] = str(tmp_path / "out")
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
    assert fold["rms"] == pytest.approx(float(np.sqrt(np.mean((pred - data) ** 2))), rel=1e-4)


def test_a_series_of_two_fractions_is_an_input_error(tmp_path):
    cfg = _config(tmp_path, grains=(9, 14))
    err = io.StringIO()
    with redirect_stderr(err):
        rc = main(["--config", str(cfg), "--quiet", "--no-posterior", "--cross-validate"])
    assert rc == 2
    assert "at least 3 grain fractions" in err.getvalue() and "measurements" in err.getvalue()
    assert not (tmp_path / "out" / "fit.json").exists()


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_configs_load_in_minimal_form(name, shared_data):
    """Each real config has no model: block (the model is chosen automatically) and states a size per fraction."""
    cfg = load_config(REPO / "configs" / name, data_root=shared_data)
    assert not cfg.model_given
    ms = cfg.load_measurements(include_held_out=False)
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
    assert main([*argv, "--quiet", "--no-posterior", "--cross-validate"]) == 0
    doc = json.loads((out / "fit.json").read_text())
    assert doc["model_choice"]["chosen"]["grain_law"] == doc["model"]["grain_law"]
    assert len(doc["cross_validation"]["folds"]) == len(doc["spectra"])
    assert (out / "cv.png").exists()
