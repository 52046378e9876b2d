"""Stability at every edge of the domain (issue 2, section 5): no NaN/Inf in values nor in gradients with respect
to every continuous input, float32 and float64; and out-of-domain concrete input raises a ValueError that names
the parameter and its valid range.

Domain: theta in [0, 90] deg (exactly), m in [1e-4, 10], eta in [1, 4] (exactly 1 included), sigma_a in [0, 1e6]
mm^-1 (exactly 0 included), sigma_s' in [1e-9, 1e6] mm^-1, r in [0, 1e6] mm, spot radius in [1e-6 mm, inf]."""

import functools
import itertools
import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings, strategies as st

import naraehon_fit as nf
from naraehon_fit import optics

DTYPES = [np.float64, np.float32]
BATCH = 16
# No shrinking (slow for batched examples): the failure message names the offending point itself.
SETTINGS = settings(
    max_examples=8,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
    phases=[Phase.explicit, Phase.generate],
)


# ----------------------------------------------------------------------------------------- domain description
def log_uniform(lo, hi):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda x: 10.0**x)


def with_edges(strategy, *edges):
    return st.one_of(st.sampled_from(edges), strategy)


COS = with_edges(st.floats(0.0, 1.0), 0.0, 1.0, 1e-12, 1 - 1e-12)
COS_SIGNED = with_edges(st.floats(-1.0, 1.0), -1.0, 0.0, 1.0)
ROUGH = with_edges(log_uniform(1e-4, 10.0), 1e-4, 10.0)
ETA = with_edges(st.floats(1.0, 4.0), 1.0, 4.0, 1.0 + 1e-7, 1.986050961701865672)
SIGMA_A = with_edges(log_uniform(1e-12, 1e6), 0.0, 1e6)
SIGMA_S = with_edges(log_uniform(1e-9, 1e6), 1e-9, 1e6)
R = with_edges(log_uniform(1e-9, 1e6), 0.0, 1e6)
RADIUS = with_edges(log_uniform(1e-6, 1e6), 1e-6, math.inf)
TOTAL = with_edges(st.floats(0.0, 1.0, exclude_max=True), 0.0, 1e-300, 1 - 1e-12)
ALBEDO = with_edges(st.floats(0.0, 1.0), 0.0, 1.0)
THETA = with_edges(st.floats(0.0, 90.0), 0.0, 90.0)
PHI = st.floats(0.0, 360.0)

EDGES = {
    "cos": [0.0, 1e-12, 0.5, 1 - 1e-12, 1.0],
    "cos_signed": [-1.0, -0.5, 0.0, 0.5, 1.0],
    "m": [1e-4, 1e-2, 1.0, 10.0],
    "eta": [1.0, 1.0 + 1e-7, 1.5, 4.0],
    "sigma_a": [0.0, 1e-12, 1.0, 1e6],
    "sigma_s": [1e-9, 1.0, 1e6],
    "r": [0.0, 1e-6, 1.0, 1e6],
    "radius": [1e-6, 1.0, 1e6, math.inf],
    "total": [0.0, 1e-300, 0.5, 0.95, 1 - 1e-12],
    "albedo": [0.0, 1e-6, 0.5, 1 - 1e-12, 1.0],
    "theta": [0.0, 45.0, 89.99, 90.0],
}


def direction(theta_deg, phi_deg):
    """Unit vector at polar angle theta (exactly horizontal at 90) and azimuth phi."""
    t, p = math.radians(theta_deg), math.radians(phi_deg)
    z = 0.0 if theta_deg == 90.0 else math.cos(t)
    s = 1.0 if theta_deg == 90.0 else math.sin(t)
    return [s * math.cos(p), s * math.sin(p), z]


# --------------------------------------------------------------------------------------------------- checker
def _paper_quiet(fn):
    @functools.wraps(fn)
    def wrapped(*args):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            return fn(*args)

    return wrapped


