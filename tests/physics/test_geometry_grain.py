"""Geometry validation and directions; Table 1 of the paper as data; the grain laws of section 4-3 (MODEL.md)."""

import dataclasses
import math
import re

import jax
import numpy as np
import pytest

import naraehon_fit as nf
from tests.conftest import SHARED

# ----------------------------------------------------------------------------------------------------- Geometry
BAD_GEOMETRIES = [
    ({"incidence_deg": 90.0}, "incidence_deg", r"\[0, 90\)"),
    ({"incidence_deg": -1.0}, "incidence_deg", r"\[0, 90\)"),
    ({"incidence_deg": float("nan")}, "incidence_deg", r"\[0, 90\)"),
    ({"incidence_deg": "30"}, "incidence_deg", "number"),
    ({"incidence_deg": True}, "incidence_deg", "number"),
    ({"view_deg": 95.0}, "view_deg", r"\[0, 90\)"),
    ({"view_deg": float("inf")}, "view_deg", r"\[0, 90\)"),
    ({"azimuth_deg": float("nan")}, "azimuth_deg", "finite"),
    ({"azimuth_deg": 400.0}, "azimuth_deg", r"\[-360, 360\]"),
    ({"spot_radius_mm": 0.0}, "spot_radius_mm", r"\(0, inf\]"),
    ({"spot_radius_mm": -1.0}, "spot_radius_mm", r"\(0, inf\]"),
    ({"spot_radius_mm": float("nan")}, "spot_radius_mm", r"\(0, inf\]"),
    ({"spot_radius_mm": "1mm"}, "spot_radius_mm", "number"),
    ({"kind": "integrating"}, "kind", "bidirectional"),
]


@pytest.mark.parametrize("kwargs,name,valid", BAD_GEOMETRIES, ids=[f"{b[1]}-{i}" for i, b in enumerate(BAD_GEOMETRIES)])
def test_geometry_rejects_bad_values_naming_field_and_range(kwargs, name, valid):
    with pytest.raises(ValueError, match=rf"Geometry\.{name}.*{valid}"):
        nf.Geometry(**kwargs)


def test_geometry_accepts_edges_and_is_frozen():
    g = nf.Geometry(0.0, 89.999, -360.0, math.inf, "hemispherical")
    assert g.wide and nf.Geometry().wide and not nf.Geometry(spot_radius_mm=1e-6).wide
    assert isinstance(nf.Geometry(incidence_deg=np.float32(10)).incidence_deg, float)
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.incidence_deg = 10.0


@pytest.mark.parametrize("ti,to,phi", [(0.0, 0.0, 180.0), (30.0, 30.0, 180.0), (20.0, 60.0, 90.0), (45.0, 10.0, 0.0)])
def test_geometry_directions(ti, to, phi):
    wi, wo = nf.Geometry(ti, to, phi).directions()
    np.testing.assert_allclose([np.linalg.norm(wi), np.linalg.norm(wo)], 1.0, rtol=1e-15)
    np.testing.assert_allclose([wi[2], wo[2]], [math.cos(math.radians(ti)), math.cos(math.radians(to))], atol=1e-15)
    # Spherical law of cosines for the angle between the two directions at relative azimuth phi.
    cos_between = math.cos(math.radians(ti)) * math.cos(math.radians(to)) + math.sin(math.radians(ti)) * math.sin(
        math.radians(to)
    ) * math.cos(math.radians(phi))
    assert float(np.dot(wi, wo)) == pytest.approx(cos_between, abs=1e-15)
    if phi == 180.0 and ti == to:  # mirror: wo is wi reflected about the normal
        np.testing.assert_allclose(wo, [-wi[0], -wi[1], wi[2]], atol=1e-15)


# ------------------------------------------------------------------------------------------------------ Table 1
def _table1_from_paper():
    """Table 1 as printed in the paper (shared/seed), parsed from its two rows: grain number, mean size in um."""
    text = next((SHARED / "seed").glob("*.txt")).read_text(encoding="utf-8")
    lines = text.splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("表1"))
    rows = [line for line in lines[k + 1 : k + 6] if line.strip()]
    numbers = [int(x) for x in re.findall(r"\d+", rows[0])]
    sizes = [float(x) for x in re.findall(r"\d+", rows[1].split(")")[-1])]
    return dict(zip(numbers, sizes))


