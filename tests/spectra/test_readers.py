"""Readers and the Measurement type: values read back against what was written, and the reduction of raw counts
against the formula (S - D)/(W - D) R_white evaluated independently."""

import csv
import json
import math
import warnings

import numpy as np
import pytest

from naraehon_fit import Geometry, InputWarning, Measurement, read_measurement
from naraehon_fit.errors import InputError
from naraehon_fit.spectra.readers import CountsNoise, read_oceanoptics, reduce_counts, sha256_file


def _oceanview(path, wl, counts, scans=10, spectrasuite=False):
    if spectrasuite:
        head = [
            "SpectraSuite Data File",
            "++++++++++++++++++++++++++++++++++++",
            "Date: Mon Jan 01 00:00:00 UTC 2024",
            "Spectrometer Serial Number: USB2G00000",
            f"Spectra Averaged: {scans} (USB2G00000)",
            f"Number of Pixels in Processed Spectrum: {len(wl)}",
            ">>>>>Begin Processed Spectral Data<<<<<",
        ]
        tail = [">>>>>End Processed Spectral Data<<<<<"]
    else:
        head = [
            "Data from test Node",
            "",
            "Spectrometer: FLMS00000",
            f"Scans to average: {scans}",
            "XAxis mode: Wavelengths",
            f"Number of Pixels in Spectrum: {len(wl)}",
            ">>>>>Begin Spectral Data<<<<<",
        ]
        tail = []
    body = [f"{float(w)!r}\t{float(c)!r}" for w, c in zip(wl, counts)]
    path.write_text("\n".join(head + body + tail) + "\n")
    return path


def test_csv_column_by_name_and_std(tmp_path):
    wl = np.arange(400.0, 701.0, 5.0)
    a = 0.2 + 0.1 * np.sin(wl / 50.0)
    b = 0.5 - 0.0003 * (wl - 400)
    s = np.full_like(wl, 0.004)
    p = tmp_path / "multi.csv"
    with p.open("w", newline="") as f:
        f.write("# instrument: test rig\n# unit: fraction\n")
        w = csv.writer(f)
        w.writerow(["wavelength_nm", "sample A", "sample B", "sd B"])
        for row in zip(wl, a, b, s):
            w.writerow([repr(float(x)) for x in row])
    m = read_measurement(p, column="sample B", std_column="sd B", geometry=Geometry(45.0, 0.0), grain=9)
    np.testing.assert_array_equal(m.wavelength_nm, wl)
    np.testing.assert_array_equal(m.values, b)
    np.testing.assert_array_equal(m.std, s)
    assert m.sample["instrument"] == "test rig"
    assert m.provenance.sha256 == sha256_file(p) and len(m.provenance.sha256) == 64
    m2 = read_measurement(p, column="sample A")
    np.testing.assert_array_equal(m2.values, a)
    assert m2.std is None
    with pytest.raises(InputError, match="several value columns"):
        read_measurement(p)
    with pytest.raises(InputError, match="'sample C' not found"):
        read_measurement(p, column="sample C")


def test_tsv_and_percent_declared(tmp_path):
    wl = np.arange(400.0, 501.0, 10.0)
    pct = np.linspace(10.0, 60.0, wl.size)
    p = tmp_path / "r.tsv"
    p.write_text("# unit: percent\nwavelength\treflectance\n" + "".join(f"{w}\t{v}\n" for w, v in zip(wl, pct)))
    m = read_measurement(p)
    np.testing.assert_allclose(m.values, pct / 100.0, rtol=1e-15)


def test_wavelengths_in_um_declared(tmp_path):
    p = tmp_path / "um.csv"
    p.write_text("wl,r\n0.40,0.2\n0.45,0.3\n0.50,0.4\n")
    m = read_measurement(p, wavelength_unit="um")
    np.testing.assert_allclose(m.wavelength_nm, [400.0, 450.0, 500.0], rtol=1e-14)


