"""The colour helper process of fit-pigment (naraehon_fit/startup/helper.py, started by naraehon_fit_cli).

The reference for every check is the same function run in this process: the helper must change where the
colour work is done, never its result; and a helper that dies or errs must leave the results unchanged too.
"""

from __future__ import annotations

import io
import json
import os
import pathlib
import subprocess
import sys

import matplotlib.image as mpimg
import numpy as np
import pytest

import naraehon_fit_cli
from naraehon_fit import load_config
from naraehon_fit.outputs.colour import delta_e2000
from naraehon_fit.outputs.plots import render_png
from naraehon_fit.spectra.measurement import _colour_resample, _interpolate
from naraehon_fit.startup import helper as _offload
from tests.cli.test_cli import _small_config

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture
def helper():
    proc = naraehon_fit_cli.start_helper()
    assert proc is not None
    h = _offload.Helper(proc)
    yield h
    h.close()
    proc.kill()
    proc.wait(timeout=10)


def _spectrum(rng, n=200):
    x = np.linspace(350.0, 750.0, n)
    return x, 0.3 + 0.2 * np.sin(x / 37.0) + 0.01 * rng.standard_normal(n)


def test_helper_does_not_import_jax(helper):
    with _offload.using(helper):
        mods = _offload.run(_offload.loaded_modules)
        assert helper.summary()["used"], helper.summary()
    assert "colour" in mods and "matplotlib" in mods  # preloaded while the main process imports JAX
    assert "jax" not in mods and "jaxlib" not in mods and "equinox" not in mods


def test_helper_results_equal_local_results(helper):
    rng = np.random.default_rng(3)
    x, y = _spectrum(rng)
    grid = np.arange(400.0, 701.0, 10.0)
    a = np.clip(rng.uniform(0.05, 0.9, (5, grid.size)), 0, 1)
    b = np.clip(a + rng.normal(0, 0.02, a.shape), 0, 1)
    plot = {
        "wavelength_nm": grid,
        "d_um": np.array([5.0, 10.0, 20.0, 40.0, 80.0]),
        "data": a,
        "model": b,
        "labels": [f"#{i} ΔE=1.00" for i in range(5)],
        "title": "test  law: paper",
    }
    local = {m: _interpolate(x, y, grid, m) for m in ("linear", "cubic")}
    local_de = delta_e2000(grid, a, b)
    local_png = render_png(**plot)
    with _offload.using(helper):
        remote = {m: _interpolate(x, y, grid, m) for m in ("linear", "cubic")}
        remote_de = delta_e2000(grid, a, b)
        job = _offload.submit(render_png, **plot)  # answered in order, after the two above
        remote_png = job.result()
        summary = helper.summary()
        # the jobs' modules (and their packages, whose __init__s import JAX) were imported there without JAX
        mods = _offload.run(_offload.loaded_modules)
    assert summary["used"] and summary["calls"] == 4 and summary["failure"] is None
    assert helper.summary()["calls"] == 5 and helper.summary()["failure"] is None
    assert "jax" not in mods and "jaxlib" not in mods and "equinox" not in mods, mods
    for m, expected in local.items():
        np.testing.assert_array_equal(remote[m], expected)
    np.testing.assert_array_equal(remote_de, local_de)
    np.testing.assert_array_equal(mpimg.imread(io.BytesIO(remote_png)), mpimg.imread(io.BytesIO(local_png)))


def test_an_error_in_the_helper_is_raised_here_and_the_helper_goes_on(helper):
    x, y = _spectrum(np.random.default_rng(0))
    grid = np.arange(400.0, 701.0, 10.0)
    with _offload.using(helper):
        with pytest.raises(KeyError):  # recomputed here after the helper reported it: the real traceback
            _offload.run(_colour_resample, x, y, grid, "no-such-method")
        assert helper.alive
        np.testing.assert_array_equal(_interpolate(x, y, grid, "linear"), np.interp(grid, x, y))


def test_a_dead_helper_falls_back_to_this_process(helper):
    rng = np.random.default_rng(1)
    grid = np.arange(400.0, 701.0, 20.0)
    a = rng.uniform(0.1, 0.8, (3, grid.size))
    expected = delta_e2000(grid, a, a[::-1])
    helper.process.kill()
    helper.process.wait(timeout=10)
    with _offload.using(helper):
        got = delta_e2000(grid, a, a[::-1])
    np.testing.assert_array_equal(got, expected)
    assert helper.failure is not None and not helper.summary()["used"]


def test_functions_outside_the_allowed_modules_run_here(helper):
    with _offload.using(helper):
        assert _offload.run(np.add, 2, 3) == 5
    assert helper.calls == 0


def test_launcher_skips_the_helper_where_it_cannot_help(monkeypatch):
    assert naraehon_fit_cli._wants_helper(["--config", "x.yaml"]) == ((os.cpu_count() or 1) >= 2)
    assert not naraehon_fit_cli._wants_helper(["predict", "--fit", "f.json"])
    assert not naraehon_fit_cli._wants_helper(["--config", "x.yaml", "-h"])
    monkeypatch.setenv("NARAEHON_FIT_HELPER", "0")
    assert not naraehon_fit_cli._wants_helper(["--config", "x.yaml"])


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="the launcher starts no helper on one core")
def test_fit_pigment_command_with_the_helper(tmp_path):
    """The real command (launcher + helper) on a small SYNTHETIC config: the spectra it fitted were resampled by
    the helper, its ΔE and fit.png computed there; each equals what this process computes from the same files."""
    cfg = _small_config(tmp_path)
    out = tmp_path / "out"
    env = {**os.environ, "NARAEHON_FIT_HELPER": "1"}
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "naraehon_fit_cli",
            "--config",
            str(cfg),
            "--out",
            str(out),
            "--no-posterior",
            "--quiet",
        ],
        capture_output=True,
        text=True,
        env=env,
        cwd=REPO,
        timeout=600,
        check=False,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    doc = json.loads((out / "fit.json").read_text())
    helper = doc["timings"]["colour_helper"]
    assert isinstance(helper, dict) and helper["used"] and helper["failure"] is None, helper
    wl = np.asarray(doc["wavelength_nm"])
    config = load_config(cfg)
    by_file = {}
    for m in config.load_measurements(include_held_out=False):
        by_file[m.provenance.path] = m.resample(wl).values  # linear, as the fit does
    data = np.array([s["data"] for s in doc["spectra"]])
    model = np.array([s["model"] for s in doc["spectra"]])
    for s in doc["spectra"]:
        np.testing.assert_array_equal(s["data"], by_file[s["file"]])
    np.testing.assert_allclose(
        [s["delta_e2000"] for s in doc["spectra"]], delta_e2000(wl, model, data), rtol=1e-12, atol=1e-12
    )
    png = (out / "fit.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert mpimg.imread(io.BytesIO(png)).shape[:2] == (650, 800)
    assert not list(out.glob(".*.tmp"))
