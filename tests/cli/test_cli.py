"""The fit-pigment command: exit statuses, fit.json contents, nothing written on failure, predict."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest
import yaml

from naraehon_fit.cli.main import main
from naraehon_fit.fit import load_fit

REPO = pathlib.Path(__file__).resolve().parents[2]
GUNJO = REPO / "configs" / "gunjo.yaml"


def _small_config(tmp_path: pathlib.Path, **fit) -> pathlib.Path:
    """gunjo.yaml with four grains and a coarse grid (same synthetic files), written to tmp_path."""
    doc = yaml.safe_load(GUNJO.read_text())
    doc["data_root"] = str((GUNJO.parent / doc["data_root"]).resolve())
    doc["measurements"] = [m for m in doc["measurements"] if m["grain"] in (7, 9, 11, 14)]
    doc["fit"] = {"wavelength_nm": {"start": 400, "stop": 700, "step": 20}, **fit}
    doc["output"] = str(tmp_path / "out")
    p = tmp_path / "cfg.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli")
    cfg = _small_config(tmp)
    rc = main(["--config", str(cfg), "--out", str(tmp / "out"), "--quiet", "--no-posterior"])
    return rc, tmp / "out"


def test_fit_writes_complete_fit_json(fitted):
    rc, out = fitted
    assert rc == 0
    doc = json.loads((out / "fit.json").read_text())
    assert doc["converged"] is True
    assert doc["posterior"] is None
    wl = np.asarray(doc["wavelength_nm"])
    assert wl[0] == 400 and wl[-1] == 700
    for name, p in doc["parameters"].items():
        assert {"value", "sigma", "unit", "determined"} <= set(p), name
    assert len(doc["spectra"]) == 4
    for s in doc["spectra"]:
        assert {"file", "grain", "grain_size_um", "model", "rms", "delta_e2000"} <= set(s)
        assert len(s["model"]) == wl.size
        # rms is what the data and model arrays in the same file say
        rms = np.sqrt(np.mean((np.asarray(s["model"]) - np.asarray(s["data"])) ** 2))
        assert rms == pytest.approx(s["rms"], rel=1e-12)
    prov = doc["provenance"]
    assert len(prov["config_sha256"]) == 64
    assert all(len(f["sha256"]) == 64 for f in prov["data"])
    assert prov["versions"]["naraehon_fit"]
    assert doc["solver"]["status"] == "successful"
    assert (out / "fit.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_predict_reproduces_fitted_spectrum_and_physics(fitted, capsys):
    """predict at a fitted grain size gives the fitted model spectrum; the spectrum also equals the forward
    model evaluated from the parameters written in fit.json (two routes to the same number)."""
    _, out = fitted
    doc = json.loads((out / "fit.json").read_text())
    s = doc["spectra"][2]
    capsys.readouterr()
    assert main(["predict", "--fit", str(out / "fit.json"), "--grain-size-um", str(s["grain_size_um"])]) == 0
    got = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(got["values"], s["model"], rtol=1e-9)
    assert got["wavelength_nm"] == doc["wavelength_nm"]
    # csv on another grid inside the fit range
    assert (
        main(
            [
                "predict",
                "--fit",
                str(out / "fit.json"),
                "--grain-size-um",
                "20",
                "--wavelengths",
                "450:650:50",
                "--format",
                "csv",
            ]
        )
        == 0
    )
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == "wavelength_nm,value" and len(lines) == 6
    # an unmeasured, finer grain is brighter under the fitted law (the paper's trend)
    fm = load_fit(out / "fit.json")
    assert np.mean(fm.predict(3.0)) > np.mean(fm.predict(100.0))


def test_predict_errors(fitted, tmp_path, capsys):
    _, out = fitted
    assert main(["predict", "--fit", str(out / "fit.json"), "--grain-size-um", "-1"]) == 2
    assert main(["predict", "--fit", str(out / "fit.json"), "--grain-size-um", "5", "--wavelengths", "300:800:10"]) == 2
    assert main(["predict", "--fit", str(tmp_path / "missing.json"), "--grain-size-um", "5"]) == 2
    err = capsys.readouterr().err
    assert "fit range" in err and "not found" in err


def test_input_error_exit_2_and_nothing_written(tmp_path):
    cfg = _small_config(tmp_path)
    doc = yaml.safe_load(cfg.read_text())
    doc["fit"]["wavelength_nm"] = {"start": 300, "stop": 700, "step": 20}  # beyond the data (350 nm)
    cfg.write_text(yaml.safe_dump(doc))
    assert main(["--config", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert not (tmp_path / "o").exists()
    doc["fit"]["bogus_key"] = 1
    cfg.write_text(yaml.safe_dump(doc))
    assert main(["--config", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert main(["--config", str(tmp_path / "nope.yaml"), "--quiet"]) == 2


def test_fit_failure_exit_1_and_nothing_written(tmp_path):
    cfg = _small_config(tmp_path, max_steps=2)
    assert main(["--config", str(cfg), "--out", str(tmp_path / "o"), "--quiet", "--no-posterior"]) == 1
    assert not (tmp_path / "o").exists()


def test_usage_error_exit_2():
    r = subprocess.run(
        [sys.executable, "-m", "naraehon_fit.cli.main", "--bogus"], capture_output=True, text=True, check=False
    )
    assert r.returncode == 2
    r = subprocess.run(
        [sys.executable, "-m", "naraehon_fit.cli.main", "predict"], capture_output=True, text=True, check=False
    )
    assert r.returncode == 2


def test_quiet_still_prints_errors(tmp_path, capsys):
    """--quiet silences progress and summaries, never an error: a bad config exits 2 with its message on stderr
    (the key path and line the config's reader names) and nothing on stdout."""
    cfg = _small_config(tmp_path)
    doc = yaml.safe_load(cfg.read_text())
    doc["fit"]["bogus_key"] = 1
    cfg.write_text(yaml.safe_dump(doc))
    capsys.readouterr()
    assert main(["--config", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    got = capsys.readouterr()
    assert "input error" in got.err and "fit.bogus_key" in got.err and "unknown key" in got.err, got.err
    assert got.out == ""
    assert not (tmp_path / "o").exists()
