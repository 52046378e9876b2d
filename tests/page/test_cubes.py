"""Image-cube readers and calibration: every format reads back the reflectance the SYNTHETIC generator made
(its own array, before any file was written), and bad inputs are errors naming the file and the problem."""

from __future__ import annotations

import numpy as np
import pytest

from naraehon_fit.errors import InputError
from naraehon_fit.page import load_page_config
from naraehon_fit.page.captures import open_captures
from naraehon_fit.page.synthetic import make_page, write_page


@pytest.fixture(scope="module")
def small_page():
    return make_page(12, 20, noise=0.01, seed=1)


@pytest.mark.parametrize("fmt", ["tiff", "envi", "bands", "exr"])
def test_every_format_calibrates_to_the_generated_reflectance(tmp_path, small_page, fmt):
    cfg = load_page_config(write_page(tmp_path, small_page, fmt))
    caps = open_captures(cfg)
    assert caps.wavelength_nm == pytest.approx(small_page.wavelength_nm)
    refl, valid = caps.reflectance(slice(0, 12), slice(0, 20))
    assert np.array_equal(valid, small_page.mask)
    truth = small_page.reflectance
    # frames are float32: (C - D)/(W - D) carries ~1e-6 relative rounding of raw values ~0.1-1
    assert np.max(np.abs(refl - truth)[valid]) < 2e-6


def test_a_window_is_the_same_as_the_whole(tmp_path, small_page):
    caps = open_captures(load_page_config(write_page(tmp_path, small_page, "tiff")))
    whole, _ = caps.reflectance(slice(0, 12), slice(0, 20))
    part, _ = caps.reflectance(slice(3, 9), slice(5, 17))
    assert np.array_equal(part, whole[3:9, 5:17])


def test_reference_region_calibrates_uniform_light(tmp_path):
    """A white target in the capture itself: with uniform light R = R_w (C - D) / mean_region(C - D)."""
    import tifffile

    rng = np.random.default_rng(0)
    truth = rng.uniform(0.05, 0.5, size=(10, 12, 4))
    truth[:3, :3] = 0.99  # the white target
    raw = 0.02 + 0.8 * truth / 0.99
    tifffile.imwrite(tmp_path / "c.tif", np.moveaxis(raw, -1, 0), photometric="minisblack")  # a page per band
    tifffile.imwrite(tmp_path / "d.tif", np.full((4, 10, 12), 0.02), photometric="minisblack")
    (tmp_path / "p.yaml").write_text(
        "page: p\nwavelengths_nm: [450, 500, 550, 600]\nwhite_reflectance: 0.99\ncaptures:\n"
        "  - {file: c.tif, dark: d.tif, light: {azimuth_deg: 0, elevation_deg: 45},\n"
        "     reference_region: {row: 0, col: 0, height: 3, width: 3}}\nlibrary:\n  - synthetic: gunjo\n"
    )
    refl, _ = open_captures(load_page_config(tmp_path / "p.yaml")).reflectance(slice(0, 10), slice(0, 12))
    assert np.max(np.abs(refl[:, :, 0] - truth)) < 1e-12


def _config(tmp_path, small_page, **replace):
    path = write_page(tmp_path, small_page, "tiff")
    text = path.read_text()
    for old, new in replace.items():
        text = text.replace(old, new)
    path.write_text(text)
    return load_page_config(path)


def test_mismatched_white_frame_is_named(tmp_path, small_page):
    import tifffile

    cfg = _config(tmp_path, small_page)
    tifffile.imwrite(tmp_path / "white_1.tif", np.ones((12, 19, 16), dtype=np.float32), planarconfig="contig")
    with pytest.raises(InputError, match=r"white_1\.tif has shape \(12, 19, 16\).*must match") as e:
        open_captures(cfg)
    assert "captures[1].white" in str(e.value)


def test_white_not_above_dark_names_the_pixel(tmp_path, small_page):
    import tifffile

    cfg = _config(tmp_path, small_page)
    white = tifffile.imread(tmp_path / "white_0.tif")
    white[4, 7, 2] = 0.0
    tifffile.imwrite(tmp_path / "white_0.tif", white, planarconfig="contig")
    with pytest.raises(InputError, match=r"white_0\.tif: white minus dark .* at row 4, column 7, band 2"):
        open_captures(cfg).reflectance(slice(0, 12), slice(0, 20))


def test_wavelength_count_must_match_bands(tmp_path, small_page):
    cfg = _config(tmp_path, small_page, **{"wavelengths_nm: [420, ": "wavelengths_nm: ["})
    with pytest.raises(InputError, match=r"15 wavelengths for 16 bands") as e:
        open_captures(cfg)
    assert "page.yaml:4" in str(e.value) and "'wavelengths_nm'" in str(e.value)


def test_missing_capture_is_named(tmp_path, small_page):
    cfg = _config(tmp_path, small_page, **{"file: capture_2.tif": "file: nowhere.tif"})
    with pytest.raises(InputError, match=r"nowhere\.tif: file not found"):
        open_captures(cfg)


def test_a_file_that_is_not_a_tiff_is_named(tmp_path, small_page):
    cfg = _config(tmp_path, small_page)
    (tmp_path / "capture_0.tif").write_bytes(b"not an image at all")
    with pytest.raises(InputError, match=r"capture_0\.tif: cannot be read as tiff"):
        open_captures(cfg)
