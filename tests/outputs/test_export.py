"""The export (issue 6): the JSON library, renderer files, OpenEXR tables, scenes, the command.

The export runs on a REAL fit: ``real_export`` (tests/conftest.py, tests/_export_fixtures.py) fits SYNTHETIC
spectra with ``fit_pigment``, writes fit.json as ``fit-pigment`` does (with a short posterior), and runs
``fit-pigment export`` on it in every format and from a scene. Every exported number is checked against an
independent computation: fit.json's own numbers through the grain laws written out here, closed forms in
NumPy, colour-science's own pipeline, an independent scipy integration of rho_dt (benchmarks/
rho_dt_reference.py), Cycles' published albedo map, and the file formats read back (OpenEXR, PNG, XML, Python).
Two fit.json-shaped files holding synth's truth (no fit) check the scattering law against the generator's
formulas and the selection of pigments by a scene.
"""

from __future__ import annotations

import ast
import hashlib
import json
import math
import os
import pathlib
import re
import struct
import xml.etree.ElementTree as ET
import zlib

import jax
import numpy as np
import pytest

from naraehon_fit import Geometry, library, reflectance_factor as _reflectance_factor, synth
from naraehon_fit.cli.export import main as export_main
from naraehon_fit.errors import InputError
from naraehon_fit.outputs.export import export
from naraehon_fit.outputs.library import GrainRequest, build_library
from naraehon_fit.outputs.scene import load_scene
from tests.outputs import _export_fixtures as fx

GUNJO = "gunjo-artificial-synthetic"  # the truth-holding file's name
REAL = fx.REAL_PIGMENT

_rf_jit = jax.jit(_reflectance_factor, static_argnames=("geometry",))


def reflectance_factor(geometry, sa, ss, eta, m, *, darkening=1.0):
    """The forward model, jit-compiled once per geometry (the tests call it many times)."""
    return _rf_jit(
        geometry,
        np.asarray(sa, float),
        np.asarray(ss, float),
        np.asarray(eta, float),
        float(m),
        darkening=float(darkening),
    )


def _load(path):
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


@pytest.fixture(scope="module")
def real(real_export):
    """The real export with its documents read by json (not by the library's reader)."""
    return {
        **real_export,
        "fit_doc": _load(real_export["fit"]),
        "lib": _load(real_export["json"]),
        "scene_lib": _load(os.path.join(real_export["scene"], "library.json")),
    }


def _pig(doc, name=REAL):
    return next(p for p in doc["pigments"] if p["name"] == name)


def _value(q):
    return None if q is None else np.asarray(q, dtype=float)


# --- the library of a real fit -----------------------------------------------------------------------------


def test_the_input_is_a_real_fit(real):
    f = real["fit_doc"]
    # what fit-pigment writes: a converged least-squares fit with its solver record and a posterior section
    assert f["fit_json_version"] == 1 and f["converged"] and f["solver"]["steps"] > 0
    assert f["posterior"]["sampler"] == "emcee" and "quantities" in f["posterior"]
    assert f["provenance"]["synthetic"] is True
    assert all("SYNTHETIC" in s["label"] for s in f["spectra"])
    assert [s["grain"] for s in f["spectra"]] == list(fx.REAL_GRAINS)
    p = _pig(real["lib"])
    with open(real["fit"], "rb") as fh:
        assert p["source_fit"]["sha256"] == hashlib.sha256(fh.read()).hexdigest()
    assert p["synthetic"] is True  # from fit.json's provenance


def _grain_law_check(g, P, d_ref, law):
    """A library grain against fit.json's parameters through the grain laws of MODEL.md, written out."""
    d = g["grain_size_um"]
    np.testing.assert_allclose(g["spectral"]["sigma_a_mm"], P["sigma_a"]["value"], rtol=1e-12)
    mult = (d_ref / d) ** P["gamma"]["value"] if law == "scattering" else 1.0
    np.testing.assert_allclose(
        g["spectral"]["sigma_s_prime_mm"], np.asarray(P["sigma_s_prime"]["value"]) * mult, rtol=1e-12
    )
    assert g["roughness_m"] == pytest.approx(P["m_ref"]["value"] * (d / d_ref) ** P["beta"]["value"], rel=1e-12)
    dark = {"power": (d_ref / d) ** P["k"]["value"] if "k" in P else None, "paper": d_ref / d, "scattering": 1.0}
    assert g["darkening"] == pytest.approx(dark[law], rel=1e-12)
    assert g["eta"] == pytest.approx(P["eta"]["value"], rel=1e-15)


