"""The export (issue 6): the JSON library, renderer files, OpenEXR tables, scenes, the CLI.

Fixtures hold the SYNTHETIC truth of naraehon_fit.synth (tests/_export_fixtures.py), so every exported number
is checked against an independent computation: the generator's formulas, colour-science's own pipeline,
closed forms written out here in NumPy, and physical limits.
"""

from __future__ import annotations

import ast
import json
import math
import os
import re
import struct
import zlib

import numpy as np
import pytest

import _export_fixtures as fx
import jax

from naraehon_fit import Geometry, synth
from naraehon_fit import reflectance_factor as _reflectance_factor
from naraehon_fit._errors import InputError
from naraehon_fit._export import export, export_main
from naraehon_fit._library import GrainRequest, build_library
from naraehon_fit._scene import Scene, load_scene
from naraehon_fit import library
from naraehon_fit.optics import dipole_total

GUNJO = "gunjo-artificial-synthetic"

_rf_jit = jax.jit(_reflectance_factor, static_argnames=("geometry",))


def reflectance_factor(geometry, sa, ss, eta, m, *, darkening=1.0):
    """The forward model, jit-compiled once per geometry (the tests call it many times)."""
    return _rf_jit(geometry, np.asarray(sa, float), np.asarray(ss, float), np.asarray(eta, float), float(m),
                   darkening=float(darkening))


@pytest.fixture(scope="module")
def fits(tmp_path_factory):
    d = tmp_path_factory.mktemp("fits")
    return [fx.write_truth_fit(d / "gunjo", posterior=True), fx.write_truth_fit(d / "rokusho", pigment="rokusho")]


@pytest.fixture(scope="module")
def lib(fits):
    # three grains of gunjo (two measured, one predicted size), the measured grains of rokusho
    grains = {GUNJO: (GrainRequest(14), GrainRequest(9), GrainRequest(grain_size_um=40.0)),
              "rokusho-natural-synthetic": None}
    return build_library(fits, grains=grains, colour="both")


def _gunjo(lib):
    return next(p for p in lib["pigments"] if p["name"] == GUNJO)


def test_library_coefficients_match_the_generator(lib):
    p = _gunjo(lib)
    wl = np.asarray(p["wavelength_nm"])
    t = synth.truth_dict("gunjo-artificial")
    d_ref = t["d_ref_um"]
    for g in p["grains"]:
        d = g["grain_size_um"]
        # the generator's own formulas (synth.TRUTH), the scattering law sigma_s'(d) = sigma_s'_ref (d_ref/d)^gamma
        np.testing.assert_allclose(g["spectral"]["sigma_a_mm"], synth.sigma_a_truth("gunjo-artificial", wl), rtol=1e-12)
        np.testing.assert_allclose(g["spectral"]["sigma_s_prime_mm"],
                                   synth.sigma_s_truth("gunjo-artificial", wl) * (d_ref / d) ** t["gamma"], rtol=1e-12)
        assert g["roughness_m"] == pytest.approx(t["m_ref"] * (d / d_ref) ** t["beta"], rel=1e-12)
        assert g["eta"] == pytest.approx(t["eta"])
        assert g["darkening"] == 1.0  # the scattering law has no darkening factor
    sizes = [g["grain_size_um"] for g in p["grains"]]
    assert sizes == [5.0, 50.0, 40.0]
    assert [g["measured"] for g in p["grains"]] == [True, True, False]


def test_render_medium_keeps_the_darkened_total(lib):
    # rokusho follows the 'power' law: the render albedo must reproduce (d_ref/d)^k R(alpha') exactly
    p = next(p for p in lib["pigments"] if p["name"].startswith("rokusho"))
    assert p["grain_law"] == "power"
    t = synth.truth_dict("rokusho")
    for g in p["grains"]:
        s = g["spectral"]
        dark = (t["d_ref_um"] / g["grain_size_um"]) ** t["k"]
        assert g["darkening"] == pytest.approx(dark, rel=1e-12)
        want = dark * np.asarray(dipole_total(np.asarray(s["sigma_a_mm"]), np.asarray(s["sigma_s_prime_mm"]), g["eta"]))
        r = s["render"]
        got = np.asarray(dipole_total(np.asarray(r["sigma_a_mm"]), np.asarray(r["sigma_s_mm"]), g["eta"]))
        np.testing.assert_allclose(got, want, rtol=1e-9)
        np.testing.assert_allclose(np.add(r["sigma_a_mm"], r["sigma_s_mm"]),
                                   np.add(s["sigma_a_mm"], s["sigma_s_prime_mm"]), rtol=1e-12)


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