FUNCTIONS = {
    "fresnel_dielectric": (optics.fresnel_dielectric, ("cos_signed", "eta")),
    "beckmann_unit": (lambda c, m: optics.beckmann(c, m, "unit"), ("cos_signed", "m")),
    "beckmann_paper": (_paper_quiet(lambda c, m: optics.beckmann(c, m, "paper")), ("cos_signed", "m")),
    "rho_dt": (optics.rho_dt, ("cos", "m", "eta")),
    "dipole_profile": (optics.dipole_profile, ("r", "sigma_a", "sigma_s", "eta")),
    "dipole_disk": (optics.dipole_disk, ("radius", "sigma_a", "sigma_s", "eta")),
    "dipole_total": (optics.dipole_total, ("sigma_a", "sigma_s", "eta")),
    "albedo_from_total": (optics.albedo_from_total, ("total", "eta")),
    "total_from_albedo": (optics.total_from_albedo, ("albedo", "eta")),
}
STRATEGIES = {
    "cos": COS,
    "cos_signed": COS_SIGNED,
    "m": ROUGH,
    "eta": ETA,
    "sigma_a": SIGMA_A,
    "sigma_s": SIGMA_S,
    "r": R,
    "radius": RADIUS,
    "total": TOTAL,
    "albedo": ALBEDO,
}


@functools.cache
def _value_and_grads(name):
    fn, params = FUNCTIONS[name]
    return jax.jit(jax.vmap(jax.value_and_grad(fn, argnums=tuple(range(len(params))))))


def in_batches(fn, *columns):
    """fn over the rows in chunks of BATCH (the last padded by repetition): one compilation per function and
    dtype serves the edge grid and the hypothesis examples alike. Returns fn's output pytree, concatenated."""
    n = len(columns[0])
    pad = (-n) % BATCH
    cols = [np.concatenate([c, np.repeat(c[-1:], pad, axis=0)]) for c in columns]
    outs = [fn(*(c[k : k + BATCH] for c in cols)) for k in range(0, n + pad, BATCH)]
    return jax.tree.map(lambda *xs: np.concatenate([np.asarray(x) for x in xs])[:n], *outs)


def assert_finite(name, dtype, columns):
    args = [np.asarray(c, dtype) for c in columns]
    value, grads = in_batches(_value_and_grads(name), *args)
    assert value.dtype == dtype, (name, value.dtype)
    arrays = {"value": value, **{f"d/d{p}": g for p, g in zip(FUNCTIONS[name][1], grads)}}
    for what, a in arrays.items():
        a = np.asarray(a, np.float64)
        bad = ~np.isfinite(a)
        if bad.any():
            k = int(np.flatnonzero(bad.reshape(len(args[0]), -1).any(axis=-1))[0])
            raise AssertionError(
                f"{name} ({np.dtype(dtype).name}): {what} = {a.reshape(len(args[0]), -1)[k]} at "
                f"{dict(zip(FUNCTIONS[name][1], (float(c[k]) for c in args)))}"
            )


# ------------------------------------------------------------------------------------------ explicit edge grid
@pytest.mark.parametrize("dtype", DTYPES, ids=["f64", "f32"])
@pytest.mark.parametrize("name", list(FUNCTIONS))
def test_edge_grid_is_finite(name, dtype):
    params = FUNCTIONS[name][1]
    rows = list(itertools.product(*(EDGES[p] for p in params)))
    assert_finite(name, dtype, list(zip(*rows)))


# --------------------------------------------------------------------------------------- property-based tests
@pytest.mark.parametrize("dtype", DTYPES, ids=["f64", "f32"])
@pytest.mark.parametrize("name", list(FUNCTIONS))
def test_random_points_are_finite(name, dtype):
    params = FUNCTIONS[name][1]
    row = st.tuples(*(STRATEGIES[p] for p in params))

    @SETTINGS
    @given(st.lists(row, min_size=BATCH, max_size=BATCH))
    def check(rows):
        assert_finite(name, dtype, list(zip(*rows)))

    check()


# ---------------------------------------------------------------------------- vector inputs: G and f_r (Eqs. 5-6)
@functools.cache
def _ts_value_and_grads():
    return jax.jit(jax.vmap(jax.value_and_grad(optics.torrance_sparrow, argnums=(0, 1, 2, 3))))


@functools.cache
def _g_value_and_grads():
    return jax.jit(jax.vmap(jax.value_and_grad(optics.vcavity_shadowing, argnums=(0, 1, 2, 3))))