def test_library_coefficients_follow_the_fit(real):
    f = real["fit_doc"]
    P, d_ref = f["parameters"], f["model"]["d_ref_um"]
    assert f["model"]["grain_law"] == "power" and d_ref == 5.0
    p = _pig(real["lib"])
    assert [g["grain_size_um"] for g in p["grains"]] == [s["grain_size_um"] for s in f["spectra"]] == [50, 15, 5]
    assert all(g["measured"] for g in p["grains"])
    for g in p["grains"]:
        _grain_law_check(g, P, d_ref, "power")
    assert P["eta"]["fixed"] and P["eta"]["value"] == 1.73
    # a size the scene asks for that was not measured is predicted by the same law
    sp = _pig(real["scene_lib"])
    assert [(g["grain"], g["grain_size_um"], g["measured"]) for g in sp["grains"]] == [
        (14, 5.0, True),
        (9, 50.0, True),
        (None, 20.0, False),
    ]
    for g in sp["grains"]:
        d = g["grain_size_um"]
        assert g["roughness_m"] == pytest.approx(P["m_ref"]["value"] * (d / d_ref) ** P["beta"]["value"], rel=1e-12)
        assert g["darkening"] == pytest.approx((d_ref / d) ** P["k"]["value"], rel=1e-12)


def _dipole_total_numpy(alpha, eta):
    """Total diffuse reflectance of the Jensen dipole, alpha'/2 (exp(-u) + exp(-u (1 + 4A/3))), u = sqrt(3(1 -
    alpha')) (MODEL.md), with Jensen's polynomial F_dr (valid for eta < 1.98)."""
    alpha = np.asarray(alpha, float)
    fdr = -1.440 / eta**2 + 0.710 / eta + 0.668 + 0.0636 * eta
    A = (1 + fdr) / (1 - fdr)
    u = np.sqrt(3 * (1 - alpha))
    return alpha / 2 * (np.exp(-u) + np.exp(-u * (1 + 4 * A / 3)))


def test_render_medium_keeps_the_darkened_total(real):
    # the power law darkens the coarse grains (0.10 at 50 µm): the render albedo must give (d_ref/d)^k R(alpha')
    p = _pig(real["lib"])
    assert min(g["darkening"] for g in p["grains"]) < 0.2
    for g in p["grains"]:
        s, r = g["spectral"], g["spectral"]["render"]
        a_model = np.asarray(s["sigma_s_prime_mm"]) / np.add(s["sigma_a_mm"], s["sigma_s_prime_mm"])
        want = g["darkening"] * _dipole_total_numpy(a_model, g["eta"])
        np.testing.assert_allclose(_dipole_total_numpy(r["albedo"], g["eta"]), want, rtol=1e-9)
        np.testing.assert_allclose(r["total_diffuse_reflectance"], want, rtol=1e-9)
        np.testing.assert_allclose(
            np.add(r["sigma_a_mm"], r["sigma_s_mm"]), np.add(s["sigma_a_mm"], s["sigma_s_prime_mm"]), rtol=1e-12
        )
        np.testing.assert_allclose(r["sigma_t_mm"], np.add(s["sigma_a_mm"], s["sigma_s_prime_mm"]), rtol=1e-12)