def test_rgb_reduction_reproduces_the_spectral_rgb(lib):
    p = _gunjo(lib)
    wl = np.asarray(p["wavelength_nm"])
    for g in p["grains"]:
        rgb = g["rgb"]
        geom = Geometry(**rgb["reference_geometry"])
        assert geom.wide
        r = g["spectral"]["render"]
        rf_spec = np.asarray(reflectance_factor(geom, np.asarray(r["sigma_a_mm"]), np.asarray(r["sigma_s_mm"]),
                                                g["eta"], g["roughness_m"]))
        target, _ = _colour_pipeline(wl, rf_spec)
        np.testing.assert_allclose(rgb["target_linear_srgb"], target, rtol=2e-4, atol=2e-5)
        a = np.asarray(rgb["albedo"])
        rf_rgb = np.asarray(reflectance_factor(geom, 1.0 - a, a, rgb["eta"], g["roughness_m"]))
        # a channel whose target lies below the boundary's own reflection is clipped and flagged out_of_range
        ok = np.asarray(rgb["total_diffuse_reflectance"]) > 2e-9
        np.testing.assert_allclose(rf_rgb[ok], np.asarray(rgb["target_linear_srgb"])[ok], rtol=1e-9)
        if not ok.all():
            assert rgb["out_of_range"]
        # naive band averaging of the albedo with the same channel weights misses (the RF is non-linear in a')
        from naraehon_fit._colour import linear_srgb_weights

        w = np.maximum(linear_srgb_weights(wl), 0.0)
        a_band = (w @ np.asarray(r["albedo"])) / w.sum(axis=1)
        rf_band = np.asarray(reflectance_factor(geom, 1.0 - a_band, a_band, rgb["eta"], g["roughness_m"]))
        assert np.max(np.abs(rf_band[ok] / np.asarray(rgb["target_linear_srgb"])[ok] - 1.0)) > 0.05


def test_swatch_colours_match_colour_science(lib):
    for p in lib["pigments"]:
        wl = np.asarray(p["wavelength_nm"])
        for g in p["grains"]:
            sw = g["swatch"]
            geom = Geometry(**sw["geometry"])
            s = g["spectral"]
            rf = np.asarray(reflectance_factor(geom, np.asarray(s["sigma_a_mm"]), np.asarray(s["sigma_s_prime_mm"]),
                                               g["eta"], g["roughness_m"], darkening=g["darkening"]))
            np.testing.assert_allclose(sw["reflectance_factor"], rf, rtol=1e-10)
            lin, lab = _colour_pipeline(wl, rf)
            np.testing.assert_allclose(sw["linear_srgb"], lin, rtol=2e-4, atol=2e-5)
            np.testing.assert_allclose(sw["cielab_d65"], lab, atol=0.02)
            import colour

            enc = colour.cctf_encoding(np.clip(lin, 0, 1), "sRGB")
            np.testing.assert_allclose(sw["srgb"], enc, atol=1e-4)
            assert all(abs(a - round(255 * b)) <= 1 for a, b in zip(sw["srgb8"], enc))


def test_uncertainties_and_flags_are_carried(lib):
    p = _gunjo(lib)
    eta = p["parameters"]["eta"]
    assert eta["uncertainty_source"] == "posterior" and eta["posterior"]["p84"] == pytest.approx(1.74)
    sa = p["parameters"]["sigma_a"]
    assert sa["uncertainty_source"] == "least_squares_1sigma"
    assert sa["determined"][0] is False and sa["sigma"][0] is None
    assert "sigma_a (1/16 wavelengths)" in p["identifiability"]["undetermined"]
    assert p["parameters"]["k"]["fixed"] is True
    assert len(p["source_fit"]["sha256"]) == 64 and p["synthetic"] is True
    for key in ("wavelength", "coefficients", "roughness", "colour"):
        assert key in lib["conventions"]


