"""The shipped library of REAL pigments (``naraehon_fit/data/real_pigments.json``) against the real measurements it
was fitted to, and a SYNTHETIC page painted with those pigments mapped against its truth (issue 17 §2: "regions
of several shipped real pigments")."""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

from naraehon_fit.config import load_config
from naraehon_fit.errors import InputError
from naraehon_fit.library import load
from naraehon_fit.outputs.colour import colour_delta_e2000
from naraehon_fit.page import PageStore, load_page_config, map_page
from naraehon_fit.page.pigments import library_file_models, real_library_path
from naraehon_fit.page.synthetic import make_page, write_page
from tools.build_real_pigment_library import CONFIGS

REPO = pathlib.Path(__file__).resolve().parents[2]


def _config_of(entry: dict) -> str:
    """The shipped config (its stem) a library entry was fitted with, from the entry's own provenance."""
    return pathlib.Path(entry["fit_provenance"]["config"]).stem


def test_the_library_holds_the_four_real_series_fitted_not_synthetic():
    lib = load(real_library_path())
    entries = [lib.pigment(n) for n in lib.pigments]
    assert sorted(_config_of(e) for e in entries) == sorted(CONFIGS)  # one pigment per real series, each once
    for entry in entries:
        assert entry["synthetic"] is False
        assert "usgs_splib07" in json.dumps(entry["fit_provenance"])  # fitted to the USGS files


# the USGS files' known quirks (overlapping detector segments, the empty last ASD band) are warned of on reading
@pytest.mark.filterwarnings("ignore::naraehon_fit.errors.InputWarning")
@pytest.mark.parametrize("config", CONFIGS)
def test_a_real_pigment_reproduces_its_measured_series(config, shared_data):
    """Each model, at each fraction's assumed size and the instrument's geometry, against the USGS spectrum itself
    (400-700 nm): median ΔE2000 over the fractions ≤ 1.5 (the fits reached 0.2-1.2, BENCHMARKS "real grain
    series"), every fraction ≤ 4."""
    lib = load(real_library_path())
    (name,) = [n for n in lib.pigments if _config_of(lib.pigment(n)) == config]
    (pigment,) = library_file_models(real_library_path(), [name])
    cfg = load_config(REPO / "configs" / f"{config}.yaml", data_root=shared_data)
    wl = np.arange(400.0, 701.0, 10.0)
    de = []
    for meas in cfg.load_measurements(include_held_out=False):
        assert meas.grain_size_um is not None
        model = pigment.model.predict(meas.grain_size_um, meas.geometry, wl)
        data = np.interp(wl, meas.wavelength_nm, meas.values)
        de.append(float(colour_delta_e2000(wl, model, data)))
    assert len(de) >= 3
    assert np.median(de) <= 1.5 and max(de) <= 4.0, de


@pytest.fixture(scope="module")
def real_page(tmp_path_factory):
    """A 28 x 44 SYNTHETIC page of the 4 real pigments (1% noise), written and mapped (tiles of 16 x 16)."""
    page = make_page(28, 44, pigment_set="real", n_regions=8, noise=0.01, seed=11)
    d = tmp_path_factory.mktemp("real_page")
    cfg = write_page(d, page, "tiff")
    cfg.write_text(cfg.read_text().replace("chunk: {rows: 32, cols: 32}", "chunk: {rows: 16, cols: 16}"))
    return page, d, map_page(load_page_config(cfg))


def test_a_page_of_real_pigments_is_mapped_to_its_truth(real_page):
    page, d, result = real_page
    assert list(page.names) == load(real_library_path()).pigments
    assert (d / real_library_path().name).is_file()  # the page holds its library
    store = PageStore.open(result.store)
    m = page.mask
    assert len(set(page.pigment[m].tolist())) == 4  # every pigment is on the page
    assert np.mean(store.read("pigment")[m] == page.pigment[m]) >= 0.99
    assert np.median(np.abs(store.read("grain_size_um")[m] / page.grain_size_um[m] - 1)) <= 0.10
    assert store.attrs["synthetic_library"] is False
    assert "SYNTHETIC" in (d / "README.md").read_text() and "REAL" in (d / "README.md").read_text()


def test_an_unknown_pigment_set_names_the_valid_ones(tmp_path):
    with pytest.raises(InputError, match="valid sets are"):
        make_page(8, 8, pigment_set="imaginary")
    with pytest.raises(InputError, match="not in pigment set 'real'"):
        make_page(8, 8, pigment_set="real", pigments=["azurite"])
    from naraehon_fit.cli.synth_page import main

    assert main(["--out", str(tmp_path / "p"), "--pigments", "imaginary"]) == 2
    assert not (tmp_path / "p").exists()


def test_the_shipped_library_is_package_data():
    """The file is where the package reads it from, and the builder writes it there."""
    from tools.build_real_pigment_library import DEFAULT_PATH

    assert real_library_path().resolve() == DEFAULT_PATH.resolve()