@pytest.mark.parametrize("spectrasuite", [False, True])
def test_oceanoptics_raw_counts_reduce_to_reflectance(tmp_path, spectrasuite):
    wl = np.round(np.linspace(350.0, 1000.0, 300), 3)
    rng = np.random.default_rng(1)
    R_true = 0.05 + 0.4 * np.exp(-0.5 * ((wl - 500.0) / 60.0) ** 2)
    rw = 0.98
    D = 1500.0 + rng.normal(0, 5, wl.size)
    L = 30000.0 * np.exp(-0.5 * ((wl - 620.0) / 200.0) ** 2)
    W = D + L * rw
    S = D + L * R_true
    fs = _oceanview(tmp_path / "s.txt", wl, S, spectrasuite=spectrasuite)
    fd = _oceanview(tmp_path / "d.txt", wl, D, scans=50, spectrasuite=spectrasuite)
    fw = _oceanview(tmp_path / "w.txt", wl, W, scans=50, spectrasuite=spectrasuite)
    t = read_oceanoptics(fs)
    assert t.scans == 10 and t.wavelength_nm.size == wl.size
    m = read_measurement(
        fs,
        "spectrasuite" if spectrasuite else "oceanview",
        dark=fd,
        white=fw,
        white_reflectance=rw,
        geometry=Geometry(45.0, 0.0),
        fit_range_nm=(400, 700),
    )
    np.testing.assert_allclose(m.values, R_true, rtol=1e-12, atol=1e-14)
    assert m.provenance.extra["dark"]["sha256"] == sha256_file(fd)


def test_white_reflectance_spectrum_file(tmp_path):
    wl = np.arange(400.0, 701.0, 1.0)
    D = np.full(wl.size, 1000.0)
    W = D + 20000.0
    S = D + 5000.0
    rwl = np.arange(380.0, 721.0, 20.0)
    rwv = 0.95 + 0.0001 * (rwl - 380.0)
    (tmp_path / "rw.csv").write_text("wavelength_nm,reflectance\n" + "".join(f"{a},{b}\n" for a, b in zip(rwl, rwv)))
    for n, c in (("s", S), ("d", D), ("w", W)):
        _oceanview(tmp_path / f"{n}.txt", wl, c)
    m = read_measurement(
        tmp_path / "s.txt",
        dark=tmp_path / "d.txt",
        white=tmp_path / "w.txt",
        white_reflectance=str(tmp_path / "rw.csv"),
    )
    # R_white is linear in wavelength, so its linear interpolation is exact
    np.testing.assert_allclose(m.values, 0.25 * (0.95 + 0.0001 * (wl - 380.0)), rtol=1e-13)


def test_reduce_counts_std_matches_monte_carlo():
    rng = np.random.default_rng(7)
    noise = CountsNoise(gain_e_per_count=1.0, read_noise_counts=15.0, bias_counts=1500.0)
    D, W, S = np.array([1540.0]), np.array([1540.0 + 20000.0]), np.array([1540.0 + 4000.0])
    scans = (10, 50, 50)
    n = 200_000
    draw = lambda x, k: x + rng.normal(0, 1, n) * np.sqrt(noise.variance(x, k))
    d = draw(D, 50)
    R_mc = (draw(S, 10) - d) / (draw(W, 50) - d) * 0.99
    _, std = reduce_counts(S, D, W, 0.99, noise=noise, scans=scans)
    assert abs(R_mc.std() / std[0] - 1.0) < 0.01


def test_resample_linear_exact_and_never_extrapolates():
    wl = np.linspace(380.0, 720.0, 35)
    v = 0.1 + 0.001 * (wl - 380.0)
    m = Measurement(wl, v, std=np.full(wl.size, 0.01))
    grid = np.arange(400.0, 701.0, 10.0)
    r = m.resample(grid)
    np.testing.assert_allclose(r.values, 0.1 + 0.001 * (grid - 380.0), rtol=1e-13)
    assert r.std.shape == grid.shape
    with pytest.raises(InputError) as e:
        m.resample(np.arange(350.0, 701.0, 10.0))
    assert "350-700 nm" in str(e.value) and "380-720 nm" in str(e.value)