def test_library_round_trip_and_schema(lib, tmp_path):
    path = library.write_library(lib, tmp_path / "lib.json")
    back = library.load(path)
    assert back.doc == json.loads(json.dumps(lib))
    assert back.grain(GUNJO, grain=9)["grain_size_um"] == 50.0
    # validated on write: a negative coefficient names its key
    bad = json.loads(json.dumps(lib))
    bad["pigments"][0]["grains"][0]["spectral"]["render"]["sigma_t_mm"][2] = -1.0
    with pytest.raises(InputError, match=r"pigments/0/grains/0/spectral/render/sigma_t_mm/2"):
        library.write_library(bad, tmp_path / "bad.json")
    assert not (tmp_path / "bad.json").exists()
    # validated on read: a missing key, a wrong version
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


# --- renderer files ----------------------------------------------------------------------------------------


def test_pbrt_file_encodes_the_render_medium(lib, tmp_path):
    from naraehon_fit._renderers import write_pbrt

    (path,) = write_pbrt(lib, str(tmp_path), "spectral")
    text = open(path).read()
    assert "Trowbridge" in text and "mm^-1" in text
    blocks = text.split('MakeNamedMaterial "')[1:]
    assert len(blocks) == sum(len(p["grains"]) for p in lib["pigments"])
    p = _gunjo(lib)
    g = p["grains"][0]
    blk = next(b for b in blocks if b.startswith("gunjo_artificial_synthetic_g14"))
    nums = [float(x) for x in re.search(r'"spectrum sigma_a" \[([^\]]*)\]', blk).group(1).split()]
    np.testing.assert_allclose(nums[0::2], p["wavelength_nm"])
    np.testing.assert_allclose(nums[1::2], g["spectral"]["render"]["sigma_a_mm"], rtol=1e-8)
    assert '"bool remaproughness" false' in blk and '"string type" "subsurface"' in blk
    assert float(re.search(r'"float roughness" \[ ([^ ]*) \]', blk).group(1)) == pytest.approx(g["roughness_m"], rel=1e-8)


def test_blender_inverts_the_cycles_albedo_map(lib, tmp_path):
    from naraehon_fit._renderers import cycles_base_color, cycles_single_scatter_albedo, write_blender

    (path,) = write_blender(lib, str(tmp_path))
    tree = ast.parse(open(path).read())
    node = next(n for n in tree.body if isinstance(n, ast.Assign) and n.targets[0].id == "PIGMENTS")
    pig = ast.literal_eval(node.value)
    g = _gunjo(lib)["grains"][1]
    e = pig["gunjo_artificial_synthetic_g09"]
    a = np.asarray(g["rgb"]["albedo"])
    # Cycles' map of the exported Base Color gives back the library's single-scattering albedo
    np.testing.assert_allclose(cycles_single_scatter_albedo(np.asarray(e["base_color"])), a, rtol=1e-6, atol=1e-7)
    assert not np.allclose(e["base_color"], a, rtol=0.05)  # not the albedo pasted in
    np.testing.assert_allclose(e["subsurface_radius_mm"], 1.0 / np.asarray(g["rgb"]["sigma_t_mm"]), rtol=1e-8)
    assert e["roughness"] == pytest.approx(math.sqrt(g["roughness_m"]), rel=1e-8)
    # the map's physical ends: no scattering -> black, and it increases
    x = np.linspace(0, 1, 201)
    y = cycles_single_scatter_albedo(x)
    live = y < 0.999999  # Cycles clamps the albedo at 0.999999 near A = 1
    assert y[0] == 0 and np.all(np.diff(y[live]) > 0) and y[-1] == pytest.approx(0.999999)
    yl = y[live][1:]
    np.testing.assert_allclose(cycles_single_scatter_albedo(cycles_base_color(yl)), yl, rtol=1e-9)


