"""Exports and the transport (issue 15 §3): a fit made with adding-doubling exports its volumetric parameters as
they are (the render albedo reproduces adding-doubling's level, darkening folded in); a dipole fit's export says
that its parameters are the dipole's and by how much a path tracer differs at its albedo, or re-maps them.

Independent truths: the adding-doubling solver (``exact_level``) for the render albedos; the shipped
dipole-vs-AD table (itself checked against the solver in tests/physics/test_transport_table.py) for the quoted
differences. Inputs: fit.json-shaped files holding the synthetic generator's truth (tests/outputs/_export_fixtures)."""

from __future__ import annotations

import json
import logging
import math
import os
import re

import jax.numpy as jnp
import numpy as np
import pytest

from naraehon_fit.outputs.export import export
from naraehon_fit.physics.dipole import total_from_albedo
from naraehon_fit.physics.transport.difference import dipole_vs_path_tracer
from naraehon_fit.physics.transport.solver_level import exact_level

from ._export_fixtures import truth_fit_doc

PIGMENT = "rokusho-natural"  # the power law: its grains' darkening differs from 1


def _fit_file(tmp_path, transport: str) -> str:
    doc = truth_fit_doc(PIGMENT)
    doc["model"]["transport"] = transport
    for s in doc["spectra"]:
        s["geometry"] = {**s["geometry"], "spot_radius_mm": None}
    d = tmp_path / transport
    d.mkdir()
    path = os.path.join(d, "fit.json")
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(doc, fh)
    return path


def _library(out_dir) -> dict:
    with open(os.path.join(out_dir, "library.json"), encoding="utf-8") as fh:
        return json.load(fh)


def _solver_level(albedo, eta, mu) -> np.ndarray:
    a = np.asarray(albedo, dtype=np.float64).ravel()
    return np.concatenate(
        [np.asarray(exact_level(jnp.asarray(a[i : i + 16]), jnp.asarray(eta), mu)) for i in range(0, a.size, 16)]
    )


def test_dipole_export_warns_with_the_albedo_and_the_difference(tmp_path, caplog):
    fit = _fit_file(tmp_path, "dipole")
    out = tmp_path / "mi"
    with caplog.at_level(logging.WARNING, logger="naraehon_fit.outputs.export"):
        export([fit], str(out), fmt="mitsuba", colour="spectral")
    lib = _library(out)
    p = lib["pigments"][0]
    assert p["transport"] == "dipole" and p["render_transport"] == "dipole"
    xml = (out / "materials.xml").read_text()
    notes = re.findall(r"WARNING: the volumetric parameters are the dipole's[^>]*", xml)
    assert len(notes) == len(p["grains"])
    warned = [r.getMessage() for r in caplog.records]
    assert len(warned) == len(p["grains"])
    theta = p["measurement_geometry"]["incidence_deg"]
    for g, note, msg in zip(p["grains"], notes, warned, strict=True):
        albedo = np.asarray(g["spectral"]["render"]["albedo"])
        lo = int(np.argmin(albedo))
        q = float(dipole_vs_path_tracer(albedo[lo], float(np.mean(g["eta"])), theta))
        expected = f"{100 * q:+.0f} % at albedo {albedo[lo]:.3f}"
        assert expected in note and expected in msg
        assert "--remap" in msg  # (the Mitsuba file spells it without the XML-illegal "--")
        # a dark medium: the path tracer renders its subsurface part well below the dipole's
        assert q < -0.2


def test_adding_doubling_export_renders_the_fitted_level(tmp_path, caplog):
    """The render albedo alpha_r of each grain and wavelength has the adding-doubling level that the fit's
    subsurface term has, darkening folded in: R_AD(alpha_r) = (d_ref/d)^k R_AD(alpha'), by the solver (1e-4)."""
    fit = _fit_file(tmp_path, "adding_doubling")
    out = tmp_path / "pb"
    with caplog.at_level(logging.WARNING, logger="naraehon_fit.outputs.export"):
        export([fit], str(out), fmt="pbrt", colour="spectral")
    assert not caplog.records
    lib = _library(out)
    p = lib["pigments"][0]
    assert p["transport"] == p["render_transport"] == "adding_doubling"
    text = (out / "materials.pbrt").read_text()
    assert "WARNING" not in text and text.count("model.transport: adding_doubling") == len(p["grains"])
    mu = math.cos(math.radians(p["measurement_geometry"]["incidence_deg"]))
    sa = np.asarray(p["grains"][0]["spectral"]["sigma_a_mm"])
    for g in p["grains"]:
        ss = np.asarray(g["spectral"]["sigma_s_prime_mm"])
        fitted = g["darkening"] * _solver_level(ss / (sa + ss), g["eta"], mu)
        rendered = _solver_level(g["spectral"]["render"]["albedo"], g["eta"], mu)
        np.testing.assert_allclose(rendered, fitted, rtol=1e-4)
        # the render medium keeps sigma_t'
        r = g["spectral"]["render"]
        np.testing.assert_allclose(np.asarray(r["sigma_a_mm"]) + np.asarray(r["sigma_s_mm"]), sa + ss, rtol=1e-12)
    assert any(g["darkening"] != pytest.approx(1.0) for g in p["grains"])


