"""Config files: schema, unknown keys with key paths and lines, path resolution, the data root's precedence, and the
shipped configs (synthetic and the real USGS series)."""

import csv
import json
import math
import pathlib
import shutil
import warnings

import numpy as np
import pytest

from naraehon_fit import InputWarning, load_config
from naraehon_fit.errors import InputError
from naraehon_fit.fit.options import FitOptions, ModelOptions

REPO = pathlib.Path(__file__).resolve().parents[2]
CONFIGS = REPO / "configs"
SYNTH = REPO / "data" / "measurements" / "synthetic"


def _write(tmp_path, text, name="c.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BASE = """pigment: test
data_root: data
defaults:
  geometry: {incidence_deg: 45, view_deg: 0, spot_radius_mm: 0.5}
measurements:
  - file: a.csv
    grain: 9
"""


def _data(tmp_path, folder="data"):
    d = tmp_path / folder
    d.mkdir(exist_ok=True)
    wl = np.arange(380.0, 721.0, 5.0)
    (d / "a.csv").write_text("wavelength_nm,r\n" + "".join(f"{w},{0.2 + 0.0001 * w}\n" for w in wl))
    return d


def test_minimal_config_paths_relative_to_config(tmp_path, monkeypatch):
    monkeypatch.delenv("NARAEHON_DATA", raising=False)
    _data(tmp_path)
    monkeypatch.chdir("/")
    cfg = load_config(_write(tmp_path, BASE))
    assert isinstance(cfg.model, ModelOptions) and isinstance(cfg.fit, FitOptions)
    assert cfg.data_root_dir == (tmp_path / "data").resolve()
    (m,) = cfg.load_measurements(resample=True)
    assert m.grain == 9 and m.grain_size_um == 50.0  # Table 1
    np.testing.assert_array_equal(m.wavelength_nm, np.arange(400.0, 701.0, 10.0))
    np.testing.assert_allclose(m.values, 0.2 + 0.0001 * m.wavelength_nm, rtol=1e-13)
    assert len(cfg.sha256) == 64 and cfg.path == (tmp_path / "c.yaml").resolve()
    assert cfg.output_dir == (tmp_path / "out" / "test").resolve()


def test_data_root_precedence(tmp_path, monkeypatch):
    _data(tmp_path, "data")
    other = _data(tmp_path, "env")
    third = _data(tmp_path, "arg")
    p = _write(tmp_path, BASE)
    monkeypatch.delenv("NARAEHON_DATA", raising=False)
    assert load_config(p).data_root_dir == (tmp_path / "data").resolve()
    monkeypatch.setenv("NARAEHON_DATA", str(other))
    assert load_config(p).data_root_dir == other.resolve()
    assert load_config(p, data_root=third).data_root_dir == third.resolve()
    e = pytest.raises(InputError, load_config, p, data_root=tmp_path / "missing").value
    assert "--data-root" in str(e)


@pytest.mark.parametrize(
    "text,key,line",
    [
        (BASE + "colour: red\n", "colour", 8),
        (BASE.replace("    grain: 9\n", "    grain: 9\n    colum: x\n"), "measurements[0].colum", 8),
        (BASE + "model:\n  grain_law: paper\n  beckman: unit\n", "model.beckman", 10),
        (BASE + "fit:\n  wavelength_nm: {start: 400, stop: 700, stpe: 10}\n", "fit.wavelength_nm.stpe", 9),
        (BASE.replace("spot_radius_mm: 0.5", "spot_radius_mm: 0.5, tilt: 3"), "defaults.geometry.tilt", 4),
    ],
)
def test_unknown_keys_name_path_and_line(tmp_path, text, key, line):
    e = pytest.raises(InputError, load_config, _write(tmp_path, text)).value
    assert e.key == key and f"'{key}'" in str(e) and "unknown key" in str(e)
    assert e.line == line and f"c.yaml:{line}" in str(e)


def test_bad_values_are_errors(tmp_path):
    e = pytest.raises(InputError, load_config, _write(tmp_path, BASE + "model: {grain_law: cubic}\n")).value
    assert e.key == "model.grain_law" and "cubic" in str(e)
    e = pytest.raises(
        InputError, load_config, _write(tmp_path, BASE.replace("incidence_deg: 45", "incidence_deg: 90"))
    ).value
    assert e.key == "defaults.geometry.incidence_deg" and "90" in str(e) and e.line == 4
    e = pytest.raises(InputError, load_config, _write(tmp_path, "pigment: [unclosed\n")).value
    assert "invalid YAML" in str(e)
    e = pytest.raises(InputError, load_config, _write(tmp_path, "- a\n- b\n")).value
    assert "mapping" in str(e)
    e = pytest.raises(InputError, load_config, tmp_path / "none.yaml").value
    assert "not found" in str(e)


def test_yaml_is_safe_loaded(tmp_path):
    text = BASE + "description: !!python/object/apply:os.system ['echo pwned']\n"
    e = pytest.raises(InputError, load_config, _write(tmp_path, text)).value
    assert "invalid YAML" in str(e)


@pytest.mark.parametrize("grain", [5, 6])
def test_grain_without_size_names_config_and_measurement(tmp_path, grain, monkeypatch):
    monkeypatch.delenv("NARAEHON_DATA", raising=False)
    _data(tmp_path)
    text = BASE.replace("    grain: 9\n", f"    grain: 9\n  - file: a.csv\n    grain: {grain}\n")
    cfg = load_config(_write(tmp_path, text))
    e = pytest.raises(InputError, cfg.load_measurements).value
    assert "c.yaml" in str(e) and "measurements[1].grain" in str(e) and "grain_size_um" in str(e)
    assert e.line == 9
    ok = load_config(
        _write(tmp_path, text.replace(f"grain: {grain}\n", f"grain: {grain}\n    grain_size_um: 150\n"), "d.yaml")
    )
    assert ok.load_measurements()[1].grain_size_um == 150.0


def test_missing_geometry(tmp_path, monkeypatch):
    monkeypatch.delenv("NARAEHON_DATA", raising=False)
    _data(tmp_path)
    cfg = load_config(_write(tmp_path, "pigment: t\ndata_root: data\nmeasurements:\n  - file: a.csv\n    grain: 9\n"))
    e = pytest.raises(InputError, cfg.load_measurements).value
    assert "geometry" in str(e) and "measurements[0]" in str(e)


def test_fit_range_beyond_data_via_config(tmp_path, monkeypatch):
    monkeypatch.delenv("NARAEHON_DATA", raising=False)
    _data(tmp_path)
    cfg = load_config(_write(tmp_path, BASE + "fit:\n  wavelength_nm: {start: 350, stop: 700, step: 10}\n"))
    e = pytest.raises(InputError, cfg.load_measurements, resample=True).value
    assert "350-700" in str(e) and "380-720" in str(e)


@pytest.mark.parametrize(
    "name,n,law",
    [
        ("gunjo", 9, "scattering"),
        ("gunjo-natural", 2, "scattering"),
        ("rokusho", 2, "power"),
        ("gunryoku", 6, "scattering"),
    ],
)
def test_shipped_synthetic_configs(name, n, law, monkeypatch):
    monkeypatch.delenv("NARAEHON_DATA", raising=False)
    path = CONFIGS / f"{name}.yaml"
    text = path.read_text()
    assert "SYNTHETIC" in text and "ASSUMPTION" in text
    cfg = load_config(path)
    assert "synthetic" in cfg.pigment
    ms = cfg.load_measurements()
    assert len(ms) == n
    series = cfg.pigment.removesuffix("-synthetic")
    truth = json.loads((SYNTH / "truth.json").read_text())["series"][series]
    assert cfg.model.grain_law == truth["grain_law"] == law
    for m, g in zip(ms, truth["grains"]):
        assert (m.grain, m.grain_size_um) == (g["grain"], g["grain_size_um"])
        assert m.geometry.to_dict() == truth["geometry"]
        assert m.std is not None and np.all(m.std > 0)
    assert min(m.grain_size_um for m in ms) == truth["d_ref_um"]


def test_usgs_malachite_config(shared_data, monkeypatch):
    monkeypatch.delenv("NARAEHON_DATA", raising=False)
    cfg = load_config(CONFIGS / "malachite_usgs.yaml")
    with pytest.warns(InputWarning) as rec:
        ms = cfg.load_measurements()
    msgs = " ".join(str(w.message) for w in rec)
    assert "2508.2" in msgs and "overlap" in msgs
    assert [m.grain_size_um for m in ms] == [2.5, 19.2, 136.0, 548.0]
    assert ms[2].grain_size_um == pytest.approx(math.sqrt(74 * 250), abs=0.5)
    assert ms[3].grain_size_um == pytest.approx(math.sqrt(250 * 1200), abs=0.5)
    assert ms[1].grain_size_um == pytest.approx(math.sqrt(5 * 74), abs=0.05)
    # values are the file's cells (independent csv readback at 500.14 nm)
    f = shared_data / "usgs_splib07" / "splib07_av95_pigment_minerals.csv"
    with f.open() as fh:
        rows = list(csv.reader(fh))
    row = next(r for r in rows if r[0] == "500.14")
    for m in ms:
        j = rows[0].index(m.provenance.extra["column"])
        i = int(np.flatnonzero(m.wavelength_nm == 500.14)[0])
        assert m.values[i] == float(row[j])
    # the finer fractions are brighter at the green peak (the paper's trend)
    g = [m.resample([530.0]).values[0] for m in ms]
    assert g == sorted(g, reverse=True)
    assert all(m.geometry.wide and m.geometry.kind == "bidirectional" for m in ms)


def test_usgs_empty_cell_inside_fit_range_is_an_error(shared_data, tmp_path, monkeypatch):
    monkeypatch.delenv("NARAEHON_DATA", raising=False)
    text = (
        (CONFIGS / "malachite_usgs.yaml")
        .read_text()
        .replace(
            "wavelength_nm: {start: 400, stop: 700, step: 10}", "wavelength_nm: {start: 2400, stop: 2508.2, step: 0.1}"
        )
    )
    cfg = load_config(_write(tmp_path, text), data_root=shared_data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)
        e = pytest.raises(InputError, cfg.load_measurements).value
    assert e.line == 225 and "empty cell" in str(e) and "2508.2" in str(e)


def test_configs_move_with_data(tmp_path, monkeypatch):
    """A config and its data copied elsewhere still load (paths relative to the config, not the cwd)."""
    monkeypatch.delenv("NARAEHON_DATA", raising=False)
    (tmp_path / "configs").mkdir()
    shutil.copy(CONFIGS / "gunjo-natural.yaml", tmp_path / "configs")
    shutil.copytree(SYNTH, tmp_path / "data" / "measurements" / "synthetic")
    monkeypatch.chdir(tmp_path / "data")
    assert len(load_config(tmp_path / "configs" / "gunjo-natural.yaml").load_measurements()) == 2
