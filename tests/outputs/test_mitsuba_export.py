"""The Mitsuba 3 export in a real renderer (issue 6, part 5): a flat, thick slab under a distant light.

The material is grain 14 of the REAL fit of ``real_export`` (tests/_export_fixtures.py: fit_pigment on SYNTHETIC
spectra, eta and m_ref held at 1.73 and 0.2, so that grain 14, at d = d_ref, has exactly the eta and Beckmann m
of the tables below), exported by ``fit-pigment export`` (spectral: ``--format mitsuba``; RGB: the scene).

The tolerances come from tables measured independently of these tests (BENCHMARKS.md, "export"), at this
geometry (45 deg in, 0 deg view), eta = 1.73, m = 0.2, on gray materials written by the same exporter:

* volumetric path tracing of the medium vs the dipole model (``bench_export.py --mitsuba-table``);
* the ``roughplastic`` surface vs the model (``bench_export.py --roughplastic-table``).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")

from benchmarks.mitsuba_slab import render_reflectance_factor, slab_scene_xml
from naraehon_fit import Geometry, library, reflectance_factor
from naraehon_fit.outputs.renderers import material_id

# BENCHMARKS.md, export: albedo a' -> dipole/Mitsuba - 1 (volpath, 16x16 px x 512 spp, s.e. <= 0.015 relative)
TABLE_ALBEDO = np.array([0.3, 0.5, 0.7, 0.8, 0.9, 0.95, 0.98, 0.99, 0.995])
TABLE_REL = np.array([0.587, 0.654, 0.661, 0.527, 0.285, 0.140, 0.021, -0.019, -0.040])
TABLE_SE = 0.02

# BENCHMARKS.md, export, roughplastic table, row m = 0.2: albedo a' (TABLE_ALBEDO) -> roughplastic/model - 1.
# Printed to 4 decimals; its Monte Carlo standard error is ~1e-17 (a flat surface under a delta light: every
# sample evaluates the same BSDF value), so the table is exact to its rounding, 5e-5.
PLASTIC_REL_M02 = np.array([-0.0654, -0.0768, -0.0829, -0.0851, -0.0869, -0.0879, -0.0887, -0.0892, -0.0895])
PLASTIC_ROUNDING = 5e-5

GRAIN = 14
GEOM = Geometry(45.0, 0.0, 180.0, None)


@pytest.fixture(scope="module")
def exported(real_export):
    lib = library.load(os.path.join(real_export["scene"], "library.json"))
    (name,) = lib.pigments
    g = lib.grain(name, grain=GRAIN)
    return {"spectral": real_export["mitsuba"], "rgb": real_export["scene"], "grain": g, "id": material_id(name, g)}


def test_spectral_export_loads_and_renders(exported):
    mi.set_variant("scalar_spectral")
    xml = slab_scene_xml(os.path.join(exported["spectral"], "materials.xml"), exported["id"], spp=4, size=4, rgb=False)
    mean, _ = render_reflectance_factor(xml, 45.0)
    # finite, a plausible level, and blue: the spectral medium of azurite reaches Mitsuba's film as a blue
    # (its red can be slightly negative: the colour lies outside the sRGB gamut)
    assert np.all(np.isfinite(mean)) and 0.05 < mean[1] < 1 and mean[2] > mean[0]


def _model(g):
    a = np.asarray(g["rgb"]["albedo"])
    return a, np.asarray(reflectance_factor(GEOM, 1.0 - a, a, g["rgb"]["eta"], g["roughness_m"]))


def test_medium_matches_the_dipole_within_the_tabulated_difference(exported):
    mi.set_variant("scalar_rgb")
    g = exported["grain"]
    assert g["roughness_m"] == pytest.approx(0.2, rel=1e-12) and g["rgb"]["eta"] == pytest.approx(1.73, rel=1e-12)
    xml = slab_scene_xml(os.path.join(exported["rgb"], "materials.xml"), exported["id"], spp=48, size=8)
    mean, se = render_reflectance_factor(xml, 45.0, seed=1)
    a, model = _model(g)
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
    g = exported["grain"]
    assert g["roughness_m"] == pytest.approx(0.2, rel=1e-12) and g["rgb"]["eta"] == pytest.approx(1.73, rel=1e-12)
    xml = slab_scene_xml(os.path.join(exported["rgb"], "materials.xml"), exported["id"], kind="plastic", spp=4, size=4)
    mean, se = render_reflectance_factor(xml, 45.0, seed=2)
    a, model = _model(g)
    rel = mean / model - 1.0
    noise = 4.0 * se / model  # a few Monte Carlo standard errors (here ~1e-16: see PLASTIC_REL_M02)
    # the tolerance: the table's largest difference at this point (eta 1.73, m 0.2, 45/0) plus the noise
    tol = np.max(np.abs(PLASTIC_REL_M02)) + noise
    assert np.all(np.abs(rel) <= tol), (a, rel, tol)
    assert np.all(rel < 0)  # roughplastic is below the model everywhere in the table
    # and sharper: the difference lies between the two table rows that bracket each channel's albedo (it falls
    # monotonically with a' in the table)
    assert np.all(np.diff(PLASTIC_REL_M02) < 0)
    checked = 0
    for c in range(3):
        i = np.searchsorted(TABLE_ALBEDO, a[c])
        if not 0 < i < TABLE_ALBEDO.size:
            continue
        hi, lo = PLASTIC_REL_M02[i - 1], PLASTIC_REL_M02[i]
        assert lo - PLASTIC_ROUNDING - noise[c] <= rel[c] <= hi + PLASTIC_ROUNDING + noise[c], (c, a[c], rel[c])
        checked += 1
    assert checked >= 2