def test_mitsuba_file_is_well_formed(lib, tmp_path):
    import xml.etree.ElementTree as ET

    from naraehon_fit._renderers import write_mitsuba

    (path,) = write_mitsuba(lib, str(tmp_path), "spectral")
    root = ET.parse(path).getroot()
    g = _gunjo(lib)["grains"][0]
    med = root.find("medium[@id='gunjo_artificial_synthetic_g14_medium']")
    vals = [float(s.split(":")[1]) for s in med.find("spectrum[@name='albedo']").get("value").split(",")][1:-1]
    np.testing.assert_allclose(vals, g["spectral"]["render"]["albedo"], rtol=1e-8)
    st = [float(s.split(":")[1]) for s in med.find("spectrum[@name='sigma_t']").get("value").split(",")][1:-1]
    scale = float(med.find("float[@name='scale']").get("value"))
    np.testing.assert_allclose(np.asarray(st) * scale, g["spectral"]["render"]["sigma_t_mm"], rtol=1e-8)
    b = root.find("bsdf[@id='gunjo_artificial_synthetic_g14_boundary']")
    assert b.get("type") == "roughdielectric" and b.find("string[@name='distribution']").get("value") == "beckmann"
    pl = root.find("bsdf[@id='gunjo_artificial_synthetic_g14_plastic']")
    dr = [float(s.split(":")[1]) for s in pl.find("spectrum").get("value").split(",")][1:-1]
    np.testing.assert_allclose(dr, np.asarray(g["spectral"]["render"]["total_diffuse_reflectance"])
                               * g["hemispherical_transmittance"], rtol=1e-8)


# --- OpenEXR -----------------------------------------------------------------------------------------------


def test_rho_dt_lut_reads_back(tmp_path):
    from naraehon_fit._exr import read_exr, write_rho_dt_lut
    from naraehon_fit.optics import rho_dt

    eta = 1.73
    hdr, ch = read_exr(write_rho_dt_lut(str(tmp_path / "lut.exr"), eta, n_cos=9, n_m=5))
    y = ch["Y"]
    assert y.dtype == np.float32 and y.shape == (5, 9)
    cos_axis, m_axis = np.asarray(hdr["cos_theta"]), np.asarray(hdr["roughness_m"])
    assert float(hdr["eta_repr"]) == eta
    # the values it encodes, recomputed at the stored axes (float32 storage), and converged: a quadrature of
    # twice the order moves them by < 2e-3 (near grazing incidence, the hardest case)
    want = np.asarray(rho_dt(cos_axis[None, :], m_axis[:, None], eta))
    np.testing.assert_allclose(y, want, rtol=1e-6, atol=1e-7)
    fine = np.asarray(rho_dt(cos_axis[None, :], m_axis[:, None], eta, n_tau=96, n_phi=96))
    np.testing.assert_allclose(y, fine, atol=2e-3)
    # physical anchor: a nearly smooth boundary at normal incidence transmits 1 - ((eta-1)/(eta+1))^2
    assert y[0, -1] == pytest.approx(1 - ((eta - 1) / (eta + 1)) ** 2, abs=2e-3)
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
    return alpha / (4 * math.pi) * (zr * (1 + s_tr * dr) * np.exp(-s_tr * dr) / dr**3
                                    + zv * (1 + s_tr * dv) * np.exp(-s_tr * dv) / dv**3)


def test_profile_reads_back(lib, tmp_path):
    from naraehon_fit._exr import read_exr, write_profile

    rgb = _gunjo(lib)["grains"][1]["rgb"]
    hdr, ch = read_exr(write_profile(str(tmp_path / "p.exr"), rgb, n_r=33))
    r = np.asarray(hdr["r_mm"], dtype=np.float64)
    for c, name in enumerate("RGB"):
        got = ch["RGB"][0, :, c]  # OpenEXR groups R, G, B into one RGB array
        assert got.dtype == np.float32
        want = _dipole_numpy(r, rgb["sigma_a_mm"][c], rgb["sigma_s_mm"][c], rgb["eta"])
        np.testing.assert_allclose(got, want, rtol=2e-6)


def _read_png(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w, h = 8, b"", None, None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos:pos + 4])
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        assert zlib.crc32(tag + body) & 0xFFFFFFFF == struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])[0]
        if tag == b"IHDR":
            w, h = struct.unpack(">II", body[:8])
        elif tag == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    rows = [raw[i * (3 * w + 1):(i + 1) * (3 * w + 1)] for i in range(h)]
    assert all(r[0] == 0 for r in rows)
    return np.frombuffer(b"".join(r[1:] for r in rows), dtype=np.uint8).reshape(h, w, 3)


