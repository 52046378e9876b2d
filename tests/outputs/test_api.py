"""The public API the notebooks use (issue 8): the names exist at the top level, ``import naraehon_fit`` loads no
heavy optional module, and :func:`naraehon_fit.save_fit` writes a fit.json that :func:`naraehon_fit.load_fit`
reads back into the same model (checked against the fit's own spectra, and against the noise-free synthetic
data the fit was made from, i.e. the model at the generating truth).

The fit is tiny on purpose (three grains, five wavelengths) so that this file stays fast.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys

import numpy as np
import pytest

import naraehon_fit as nf
from naraehon_fit import synth
from naraehon_fit.errors import InputError

PIGMENT = "gunjo-artificial"
GRID = {"start": 450.0, "stop": 650.0, "step": 50.0}


def test_public_names_exist():
    for name in (
        "save_fit",
        "export",
        "delta_e2000",
        "write_corner",
        "FitOptions",
        "ModelOptions",
        "fit_pigment",
        "compare_laws",
        "load_fit",
        "predict",
        "sample_posterior",
        "PosteriorOptions",
    ):
        assert hasattr(nf, name), name
        assert getattr(nf, name).__doc__, f"{name} has no docstring"
    from naraehon_fit.fit.options import FitOptions, ModelOptions

    assert nf.FitOptions is FitOptions and nf.ModelOptions is ModelOptions


def test_import_stays_light():
    code = (
        "import sys, naraehon_fit; "
        "print(','.join(m for m in ('matplotlib', 'colour', 'OpenEXR', 'emcee', 'corner', 'h5py') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"import naraehon_fit loaded {out.stdout.strip()}"


def test_delta_e2000_zero_for_equal_spectra_and_positive_otherwise():
    wl = np.linspace(400.0, 700.0, 7)
    a = np.full((2, 7), 0.4)
    assert np.allclose(nf.delta_e2000(wl, a, a), 0.0, atol=1e-9)
    # a neutral grey against a lighter grey: CIEDE2000 of a pure lightness difference is
    # dL / (S_L) with S_L = 1 + 0.015 (L-50)^2 / sqrt(20 + (L-50)^2), L the mean lightness (Sharma et al. 2005)
    de = nf.delta_e2000(wl, np.full(7, 0.4), np.full(7, 0.5))
    L1, L2 = (116.0 * y ** (1 / 3) - 16.0 for y in (0.4, 0.5))
    Lm = 0.5 * (L1 + L2)
    SL = 1 + 0.015 * (Lm - 50) ** 2 / np.sqrt(20 + (Lm - 50) ** 2)
    assert float(de) == pytest.approx(abs(L2 - L1) / SL, rel=1e-3)


@pytest.fixture(scope="module")
def tiny_fit():
    wl = np.arange(GRID["start"], GRID["stop"] + 1.0, GRID["step"])
    ms, _ = synth.make_series(PIGMENT, noise=False, seed=0, wavelength_nm=wl)
    ms = sorted(ms, key=lambda m: m.grain_size_um)[::4][:3]  # three grains spanning the series
    result = nf.fit_pigment(ms, nf.ModelOptions(grain_law="scattering"), nf.FitOptions(wavelength_nm=GRID))
    return ms, result


def test_save_fit_round_trips_through_load_fit(tiny_fit, tmp_path):
    ms, result = tiny_fit
    config = tmp_path / "pigment.yaml"
    config.write_text("# a stand-in config file, only hashed\n")
    path = nf.save_fit(result, tmp_path / "out", config_path=config, notes=["tiny test fit"])
    assert path == tmp_path / "out" / "fit.json"
    assert (tmp_path / "out" / "fit.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list((tmp_path / "out").glob("*.tmp"))  # atomic writes leave no temporary files
    doc = json.loads(path.read_text())
    assert doc["provenance"]["config_sha256"] == hashlib.sha256(config.read_bytes()).hexdigest()
    assert doc["notes"] == ["tiny test fit"]
    assert doc["provenance"]["synthetic"] is True
    # the data in fit.json are the measurements themselves
    for entry, m in zip(doc["spectra"], ms):
        assert entry["grain_size_um"] == m.grain_size_um
        np.testing.assert_allclose(entry["data"], m.values, rtol=0, atol=1e-15)

    fm = nf.load_fit(path)
    for i, m in enumerate(ms):
        predicted = np.asarray(nf.predict(path, m.grain_size_um, m.geometry))
        # the fit may evaluate rho_dt from its table and predict by the quadrature (model.rho_dt: auto): they agree
        # far below this tolerance (tests/test_rho_dt_table.py), which a wrong parameter in fit.json would not meet
        np.testing.assert_allclose(predicted, result.model_spectra[i], rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(fm.predict(m.grain_size_um), predicted, rtol=1e-12)
        # noise-free data = the model at the generating truth: the fit reproduces them
        np.testing.assert_allclose(predicted, m.values, rtol=0, atol=2e-3)


def test_save_fit_records_a_law_comparison(tiny_fit, tmp_path):
    _, result = tiny_fit
    failed = nf.FitFailed("did not converge", status="max steps", steps=3)
    path = nf.save_fit(result, tmp_path, comparison=[("scattering", result), ("power", failed)], plot=False)
    rows = json.loads(path.read_text())["law_comparison"]
    assert [r["law"] for r in rows] == ["scattering", "power"]
    assert rows[0]["bic"] == pytest.approx(result.bic) and rows[0]["converged"] is True
    assert rows[1]["converged"] is False and rows[1]["status"] == "max steps"
    assert not (tmp_path / "fit.png").exists()


def test_save_fit_bad_input(tiny_fit, tmp_path):
    _, result = tiny_fit
    with pytest.raises(TypeError, match="FitResult"):
        nf.save_fit({"not": "a fit"}, tmp_path)
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    with pytest.raises(InputError, match="existing file"):
        nf.save_fit(result, blocker)
    with pytest.raises(TypeError, match=r"comparison\[0\]"):
        nf.save_fit(result, tmp_path / "c", comparison=["paper"])


def test_export_reads_the_saved_fit(tiny_fit, tmp_path):
    ms, result = tiny_fit
    fit_json = nf.save_fit(result, tmp_path / "fit", plot=False)
    written = nf.export(fit_json, tmp_path / "lib.json", colour="spectral")
    assert written == [tmp_path / "lib.json"]
    lib = nf.library.load(tmp_path / "lib.json")
    (name,) = lib.pigments
    sizes = sorted(g["grain_size_um"] for g in lib.pigment(name)["grains"])
    assert sizes == sorted(m.grain_size_um for m in ms)
    with pytest.raises(InputError, match="not found"):
        nf.export(tmp_path / "missing" / "fit.json", tmp_path / "x.json")
