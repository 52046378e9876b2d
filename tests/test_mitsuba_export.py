"""The Mitsuba 3 export in a real renderer (issue 6, part 5): a flat, thick slab under a distant light.

The dipole approximates the transport Mitsuba's volumetric path tracer solves; BENCHMARKS.md ("export") tabulates
dipole/Mitsuba - 1 across albedo at this geometry (45 deg in, 0 deg view), eta = 1.73, Beckmann m = 0.2 (the
finest gunjo grain exported here). The test expects that tabulated difference, within 4 standard errors of its
own small render plus the table's own uncertainty.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")

import _export_fixtures as fx  # noqa: E402
from naraehon_fit import Geometry, reflectance_factor  # noqa: E402
from naraehon_fit._export import export  # noqa: E402
from naraehon_fit._library import GrainRequest  # noqa: E402
from naraehon_fit._scene import Scene  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "benchmarks"))
from mitsuba_slab import render_reflectance_factor, slab_scene_xml  # noqa: E402

# BENCHMARKS.md, export section: albedo a' -> dipole/Mitsuba - 1 (16x16 px x 512 spp, s.e. <= 0.015 relative)
TABLE_ALBEDO = np.array([0.3, 0.5, 0.7, 0.8, 0.9, 0.95, 0.98, 0.99, 0.995])
TABLE_REL = np.array([0.587, 0.654, 0.661, 0.527, 0.285, 0.140, 0.021, -0.019, -0.040])
TABLE_SE = 0.02

MAT = "gunjo_artificial_synthetic_g14"


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    d = tmp_path_factory.mktemp("mi")
    fit = fx.write_truth_fit(d / "fit")
    out = {}
    for colour in ("rgb", "spectral"):
        scene = Scene(renderer="mitsuba", colour=colour, pigments={"gunjo-artificial-synthetic": (GrainRequest(14),)})
        export([fit], str(d / colour), scene=scene)
        out[colour] = str(d / colour)
    from naraehon_fit import library

    out["lib"] = library.load(os.path.join(out["rgb"], "library.json")).grain("gunjo-artificial-synthetic", 14)
    return out


def test_spectral_export_loads_and_renders(exported):
    mi.set_variant("scalar_spectral")
    xml = slab_scene_xml(os.path.join(exported["spectral"], "materials.xml"), MAT, spp=4, size=4, rgb=False)
    mean, _ = render_reflectance_factor(xml, 45.0)
    # finite, a plausible level, and blue: the spectral medium of azurite reaches Mitsuba's film as a blue
    # (its red can be slightly negative: the colour lies outside the sRGB gamut)
    assert np.all(np.isfinite(mean)) and 0.05 < mean[1] < 1 and mean[2] > mean[0]


def test_medium_matches_the_dipole_within_the_tabulated_difference(exported):
    mi.set_variant("scalar_rgb")
    g = exported["lib"]
    assert g["roughness_m"] == pytest.approx(0.2) and g["rgb"]["eta"] == pytest.approx(1.73)
    xml = slab_scene_xml(os.path.join(exported["rgb"], "materials.xml"), MAT, spp=48, size=8)
    mean, se = render_reflectance_factor(xml, 45.0, seed=1)
    a = np.asarray(g["rgb"]["albedo"])
    geom = Geometry(45.0, 0.0, 180.0, None)
    model = np.asarray(reflectance_factor(geom, 1.0 - a, a, g["rgb"]["eta"], g["roughness_m"]))
    checked = 0
    for c in range(3):
        if not (TABLE_ALBEDO[0] <= a[c] <= TABLE_ALBEDO[-1]):
            continue
        expected = np.interp(a[c], TABLE_ALBEDO, TABLE_REL)
        got = model[c] / mean[c] - 1.0
        tol = 4.0 * (se[c] / mean[c]) * (1.0 + got) + TABLE_SE
        assert abs(got - expected) <= tol, (c, a[c], got, expected, tol)
        checked += 1
    assert checked >= 2


def test_roughplastic_matches_the_model_surface(exported):
    mi.set_variant("scalar_rgb")
    g = exported["lib"]
    xml = slab_scene_xml(os.path.join(exported["rgb"], "materials.xml"), MAT, kind="plastic", spp=16, size=8)
    mean, se = render_reflectance_factor(xml, 45.0, seed=2)
    a = np.asarray(g["rgb"]["albedo"])
    geom = Geometry(45.0, 0.0, 180.0, None)
    model = np.asarray(reflectance_factor(geom, 1.0 - a, a, g["rgb"]["eta"], g["roughness_m"]))
    print("roughplastic", mean, se, model)
    # measured (BENCHMARKS.md, export): roughplastic is 7-9 % below the model here (its own F_int and Smith
    # masking vs the V-cavity rho_dt); the tolerance is that difference plus noise, not a fit to this render
    np.testing.assert_allclose(mean, model, rtol=0.10, atol=4 * se.max())
    assert np.all(mean < model)
