"""A whole SYNTHETIC page mapped end to end against its stored truth (issue 17's targets: the pigment right on
≥ 99% of pixels at 1% noise, median grain-size error ≤ 10%, the maps reproducing the captures within the
noise), and the store's promises: resumable, nothing final half-written, the same answer on Dask and sharded
over several devices."""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

from naraehon_fit.errors import InputError
from naraehon_fit.page import PageStore, load_page_config, map_page
from naraehon_fit.page.render import reflectance
from naraehon_fit.page.store import partial_path

REPO = pathlib.Path(__file__).resolve().parents[2]


def test_pigment_and_grain_size_are_recovered(mapped, synthetic_page):
    result, _ = mapped
    store = PageStore.open(result.store)
    m = synthetic_page.mask
    pig, d = store.read("pigment"), store.read("grain_size_um")
    assert np.mean(pig[m] == synthetic_page.pigment[m]) >= 0.99
    assert np.median(np.abs(d[m] / synthetic_page.grain_size_um[m] - 1)) <= 0.10
    assert np.all(pig[~m] == -1) and np.all(np.isnan(d[~m]))  # the mask is honoured


def test_maps_reproduce_the_captures_within_the_noise(mapped, synthetic_page):
    """The relative residual of each capture against the maps' prediction has the noise's std (1%)."""
    store = PageStore.open(mapped[0].store)
    m = synthetic_page.mask
    ratios = []
    for j, light in enumerate(synthetic_page.lights):
        _, pred = reflectance(store, light, wavelength_nm=synthetic_page.wavelength_nm)
        ratios.append(synthetic_page.reflectance[:, :, j][m] / pred[m] - 1)
    spread = float(np.std(np.concatenate(ratios)))
    # 1 - (fitted parameters per pixel: 2 of 48 values) would shrink it by ~2%
    assert 0.9 * synthetic_page.noise < spread < 1.05 * synthetic_page.noise


def test_outputs_are_written_and_consistent(mapped, synthetic_page):
    out = mapped[1] / "out"
    assert {p.name for p in out.iterdir()} == {"maps.zarr", "maps.exr", "maps.png", "page.json"}
    doc = json.loads((out / "page.json").read_text())
    assert doc["pixels_fitted"] == int(synthetic_page.mask.sum())
    counts = {p["name"]: p["pixels"] for p in doc["pigments"]}
    truth = {n: int((synthetic_page.pigment == i).sum()) for i, n in enumerate(synthetic_page.names)}
    assert all(abs(counts[n] - truth[n]) <= 0.01 * truth[n] + 1 for n in truth)
    from naraehon_fit.outputs.exr import read_exr

    header, chans = read_exr(str(out / "maps.exr"))
    store = PageStore.open(out)
    assert np.allclose(chans["grain_size_um"], store.read("grain_size_um").astype(np.float32), equal_nan=True)
    assert json.loads(header["pigments"]) == list(synthetic_page.names)
    assert store.attrs["synthetic_library"] is True


def test_a_killed_run_resumes_from_its_last_tile(page_dir, mapped, tmp_path):
    shutil.copytree(page_dir, tmp_path, dirs_exist_ok=True)
    cfg = load_page_config(tmp_path / "page.yaml")

    class Killed(Exception):
        pass

    def kill_after_three(step, done, total):
        if step == "tiles" and done == 3:
            raise Killed

    with pytest.raises(Killed):
        map_page(cfg, progress=kill_after_three)
    out = tmp_path / "out"
    assert partial_path(out).is_dir() and not (out / "maps.zarr").exists() and not (out / "page.json").exists()
    again = map_page(cfg)
    assert again.summary["timings"]["tiles_resumed"] == 3
    assert not partial_path(out).exists()
    fresh = PageStore.open(mapped[0].store)
    resumed = PageStore.open(again.store)
    for name in ("pigment", "grain_size_um", "grain_size_sigma_um", "sigma_a"):
        np.testing.assert_allclose(resumed.read(name), fresh.read(name), rtol=1e-12, equal_nan=True)


def test_an_unfinished_map_of_other_inputs_is_not_mixed_in(page_dir, tmp_path):
    shutil.copytree(page_dir, tmp_path, dirs_exist_ok=True)
    cfg = load_page_config(tmp_path / "page.yaml")

    def kill(step, done, total):
        if step == "tiles" and done == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        map_page(cfg, progress=kill)
    path = tmp_path / "page.yaml"
    path.write_text(path.read_text().replace("grain_size_um: {min: 2, max: 300}", "grain_size_um: {min: 3, max: 300}"))
    changed = load_page_config(path)
    with pytest.raises(InputError, match="unfinished map of other inputs .* --restart"):
        map_page(changed)
    assert map_page(changed, restart=True).summary["timings"]["tiles_resumed"] == 0


def test_dask_local_cluster_gives_the_same_maps(page_dir, mapped, tmp_path):
    shutil.copytree(page_dir, tmp_path, dirs_exist_ok=True)
    result = map_page(load_page_config(tmp_path / "page.yaml"), scheduler="local:2")
    assert result.summary["timings"]["scheduler"] == "local:2"
    a, b = PageStore.open(result.store), PageStore.open(mapped[0].store)
    for name in ("pigment", "grain_size_um", "scale", "delta_e2000"):
        np.testing.assert_allclose(a.read(name), b.read(name), rtol=1e-10, equal_nan=True)


def test_sharded_over_two_host_devices_gives_the_same_maps(page_dir, mapped, tmp_path):
    """The pixel axis split over 2 XLA host devices (a subprocess: the device count is fixed at JAX's start)."""
    shutil.copytree(page_dir, tmp_path, dirs_exist_ok=True)
    code = (
        "import jax, sys; from naraehon_fit.page import load_page_config, map_page; "
        "assert jax.device_count() == 2, jax.devices(); "
        f"map_page(load_page_config({str(tmp_path / 'page.yaml')!r}))"
    )
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2", "JAX_PLATFORMS": "cpu"}
    proc = subprocess.run(
        check=False, args=[sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    a, b = PageStore.open(tmp_path / "out"), PageStore.open(mapped[0].store)
    assert np.array_equal(a.read("pigment"), b.read("pigment"))
    # the split changes the order of XLA's sums; the Newton refinement then ends ~1e-8 apart (its 1σ is ~1e-2)
    for name in ("grain_size_um", "grain_size_sigma_um"):
        np.testing.assert_allclose(a.read(name), b.read(name), rtol=1e-6, equal_nan=True)


def test_bad_dask_scheduler_is_an_input_error(page_dir, tmp_path):
    shutil.copytree(page_dir, tmp_path, dirs_exist_ok=True)
    with pytest.raises(InputError, match="scheduler 'nonsense'"):
        map_page(load_page_config(tmp_path / "page.yaml"), scheduler="nonsense")