def test_remapped_dipole_export_renders_the_dipole_level_with_adding_doubling(tmp_path, caplog):
    """``remap``: a dipole fit's render albedo whose adding-doubling level is the fit's dipole level
    (darkened): R_AD(alpha_r) = (d_ref/d)^k R_d(alpha'), by the solver and the dipole's closed form (1e-4)."""
    fit = _fit_file(tmp_path, "dipole")
    out = tmp_path / "remap"
    with caplog.at_level(logging.WARNING, logger="naraehon_fit.outputs.export"):
        export([fit], str(out), fmt="mitsuba", colour="spectral", remap=True)
    assert not caplog.records
    p = _library(out)["pigments"][0]
    assert p["transport"] == "dipole" and p["render_transport"] == "adding_doubling"
    assert "Re-mapped for a path tracer" in (out / "materials.xml").read_text()
    mu = math.cos(math.radians(p["measurement_geometry"]["incidence_deg"]))
    sa = np.asarray(p["grains"][0]["spectral"]["sigma_a_mm"])
    for g in p["grains"]:
        ss = np.asarray(g["spectral"]["sigma_s_prime_mm"])
        fitted = g["darkening"] * np.asarray(total_from_albedo(ss / (sa + ss), g["eta"]))
        rendered = _solver_level(g["spectral"]["render"]["albedo"], g["eta"], mu)
        np.testing.assert_allclose(rendered, fitted, rtol=1e-4)


@pytest.mark.slow
def test_adding_doubling_export_renders_the_fitted_spectrum_in_mitsuba(tmp_path):
    """Issue 15 §3: an adding-doubling fit's exported medium (RGB), rendered by Mitsuba 3 ``volpath`` on a thick
    flat slab at the fit geometry under wide illumination, against the fitted spectrum's reflectance factor at
    the rendered channels (the library's ``target_linear_srgb``: the linear sRGB of the fitted spectral RF at that
    geometry): within 4 standard errors of the render + 2 %."""
    mi = pytest.importorskip("mitsuba")
    from benchmarks.mitsuba_slab import render_reflectance_factor, slab_scene_xml
    from naraehon_fit.outputs.renderers import material_id

    mi.set_variant("scalar_rgb")
    doc = truth_fit_doc("gunjo-artificial")
    doc["model"]["transport"] = "adding_doubling"
    for s in doc["spectra"]:
        s["geometry"] = {**s["geometry"], "spot_radius_mm": None}
    path = tmp_path / "fit.json"
    path.write_text(json.dumps(doc))
    out = tmp_path / "mi"
    export([str(path)], str(out), fmt="mitsuba", colour="rgb")
    p = _library(out)["pigments"][0]
    g = next(g for g in p["grains"] if g["grain_size_um"] == p["d_ref_um"])  # m = m_ref there
    theta = p["measurement_geometry"]["incidence_deg"]
    xml = slab_scene_xml(str(out / "materials.xml"), material_id(p["name"], g), incidence_deg=theta, spp=64, size=8)
    mean, se = render_reflectance_factor(xml, theta, seed=3)
    target = np.asarray(g["rgb"]["target_linear_srgb"])
    # channels with a medium to render: a channel whose target lies below the boundary's specular part alone is
    # out of the model's gamut (its albedo is clipped to 0) and renders the specular part only
    albedo = np.asarray(g["rgb"]["albedo"])
    checked = [c for c in range(3) if albedo[c] > 0.05]
    assert checked
    for c in checked:
        tol = 4.0 * se[c] + 0.02 * target[c]
        assert abs(mean[c] - target[c]) <= tol, (c, mean[c], target[c], tol)
