"""The transport registry (issue 15): the dipole transport is the old Eq. (2) path bit for bit, and the
adding-doubling transport against the solver it wraps (a second method), energy and its domain.

Independent truths: the dipole's subsurface term rebuilt from its parts (rho_dt, dipole_total, dipole_disk,
torrance_sparrow: the formula reflectance.py evaluated before the registry existed, MODEL.md Eq. 2) must be
equal to the last bit; the adding-doubling transport's directional--hemispherical reflectance under a nearly
smooth boundary (m = 1e-3) must be the solver's total reflectance for a smooth boundary, first-surface reflection
included (``adding_doubling_reflectance(...).r_total``, iadpython's UR1)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from naraehon_fit.errors import InputError
from naraehon_fit.physics import Geometry, PigmentParameters, adding_doubling_reflectance, predict_spectrum
from naraehon_fit.physics.dipole import dipole_disk, dipole_total
from naraehon_fit.physics.microfacet import torrance_sparrow
from naraehon_fit.physics.reflectance import reflectance_components, reflectance_factor
from naraehon_fit.physics.rho_dt import rho_dt, rho_dt_hemispherical_average
from naraehon_fit.physics.transport import Transport, get_transport, transport_names

SA = jnp.asarray([0.05, 0.4, 2.0, 9.0, 30.0])  # mm^-1
SS = jnp.asarray([20.0, 15.0, 12.0, 10.0, 8.0])  # mm^-1
GEOMETRIES = [
    Geometry(45.0, 0.0),
    Geometry(30.0, 20.0, 150.0, spot_radius_mm=0.5),
    Geometry(10.0, kind="hemispherical"),
]


def _old_path(g: Geometry, sa, ss, eta, m, darkening=1.0):
    """Eq. (2) as reflectance.py computed it before the transports (from the physics functions themselves)."""
    cos_i = math.cos(math.radians(g.incidence_deg))
    diffuse = dipole_total(sa, ss, eta) if g.wide else dipole_disk(g.spot_radius_mm, sa, ss, eta)
    t_i = rho_dt(cos_i, m, eta, "unit")
    if g.kind == "bidirectional":
        wi, wo = g.directions()
        t_o = rho_dt(math.cos(math.radians(g.view_deg)), m, eta, "unit")
        return math.pi * torrance_sparrow(jnp.asarray(wi), jnp.asarray(wo), m, eta, "unit") + darkening * (
            t_i * t_o * diffuse
        )
    return (1.0 - t_i) + darkening * (t_i * rho_dt_hemispherical_average(m, eta, "unit") * diffuse)


def test_registry():
    assert set(transport_names()) == {"dipole", "adding_doubling"}
    assert isinstance(get_transport("dipole"), Transport)
    assert get_transport(get_transport("dipole")) is get_transport("dipole")
    with pytest.raises(InputError, match="valid values are") as e:
        get_transport("monte_carlo")
    assert e.value.key == "model.transport"
    assert get_transport("dipole").finite_spot and not get_transport("adding_doubling").finite_spot
    assert get_transport("adding_doubling").path_traced and not get_transport("dipole").path_traced


@pytest.mark.parametrize("g", GEOMETRIES)
def test_dipole_transport_is_the_old_path_bit_for_bit(g):
    old = np.asarray(_old_path(g, SA, SS, 1.6, 0.3, darkening=0.7))
    for transport in ("dipole", get_transport("dipole")):
        new = np.asarray(reflectance_factor(g, SA, SS, 1.6, 0.3, darkening=0.7, transport=transport))
        assert np.array_equal(new, old)
    assert np.array_equal(np.asarray(reflectance_factor(g, SA, SS, 1.6, 0.3, darkening=0.7)), old)
    jitted = jax.jit(lambda a, s: reflectance_factor(g, a, s, 1.6, 0.3, darkening=0.7))
    ref = jax.jit(lambda a, s: _old_path(g, a, s, 1.6, 0.3, darkening=0.7))
    assert np.array_equal(np.asarray(jitted(SA, SS)), np.asarray(ref(SA, SS)))


def test_predict_spectrum_passes_the_transport_through():
    params = PigmentParameters(
        sigma_a=SA,
        sigma_s_prime=SS,
        eta=jnp.asarray(1.6),
        m_ref=jnp.asarray(0.3),
        beta=jnp.asarray(0.0),
        k=jnp.asarray(1.0),
        gamma=jnp.asarray(0.0),
        d_ref_um=10.0,
    )
    g = Geometry(45.0, 0.0)
    dip = predict_spectrum(params, g, 10.0, "paper")
    assert np.array_equal(np.asarray(dip), np.asarray(_old_path(g, SA, SS, 1.6, 0.3)))
    ad = predict_spectrum(params, g, 10.0, "paper", transport="adding_doubling")
    spec, sub = reflectance_components(g, SA, SS, 1.6, 0.3, transport="adding_doubling")
    np.testing.assert_allclose(np.asarray(ad), np.asarray(spec + sub), rtol=1e-14, atol=0)
    assert not np.allclose(np.asarray(ad), np.asarray(dip), rtol=1e-2)


def test_adding_doubling_refuses_a_finite_spot():
    with pytest.raises(InputError, match="finite spot") as e:
        reflectance_factor(GEOMETRIES[1], SA, SS, 1.6, 0.3, transport="adding_doubling")
    assert e.value.key == "geometry.spot_radius_mm"
    assert "0.5 mm" in str(e.value)
    # an infinite spot radius is wide illumination
    wide = Geometry(45.0, 0.0, spot_radius_mm=math.inf)
    assert np.all(np.isfinite(np.asarray(reflectance_factor(wide, SA, SS, 1.6, 0.3, transport="adding_doubling"))))


@pytest.mark.parametrize("incidence", [0.0, 45.0])
def test_adding_doubling_hemispherical_is_the_solver_at_a_smooth_boundary(incidence):
    """Second method: the solver's total reflectance (smooth Fresnel boundary, first surface included) against
    the transport's specular + subsurface parts under a Beckmann boundary of m = 1e-3. Tolerance 1e-3: the rough
    boundary's hemispherical transmittance at m = 1e-3 (quadrature of Eq. 3) against the solver's own
    quadrature of the smooth one (they differ by 8e-4 relative), which the subsurface term carries."""
    a = jnp.asarray([0.0, 0.3, 0.7, 0.9, 0.99, 1.0])
    g = Geometry(incidence, kind="hemispherical")
    spec, sub = reflectance_components(g, 1.0 - a, a, 1.5, 1e-3, transport="adding_doubling")
    ref = adding_doubling_reflectance(a, jnp.inf, 0.0, 1.5, None, math.cos(math.radians(incidence))).r_total
    np.testing.assert_allclose(np.asarray(spec + sub), np.asarray(ref), rtol=0, atol=1e-3)
    # and at albedo 0 nothing enters that comes back: the first surface alone, to rounding
    assert abs(float(sub[0])) < 1e-12


def test_adding_doubling_energy_and_monotonicity():
    """Without absorption everything that enters comes back: R = 1, within 3e-2 at m = 0.3 (the light enters and
    leaves through the rough boundary's rho_dt, whose hemispherical average exceeds the smooth boundary's that
    the level divides by: 2.1 % here); the reflectance increases with the albedo and stays >= 0."""
    a = jnp.linspace(0.0, 1.0, 21)
    g = Geometry(30.0, kind="hemispherical")
    spec, sub = reflectance_components(g, 1.0 - a, a, 1.6, 0.3, transport="adding_doubling")
    total = np.asarray(spec + sub)
    assert np.all(np.diff(total) > 0)
    assert np.all((total >= 0) & (total <= 1.0 + 3e-2))
    assert abs(total[-1] - 1.0) < 3e-2


def test_adding_doubling_gradients_finite_at_the_edges():
    g = Geometry(45.0, 0.0)

    def f(sa, ss, eta):
        return jnp.sum(reflectance_factor(g, sa, ss, eta, 0.2, transport="adding_doubling"))

    grad = jax.jit(jax.vmap(jax.grad(f, argnums=(0, 1, 2))))
    cases = [(sa, ss, e) for sa, ss in ((0.0, 10.0), (1e-12, 10.0), (1e6, 1e-3), (3.0, 3.0)) for e in (1.0, 1.5, 3.0)]
    sa, ss, eta = (jnp.asarray(c) for c in zip(*cases, strict=True))
    grads = np.stack([np.asarray(x) for x in grad(sa, ss, eta)])
    assert np.all(np.isfinite(grads)), grads


def test_adding_doubling_float32():
    g = Geometry(45.0, 0.0)
    f = jax.jit(lambda sa, ss, eta, m: reflectance_factor(g, sa, ss, eta, m, transport="adding_doubling"))
    r64 = f(SA, SS, jnp.float64(1.6), jnp.float64(0.3))
    r32 = f(SA.astype(jnp.float32), SS.astype(jnp.float32), jnp.float32(1.6), jnp.float32(0.3))
    assert r32.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(r32), np.asarray(r64), rtol=2e-4)


def test_albedo_from_level_inverts_level():
    """The export's inversion (bisection for adding-doubling, closed form for the dipole) against the forward
    level at known albedos: within 1e-9."""
    a = jnp.asarray([0.05, 0.3, 0.8, 0.97, 0.999])
    for name in transport_names():
        t = get_transport(name)
        level = t.level(1.0 - a, a, 1.7, 0.8)
        np.testing.assert_allclose(np.asarray(t.albedo_from_level(level, 1.7, 0.8)), np.asarray(a), atol=1e-9)
        assert float(t.max_level(1.7, 0.8)) >= float(jnp.max(level))


@pytest.mark.slow
def test_adding_doubling_subsurface_against_the_direct_rough_solver():
    """Second method: the solver's own bidirectional output under the rough Torrance--Sparrow boundary
    (``adding_doubling_brf(..., include_surface=False)``: only the light that entered; the boundary's operators
    discretised on the solver's quadrature) against the transport's subsurface term (Eq. 2's form, rho_dt in and
    out, the level from the smooth-boundary solve). Measured: +0.5..+4.4 % over alpha' 0.3-0.999 at eta 1.73,
    45/0 deg, m = 0.05 and 0.2 (the transport assumes the light inside diffuse, and carries the rough boundary by
    its rho_dt); tolerance 5 %."""
    from naraehon_fit.optics import adding_doubling_brf

    a = jnp.asarray([0.3, 0.5, 0.7, 0.8, 0.9, 0.95, 0.98, 0.99, 0.995, 0.999])
    for m in (0.05, 0.2):
        direct = np.asarray(adding_doubling_brf(a, jnp.inf, 0.0, 1.73, m, 45.0, 0.0, include_surface=False))
        ours = np.asarray(get_transport("adding_doubling").subsurface(Geometry(45.0, 0.0), 1.0 - a, a, 1.73, m))
        rel = ours / direct - 1.0
        assert np.all(np.abs(rel) <= 0.05), (m, rel)
