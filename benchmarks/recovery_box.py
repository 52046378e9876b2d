"""The box the recovery battery draws its truths from (issue 18 §2), and the SYNTHETIC measurements made from them.

A *shape* fixes everything that goes into the fit's compiled program: the grain law, the geometries, the grain
sizes, the reference size d_ref and the wavelength grid. Several *truths* share a shape (the traced solve
program is keyed by the problem's structure, so that they reuse one compiled program) and differ in every
physical parameter. Both are drawn, seeded, from the box below (units as MODEL.md: nm, mm^-1, µm, degrees).

Shape (one per ``truths_per_shape`` truths):

* grain law: every registered law (:func:`naraehon_fit.physics.grains.law_names`), in turn;
* geometry, in turn: bidirectional 45/0, 0/45 or 30/0 with a finite spot (radius log-uniform in [0.2, 2] mm);
  several angles per grain (45/0, 0/45 and 30/0, one finite spot); bidirectional 45/0 under wide illumination;
  directional-hemispherical at 8 deg, wide;
* 3 to 8 grain sizes, log-uniform in [3, 200] µm, neighbours at least 1.15x apart; under a law acting on the
  darkening (``paper``, ``power``: R_d scales as (d_ref/d)^k) the series spans at most 8x, since a wider one
  has reflectances outside the range below for any albedo;
* d_ref log-uniform between the finest and the coarsest size (anywhere in the series);
* the fit grid: 400-700 nm in steps of ``step_nm`` (10 nm in the battery).

Truth:

* sigma_a(lambda) = a0 + one of: nothing (flat); a logistic absorption edge A / (1 + exp(+-(lambda - l_e)/w))
  (absorbing below or above l_e in [450, 650] nm, w in [10, 40] nm); one or two Gaussian bands
  A_j exp(-(lambda - c_j)^2 / (2 w_j^2)), c_j in [400, 700] nm, w_j in [20, 80] nm. a0 log-uniform in
  [0.01, 1] mm^-1, A, A_j log-uniform in [1, 100] mm^-1;
* sigma_s'(lambda) at d_ref = s0 (lambda / 550 nm)^-b, s0 log-uniform in [20, 500] mm^-1, b in [0, 1.5];
* eta in [1.3, 2.2]; m_ref log-uniform in [0.05, 1]; beta in [-1.5, 1];
* the law's exponent from :data:`EXPONENT_BOX` (k in [0.3, 2], gamma in [0.3, 1.5]); an exponent without a
  box there takes the middle half of its ``ModelOptions`` bounds (``<name>_bounds``), else [0.5, 1.5];
* a truth is drawn again (at most 500 times) until every spectrum is finite and within [0.002, 1.2].

Noise: the noisy copy is y (1 + 0.003 e), e standard normal (0.3 % relative, Gaussian); both copies carry the
std 0.003 y of the noise-free spectrum, so that both fit the same program.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax.numpy as jnp
import numpy as np

from naraehon_fit.fit.options import FitOptions, ModelOptions, WavelengthGrid
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.grains import get_law, law_names
from naraehon_fit.physics.pigment import PigmentParameters, predict_spectrum
from naraehon_fit.spectra.measurement import Measurement, Provenance

__all__ = [
    "BOX",
    "EXPONENT_BOX",
    "GEOMETRY_KINDS",
    "NOISE_REL",
    "Case",
    "Shape",
    "Truth",
    "draw_shapes",
    "draw_truth",
    "exponent_box",
    "measurements",
    "pigment_parameters",
    "truth_quantities",
]

NOISE_REL = 0.003  # relative Gaussian noise of the noisy copy (0.3 %)

#: the documented box (lo, hi) of every drawn number; ``log`` marks those drawn log-uniformly.
BOX: dict[str, tuple[float, float]] = {
    "a0_per_mm": (0.01, 1.0),
    "amplitude_per_mm": (1.0, 100.0),
    "edge_nm": (450.0, 650.0),
    "edge_width_nm": (10.0, 40.0),
    "band_centre_nm": (400.0, 700.0),
    "band_width_nm": (20.0, 80.0),
    "s0_per_mm": (20.0, 500.0),
    "b": (0.0, 1.5),
    "eta": (1.3, 2.2),
    "m_ref": (0.05, 1.0),
    "beta": (-1.5, 1.0),
    "grain_size_um": (3.0, 200.0),
    "spot_radius_mm": (0.2, 2.0),
    "n_sizes": (3, 8),
}
LOG_UNIFORM = {"a0_per_mm", "amplitude_per_mm", "s0_per_mm", "m_ref", "grain_size_um", "spot_radius_mm"}
EXPONENT_BOX: dict[str, tuple[float, float]] = {"k": (0.3, 2.0), "gamma": (0.3, 1.5)}
MIN_SIZE_RATIO = 1.15
SPECTRUM_RANGE = (0.002, 1.2)
DARKENING_MAX_SPAN = 8.0  # largest d_max / d_min of a series under a law acting on the darkening
MAX_ATTEMPTS = 500
GEOMETRY_KINDS = ("45/0 spot", "0/45 spot", "30/0 spot", "multi-angle spot", "45/0 wide", "hemispherical 8 wide")
# the generator's rho_dt: the shipped table where every angle allows (within 1e-8 of its quadrature), quicker
RHO_DT = "auto"
SIGMA_A_SHAPES = ("flat", "edge", "band")


def _draw(rng: np.random.Generator, name: str, box: dict[str, tuple[float, float]] = BOX) -> float:
    lo, hi = box[name]
    if name in LOG_UNIFORM:
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    return float(rng.uniform(lo, hi))


def exponent_box(name: str) -> tuple[float, float]:
    """The box of a grain law's exponent: :data:`EXPONENT_BOX`, else the middle half of ``ModelOptions``'
    ``<name>_bounds``, else [0.5, 1.5] (a law registered later with an exponent unknown here)."""
    if name in EXPONENT_BOX:
        return EXPONENT_BOX[name]
    bounds = getattr(ModelOptions(), f"{name}_bounds", None)
    if bounds is not None:
        w = bounds.hi - bounds.lo
        return (bounds.lo + 0.25 * w, bounds.hi - 0.25 * w)
    return (0.5, 1.5)


@dataclasses.dataclass(frozen=True)
class Shape:
    """What a compiled fit program depends on: law, geometries, grain sizes (µm), d_ref (µm), grid (nm)."""

    index: int
    law: str
    geometry_kind: str
    geometries: tuple[Geometry, ...]
    sizes_um: tuple[float, ...]
    d_ref_um: float
    step_nm: float

    @property
    def wavelength_nm(self) -> np.ndarray:
        n = round(300.0 / self.step_nm) + 1
        return 400.0 + self.step_nm * np.arange(n)

    def model_options(self) -> ModelOptions:
        """The fit's model: the law and d_ref, nothing else (default settings)."""
        return ModelOptions(grain_law=self.law, d_ref_um=self.d_ref_um)

    def fit_options(self) -> FitOptions:
        """The fit's options: the grid only (default settings)."""
        return FitOptions(wavelength_nm=WavelengthGrid(start=400.0, stop=700.0, step=self.step_nm))

    def to_json(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "law": self.law,
            "geometry_kind": self.geometry_kind,
            "geometries": [g.to_dict() for g in self.geometries],
            "sizes_um": list(self.sizes_um),
            "d_ref_um": self.d_ref_um,
            "step_nm": self.step_nm,
        }