def _check_microfacet(rows, dtype):
    wi = np.array([direction(r[0], 0.0) for r in rows], dtype)
    wo = np.array([direction(r[1], r[2]) for r in rows], dtype)
    m = np.array([r[3] for r in rows], dtype)
    eta = np.array([r[4] for r in rows], dtype)
    value, grads = in_batches(_ts_value_and_grads(), wi, wo, m, eta)
    assert value.dtype == dtype
    for what, a in zip(("f_r", "d/dwi", "d/dwo", "d/dm", "d/deta"), (value, *grads)):
        a = np.asarray(a, np.float64).reshape(len(rows), -1)
        bad = ~np.isfinite(a).all(axis=-1)
        assert not bad.any(), f"torrance_sparrow {what} ({np.dtype(dtype).name}) at {rows[np.flatnonzero(bad)[0]]}"
    # The V-cavity term on the same configurations (its own inputs: n.h, n.o, n.i, o.h), where the half vector
    # exists (not exactly opposite directions).
    s = wi.astype(np.float64) + wo
    ok = np.linalg.norm(s, axis=-1) > 1e-6
    h = s[ok] / np.linalg.norm(s[ok], axis=-1, keepdims=True)
    cols = [h[:, 2], wo[ok, 2], wi[ok, 2], np.clip(np.sum(wo[ok] * h, axis=-1), -1, 1)]
    if ok.any():
        gv, gg = in_batches(_g_value_and_grads(), *(np.asarray(c, dtype) for c in cols))
        for a in (gv, *gg):
            assert np.isfinite(np.asarray(a, np.float64)).all()


@pytest.mark.parametrize("dtype", DTYPES, ids=["f64", "f32"])
def test_microfacet_edge_grid_is_finite(dtype):
    rows = list(itertools.product(EDGES["theta"], EDGES["theta"], [0.0, 90.0, 180.0], EDGES["m"], EDGES["eta"]))
    _check_microfacet(rows, dtype)


@pytest.mark.parametrize("dtype", DTYPES, ids=["f64", "f32"])
def test_microfacet_random_points_are_finite(dtype):
    @SETTINGS
    @given(st.lists(st.tuples(THETA, THETA, PHI, ROUGH, ETA), min_size=BATCH, max_size=BATCH))
    def check(rows):
        _check_microfacet(rows, dtype)

    check()


# ------------------------------------------------------------------------------------ the measurement prediction
# Each geometry costs a compilation (with rho_dt's gradient) per dtype, so only two: grazing light, normal view
# and the smallest spot; grazing light, hemispherical, infinite spot. The other spot radii and angles are covered
# by the dipole_disk and rho_dt tests above, whose edges these merely assemble.
GEOMETRIES = [
    nf.Geometry(89.999, 0.0, 0.0, 1e-6),
    nf.Geometry(89.999, kind="hemispherical", spot_radius_mm=math.inf),
]


@functools.cache
def _reflectance_grads(geometry):
    """Per-point values and the gradients (elementwise in sigma, summed over wavelength in eta and m): one jit."""

    def f(sa, ss, eta, m):
        return nf.reflectance_factor(geometry, sa, ss, eta, m)

    @jax.jit
    def value_and_grads(sa, ss, eta, m):
        grads = jax.grad(lambda *a: jnp.sum(f(*a)), argnums=(0, 1, 2, 3))(sa, ss, eta, m)
        return f(sa, ss, eta, m), grads

    return value_and_grads


@pytest.mark.slow
@pytest.mark.parametrize("dtype", DTYPES, ids=["f64", "f32"])
@pytest.mark.parametrize("geometry", GEOMETRIES, ids=lambda g: f"{g.kind[:4]}-{g.incidence_deg}-{g.spot_radius_mm}")
def test_reflectance_factor_edges_are_finite(geometry, dtype):
    sa = np.array([0.0, 1e-12, 1.0, 1e6, 0.0, 1e6], dtype)
    ss = np.array([1e-9, 1.0, 1e6, 1e-9, 1e6, 1e6], dtype)
    for eta, m in [(1.0, 1e-4), (1.5, 0.3), (4.0, 10.0)]:
        per_point, grads = _reflectance_grads(geometry)(sa, ss, dtype(eta), dtype(m))
        assert per_point.dtype == dtype
        for what, a in zip(("value", "d/dsigma_a", "d/dsigma_s", "d/deta", "d/dm"), (per_point, *grads)):
            assert np.isfinite(np.asarray(a, np.float64)).all(), (what, eta, m, np.asarray(a))