def test_table1_matches_the_paper():
    paper = _table1_from_paper()
    assert len(paper) == 8
    assert dict(nf.grain_size_table()) == paper
    for grain, size in paper.items():
        assert nf.grain_size_um(grain) == size


def test_table1_is_read_only():
    with pytest.raises(TypeError):
        nf.grain_size_table()[7] = 1.0


@pytest.mark.parametrize("grain", [5, 6, 15, 0])
def test_grain_without_size_asks_for_grain_size_um(grain):
    with pytest.raises(ValueError, match=rf"#{grain}.*grain_size_um"):
        nf.grain_size_um(grain)
    assert nf.grain_size_um(grain, grain_size_um=120.0) == 120.0


def test_explicit_size_wins_and_is_validated():
    assert nf.grain_size_um(9, grain_size_um=42.0) == 42.0
    for bad in (0.0, -5.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="grain_size_um"):
            nf.grain_size_um(9, grain_size_um=bad)
    with pytest.raises(ValueError, match="grain_size_um"):
        nf.grain_size_um()


# ------------------------------------------------------------------------------------------------- grain laws
def test_darkening_factor_is_the_power_law():
    d = np.array([5.0, 15.0, 50.0, 100.0])
    for k in (0.0, 0.5, 1.0, 2.0):
        np.testing.assert_allclose(nf.darkening_factor(d, 30.0, k), (30.0 / d) ** k, rtol=1e-14)
    # k = 1 is the paper's R_d / sigma_p: the ratio between two grain sizes is the inverse ratio of the sizes.
    f = np.asarray(nf.darkening_factor(d, 30.0))
    np.testing.assert_allclose(f[:-1] / f[1:], d[1:] / d[:-1], rtol=1e-14)
    assert float(nf.darkening_factor(30.0, 30.0, 1.7)) == pytest.approx(1.0, abs=1e-15)


def test_darkening_factor_gradients():
    d, d_ref, k = 15.0, 30.0, 1.3
    g = jax.grad(nf.darkening_factor, argnums=(0, 1, 2))(d, d_ref, k)
    f = (d_ref / d) ** k
    np.testing.assert_allclose(g, [-k * f / d, k * f / d_ref, f * math.log(d_ref / d)], rtol=1e-13)


def test_roughness_from_grain_is_the_power_law():
    d = np.array([5.0, 15.0, 50.0, 100.0])
    for beta in (-0.5, 0.0, 0.3, 1.0):
        np.testing.assert_allclose(nf.roughness_from_grain(d, 0.2, 30.0, beta), 0.2 * (d / 30.0) ** beta, rtol=1e-14)
    g = jax.grad(nf.roughness_from_grain, argnums=(0, 1, 2, 3))(15.0, 0.2, 30.0, 0.4)
    m = 0.2 * 0.5**0.4
    np.testing.assert_allclose(g, [0.4 * m / 15.0, m / 0.2, -0.4 * m / 30.0, m * math.log(0.5)], rtol=1e-13)


@pytest.mark.parametrize(
    "call,name",
    [
        (lambda: nf.darkening_factor(0.0, 30.0), "d_um"),
        (lambda: nf.darkening_factor(10.0, -1.0), "d_ref_um"),
        (lambda: nf.darkening_factor(float("nan"), 30.0), "d_um"),
        (lambda: nf.roughness_from_grain(-1.0, 0.2, 30.0, 0.5), "d_um"),
        (lambda: nf.roughness_from_grain(10.0, 0.0, 30.0, 0.5), "m_ref"),
        (lambda: nf.roughness_from_grain(10.0, 0.2, 0.0, 0.5), "d_ref_um"),
    ],
)
def test_grain_laws_reject_bad_sizes(call, name):
    with pytest.raises(ValueError, match=rf"^{name}.*valid range"):
        call()