def _geometries(kind: str, rng: np.random.Generator) -> tuple[Geometry, ...]:
    spot = _draw(rng, "spot_radius_mm")
    if kind == "multi-angle spot":
        return tuple(Geometry(i, v, 180.0, spot) for i, v in ((45.0, 0.0), (0.0, 45.0), (30.0, 0.0)))
    if kind == "45/0 wide":
        return (Geometry(45.0, 0.0, 180.0, None),)
    if kind == "hemispherical 8 wide":
        return (Geometry(8.0, 0.0, 180.0, None, "hemispherical"),)
    inc, view = (float(x) for x in kind.split()[0].split("/"))
    return (Geometry(inc, view, 180.0, spot),)


def _sizes(rng: np.random.Generator, max_span: float) -> tuple[float, ...]:
    lo, hi = BOX["n_sizes"]
    n = int(rng.integers(int(lo), int(hi) + 1))
    while True:
        d = np.sort([_draw(rng, "grain_size_um") for _ in range(n)])
        if np.all(d[1:] / d[:-1] >= MIN_SIZE_RATIO) and d[-1] / d[0] <= max_span:
            return tuple(float(round(x, 3)) for x in d)


def draw_shapes(n_shapes: int, seed: int, step_nm: float = 10.0) -> list[Shape]:
    """``n_shapes`` shapes: law ``i mod n_laws``, geometry kind ``(i div n_laws) mod n_kinds``, the rest drawn."""
    laws = law_names()
    out = []
    for i in range(n_shapes):
        rng = np.random.default_rng([seed, 1, i])
        kind = GEOMETRY_KINDS[(i // len(laws)) % len(GEOMETRY_KINDS)]
        law = laws[i % len(laws)]
        sizes = _sizes(rng, DARKENING_MAX_SPAN if get_law(law).acts_on == "darkening" else math.inf)
        d_ref = float(round(math.exp(rng.uniform(math.log(sizes[0]), math.log(sizes[-1]))), 3))
        out.append(Shape(i, law, kind, _geometries(kind, rng), sizes, d_ref, step_nm))
    return out


@dataclasses.dataclass(frozen=True)
class Truth:
    """One drawn truth: the physical numbers of the box (a JSON-ready dict) and its shape."""

    shape: Shape
    index: int
    numbers: dict[str, Any]

    def sigma_a(self, wl: np.ndarray) -> np.ndarray:
        """sigma_a(lambda), mm^-1 (module docstring)."""
        n = self.numbers
        out = np.full(wl.shape, n["a0_per_mm"])
        if n["sigma_a_shape"] == "edge":
            amp, edge, w, sign = n["edge"]
            out = out + amp / (1.0 + np.exp(sign * (wl - edge) / w))
        elif n["sigma_a_shape"] == "band":
            for amp, c, w in n["bands"]:
                out = out + amp * np.exp(-0.5 * ((wl - c) / w) ** 2)
        return out

    def sigma_s_prime(self, wl: np.ndarray) -> np.ndarray:
        """sigma_s'(lambda) at d_ref, mm^-1: s0 (lambda/550)^-b."""
        return self.numbers["s0_per_mm"] * (wl / 550.0) ** (-self.numbers["b"])


def _draw_numbers(shape: Shape, rng: np.random.Generator) -> dict[str, Any]:
    kind = SIGMA_A_SHAPES[int(rng.integers(len(SIGMA_A_SHAPES)))]
    n: dict[str, Any] = {"sigma_a_shape": kind, "a0_per_mm": _draw(rng, "a0_per_mm")}
    if kind == "edge":
        n["edge"] = [
            _draw(rng, "amplitude_per_mm"),
            _draw(rng, "edge_nm"),
            _draw(rng, "edge_width_nm"),
            float(rng.choice([-1.0, 1.0])),
        ]
    elif kind == "band":
        n["bands"] = [
            [_draw(rng, "amplitude_per_mm"), _draw(rng, "band_centre_nm"), _draw(rng, "band_width_nm")]
            for _ in range(int(rng.integers(1, 3)))
        ]
    for name in ("s0_per_mm", "b", "eta", "m_ref", "beta"):
        n[name] = _draw(rng, name)
    exponent = get_law(shape.law).exponent
    if exponent is not None:
        n[exponent] = _draw(rng, exponent, {exponent: exponent_box(exponent)})
    return n


def pigment_parameters(truth: Truth, wl: np.ndarray) -> PigmentParameters:
    """The truth as PigmentParameters on ``wl`` (nm); the exponents a law does not use are neutral (k = 1,
    gamma = 0), a law's fixed values (paper: k = 1) applied."""
    n = truth.numbers
    law = get_law(truth.shape.law)
    exps: dict[str, float] = {"k": 1.0, "gamma": 0.0, **law.fixed}
    if law.exponent is not None:
        exps[law.exponent] = n[law.exponent]
    return PigmentParameters(
        sigma_a=jnp.asarray(truth.sigma_a(wl)),
        sigma_s_prime=jnp.asarray(truth.sigma_s_prime(wl)),
        eta=jnp.asarray(n["eta"]),
        m_ref=jnp.asarray(n["m_ref"]),
        beta=jnp.asarray(n["beta"]),
        **{k: jnp.asarray(v) for k, v in exps.items()},
        d_ref_um=truth.shape.d_ref_um,
    )


def spectra(truth: Truth) -> list[tuple[Geometry, float, np.ndarray]]:
    """(geometry, grain size µm, noise-free reflectance factor on the grid) of every measurement of the truth:
    every grain under every geometry of its shape."""
    shape = truth.shape
    p = pigment_parameters(truth, shape.wavelength_nm)
    out = []
    for g in shape.geometries:  # eagerly, all sizes at once (a column): cheaper than compiling per shape
        d = jnp.asarray(shape.sizes_um)[:, None]
        ys = np.asarray(predict_spectrum(p, g, d, shape.law, rho_dt_method=RHO_DT), dtype=np.float64)
        ys = np.broadcast_to(ys, (len(shape.sizes_um), shape.wavelength_nm.size))
        out += [(g, float(di), ys[i].copy()) for i, di in enumerate(shape.sizes_um)]
    return out


def draw_truth(shape: Shape, index: int, seed: int) -> Truth:
    """Truth ``index`` of ``shape`` (module docstring), redrawn until its spectra are finite and in range."""
    rng = np.random.default_rng([seed, 2, shape.index, index])
    for attempt in range(MAX_ATTEMPTS):
        t = Truth(shape, index, {**_draw_numbers(shape, rng), "attempt": attempt})
        ys = np.stack([y for _, _, y in spectra(t)])
        if np.all(np.isfinite(ys)) and ys.min() >= SPECTRUM_RANGE[0] and ys.max() <= SPECTRUM_RANGE[1]:
            return t
    raise RuntimeError(f"shape {shape.index}: no truth with spectra in {SPECTRUM_RANGE} in {MAX_ATTEMPTS} draws")


@dataclasses.dataclass(frozen=True)
class Case:
    """One fit of the battery: a truth, noise-free or noisy (seeded per truth)."""

    truth: Truth
    noisy: bool

    @property
    def name(self) -> str:
        return f"s{self.truth.shape.index:03d}t{self.truth.index}{'n' if self.noisy else 'c'}"

    @property
    def seed(self) -> list[int]:
        return [self.truth.shape.index, self.truth.index, 3]


def measurements(case: Case, clean: list[tuple[Geometry, float, np.ndarray]] | None = None) -> list[Measurement]:
    """The case's SYNTHETIC measurements on the fit grid: std 0.3 % of the noise-free value; values noise-free
    or with that Gaussian noise."""
    clean = spectra(case.truth) if clean is None else clean
    wl = case.truth.shape.wavelength_nm
    rng = np.random.default_rng(case.seed)
    out = []
    for i, (g, d, y) in enumerate(clean):
        values = y * (1.0 + NOISE_REL * rng.standard_normal(y.shape)) if case.noisy else y
        out.append(
            Measurement(
                wavelength_nm=wl,
                values=values,
                geometry=g,
                std=NOISE_REL * y,
                grain_size_um=d,
                sample={
                    "synthetic": True,
                    "generator": "benchmarks.recovery_box",
                    "case": case.name,
                    "noise": case.noisy,
                },
                provenance=Provenance(path=f"<synthetic {case.name} #{i} d={d:g}um>", sha256="", format="synthetic"),
            )
        )
    return out


def truth_quantities(truth: Truth) -> dict[str, np.ndarray]:
    """The truth as the fit reports it (on the grid, at d_ref): sigma_a, sigma_s_prime, albedo, eta, m_ref,
    beta and the law's exponent."""
    wl = truth.shape.wavelength_nm
    sa, ss = truth.sigma_a(wl), truth.sigma_s_prime(wl)
    q = {"sigma_a": sa, "sigma_s_prime": ss, "albedo": ss / (sa + ss)}
    for name in ("eta", "m_ref", "beta"):
        q[name] = np.asarray(truth.numbers[name])
    exponent = get_law(truth.shape.law).exponent
    if exponent is not None:
        q[exponent] = np.asarray(truth.numbers[exponent])
    return q