# -------------------------------------------------------------------- the sqrt(sigma_a) convention at sigma_a = 0
def test_sigma_a_zero_gradient_convention():
    """The total is -c sqrt(sigma_a) near sigma_a = 0: its true derivative there is -inf. The library's
    convention (_safe_sqrt: derivative 0 at exactly 0, as relu'(0) = 0) keeps it finite there; away from 0 it must
    be the true derivative, and it must be large and negative close to 0 (the convention does not leak)."""
    ss, eta = 1.0, 1.3
    g = jax.grad(optics.dipole_total, argnums=0)
    at_zero = float(g(0.0, ss, eta))
    assert math.isfinite(at_zero)
    # At exactly 0 only alpha' = ss/(sa+ss) contributes: d alpha'/d sa = -1/ss, times R/alpha' = R(alpha'=1)=1.
    assert at_zero == pytest.approx(-1.0, rel=1e-12)
    for sa in (1e-12, 1e-6, 1e-2):
        h = sa * 1e-4
        fd = (float(optics.dipole_total(sa + h, ss, eta)) - float(optics.dipole_total(sa - h, ss, eta))) / (2 * h)
        assert float(g(sa, ss, eta)) == pytest.approx(fd, rel=1e-5)
    assert float(g(1e-12, ss, eta)) < -1e5
    # The finite disk is analytic in sigma_a (its sqrt terms cancel): there the derivative at 0 is the true limit.
    gd = jax.grad(optics.dipole_disk, argnums=1)
    # (the next term of its expansion is odd in sigma_tr = sqrt(3 sigma_a sigma_t'): ~1e-8 relative at 1e-16)
    assert float(gd(1.0, 0.0, ss, eta)) == pytest.approx(float(gd(1.0, 1e-16, ss, eta)), rel=1e-6)
    # and it is the one-sided derivative at 0, evaluated in mpmath (tiny steps at 50 digits)
    import mpmath as mp

    from tests.physics import _mp_reference as ref

    one_sided = mp.diff(lambda x: ref.dipole_disk(1.0, x, ss, eta), mp.mpf(0), direction=1)
    assert float(gd(1.0, 0.0, ss, eta)) == pytest.approx(float(one_sided), rel=1e-10)