def test_swatch_previews_read_back(lib, tmp_path):
    import colour

    from naraehon_fit._exr import read_exr, write_swatches

    geom = Geometry(30.0, 10.0, 180.0, None)
    exr, png = write_swatches(str(tmp_path / "s.exr"), str(tmp_path / "s.png"), lib, geom, tile=4)
    hdr, ch = read_exr(exr)
    img = ch["RGB"]
    assert img.dtype == np.float32 and json.loads(hdr["geometry"])["incidence_deg"] == 30.0
    enc = _read_png(png)
    for i, p in enumerate(lib["pigments"]):
        wl = np.asarray(p["wavelength_nm"])
        for j, g in enumerate(p["grains"]):
            s = g["spectral"]
            # recomputed from the model's own coefficients (darkening as a factor, not folded)
            rf = np.asarray(reflectance_factor(geom, np.asarray(s["sigma_a_mm"]), np.asarray(s["sigma_s_prime_mm"]),
                                               g["eta"], g["roughness_m"], darkening=g["darkening"]))
            lin, _ = _colour_pipeline(wl, rf)
            tile = img[i * 4:(i + 1) * 4, j * 4:(j + 1) * 4]
            np.testing.assert_allclose(tile.reshape(-1, 3), np.broadcast_to(lin, (16, 3)), rtol=5e-4, atol=5e-5)
            want8 = np.round(255 * colour.cctf_encoding(np.clip(lin, 0, 1), "sRGB"))
            assert np.max(np.abs(enc[i * 4, j * 4].astype(float) - want8)) <= 1
            assert f"{i},{j}:{p['name']}" in hdr["swatch_tiles"][sum(len(q["grains"]) for q in lib["pigments"][:i]) + j]


# --- scenes and the command --------------------------------------------------------------------------------


def test_scene_driven_export_writes_only_what_is_asked(fits, tmp_path):
    scene = tmp_path / "scene.yaml"
    scene.write_text("renderer: mitsuba\ncolour: rgb\npigments:\n  - name: gunjo-artificial-synthetic\n"
                     "    grains: [14]\ntables: [profile]\n")
    out = tmp_path / "out"
    assert export_main(["--fit", *map(str, fits), "--scene", str(scene), "--out", str(out), "--quiet"]) == 0
    names = sorted(os.listdir(out))
    assert names == ["library.json", "materials.xml", "profile_gunjo_artificial_synthetic_g14.exr"]
    doc = library.load(out / "library.json").doc
    assert [p["name"] for p in doc["pigments"]] == [GUNJO]
    (g,) = doc["pigments"][0]["grains"]
    assert "rgb" in g and "spectral" not in g and g["grain"] == 14


def test_scene_errors_name_file_line_and_key(fits, tmp_path):
    scene = tmp_path / "bad.yaml"
    scene.write_text("renderer: mitsuba\ncolours: rgb\n")
    with pytest.raises(InputError, match=r"bad.yaml:2.*colours"):
        load_scene(scene)
    scene.write_text("pigments:\n  - name: nope\n")
    assert export_main(["--fit", str(fits[0]), "--scene", str(scene), "--out", str(tmp_path / "o")]) == 2
    assert export_main(["--fit", str(tmp_path / "missing.json"), "--out", str(tmp_path / "o.json")]) == 2
    assert export_main(["--fit", str(fits[0]), "--format", "povray", "--out", str(tmp_path / "o")]) == 2


def test_default_json_export(fits, tmp_path):
    out = tmp_path / "lib.json"
    assert export_main(["--fit", str(fits[1]), "--out", str(out), "--quiet"]) == 0
    doc = library.load(out).doc
    assert doc["colour_mode"] == "both"
    assert [g["grain"] for g in doc["pigments"][0]["grains"]] == [5, 14]  # the measured grains


def test_benchmark_smoke():
    import subprocess
    import sys

    here = os.path.dirname(os.path.abspath(__file__))
    r = subprocess.run([sys.executable, os.path.join(here, "..", "benchmarks", "bench_export.py"), "--smoke"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "smoke: scene-driven export wrote" in r.stdout
