"""The stress test of issue 7, section 3: numerical stability over the whole domain, and fits on adversarial data.

    python -m benchmarks.stress                 # full size: >= 10^6 points per dtype (make stress)
    python -m benchmarks.stress --scale 0.01    # reduced (the test suite runs a reduced version itself)
    python -m benchmarks.stress --no-fits       # the sweep only

1. The sweep. Every public function of ``naraehon_fit.optics`` and ``naraehon_fit.reflectance_factor`` is
   evaluated with its gradient with respect to every continuous input (``jax.value_and_grad`` under ``vmap``)
   at random points of the domain of issue 2 section 5, with the edges mixed in (a fifth of the coordinates is
   drawn from each parameter's edge list: theta exactly 0 and 90 deg, m = 1e-4 and 10, eta exactly 1 and 4,
   sigma_a exactly 0 and 1e6 mm^-1, sigma_s' = 1e-9 and 1e6 mm^-1, r exactly 0 and 1e6 mm, spot radius 1e-6 mm
   and infinite, ...), in float32 and in float64. The points are drawn in float64, rounded to float32, and the
   float64 reference is evaluated at the rounded points, so that the float32 error measures the arithmetic,
   not the rounding of the inputs. The tabulated rho_dt (``method="table"``, cos theta traced, and
   ``rho_dt_table`` at fixed directions 0, 45, 75 deg) and reflectance_factor with ``rho_dt_method="table"`` are
   swept over the table's domain (theta <= 75 deg, eta in [1, 3], m from 1e-6 to 1e4 -- beyond the tabulated
   1e-4 .. 1000, where its limits take over -- with its patch edges among the edge values). Reported per function: non-finite values and gradients (target 0), the
   largest float32 error against the float64 reference (relative where |reference| >= 1e-30, absolute
   otherwise), its 99th percentile, and the worst points.
2. Adversarial fits: :func:`adversarial_cases`. Each must end with a clear status -- a converged
   :class:`FitResult` whose parameters are all finite (a 1 sigma may be NaN only where the result itself says
   the data do not determine that quantity), a :class:`FitFailed` carrying the solver's status, or an
   :class:`InputError` naming what to fix -- and never with NaN parameters reported as a success.

The exit status is 1 when any non-finite value or gradient is found or any adversarial fit ends without a clear
status; the markdown report is printed either way.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

# --------------------------------------------------------------------------------------- the domain (issue 2 §5)
# kind -> (sampler on the interior, edge values). Samplers take (rng, n) and return float64.


def _log_uniform(lo, hi):
    return lambda rng, n: 10.0 ** rng.uniform(math.log10(lo), math.log10(hi), n)


def _uniform(lo, hi):
    return lambda rng, n: rng.uniform(lo, hi, n)


def _near_ends(lo, hi):
    """Uniform on [lo, hi], a third of the points log-spaced towards each end (1e-16 .. 1 away from it)."""

    def draw(rng, n):
        x = rng.uniform(lo, hi, n)
        k = rng.integers(0, 3, n)
        gap = (hi - lo) * 10.0 ** rng.uniform(-16.0, 0.0, n)
        return np.where(k == 1, lo + gap, np.where(k == 2, hi - gap, x)).clip(lo, hi)

    return draw


COS_75 = math.cos(math.radians(75.0))  # the rho_dt table's grazing limit
ETA_SWITCH = 1.986050961701865672  # where diffuse_fresnel_reflectance changes branch
DOMAIN: dict[str, tuple[Callable, tuple[float, ...]]] = {
    "cos": (_near_ends(0.0, 1.0), (0.0, 1.0, 1e-12, 1.0 - 1e-12, 0.5)),
    "cos_signed": (_near_ends(-1.0, 1.0), (-1.0, 0.0, 1.0, -1e-12, 1e-12)),
    "m": (_log_uniform(1e-4, 10.0), (1e-4, 10.0, 1.0)),
    "eta": (_near_ends(1.0, 4.0), (1.0, 4.0, 1.0 + 1e-7, ETA_SWITCH, 1.5)),
    "sigma_a": (_log_uniform(1e-12, 1e6), (0.0, 1e6, 1e-12, 1.0)),
    "sigma_s": (_log_uniform(1e-9, 1e6), (1e-9, 1e6, 1.0)),
    "r": (_log_uniform(1e-9, 1e6), (0.0, 1e6, 1e-9)),
    "radius": (_log_uniform(1e-6, 1e6), (1e-6, 1e6, math.inf)),
    "total": (_near_ends(0.0, 1.0 - 1e-12), (0.0, 1e-300, 0.5, 0.95, 1.0 - 1e-12)),
    "albedo": (_near_ends(0.0, 1.0), (0.0, 1.0, 1e-6, 1.0 - 1e-12)),
    "theta_deg": (_uniform(0.0, 90.0), (0.0, 90.0, 89.999999, 1e-6)),
    "phi_deg": (_uniform(0.0, 360.0), (0.0, 90.0, 180.0)),
    "darkening": (_log_uniform(1e-3, 1e3), (1.0,)),
    # the domain of the rho_dt table (theta <= 75 deg, eta in [1, 3], any m > 0), its patch edges mixed in
    "cos_table": (_near_ends(COS_75, 1.0), (COS_75, 1.0, math.cos(math.radians(60.0)), math.cos(math.radians(45.0)))),
    "m_table": (_log_uniform(1e-6, 1e4), (1e-6, 1e-4, 1e-3, 0.01, 1.0, 100.0, 1000.0, 1e4)),
    "eta_table": (_near_ends(1.0, 3.0), (1.0, 3.0, 1.04, 1.1, 1.3, 1.75)),
}
EDGE_FRACTION = 0.2


def sample(kind: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """n float64 points of a domain kind, a fifth of them edge values."""
    draw, edges = DOMAIN[kind]
    x = draw(rng, n)
    pick = rng.random(n) < EDGE_FRACTION
    x[pick] = np.asarray(edges)[rng.integers(0, len(edges), int(pick.sum()))]
    return x


def direction(theta_deg: np.ndarray, phi_deg: np.ndarray) -> np.ndarray:
    """Unit vectors (n, 3) at polar angle theta (exactly horizontal at 90 deg, exactly +z at 0) and azimuth phi."""
    t = np.radians(theta_deg)
    p = np.radians(phi_deg)
    z = np.where(theta_deg == 90.0, 0.0, np.cos(t))
    s = np.where(theta_deg == 90.0, 1.0, np.sin(t))
    return np.stack([s * np.cos(p), s * np.sin(p), z], axis=-1)


# ----------------------------------------------------------------------------------------- the functions swept
@dataclasses.dataclass(frozen=True)
class Case:
    """One function of the sweep: ``fn(*args)`` for one point (scalars, or (3,) vectors), its argument names,
    how to draw ``n`` points, the full-size point count and the chunk evaluated at once."""

    name: str
    fn: Callable
    args: tuple[str, ...]
    draw: Callable[[np.random.Generator, int], list[np.ndarray]]
    n_full: int
    chunk: int


def _scalar_draw(*kinds):
    return lambda rng, n: [sample(k, n, rng) for k in kinds]


def _quiet_paper(fn):
    def wrapped(*a):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            return fn(*a)

    return wrapped


def _vcavity_draw(rng, n):
    """Half of the points from real configurations (directions at the domain's angles), half independent values
    in [-1, 1] with edges (the function's own domain)."""
    half = n // 2
    wi = direction(sample("theta_deg", half, rng), np.zeros(half))
    wo = direction(sample("theta_deg", half, rng), sample("phi_deg", half, rng))
    s = wi + wo
    norm = np.linalg.norm(s, axis=-1, keepdims=True)
    h = np.where(norm > 1e-12, s / np.where(norm > 0, norm, 1.0), np.array([0.0, 0.0, 1.0]))
    real = [h[:, 2], wo[:, 2], wi[:, 2], np.clip(np.sum(wo * h, axis=-1), -1.0, 1.0)]
    rest = [sample("cos_signed", n - half, rng) for _ in range(4)]
    return [np.concatenate([a, b]) for a, b in zip(real, rest)]


def _ts_draw(rng, n):
    wi = direction(sample("theta_deg", n, rng), np.zeros(n))
    wo = direction(sample("theta_deg", n, rng), sample("phi_deg", n, rng))
    return [wi, wo, sample("m", n, rng), sample("eta", n, rng)]


def optics_cases() -> list[Case]:
    from naraehon_fit import optics

    S = _scalar_draw
    return [
        Case(
            "fresnel_dielectric",
            optics.fresnel_dielectric,
            ("cos_theta", "eta"),
            S("cos_signed", "eta"),
            150_000,
            65536,
        ),
        Case(
            "beckmann",
            lambda c, m: optics.beckmann(c, m),
            ("cos_theta_h", "roughness"),
            S("cos_signed", "m"),
            100_000,
            65536,
        ),
        Case(
            "beckmann (paper)",
            _quiet_paper(lambda c, m: optics.beckmann(c, m, "paper")),
            ("cos_theta_h", "roughness"),
            S("cos_signed", "m"),
            50_000,
            65536,
        ),
        Case(
            "vcavity_shadowing",
            optics.vcavity_shadowing,
            ("n_dot_h", "n_dot_o", "n_dot_i", "o_dot_h"),
            _vcavity_draw,
            100_000,
            65536,
        ),
        Case("torrance_sparrow", optics.torrance_sparrow, ("wi", "wo", "roughness", "eta"), _ts_draw, 150_000, 32768),
        Case("rho_dt", optics.rho_dt, ("cos_theta", "roughness", "eta"), S("cos", "m", "eta"), 100_000, 1024),
        Case(
            "rho_dt (paper)",
            _quiet_paper(lambda c, m, e: optics.rho_dt(c, m, e, "paper")),
            ("cos_theta", "roughness", "eta"),
            S("cos", "m", "eta"),
            20_000,
            1024,
        ),
        Case(
            "rho_dt (table, traced cos)",
            lambda c, m, e: optics.rho_dt(c, m, e, method="table"),
            ("cos_theta", "roughness", "eta"),
            S("cos_table", "m_table", "eta_table"),
            200_000,
            4096,
        ),
        *(
            Case(
                f"rho_dt (table, fixed {t:g} deg)",
                lambda m, e, c=math.cos(math.radians(t)): optics.rho_dt_table(c, m, e),  # noqa: B008 (binds t)
                ("roughness", "eta"),
                S("m_table", "eta_table"),
                100_000,
                16384,
            )
            for t in (0.0, 45.0, 75.0)
        ),
        Case(
            "rho_dt_hemispherical_average",
            optics.rho_dt_hemispherical_average,
            ("roughness", "eta"),
            S("m", "eta"),
            4_000,
            64,
        ),
        Case(
            "dipole_profile",
            optics.dipole_profile,
            ("r", "sigma_a", "sigma_s_prime", "eta"),
            S("r", "sigma_a", "sigma_s", "eta"),
            150_000,
            65536,
        ),
        Case(
            "dipole_disk",
            optics.dipole_disk,
            ("radius", "sigma_a", "sigma_s_prime", "eta"),
            S("radius", "sigma_a", "sigma_s", "eta"),
            150_000,
            65536,
        ),
        Case(
            "dipole_total",
            optics.dipole_total,
            ("sigma_a", "sigma_s_prime", "eta"),
            S("sigma_a", "sigma_s", "eta"),
            100_000,
            65536,
        ),
        Case("total_from_albedo", optics.total_from_albedo, ("alpha", "eta"), S("albedo", "eta"), 100_000, 65536),
        Case("albedo_from_total", optics.albedo_from_total, ("total", "eta"), S("total", "eta"), 100_000, 16384),
        Case("diffuse_fresnel_reflectance", optics.diffuse_fresnel_reflectance, ("eta",), S("eta"), 50_000, 65536),
    ]


def stress_geometries():
    """Geometries of the reflectance_factor sweep: normal, oblique and (nearly) grazing light and view (Geometry
    admits angles < 90 deg), mirror and off-mirror azimuths, the smallest and largest spots and the wide limit,
    both kinds."""
    import naraehon_fit as nf

    G = nf.Geometry
    return [
        G(0.0, 0.0, 180.0, None),
        G(0.0, 0.0, 180.0, 1e-6),
        G(45.0, 0.0, 180.0, 0.5),
        G(30.0, 30.0, 180.0, 1e6),
        G(60.0, 45.0, 90.0, 1.0),
        G(89.9, 0.0, 180.0, 0.5),
        G(89.999999, 89.999999, 180.0, None),
        G(89.999999, 89.999999, 0.0, 1e-6),
        G(0.0, kind="hemispherical"),
        G(89.999999, kind="hemispherical", spot_radius_mm=1e-6),
    ]


def reflectance_cases() -> list[Case]:
    import naraehon_fit as nf

    out = []
    for g in stress_geometries():

        def fn(sa, ss, eta, m, dark, g=g):
            return nf.reflectance_factor(g, sa, ss, eta, m, darkening=dark)

        label = (
            f"reflectance_factor {g.kind[:5]} {g.incidence_deg:.10g}/{g.view_deg:.10g}/{g.azimuth_deg:g} deg, "
            f"spot {g.spot_radius_mm if g.spot_radius_mm is not None else 'wide'}"
        )
        out.append(
            Case(
                label,
                fn,
                ("sigma_a", "sigma_s_prime", "eta", "roughness", "darkening"),
                _scalar_draw("sigma_a", "sigma_s", "eta", "m", "darkening"),
                6_000,
                1024,
            )
        )
    # the fits' path: rho_dt from the table (model.rho_dt: auto), at geometries inside its domain, eta in [1, 3]
    for g in (nf.Geometry(45.0, 0.0, 180.0, 0.5), nf.Geometry(60.0, 45.0, 90.0, None)):

        def fn_t(sa, ss, eta, m, dark, g=g):
            return nf.reflectance_factor(g, sa, ss, eta, m, darkening=dark, rho_dt_method="table")

        out.append(
            Case(
                f"reflectance_factor (rho_dt table) bidir {g.incidence_deg:g}/{g.view_deg:g}/{g.azimuth_deg:g} "
                f"deg, spot {g.spot_radius_mm if g.spot_radius_mm is not None else 'wide'}",
                fn_t,
                ("sigma_a", "sigma_s_prime", "eta", "roughness", "darkening"),
                _scalar_draw("sigma_a", "sigma_s", "eta_table", "m_table", "darkening"),
                20_000,
                4096,
            )
        )
    return out


# ------------------------------------------------------------------------------------------------ evaluation
@dataclasses.dataclass
class SweepResult:
    name: str
    args: tuple[str, ...]
    n: int
    nonfinite: dict[str, dict[str, int]]  # dtype -> {"value": k, "d/dx": k, ...}
    bad_points: dict[str, list[str]]  # dtype -> a few offending points
    max_err: float  # float32 vs float64: relative where |ref| >= REL_FLOOR, else absolute
    p99_err: float
    max_grad_err: float
    worst: list[str]
    dtype_ok: bool
    seconds: float


REL_FLOOR = 1e-30


def _compiled(case: Case):
    import jax

    return jax.jit(jax.vmap(jax.value_and_grad(case.fn, argnums=tuple(range(len(case.args))))))


def _evaluate(fn, cols: list[np.ndarray], chunk: int):
    """fn over the rows in chunks (the last padded by repeating its last row): one compilation per case and
    dtype. Returns (values, [grads]) as float64 numpy arrays plus the output dtype."""
    import jax

    n = cols[0].shape[0]
    chunk = min(chunk, n)
    pad = (-n) % chunk
    cols = [np.concatenate([c, np.repeat(c[-1:], pad, axis=0)]) for c in cols]
    vals, grads, dtype = [], [], None
    for k in range(0, n + pad, chunk):
        v, g = fn(*(c[k : k + chunk] for c in cols))
        v, g = jax.device_get((v, g))
        dtype = v.dtype
        vals.append(np.asarray(v, np.float64))
        grads.append([np.asarray(x, np.float64) for x in g])
    value = np.concatenate(vals)[:n]
    grad = [np.concatenate([gg[i] for gg in grads])[:n] for i in range(len(cols))]
    return value, grad, dtype


def _fmt_point(case: Case, cols, k) -> str:
    parts = []
    for name, c in zip(case.args, cols):
        x = np.asarray(c[k], np.float64)
        parts.append(f"{name}={np.array2string(x, precision=17, separator=',') if x.ndim else repr(float(x))}")
    return ", ".join(parts)


def run_case(case: Case, n: int, seed: int) -> SweepResult:
    import jax.numpy as jnp  # noqa: F401  (x64 is on: naraehon_fit enables it)

    t0 = time.perf_counter()
    rng = np.random.default_rng([seed, sum(map(ord, case.name))])
    cols64 = case.draw(rng, n)
    cols32 = [c.astype(np.float32) for c in cols64]
    ref_cols = [c.astype(np.float64) for c in cols32]  # the float64 reference at the float32-rounded points
    fn = _compiled(case)
    nonfinite, bad_points, out = {}, {}, {}
    dtype_ok = True
    for label, cols in (("float64", ref_cols), ("float32", cols32)):
        value, grads, dtype = _evaluate(fn, cols, case.chunk)
        dtype_ok &= np.dtype(dtype) == np.dtype(label)
        out[label] = (value, grads)
        counts = {"value": int((~np.isfinite(value)).sum())}
        bad = ~np.isfinite(value)
        for name, g in zip(case.args, grads):
            gbad = ~np.isfinite(g.reshape(n, -1)).all(axis=-1)
            counts[f"d/d{name}"] = int(gbad.sum())
            bad |= gbad
        nonfinite[label] = counts
        bad_points[label] = [_fmt_point(case, cols, k) for k in np.flatnonzero(bad)[:3]]
    v64, g64 = out["float64"]
    v32, g32 = out["float32"]
    both = np.isfinite(v64) & np.isfinite(v32)
    scale = np.abs(v64)
    err = np.where(scale >= REL_FLOOR, np.abs(v32 - v64) / np.maximum(scale, REL_FLOOR), np.abs(v32 - v64))
    err = np.where(both, err, 0.0)
    order = np.argsort(err)[::-1][:3]
    worst = [
        f"{_fmt_point(case, ref_cols, k)}: float64 {v64[k]:.17g}, float32 {v32[k]:.9g} (error {err[k]:.2e})"
        for k in order
        if err[k] > 0
    ]
    gerr = 0.0
    for a, b in zip(g64, g32):
        a = a.reshape(n, -1)
        b = b.reshape(n, -1)
        ok = np.isfinite(a) & np.isfinite(b)
        s = np.abs(a)
        e = np.where(s >= REL_FLOOR, np.abs(b - a) / np.maximum(s, REL_FLOOR), np.abs(b - a))
        gerr = max(gerr, float(np.max(np.where(ok, e, 0.0), initial=0.0)))
    return SweepResult(
        case.name,
        case.args,
        n,
        nonfinite,
        bad_points,
        float(err.max(initial=0.0)),
        float(np.percentile(err, 99)) if n else 0.0,
        gerr,
        worst,
        bool(dtype_ok),
        time.perf_counter() - t0,
    )


def sweep(
    scale: float = 1.0,
    seed: int = 0,
    *,
    include_reflectance: bool = True,
    only: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[SweepResult]:
    """Run every case (or those whose name contains ``only``) with ``max(16, round(scale * n_full))`` points
    per dtype."""
    say = progress or (lambda s: None)
    cases = optics_cases() + (reflectance_cases() if include_reflectance else [])
    if only:
        cases = [c for c in cases if only in c.name]
    results = []
    for case in cases:
        n = max(16, round(scale * case.n_full))
        r = run_case(case, n, seed)
        say(
            f"{case.name}: {n} points, {r.seconds:.1f} s, non-finite {sum(sum(c.values()) for c in r.nonfinite.values())}"
        )
        results.append(r)
    return results


def total_nonfinite(results: Sequence[SweepResult]) -> int:
    return sum(sum(c.values()) for r in results for c in r.nonfinite.values())


# ------------------------------------------------------------------------------------------- adversarial fits
ADV_GRID = (400.0, 700.0, 50.0)  # nm: start, stop, step of the adversarial fits (7 wavelengths)
ADV_SIZES_UM = (5.0, 30.0)


def _synthetic_series(geometry, sizes_um=ADV_SIZES_UM, grid=ADV_GRID, rel_noise=0.01, seed=0):
    """SYNTHETIC data: the truth of ``naraehon_fit.spectra.synth`` (artificial gunjo) through
    :func:`predict_spectrum` (grain law ``paper``) at ``geometry``, with Gaussian noise of std
    0.002 + rel_noise x value (stated as the measurement std)."""
    import naraehon_fit as nf
    from naraehon_fit.physics.pigment import predict_spectrum
    from naraehon_fit.spectra.synth import truth_parameters

    wl = np.arange(grid[0], grid[1] + 0.5 * grid[2], grid[2])
    p = truth_parameters("gunjo-artificial", wl)
    rng = np.random.default_rng(seed)
    out = []
    for d in sizes_um:
        v = np.asarray(predict_spectrum(p, geometry, d, "paper"), np.float64)
        std = 0.002 + rel_noise * np.abs(v)
        out.append(
            nf.Measurement(
                wavelength_nm=wl,
                values=v + rng.normal(0.0, 1.0, v.shape) * std,
                std=std,
                geometry=geometry,
                grain_size_um=d,
                sample={"synthetic": True, "generator": "benchmarks.stress._synthetic_series"},
            )
        )
    return out


def _replace(m, **kw):
    return dataclasses.replace(m, **kw)


ADVERSARIAL_NAMES = (
    "all-zero spectra",
    "saturated spectra (all 1)",
    "single wavelength (default basis)",
    "single wavelength (grid basis)",
    "one grain only",
    "one grain only, law 'scattering'",
    "duplicate spectra",
    "huge noise (std 1)",
    "geometry at 89.9 deg",
    "NaN in the data",
)


def adversarial_cases(grid=ADV_GRID) -> list[tuple[str, list, Any, Any]]:
    """(name, measurements, ModelOptions, FitOptions) of the adversarial fits (SYNTHETIC data), in the order of
    :data:`ADVERSARIAL_NAMES`."""
    import naraehon_fit as nf
    from naraehon_fit.fit.options import FitOptions, ModelOptions

    geom = nf.Geometry(45.0, 0.0, 180.0, 0.5)
    base = _synthetic_series(geom, grid=grid)
    fit = FitOptions(wavelength_nm={"start": grid[0], "stop": grid[1], "step": grid[2]})
    paper = ModelOptions(grain_law="paper")
    rng = np.random.default_rng(7)
    huge = [
        _replace(m, values=m.values + rng.normal(0.0, 1.0, m.values.shape), std=np.ones_like(m.values)) for m in base
    ]
    single_wl = [
        nf.Measurement(
            wavelength_nm=np.array([550.0]),
            values=np.array([0.3]),
            std=np.array([0.003]),
            geometry=geom,
            grain_size_um=d,
        )
        for d in ADV_SIZES_UM
    ]
    fit_one_wl = FitOptions(wavelength_nm={"start": 550.0, "stop": 555.0, "step": 10.0})
    grazing = nf.Geometry(89.9, 0.0, 180.0, 0.5)
    cases = [
        ("all-zero spectra", [_replace(m, values=np.zeros_like(m.values)) for m in base], paper, fit),
        ("saturated spectra (all 1)", [_replace(m, values=np.ones_like(m.values)) for m in base], paper, fit),
        ("single wavelength (default basis)", single_wl, paper, fit_one_wl),
        (
            "single wavelength (grid basis)",
            single_wl,
            paper.model_copy(update={"scattering_basis": "grid"}),
            fit_one_wl,
        ),
        ("one grain only", base[:1], paper, fit),
        ("one grain only, law 'scattering'", base[:1], ModelOptions(grain_law="scattering"), fit),
        ("duplicate spectra", [base[0], base[0], base[1], base[1]], paper, fit),
        ("huge noise (std 1)", huge, paper, fit),
        ("geometry at 89.9 deg", _synthetic_series(grazing, grid=grid), paper, fit),
        (
            "NaN in the data",
            [_replace(base[0], values=np.where(np.arange(base[0].values.size) == 2, np.nan, base[0].values)), base[1]],
            paper,
            fit,
        ),
    ]
    assert tuple(c[0] for c in cases) == ADVERSARIAL_NAMES
    return cases


@dataclasses.dataclass
class FitOutcome:
    name: str
    outcome: str  # "converged", "FitFailed", "InputError", or "DEFECT: ..."
    detail: str
    clear: bool
    seconds: float


def check_result(res) -> tuple[bool, str]:
    """A FitResult is a clear success only if it says converged and every reported value is finite, every 1 sigma
    finite where it is flagged determined, the model spectra and the cost finite."""
    problems = []
    if res.converged is not True:
        problems.append(f"converged={res.converged!r}")
    if not math.isfinite(res.cost):
        problems.append(f"cost={res.cost}")
    if not np.all(np.isfinite(res.model_spectra)):
        problems.append("non-finite model spectra")
    if not np.all(np.isfinite(res.theta)):
        problems.append("non-finite theta")
    for q in res.quantities.values():
        v = np.asarray(q.value, np.float64)
        s = np.asarray(q.sigma, np.float64)
        det = np.asarray(q.determined, bool)
        if not np.all(np.isfinite(v)):
            problems.append(f"{q.name} value not finite")
        if np.any(det & ~np.isfinite(s)):
            problems.append(f"{q.name} determined but sigma not finite")
    return (not problems), "; ".join(problems)


def run_fit_case(name, measurements, model, fit) -> FitOutcome:
    import naraehon_fit as nf
    from naraehon_fit.errors import InputError

    t0 = time.perf_counter()
    try:
        res = nf.fit_pigment(measurements, model, fit)
    except nf.FitFailed as e:
        clear = bool(str(e)) and bool(getattr(e, "status", ""))
        return FitOutcome(name, "FitFailed", f"status: {e.status}", clear, time.perf_counter() - t0)
    except InputError as e:
        return FitOutcome(name, "InputError", str(e), bool(str(e)), time.perf_counter() - t0)
    except Exception as e:  # noqa: BLE001 (anything else is not a clear status: the sweep reports it)
        return FitOutcome(name, f"DEFECT: {type(e).__name__}", str(e)[:300], False, time.perf_counter() - t0)
    ok, problems = check_result(res)
    und = res.undetermined()
    detail = (
        f"{res.solver['status']}, {res.solver['steps']} steps, cost {res.cost:.4g}, rank "
        f"{res.solver['rank']}/{res.n_params}" + (f"; undetermined: {', '.join(und)}" if und else "")
    )
    if not ok:
        return FitOutcome(name, "DEFECT: converged with bad numbers", problems, False, time.perf_counter() - t0)
    return FitOutcome(name, "converged", detail, True, time.perf_counter() - t0)


def adversarial_fits(grid=ADV_GRID, progress=None) -> list[FitOutcome]:
    say = progress or (lambda s: None)
    out = []
    for case in adversarial_cases(grid):
        r = run_fit_case(*case)
        say(f"{r.name}: {r.outcome} ({r.seconds:.1f} s)")
        out.append(r)
    return out


# ----------------------------------------------------------------------------------------------------- report
def _cell(s: str) -> str:
    return s.replace("|", "\\|").replace("\n", " ")


def markdown(results: Sequence[SweepResult], fits: Sequence[FitOutcome] | None, seconds: float) -> str:
    n_points = sum(r.n for r in results)
    bad = total_nonfinite(results)
    lines = [
        (
            f"Sweep: {n_points:,} points per dtype ({2 * n_points:,} evaluations with gradients, float32 and float64) "
            f"over the domain of issue 2 §5, {len(results)} functions/geometries, {seconds:.0f} s wall."
        ),
        "",
        f"**Non-finite values or gradients: {bad}** (target 0).",
        "",
        (
            "| function | points | non-finite f64 (value; grads) | non-finite f32 (value; grads) | max f32 err | "
            "99th pct f32 err | max f32 grad err | dtype kept |"
        ),
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results:

        def nf_(d):
            c = r.nonfinite[d]  # noqa: B023 (used within this iteration)
            return f"{c['value']}; {sum(v for k, v in c.items() if k != 'value')}"

        lines.append(
            f"| {_cell(r.name)} | {r.n:,} | {nf_('float64')} | {nf_('float32')} | {r.max_err:.1e} | "
            f"{r.p99_err:.1e} | {r.max_grad_err:.1e} | {'yes' if r.dtype_ok else 'NO'} |"
        )
    lines += [
        "",
        (
            "Errors: float32 against float64 at the same (float32-rounded) inputs, relative where |float64| >= 1e-30, "
            "absolute below. Large float32 errors sit where the function itself is ill-conditioned or leaves the "
            "float32 range (e.g. exp(-tan^2/m^2) at m = 1e-4, R_d at r = 1e6 mm underflowing); the worst points:"
        ),
        "",
    ]
    for r in results:
        if r.worst:
            lines.append(f"- {_cell(r.name)}: {_cell(r.worst[0])}")
    offenders = [(r.name, d, p) for r in results for d, ps in r.bad_points.items() for p in ps]
    if offenders:
        lines += ["", "Non-finite points (first three per function and dtype):", ""]
        lines += [f"- {_cell(n)} ({d}): {_cell(p)}" for n, d, p in offenders]
    if fits is not None:
        lines += [
            "",
            (
                f"Adversarial fits (SYNTHETIC data from `naraehon_fit.spectra.synth`'s artificial-gunjo truth through "
                f"`predict_spectrum`, {int((ADV_GRID[1] - ADV_GRID[0]) / ADV_GRID[2]) + 1} wavelengths, law 'paper' "
                f"unless named): **{sum(not f.clear for f in fits)} without a clear status** (target 0)."
            ),
            "",
            "| case | outcome | detail | s |",
            "|---|---|---|---|",
        ]
        lines += [f"| {_cell(f.name)} | {f.outcome} | {_cell(f.detail[:220])} | {f.seconds:.1f} |" for f in fits]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.stress", description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=1.0, help="fraction of the full point counts (default 1)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-fits", action="store_true", help="skip the adversarial fits")
    ap.add_argument("--no-reflectance", action="store_true", help="skip the reflectance_factor geometries")
    ap.add_argument("--only", default=None, help="sweep only the functions whose name contains this")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    a = ap.parse_args(argv)
    import naraehon_fit  # noqa: F401  (enables float64)

    say = (lambda s: None) if a.quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    t0 = time.perf_counter()
    results = sweep(a.scale, a.seed, include_reflectance=not a.no_reflectance, only=a.only, progress=say)
    fits = None if a.no_fits else adversarial_fits(progress=say)
    print(markdown(results, fits, time.perf_counter() - t0))
    failed = total_nonfinite(results) > 0 or any(not r.dtype_ok for r in results)
    failed |= fits is not None and any(not f.clear for f in fits)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
