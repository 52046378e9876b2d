"""Relighting and the browser viewer: ``render`` against the model evaluated directly per pixel, the
command-line flow, and the WebGL2 page in a real headless Chromium against ``render`` for the same light."""

from __future__ import annotations

import math
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

from naraehon_fit.errors import InputError
from naraehon_fit.page import PageStore
from naraehon_fit.page.browser import chromium_paths, headless_chromium
from naraehon_fit.page.render import Crop, reflectance, render, render_wavelengths
from naraehon_fit.page.tables import camera_geometry

CLI = [sys.executable, "-m", "naraehon_fit.cli.main"]


def test_reflectance_is_the_models_per_pixel(mapped):
    """A few pixels: s × FittedModel.predict(d) under a new light, not through any table."""
    store = PageStore.open(mapped[0].store)
    from naraehon_fit.page.render import store_pigments

    pigments = store_pigments(store)
    light = (75.0, 28.0)
    wl, refl = reflectance(store, light)
    pig, d, s = store.read("pigment"), store.read("grain_size_um"), store.read("scale")
    rows, cols = np.nonzero(pig >= 0)
    for r, c in list(zip(rows, cols))[::300]:
        direct = s[r, c] * pigments[pig[r, c]].model.predict(float(d[r, c]), camera_geometry(*light), wl)
        assert refl[r, c] == pytest.approx(direct, rel=1e-6)
    assert np.all(refl[pig < 0] == 0)


def test_render_is_cosine_shaded_srgb_and_crops(mapped):
    from naraehon_fit.outputs.colour import linear_srgb

    store = PageStore.open(mapped[0].store)
    rgb = render(store, (10.0, 60.0), crop=Crop(4, 6, 10, 12), magnify=3)
    assert rgb.shape == (30, 36, 3)
    wl, refl = reflectance(store, (10.0, 60.0), crop=Crop(4, 6, 10, 12))
    expect = linear_srgb(refl, wl) * math.cos(math.radians(30.0))
    assert np.allclose(rgb[::3, ::3], expect, rtol=1e-12, atol=0)
    with pytest.raises(InputError, match="crop 30,0,20,5 is outside the 40 x 56 page"):
        render(store, (0.0, 45.0), crop=Crop(30, 0, 20, 5))
    with pytest.raises(InputError, match="elevation in \\(0, 90\\]"):
        render(store, (0.0, 95.0))


def test_render_wavelengths_stay_in_the_visible_and_the_fits():
    from naraehon_fit.page.pigments import PagePigment, synthetic_model

    wl = render_wavelengths([PagePigment("g", synthetic_model("gunjo"), "s", True)])
    assert wl[0] == 380.0 and wl[-1] == 780.0 and np.all(np.diff(wl) == 5.0)