# ------------------------------------------------------------------------------------------ out-of-domain input
NAN = float("nan")
BAD_INPUTS = [
    ("fresnel_dielectric", lambda: optics.fresnel_dielectric(1.5, 1.3), "cos_theta"),
    ("fresnel_dielectric", lambda: optics.fresnel_dielectric(-1.01, 1.3), "cos_theta"),
    ("fresnel_dielectric", lambda: optics.fresnel_dielectric(NAN, 1.3), "cos_theta"),
    ("fresnel_dielectric", lambda: optics.fresnel_dielectric(0.5, 0.99), "eta"),
    ("fresnel_dielectric", lambda: optics.fresnel_dielectric(0.5, np.array([1.3, NAN])), "eta"),
    ("beckmann", lambda: optics.beckmann(1.2, 0.3), "cos_theta_h"),
    ("beckmann", lambda: optics.beckmann(0.5, 0.0), "roughness"),
    ("beckmann", lambda: optics.beckmann(0.5, -0.1), "roughness"),
    ("beckmann", lambda: optics.beckmann(0.5, NAN), "roughness"),
    ("vcavity_shadowing", lambda: optics.vcavity_shadowing(1.1, 0.5, 0.5, 0.5), "n_dot_h"),
    ("vcavity_shadowing", lambda: optics.vcavity_shadowing(0.9, 0.5, NAN, 0.5), "n_dot_i"),
    ("torrance_sparrow", lambda: optics.torrance_sparrow([0, 0, 1], [0, 0, 1], 0.0, 1.5), "roughness"),
    ("torrance_sparrow", lambda: optics.torrance_sparrow([0, 0, 1], [0, 0, 1], 0.3, 0.8), "eta"),
    ("torrance_sparrow", lambda: optics.torrance_sparrow([0, 0, 1.5], [0, 0, 1], 0.3, 1.5), "wi"),
    ("torrance_sparrow", lambda: optics.torrance_sparrow([0, 0, 1], [0, NAN, 1], 0.3, 1.5), "wo"),
    ("rho_dt", lambda: optics.rho_dt(1.1, 0.3, 1.5), "cos_theta"),
    ("rho_dt", lambda: optics.rho_dt(-0.1, 0.3, 1.5), "cos_theta"),
    ("rho_dt", lambda: optics.rho_dt(0.5, 0.0, 1.5), "roughness"),
    ("rho_dt", lambda: optics.rho_dt(0.5, 0.3, 0.5), "eta"),
    ("rho_dt", lambda: optics.rho_dt(0.5, 0.3, NAN), "eta"),
    ("dipole_profile", lambda: optics.dipole_profile(-1.0, 0.1, 1.0, 1.3), "r"),
    ("dipole_profile", lambda: optics.dipole_profile(1.0, -0.1, 1.0, 1.3), "sigma_a"),
    ("dipole_profile", lambda: optics.dipole_profile(1.0, 0.1, 0.0, 1.3), "sigma_s_prime"),
    ("dipole_profile", lambda: optics.dipole_profile(1.0, 0.1, -1.0, 1.3), "sigma_s_prime"),
    ("dipole_profile", lambda: optics.dipole_profile(1.0, 0.1, 1.0, 0.9), "eta"),
    ("dipole_profile", lambda: optics.dipole_profile(1.0, NAN, 1.0, 1.3), "sigma_a"),
    ("dipole_disk", lambda: optics.dipole_disk(-1.0, 0.1, 1.0, 1.3), "radius"),
    ("dipole_disk", lambda: optics.dipole_disk(NAN, 0.1, 1.0, 1.3), "radius"),
    ("dipole_disk", lambda: optics.dipole_disk(1.0, np.array([0.1, -1.0]), 1.0, 1.3), "sigma_a"),
    ("dipole_total", lambda: optics.dipole_total(-0.1, 1.0, 1.3), "sigma_a"),
    ("dipole_total", lambda: optics.dipole_total(0.1, NAN, 1.3), "sigma_s_prime"),
    ("dipole_total", lambda: optics.dipole_total(0.1, 1.0, 0.0), "eta"),
    ("albedo_from_total", lambda: optics.albedo_from_total(-0.1, 1.3), "total"),
    ("albedo_from_total", lambda: optics.albedo_from_total(1.5, 1.3), "total"),
    ("albedo_from_total", lambda: optics.albedo_from_total(NAN, 1.3), "total"),
    ("albedo_from_total", lambda: optics.albedo_from_total(0.5, 0.5), "eta"),
    ("total_from_albedo", lambda: optics.total_from_albedo(1.5, 1.3), "alpha"),
    ("reflectance_factor", lambda: nf.reflectance_factor(nf.Geometry(), np.array([0.1, -1]), 1.0, 1.5, 0.3), "sigma_a"),
    ("reflectance_factor", lambda: nf.reflectance_factor(nf.Geometry(), 0.1, 1.0, 0.5, 0.3), "eta"),
    ("reflectance_factor", lambda: nf.reflectance_factor(nf.Geometry(), 0.1, 1.0, 1.5, 0.0), "roughness"),
]


@pytest.mark.parametrize("fn,call,param", BAD_INPUTS, ids=[f"{b[0]}-{b[2]}-{i}" for i, b in enumerate(BAD_INPUTS)])
def test_out_of_domain_raises_naming_parameter_and_range(fn, call, param):
    with pytest.raises(ValueError) as info:
        call()
    msg = str(info.value)
    assert msg.startswith(param), msg
    assert "valid range" in msg and ("[" in msg or "(" in msg), msg


def test_traced_inputs_are_not_checked():
    """Under jit the checks cannot run (documented in _validate.py): out-of-domain traced values pass through."""
    out = jax.jit(optics.dipole_total)(jnp.float64(0.1), jnp.float64(1.0), jnp.float64(1.3))
    assert np.isfinite(out)