def _colour_pipeline(wl, rf):
    """linear sRGB and Lab of a reflectance spectrum through colour-science's own API (independent of _colour)."""
    import colour

    sd = colour.SpectralDistribution(dict(zip(wl, rf)))
    sd = sd.copy().interpolate(colour.SpectralShape(wl[0], wl[-1], 1), interpolator=colour.LinearInterpolator)
    sd = sd.extrapolate(colour.SpectralShape(360, 830, 1))
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    xyz = colour.sd_to_XYZ(sd, cmfs, colour.SDS_ILLUMINANTS["D65"], method="Integration") / 100.0
    cs = colour.RGB_COLOURSPACES["sRGB"]
    lin = colour.XYZ_to_RGB(xyz, cs, apply_cctf_encoding=False)
    lab = colour.XYZ_to_Lab(xyz, colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"])
    return np.asarray(lin), np.asarray(lab)


@pytest.mark.filterwarnings("ignore:Aligning")
def test_rgb_reduction_reproduces_the_spectral_rgb(real):
    from naraehon_fit.outputs.colour import linear_srgb_weights

    p = _pig(real["lib"])
    wl = np.asarray(p["wavelength_nm"])
    for g in p["grains"]:
        rgb = g["rgb"]
        geom = Geometry(**rgb["reference_geometry"])
        assert geom.wide
        r = g["spectral"]["render"]
        rf_spec = np.asarray(reflectance_factor(geom, r["sigma_a_mm"], r["sigma_s_mm"], g["eta"], g["roughness_m"]))
        target, _ = _colour_pipeline(wl, rf_spec)
        np.testing.assert_allclose(rgb["target_linear_srgb"], target, rtol=2e-4, atol=2e-5)
        a = np.asarray(rgb["albedo"])
        rf_rgb = np.asarray(reflectance_factor(geom, 1.0 - a, a, rgb["eta"], g["roughness_m"]))
        # a channel whose target lies below the boundary's own reflection is clipped and flagged out_of_range
        ok = np.asarray(rgb["total_diffuse_reflectance"]) > 2e-9
        assert ok.sum() >= 2
        np.testing.assert_allclose(rf_rgb[ok], np.asarray(rgb["target_linear_srgb"])[ok], rtol=1e-9)
        if not ok.all():
            assert rgb["out_of_range"]
        # naive band averaging of the albedo with the same channel weights misses (the RF is non-linear in a')
        w = np.maximum(linear_srgb_weights(wl), 0.0)
        a_band = (w @ np.asarray(r["albedo"])) / w.sum(axis=1)
        rf_band = np.asarray(reflectance_factor(geom, 1.0 - a_band, a_band, rgb["eta"], g["roughness_m"]))
        assert np.max(np.abs(rf_band[ok] / np.asarray(rgb["target_linear_srgb"])[ok] - 1.0)) > 0.05


@pytest.mark.filterwarnings("ignore:Aligning")
def test_swatch_colours_match_colour_science(real):
    import colour

    p = _pig(real["lib"])
    wl = np.asarray(p["wavelength_nm"])
    for g in p["grains"]:
        sw = g["swatch"]
        geom = Geometry(**sw["geometry"])
        assert sw["geometry"] == real["fit_doc"]["spectra"][0]["geometry"]  # the measurement geometry
        s = g["spectral"]
        rf = np.asarray(
            reflectance_factor(
                geom, s["sigma_a_mm"], s["sigma_s_prime_mm"], g["eta"], g["roughness_m"], darkening=g["darkening"]
            )
        )
        np.testing.assert_allclose(sw["reflectance_factor"], rf, rtol=1e-10)
        lin, lab = _colour_pipeline(wl, rf)
        np.testing.assert_allclose(sw["linear_srgb"], lin, rtol=2e-4, atol=2e-5)
        np.testing.assert_allclose(sw["cielab_d65"], lab, atol=0.02)
        enc = colour.cctf_encoding(np.clip(lin, 0, 1), "sRGB")
        np.testing.assert_allclose(sw["srgb"], enc, atol=1e-4)
        assert all(abs(a - round(255 * b)) <= 1 for a, b in zip(sw["srgb8"], enc))
    # the measured grain at d_ref reproduces the fitted model spectrum of fit.json
    g14 = next(g for g in p["grains"] if g["grain"] == 14)
    s14 = next(s for s in real["fit_doc"]["spectra"] if s["grain"] == 14)
    np.testing.assert_allclose(g14["swatch"]["reflectance_factor"], s14["model"], rtol=1e-8)


def test_uncertainties_and_flags_are_carried(real):
    f = real["fit_doc"]
    post = f["posterior"]
    p = _pig(real["lib"])
    assert set(p["parameters"]) == set(f["parameters"])
    for name, q in p["parameters"].items():
        fq = f["parameters"][name]
        for key in ("value", "sigma"):
            a, b = q[key], fq[key]
            if isinstance(b, list):
                assert [x is None for x in a] == [x is None for x in b]
                np.testing.assert_allclose([x for x in a if x is not None], [x for x in b if x is not None], rtol=0)
            else:
                assert a == b
        assert q["determined"] == fq["determined"] and q["fixed"] == fq["fixed"]
        if name in post["quantities"] and not fq["fixed"]:
            assert q["uncertainty_source"] == "posterior"
            for pct in ("median", "p16", "p84", "p2.5", "p97.5"):
                np.testing.assert_array_equal(q["posterior"][pct], post["quantities"][name][pct])
            assert q["posterior"]["chain_converged"] is post["converged"] is False  # a 40-step chain
        else:
            assert q["uncertainty_source"] == "least_squares_1sigma" and "posterior" not in q
    assert p["parameters"]["eta"]["fixed"] and p["parameters"]["m_ref"]["fixed"]
    assert p["parameters"]["beta"]["uncertainty_source"] == "posterior"
    # the identifiability flags: every parameter with an undetermined entry is listed, and only those
    undet = {n for n, q in f["parameters"].items() if False in np.atleast_1d(q["determined"]).tolist()}
    assert {u.split(" ")[0] for u in p["identifiability"]["undetermined"]} == undet
    for key in ("wavelength", "coefficients", "roughness", "colour", "uncertainty"):
        assert key in real["lib"]["conventions"]


def test_library_schema_on_write_and_read(real, tmp_path):
    import jsonschema

    from naraehon_fit.outputs.library import SCHEMA_VERSION

    schema_file = os.path.join(os.path.dirname(library.__file__), "data", "library.schema.json")
    schema = _load(schema_file)
    assert schema["properties"]["schema_version"]["const"] == SCHEMA_VERSION
    # every library the export wrote is valid against the shipped schema (checked here with jsonschema itself)
    for d in (
        real["json"],
        *(os.path.join(real[k], "library.json") for k in ("pbrt", "mitsuba", "blender", "exr", "scene")),
    ):
        doc = _load(d)
        jsonschema.Draft202012Validator(schema).validate(doc)
        assert library.load(d).doc == doc
    lib = real["lib"]
    assert library.load(real["json"]).grain(REAL, grain=9)["grain_size_um"] == 50.0
    # validated on write: a negative coefficient names its key, and nothing is written
    bad = json.loads(json.dumps(lib))
    bad["pigments"][0]["grains"][0]["spectral"]["render"]["sigma_t_mm"][2] = -1.0
    with pytest.raises(InputError, match=r"pigments/0/grains/0/spectral/render/sigma_t_mm/2"):
        library.write_library(bad, tmp_path / "bad.json")
    assert not (tmp_path / "bad.json").exists()
    # validated on read: a missing key, a wrong version, an albedo above 1
    doc = json.loads(json.dumps(lib))
    del doc["pigments"][0]["grains"][0]["roughness_m"]
    (tmp_path / "missing.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="roughness_m"):
        library.load(tmp_path / "missing.json")
    doc = json.loads(json.dumps(lib))
    doc["schema_version"] = 99
    (tmp_path / "v99.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="schema_version"):
        library.load(tmp_path / "v99.json")
    doc = json.loads(json.dumps(lib))
    doc["pigments"][0]["grains"][1]["rgb"]["albedo"][0] = 1.5
    (tmp_path / "a.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"rgb/albedo/0"):
        library.load(tmp_path / "a.json")


# --- renderer files ----------------------------------------------------------------------------------------


def _numbers(s):
    return [float(x) for x in s.split()]


def test_pbrt_file_encodes_the_render_medium(real):
    from naraehon_fit.outputs.renderers import material_id

    path = os.path.join(real["pbrt"], "materials.pbrt")
    assert path in real["written"]["pbrt"]
    text = pathlib.Path(path).read_text(encoding="utf-8")
    assert "Trowbridge" in text and "NOT Beckmann" in text and "mm^-1" in text and "1 mm" in text
    p = _pig(_load(os.path.join(real["pbrt"], "library.json")))
    blocks = dict(re.findall(r'MakeNamedMaterial "([^"]+)"\n(.*?)(?=\n\n|\Z)', text, re.DOTALL))
    assert set(blocks) == {material_id(p["name"], g) for g in p["grains"]}
    for g in p["grains"]:
        blk = blocks[material_id(p["name"], g)]
        r = g["spectral"]["render"]
        assert '"string type" "subsurface"' in blk and '"bool remaproughness" false' in blk
        for key, want in (("sigma_a", r["sigma_a_mm"]), ("sigma_s", r["sigma_s_mm"])):
            nums = _numbers(re.search(rf'"spectrum {key}" \[([^\]]*)\]', blk).group(1))
            wl, v = nums[0::2], nums[1::2]
            # pbrt's piecewise-linear spectra are 0 outside their points: the ends are held to 360 and 830 nm
            assert wl[0] == 360 and wl[-1] == 830 and v[0] == v[1] and v[-1] == v[-2]
            np.testing.assert_allclose(wl[1:-1], p["wavelength_nm"])
            np.testing.assert_allclose(v[1:-1], want, rtol=1e-8)
        assert float(re.search(r'"float roughness" \[ ([^ ]*) \]', blk).group(1)) == pytest.approx(
            g["roughness_m"], rel=1e-8
        )
        assert float(re.search(r'"float eta" \[ ([^ ]*) \]', blk).group(1)) == pytest.approx(1.73, rel=1e-9)
        assert '"float scale" [ 1 ]' in blk and '"float g" [ 0 ]' in blk


def test_blender_inverts_the_cycles_albedo_map(real):
    from naraehon_fit.outputs.renderers import cycles_base_color, cycles_single_scatter_albedo, material_id

    path = os.path.join(real["blender"], "pigments_cycles.py")
    text = pathlib.Path(path).read_text(encoding="utf-8")
    tree = ast.parse(text)  # valid Python
    node = next(n for n in tree.body if isinstance(n, ast.Assign) and n.targets[0].id == "PIGMENTS")
    pig = ast.literal_eval(node.value)
    p = _pig(_load(os.path.join(real["blender"], "library.json")))
    assert set(pig) == {material_id(p["name"], g) for g in p["grains"]}
    assert "mm" in text and "GGX" in text
    for g in p["grains"]:
        e = pig[material_id(p["name"], g)]
        a = np.asarray(g["rgb"]["albedo"])
        # Cycles' own map (kernel/integrator/subsurface_random_walk.h, anisotropy 0, written out below) of the
        # exported Base Color gives back the library's single-scattering albedo
        np.testing.assert_allclose(_cycles_map(np.asarray(e["base_color"])), np.maximum(a, 0.0), rtol=1e-6, atol=1e-7)
        assert not np.allclose(e["base_color"], a, rtol=0.05)  # not the albedo pasted in
        np.testing.assert_allclose(e["subsurface_radius_mm"], 1.0 / np.asarray(g["rgb"]["sigma_t_mm"]), rtol=1e-8)
        assert e["roughness"] == pytest.approx(math.sqrt(g["roughness_m"]), rel=1e-8)
        assert e["ior"] == pytest.approx(g["rgb"]["eta"], rel=1e-9)
    # the map's physical ends: no scattering -> black, and it increases; the inverse inverts it
    x = np.linspace(0, 1, 201)
    y = cycles_single_scatter_albedo(x)
    np.testing.assert_allclose(y, _cycles_map(x), rtol=1e-12)
    live = y < 0.999999  # Cycles clamps the albedo at 0.999999 near A = 1
    assert y[0] == 0 and np.all(np.diff(y[live]) > 0) and y[-1] == pytest.approx(0.999999)
    yl = y[live][1:]
    np.testing.assert_allclose(cycles_single_scatter_albedo(cycles_base_color(yl)), yl, rtol=1e-9)


def _cycles_map(A):
    """Cycles' subsurface_random_walk_remap at anisotropy g = 0 (Chiang et al. 2016 fit): the polynomials in g
    reduce to their constant terms, B and E to c0 + c1 exp(0)."""
    a, b, c = 1.8260523782, 4.98511194385 + 0.127355959438, 1.09686102424
    d, e, f = 0.496310210422, 4.23190299701 + 0.00310603949088, 2.40602999408
    blend = A**0.25
    return np.clip((1 - blend) * a * np.arctan(b * A) ** c + blend * d * np.arctan(e * A) ** f, 0.0, 0.999999)


def _mi_values(el):
    pairs = [s.split(":") for s in el.get("value").split(",")]
    return np.asarray([float(a) for a, _ in pairs]), np.asarray([float(b) for _, b in pairs])


def test_mitsuba_file_is_well_formed(real):
    from naraehon_fit.outputs.renderers import material_id

    for key, mode in (("mitsuba", "spectral"), ("scene", "rgb")):
        path = os.path.join(real[key], "materials.xml")
        text = pathlib.Path(path).read_text(encoding="utf-8")
        assert "mm^-1" in text and "Smith" in text
        root = ET.parse(path).getroot()
        p = _pig(_load(os.path.join(real[key], "library.json")))
        ids = {b.get("id") for b in root}
        assert ids == {material_id(p["name"], g) + s for g in p["grains"] for s in ("_medium", "_boundary", "_plastic")}
        for g in p["grains"]:
            mid = material_id(p["name"], g)
            med = root.find(f"medium[@id='{mid}_medium']")
            scale = float(med.find("float[@name='scale']").get("value"))
            pl = root.find(f"bsdf[@id='{mid}_plastic']")
            if mode == "spectral":
                r = g["spectral"]["render"]
                wl, alb = _mi_values(med.find("spectrum[@name='albedo']"))
                assert wl[0] == 360 and wl[-1] == 830
                np.testing.assert_allclose(wl[1:-1], p["wavelength_nm"])
                np.testing.assert_allclose(alb[1:-1], r["albedo"], rtol=1e-8)
                _, st = _mi_values(med.find("spectrum[@name='sigma_t']"))
                np.testing.assert_allclose(st[1:-1] * scale, r["sigma_t_mm"], rtol=1e-8)
                dr = _mi_values(pl.find("spectrum"))[1][1:-1]
                total, eta = r["total_diffuse_reflectance"], g["eta"]
            else:
                r = g["rgb"]
                np.testing.assert_allclose(
                    _numbers(med.find("rgb[@name='albedo']").get("value").replace(",", " ")), r["albedo"], rtol=1e-8
                )
                st = _numbers(med.find("rgb[@name='sigma_t']").get("value").replace(",", " "))
                np.testing.assert_allclose(np.asarray(st) * scale, r["sigma_t_mm"], rtol=1e-8)
                dr = np.asarray(_numbers(pl.find("rgb").get("value").replace(",", " ")))
                total, eta = r["total_diffuse_reflectance"], r["eta"]
            np.testing.assert_allclose(dr, np.asarray(total) * g["hemispherical_transmittance"], rtol=1e-8)
            b = root.find(f"bsdf[@id='{mid}_boundary']")
            assert b.get("type") == "roughdielectric"
            assert b.find("string[@name='distribution']").get("value") == "beckmann"
            assert float(b.find("float[@name='alpha']").get("value")) == pytest.approx(g["roughness_m"], rel=1e-8)
            assert float(b.find("float[@name='int_ior']").get("value")) == pytest.approx(eta, rel=1e-8)
            assert pl.find("boolean[@name='nonlinear']").get("value") == "false"


# --- OpenEXR -----------------------------------------------------------------------------------------------


def test_rho_dt_lut_reads_back(real):
    from benchmarks.rho_dt_reference import rho_dt_reference
    from naraehon_fit.outputs.exr import read_exr

    # one table: the fit has one eta
    (path,) = [w for w in real["written"]["exr"] if os.path.basename(w).startswith("rho_dt_")]
    assert os.path.basename(path) == "rho_dt_eta1.7300.exr"
    hdr, ch = read_exr(path)
    y = ch["Y"]
    cos_axis, m_axis = np.asarray(hdr["cos_theta"], float), np.asarray(hdr["roughness_m"], float)
    assert y.dtype == np.float32 and y.shape == (m_axis.size, cos_axis.size) and y.shape == (16, 32)
    assert float(hdr["eta_repr"]) == 1.73 and hdr["beckmann_normalization"] == "unit"
    assert "dimensionless" in hdr["naraehon_description"]
    assert np.all(np.diff(cos_axis) > 0) and np.all(np.diff(m_axis) > 0)
    # the values it encodes, against an independent scipy integration of Eq. (3) at a spread of pixels, grazing
    # included: float32 storage (half an ulp <= 6e-8) plus the library's quadrature error (~1e-7 at grazing)
    rows, cols = np.arange(0, 16, 3), np.array([0, 1, 4, 10, 20, 31])
    theta = np.degrees(np.arccos(cos_axis[cols]))
    want = rho_dt_reference(theta[None, :], m_axis[rows, None], 1.73)
    np.testing.assert_allclose(y[np.ix_(rows, cols)], want, rtol=0, atol=1e-6)
    # physical anchors: a nearly smooth boundary at normal incidence transmits 1 - ((eta-1)/(eta+1))^2 and
    # almost nothing at grazing incidence (Fresnel); energy bounds
    assert y[0, -1] == pytest.approx(1 - ((1.73 - 1) / (1.73 + 1)) ** 2, abs=2e-3)
    assert y[0, 0] < 0.1 and np.all(np.diff(y[0]) > 0)
    assert np.all((y >= 0) & (y <= 1))


def _dipole_numpy(r, sa, ss, eta):
    """Eq. (4) written out again (Jensen et al. 2001, MODEL.md)."""
    st = sa + ss
    alpha = ss / st
    s_tr = math.sqrt(3 * sa * st)
    fdr = -1.440 / eta**2 + 0.710 / eta + 0.668 + 0.0636 * eta
    A = (1 + fdr) / (1 - fdr)
    zr = 1 / st
    zv = zr + 4 * A / (3 * st)
    dr, dv = np.sqrt(r**2 + zr**2), np.sqrt(r**2 + zv**2)
    return (
        alpha
        / (4 * math.pi)
        * (zr * (1 + s_tr * dr) * np.exp(-s_tr * dr) / dr**3 + zv * (1 + s_tr * dv) * np.exp(-s_tr * dv) / dv**3)
    )


def test_profile_reads_back(real):
    from naraehon_fit.outputs.exr import read_exr
    from naraehon_fit.outputs.renderers import material_id

    for key in ("exr", "scene"):
        p = _pig(_load(os.path.join(real[key], "library.json")))
        for g in p["grains"]:
            rgb = g["rgb"]
            hdr, ch = read_exr(os.path.join(real[key], f"profile_{material_id(p['name'], g)}.exr"))
            r = np.asarray(hdr["r_mm"], dtype=np.float64)
            assert "mm^-2" in hdr["naraehon_description"]
            assert r[0] == 0 and np.all(np.diff(r) > 0)
            for c in range(3):
                got = ch["RGB"][0, :, c]  # OpenEXR groups R, G, B into one RGB array
                assert got.dtype == np.float32
                want = _dipole_numpy(r, rgb["sigma_a_mm"][c], rgb["sigma_s_mm"][c], rgb["eta"])
                np.testing.assert_allclose(got, want, rtol=2e-6)
                # the profile integrates to the channel's total diffuse reflectance (2 pi int R_d r dr): the
                # default radius range (5 transport lengths) holds all but a small tail
                tot = np.trapezoid(want * 2 * np.pi * r, r)
                assert tot == pytest.approx(rgb["total_diffuse_reflectance"][c], rel=0.05)


def _read_png(path):
    data = pathlib.Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w, h = 8, b"", None, None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        tag, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + n]
        assert zlib.crc32(tag + body) & 0xFFFFFFFF == struct.unpack(">I", data[pos + 8 + n : pos + 12 + n])[0]
        if tag == b"IHDR":
            w, h = struct.unpack(">II", body[:8])
        elif tag == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    rows = [raw[i * (3 * w + 1) : (i + 1) * (3 * w + 1)] for i in range(h)]
    assert all(r[0] == 0 for r in rows)
    return np.frombuffer(b"".join(r[1:] for r in rows), dtype=np.uint8).reshape(h, w, 3)


@pytest.mark.filterwarnings("ignore:Aligning")
def test_swatch_previews_read_back(real):
    import colour

    from naraehon_fit.outputs.exr import read_exr

    # the exr export (the fit's measurement geometry) and the scene's (its own light and view)
    for key, geom in (
        ("exr", Geometry(**real["fit_doc"]["spectra"][0]["geometry"])),
        ("scene", Geometry(30.0, 10.0, 180.0, None)),
    ):
        lib = _load(os.path.join(real[key], "library.json"))
        hdr, ch = read_exr(os.path.join(real[key], "swatches.exr"))
        img = ch["RGB"]
        tile = int(hdr["tile_px"])
        assert img.dtype == np.float32 and Geometry(**json.loads(hdr["geometry"])) == geom
        enc = _read_png(os.path.join(real[key], "swatches.png"))
        assert enc.shape == img.shape
        n = 0
        for i, p in enumerate(lib["pigments"]):
            wl = np.asarray(p["wavelength_nm"])
            for j, g in enumerate(p["grains"]):
                if "spectral" in g:  # recomputed from the model's coefficients (darkening as a factor, not folded)
                    s = g["spectral"]
                    rf = np.asarray(
                        reflectance_factor(
                            geom,
                            s["sigma_a_mm"],
                            s["sigma_s_prime_mm"],
                            g["eta"],
                            g["roughness_m"],
                            darkening=g["darkening"],
                        )
                    )
                    lin, _ = _colour_pipeline(wl, rf)
                else:  # an RGB-only library: the RGB set under the model
                    a = np.asarray(g["rgb"]["albedo"])
                    lin = np.asarray(reflectance_factor(geom, 1 - a, a, g["rgb"]["eta"], g["roughness_m"]))
                t = img[i * tile : (i + 1) * tile, j * tile : (j + 1) * tile]
                np.testing.assert_allclose(
                    t.reshape(-1, 3), np.broadcast_to(lin, (tile * tile, 3)), rtol=5e-4, atol=5e-5
                )
                want8 = np.round(255 * colour.cctf_encoding(np.clip(lin, 0, 1), "sRGB"))
                assert np.max(np.abs(enc[i * tile, j * tile].astype(float) - want8)) <= 1
                assert hdr["swatch_tiles"][n].startswith(f"{i},{j}:{p['name']}")
                n += 1


# --- scenes and the command --------------------------------------------------------------------------------


def test_scene_driven_export_writes_only_what_is_asked(real):
    names = sorted(os.listdir(real["scene"]))
    assert names == sorted(
        [
            "library.json",
            "materials.xml",
            "profile_gunjo_artificial_g14.exr",
            "profile_gunjo_artificial_g09.exr",
            "profile_gunjo_artificial_20um.exr",
            "swatches.exr",
            "swatches.png",
        ]
    )
    assert sorted(map(os.path.basename, real["written"]["scene"])) == names
    doc = real["scene_lib"]
    assert doc["colour_mode"] == "rgb"
    assert all("rgb" in g and "spectral" not in g for g in doc["pigments"][0]["grains"])
    # while the default export of the same fit computes both colour modes for the measured grains only
    assert real["lib"]["colour_mode"] == "both"
    assert [g["grain"] for g in real["lib"]["pigments"][0]["grains"]] == list(fx.REAL_GRAINS)
    assert sorted(os.listdir(real["exr"])) == sorted(
        ["library.json", "rho_dt_eta1.7300.exr", "swatches.exr", "swatches.png"]
        + [f"profile_gunjo_artificial_g{g:02d}.exr" for g in fx.REAL_GRAINS]
    )


@pytest.fixture(scope="module")
def truth_fits(tmp_path_factory):
    d = tmp_path_factory.mktemp("truth_fits")
    return [fx.write_truth_fit(d / "gunjo"), fx.write_truth_fit(d / "rokusho", pigment="rokusho")]


def test_scattering_law_coefficients_match_the_generator(truth_fits):
    # the truth-holding file: the generator's own formulas (synth.TRUTH), sigma_s'(d) = sigma_s'_ref (d_ref/d)^gamma
    lib = build_library(
        truth_fits[:1],
        grains={GUNJO: (GrainRequest(14), GrainRequest(9), GrainRequest(grain_size_um=40.0))},
        colour="spectral",
    )
    p = _pig(lib, GUNJO)
    wl = np.asarray(p["wavelength_nm"])
    t = synth.truth_dict("gunjo-artificial")
    doc = _load(truth_fits[0])
    for g in p["grains"]:
        d = g["grain_size_um"]
        np.testing.assert_allclose(g["spectral"]["sigma_a_mm"], synth.sigma_a_truth("gunjo-artificial", wl), rtol=1e-12)
        np.testing.assert_allclose(
            g["spectral"]["sigma_s_prime_mm"],
            synth.sigma_s_truth("gunjo-artificial", wl) * (t["d_ref_um"] / d) ** t["gamma"],
            rtol=1e-12,
        )
        assert g["roughness_m"] == pytest.approx(t["m_ref"] * (d / t["d_ref_um"]) ** t["beta"], rel=1e-12)
        _grain_law_check(g, doc["parameters"], t["d_ref_um"], "scattering")
        assert g["darkening"] == 1.0 and "rgb" not in g
        # no darkening: the render medium is the model's
        np.testing.assert_allclose(g["spectral"]["render"]["sigma_s_mm"], g["spectral"]["sigma_s_prime_mm"], rtol=1e-9)
    assert [g["grain_size_um"] for g in p["grains"]] == [5.0, 50.0, 40.0]
    assert [g["measured"] for g in p["grains"]] == [True, True, False]


def test_scene_selects_pigments_and_grains(truth_fits, tmp_path):
    scene = tmp_path / "scene.yaml"
    scene.write_text(f"renderer: pbrt\ncolour: rgb\npigments:\n  - name: {GUNJO}\n    grains: [14]\n")
    out = tmp_path / "out"
    assert export_main(["--fit", *map(str, truth_fits), "--scene", str(scene), "--out", str(out), "--quiet"]) == 0
    assert sorted(os.listdir(out)) == ["library.json", "materials.pbrt"]
    doc = library.load(out / "library.json").doc
    assert [p["name"] for p in doc["pigments"]] == [GUNJO]
    (g,) = doc["pigments"][0]["grains"]
    assert "rgb" in g and "spectral" not in g and g["grain"] == 14
    assert '"rgb sigma_a"' in (out / "materials.pbrt").read_text()


def test_scene_errors_name_file_line_and_key(truth_fits, tmp_path):
    scene = tmp_path / "bad.yaml"
    scene.write_text("renderer: mitsuba\ncolours: rgb\n")
    with pytest.raises(InputError, match=r"bad.yaml:2.*colours"):
        load_scene(scene)
    scene.write_text("pigments:\n  - name: nope\n")
    assert export_main(["--fit", str(truth_fits[0]), "--scene", str(scene), "--out", str(tmp_path / "o")]) == 2
    assert export_main(["--fit", str(tmp_path / "missing.json"), "--out", str(tmp_path / "o.json")]) == 2
    assert export_main(["--fit", str(truth_fits[0]), "--format", "povray", "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists() and not (tmp_path / "o.json").exists()


def test_command_progress_and_quiet(real, tmp_path, capsys, monkeypatch):
    # rich draws its progress bar on stderr (forced to a terminal here); the file list goes to stdout
    monkeypatch.setenv("FORCE_COLOR", "1")
    out = tmp_path / "pbrt"
    assert export_main(["--fit", real["fit"], "--format", "pbrt", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "export:" in cap.err and "3/3" in cap.err
    assert cap.out.split() == [str(out / "library.json"), str(out / "materials.pbrt")]
    assert export_main(["--fit", real["fit"], "--format", "pbrt", "--out", str(out), "--quiet"]) == 0
    cap = capsys.readouterr()
    assert cap.err == "" and cap.out == ""
    # the callback's contract: one call per step, the total exact once the library is built
    calls = []
    export([real["fit"]], str(tmp_path / "e"), fmt="exr", progress=lambda m, d, t: calls.append((m, d, t)))
    assert calls[-1] == ("done", 7, 7)  # 1 pigment + library + rho_dt + 3 profiles + swatches
    assert [d for _, d, _ in calls] == list(range(8))


def test_benchmark_smoke(capsys):
    from benchmarks import bench_export

    assert bench_export.main(["--smoke"]) == 0
    assert "smoke: scene-driven export wrote" in capsys.readouterr().out