def test_resample_std_linear_propagation_monte_carlo():
    rng = np.random.default_rng(3)
    wl = np.array([400.0, 410.0, 420.0])
    s = np.array([0.01, 0.03, 0.02])
    grid = np.array([403.0, 417.5])
    m = Measurement(wl, np.zeros(3), std=s)
    r = m.resample(grid)
    draws = rng.normal(0, 1, (100_000, 3)) * s
    mc = np.array([np.interp(grid, wl, d) for d in draws[:20000]]).std(axis=0)
    np.testing.assert_allclose(r.std, mc, rtol=0.03)


def test_resample_sprague_reproduces_a_smooth_function():
    wl = np.arange(380.0, 781.0, 5.0)
    f = lambda x: 0.3 + 0.2 * np.sin(x / 40.0)
    r = Measurement(wl, f(wl)).resample(np.arange(401.0, 700.0, 7.0), method="sprague")
    np.testing.assert_allclose(r.values, f(r.wavelength_nm), atol=1e-6)


def test_json_round_trip_is_exact(tmp_path):
    wl = np.array([400.0, 400.1 + 1e-12, 500.0 / 3.0 + 400.0, 700.0])
    v = np.array([0.1 + 0.2, 1e-300, 5e-324, math.pi / 7])
    m = Measurement(
        wl,
        v,
        std=np.array([1e-3, 2e-3, math.e * 1e-4, 0.0]),
        geometry=Geometry(45.0, 10.0, 170.0, 0.5, "bidirectional"),
        grain=6,
        grain_size_um=130.0,
        sample={"pigment": "x", "note": "ü"},
    )
    p = tmp_path / "m.json"
    m.to_json(p)
    back = read_measurement(p)
    assert back.wavelength_nm.tobytes() == m.wavelength_nm.tobytes()
    assert back.values.tobytes() == m.values.tobytes()
    assert back.std.tobytes() == m.std.tobytes()
    assert back.geometry == m.geometry and back.grain == 6 and back.grain_size_um == 130.0
    assert back.sample["note"] == "ü"
    again = Measurement.from_json(back.to_json())
    assert again.values.tobytes() == m.values.tobytes()
    assert json.loads(p.read_text())["format"] == "naraehon_fit.measurement"


def test_overlapping_segments_dropped_with_warning(tmp_path):
    p = tmp_path / "ov.csv"
    p.write_text("wavelength_nm,r\n400,0.1\n410,0.2\n420,0.3\n405,0.9\n415,0.9\n430,0.4\n")
    with pytest.warns(InputWarning, match="dropped 2 rows"):
        m = read_measurement(p, wavelength_overlap="drop")
    np.testing.assert_array_equal(m.wavelength_nm, [400, 410, 420, 430])
    np.testing.assert_array_equal(m.values, [0.1, 0.2, 0.3, 0.4])


def test_usgs_malachite_columns_read_exactly(shared_data):
    f = shared_data / "usgs_splib07" / "splib07_av95_pigment_minerals.csv"
    with f.open() as fh:
        rows = list(csv.reader(fh))
    names = rows[0]
    col = "Malachite HS254.3B BECKb AREF"  # the Beckman record has no empty cell
    j = names.index(col)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)
        m = read_measurement(
            f,
            column=col,
            wavelength_overlap="drop",
            geometry=Geometry(8.0, 0.0, kind="hemispherical"),
            fit_range_nm=(400, 700),
        )
    # independent readback: the first spectrometer's rows, up to 687.0 nm
    first = [(float(r[0]), float(r[j])) for r in rows[1:33]]
    np.testing.assert_array_equal(m.wavelength_nm[:32], [a for a, _ in first])
    np.testing.assert_array_equal(m.values[:32], [b for _, b in first])
    assert m.values.size == 224 - 5
