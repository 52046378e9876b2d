"""The page config: errors name the file, line and key, and say what would be valid."""

from __future__ import annotations

import pytest

from naraehon_fit.errors import InputError
from naraehon_fit.page import load_page_config

BASE = """page: p
wavelengths_nm: [450, 500]
captures:
  - file: c.tif
    light: {azimuth_deg: 0, elevation_deg: 45}
    white: w.tif
library:
  - synthetic: gunjo
"""


def _load(tmp_path, text):
    path = tmp_path / "page.yaml"
    path.write_text(text)
    return load_page_config(path)


def test_a_valid_config_loads_with_its_defaults(tmp_path):
    cfg = _load(tmp_path, BASE)
    assert cfg.captures[0].cube_format() == "tiff"
    assert (cfg.grain_size_um.min, cfg.grain_size_um.max, cfg.chunk.rows, cfg.fit.candidates) == (2.0, 300.0, 128, 2)
    assert cfg.output_dir == (tmp_path / "out" / "p").resolve()


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("    white: w.tif\n", "", r"page.yaml:4, key 'captures\[0\]': .*exactly one of 'white' .* 'reference_region'"),
        ("elevation_deg: 45", "elevation_deg: 95", r"page.yaml:5, key 'captures\[0\].light.elevation_deg': .*90"),
        ("  - synthetic: gunjo\n", "  - {synthetic: gunjo, fit: a.json}\n", r"key 'library\[0\]'.*exactly one of"),
        ("[450, 500]", "[500, 450]", r"key 'wavelengths_nm'.*strictly increasing"),
        ("page: p\n", "page: p\ngrain_size_um: {min: 50, max: 5}\n", r"max \(5.0\) must exceed min \(50.0\)"),
        (
            "    white: w.tif\n",
            "    white: w.tif\n    whte: x\n",
            r"page.yaml:7, key 'captures\[0\].whte': unknown key; valid keys here are band_axis, dark, file",
        ),
        ("file: c.tif", "file: c.png", r"cannot tell the format of 'c.png'"),
    ],
)
def test_errors_name_line_and_key(tmp_path, old, new, message):
    from naraehon_fit.page.captures import open_captures

    with pytest.raises(InputError, match=message):
        open_captures(_load(tmp_path, BASE.replace(old, new)))


def test_an_unknown_synthetic_pigment_lists_the_valid_ones(tmp_path):
    from naraehon_fit.page.pigments import library_models

    cfg = _load(tmp_path, BASE.replace("synthetic: gunjo", "synthetic: vermilion"))
    with pytest.raises(InputError, match=r"key 'library\[0\].synthetic': unknown synthetic pigment 'vermilion'"):
        library_models(cfg)


def test_repeated_pigment_names_are_refused(tmp_path):
    from naraehon_fit.page.pigments import library_models

    cfg = _load(tmp_path, BASE + "  - synthetic: gunjo\n")
    with pytest.raises(InputError, match=r"pigment names must be unique on a page; repeated: \['gunjo'\]"):
        library_models(cfg)


def test_a_fit_and_its_exported_library_are_the_same_pigment(tmp_path, real_export):
    """Two routes to one pigment (fit.json, and the library exported from it) predict the same spectra."""
    import numpy as np

    from naraehon_fit.fit import load_fit
    from naraehon_fit.page.pigments import library_models
    from naraehon_fit.page.tables import camera_geometry

    entries = f"  - {{fit: {real_export['fit']}, name: from-fit}}\n  - library: {real_export['json']}\n"
    cfg = _load(tmp_path, BASE.replace("  - synthetic: gunjo\n", entries))
    a, b = library_models(cfg)
    assert a.name == "from-fit" and not a.synthetic and "sha256:" in a.source
    wl = load_fit(real_export["fit"]).wavelength_nm
    g = camera_geometry(30.0, 50.0)
    for d in (3.0, 20.0, 90.0):
        np.testing.assert_allclose(b.model.predict(d, g, wl), a.model.predict(d, g, wl), rtol=1e-9)