def test_command_line_synth_map_render(tmp_path):
    page = tmp_path / "p"
    out = subprocess.run(
        check=False,
        args=[*CLI, "synth-page", "--out", str(page), "--rows", "16", "--cols", "20"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    cfg = pathlib.Path(out.stdout.strip())
    run = subprocess.run(
        check=False, args=[*CLI, "map", "--config", str(cfg), "--quiet"], capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, run.stderr
    maps = page / "out"
    r = subprocess.run(
        check=False,
        args=[
            *CLI,
            "render",
            "--maps",
            str(maps),
            "--light",
            "30,40",
            "--scale",
            "2",
            "--out",
            str(tmp_path / "relit"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    from naraehon_fit.outputs.exr import read_exr

    _, chans = read_exr(str(tmp_path / "relit.exr"))
    assert chans["RGB"].shape == (32, 40, 3) and (tmp_path / "relit.png").stat().st_size > 100
    bad = subprocess.run(
        check=False,
        args=[*CLI, "render", "--maps", str(maps), "--light", "30", "--out", str(tmp_path / "x")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert bad.returncode == 2 and "--light '30': give 2 comma-separated numbers" in bad.stderr
    assert not (tmp_path / "x.png").exists()


def test_map_command_names_a_bad_key_and_writes_nothing(tmp_path, page_dir):
    shutil.copytree(page_dir, tmp_path, dirs_exist_ok=True)
    cfg = tmp_path / "page.yaml"
    cfg.write_text(cfg.read_text().replace("mask: mask.tif", "mask: mask.tif\nmaks: 1"))
    run = subprocess.run(
        check=False, args=[*CLI, "map", "--config", str(cfg)], capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 2
    assert "page.yaml:7, key 'maks': unknown key; valid keys here are" in run.stderr and "mask" in run.stderr
    assert not (tmp_path / "out").exists()


# --- the viewer in a real browser --------------------------------------------------------------------------

CHROMIUM, DRIVER = chromium_paths()
needs_browser = pytest.mark.skipif(
    CHROMIUM is None or DRIVER is None,
    reason="browser tests NOT RUN: Debian's chromium and chromium-driver are not installed "
    "(apt-get install chromium chromium-driver; .ci/run does this)",
)


@pytest.fixture(scope="module")
def browser():
    driver = headless_chromium((1000, 800))
    yield driver
    driver.quit()


def _open(browser, html: pathlib.Path, light: str) -> None:
    import time

    browser.get(f"{html.as_uri()}#light={light}")
    for _ in range(200):
        status = browser.execute_script("return document.getElementById('status').textContent")
        if status:
            break
        time.sleep(0.05)
    assert status == "ready", browser.execute_script("return window.viewerError || null")


def _lab_of_png(data: bytes) -> np.ndarray:
    import io

    import colour
    import matplotlib.image as mpimg

    rgb = mpimg.imread(io.BytesIO(data), format="png")[..., :3].astype(np.float64)
    return colour.XYZ_to_Lab(colour.sRGB_to_XYZ(rgb))


@needs_browser
def test_viewer_matches_render_in_chromium(mapped, browser, tmp_path):
    """The screenshot of the WebGL2 canvas against render's PNG, at a light between the table's nodes."""
    import colour

    from naraehon_fit.page.render import write_render
    from naraehon_fit.page.viewer import write_viewer

    store = PageStore.open(mapped[0].store)
    html = write_viewer(store, tmp_path / "page.html")
    assert "http://" not in html.read_text().split("<script>")[1].split("const DOC")[0]  # nothing fetched
    light = (37.0, 33.3)  # incidence 56.7°: between the 2° nodes
    write_render(render(store, light), tmp_path / "r", {})
    _open(browser, html, f"{light[0]},{light[1]}")
    browser.execute_script("window.viewer.setZoom(1, 0, 0)")  # one canvas pixel per map pixel, top left
    rows, cols = store.read("pigment").shape
    shot = browser.find_element("id", "page").screenshot_as_png
    a, b = _lab_of_png(shot)[:rows, :cols], _lab_of_png((tmp_path / "r.png").read_bytes())
    assert a.shape == b.shape
    de = colour.delta_E(a, b, method="CIE 2000")
    assert np.median(de) <= 2.0 and np.percentile(de, 99) <= 5.0
    # another light changes the picture
    browser.execute_script("window.viewer.setLight(200, 70)")
    other = _lab_of_png(browser.find_element("id", "page").screenshot_as_png)[:rows, :cols]
    assert np.median(colour.delta_E(other, a, method="CIE 2000")) > 1.0


@needs_browser
def test_viewer_readout_names_pigment_and_grain(mapped, browser, tmp_path):
    from naraehon_fit.page.viewer import write_viewer

    store = PageStore.open(mapped[0].store)
    html = write_viewer(store, tmp_path / "page.html")
    _open(browser, html, "0,45")
    browser.execute_script("window.viewer.setZoom(1, 0, 0)")
    pig, d = store.read("pigment"), store.read("grain_size_um")
    r, c = map(int, np.argwhere(pig >= 0)[len(np.argwhere(pig >= 0)) // 2])
    text = browser.execute_script(f"return window.viewer.readout({c + 0.5}, {r + 0.5})")
    names = [p["name"] for p in store.attrs["pigments"]]
    assert f"row {r}, col {c}" in text and names[pig[r, c]] in text
    shown = float(text.split("grain")[1].split("±")[0])
    assert shown == pytest.approx(d[r, c], rel=1e-3)  # 16-bit quantisation of ln d over the range: 8e-5
