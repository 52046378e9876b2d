"""Writes the three analysis notebooks (outputs stripped) from the cell sources below.

    python notebooks/make_notebooks.py          # rewrites notebooks/0*.ipynb

Edit the cells here, not in the .ipynb files, so that the notebooks stay reviewable as code and their outputs
never reach git (tests/test_notebooks.py checks both: that the files match this script and that they hold no
outputs). The notebooks use only the public API of naraehon_fit (the test also checks that no cell imports a
private ``naraehon_fit._*`` module): whatever a notebook needs is a library function first.
"""

from __future__ import annotations

import pathlib
import sys

HERE = pathlib.Path(__file__).resolve().parent

# The first code cell of every notebook: find the repository and the data, pick an output folder.
SETUP = r"""
import os, pathlib, tempfile, warnings
import numpy as np
import matplotlib.pyplot as plt
import naraehon_fit as nf

# The repository (configs/, data/): $NARAEHON_REPO, else the checkout the package is installed from (editable).
REPO = pathlib.Path(os.environ.get("NARAEHON_REPO") or pathlib.Path(nf.__file__).resolve().parents[1])
# Real data (USGS splib07): $NARAEHON_DATA, else ../shared/data beside the repository (the configs' data_root).
DATA = pathlib.Path(os.environ.get("NARAEHON_DATA") or REPO.parent / "shared" / "data")
# Everything this notebook writes goes to $NARAEHON_NOTEBOOK_OUT or a fresh temporary folder, never the repository.
OUT = pathlib.Path(os.environ.get("NARAEHON_NOTEBOOK_OUT") or tempfile.mkdtemp(prefix="naraehon_nb_"))
OUT.mkdir(parents=True, exist_ok=True)
print("repository:", REPO, "| data:", DATA, "| output:", OUT)
"""


def _cells_01():
    return [
        (
            "md",
            r"""
# 01 — The spectra: synthetic series and the real USGS malachite grain series

What the measurements say before any fit. Two data sets:

* the **synthetic** example set in `data/measurements/synthetic/` (made by `naraehon_fit.synth` with the model
  itself, from the truth in `truth.json`; raw Ocean Optics counts with noise, reduced with their dark and white
  references — *not measurements*);
* the **real** USGS Spectral Library 7 malachite HS254 grain-size series (four sieve fractions, absolute
  reflectance), read from `../shared/data` (or `$NARAEHON_DATA`) through `configs/malachite_usgs.yaml`.

We plot the spectra, show their colours (colour-science, D65, CIE 1931 2°), and check the paper's two claims:
*finer grains are brighter* and *the reflectance peak moves with grain size*.""",
        ),
        ("code", SETUP),
        (
            "md",
            r"""
## Loading the series through their configs

`load_config(...).load_measurements()` reads every file with its dark/white references, its geometry and its
grain size (Table 1, or the size the config states where Table 1 has none). The synthetic configs are given
their data folder explicitly, so that `$NARAEHON_DATA` (which points at the real data) does not redirect them.""",
        ),
        (
            "code",
            r"""
SYNTH = REPO / "data" / "measurements" / "synthetic"
series = {}
for name in ("gunjo", "gunjo-natural", "gunryoku", "rokusho"):
    cfg = nf.load_config(REPO / "configs" / f"{name}.yaml", data_root=SYNTH)
    series[cfg.pigment] = cfg.load_measurements()

with warnings.catch_warnings():
    # the AVIRIS file's overlapping bands and its empty last band are dropped with a warning (see the config)
    warnings.simplefilter("ignore", nf.InputWarning)
    mal_cfg = nf.load_config(REPO / "configs" / "malachite_usgs.yaml")
    series[mal_cfg.pigment] = mal_cfg.load_measurements()

for name, ms in series.items():
    sizes = ", ".join(f"{m.grain_size_um:g}" for m in ms)
    print(f"{name:32s} {len(ms)} spectra, {ms[0].range_nm[0]:.0f}-{ms[0].range_nm[1]:.0f} nm, sizes (µm): {sizes}")""",
        ),
        (
            "md",
            r"""
## The spectra

Everything is put on one 5 nm grid over 400–700 nm with `Measurement.resample` (linear, never extrapolating), so
that the synthetic 1 nm data and the ~10 nm AVIRIS bands are compared alike. Colour encodes the grain size
(dark = coarse).""",
        ),
        (
            "code",
            r"""
GRID = np.arange(400.0, 701.0, 5.0)
on_grid = {name: [m.resample(GRID) for m in ms] for name, ms in series.items()}

fig, axes = plt.subplots(1, len(on_grid), figsize=(4.0 * len(on_grid), 3.4), sharey=False)
for ax, (name, ms) in zip(axes, on_grid.items()):
    sizes = np.array([m.grain_size_um for m in ms])
    shade = plt.cm.viridis(np.linspace(0.9, 0.1, len(ms)))
    for c, i in zip(shade, np.argsort(sizes)):
        ax.plot(GRID, ms[i].values, color=c, lw=1.2, label=f"{sizes[i]:g} µm")
    ax.set_title(name + ("" if "usgs" in name else " (SYNTHETIC)"), fontsize=9)
    ax.set_xlabel("wavelength (nm)")
    ax.legend(fontsize=6, frameon=False)
axes[0].set_ylabel("reflectance factor")
fig.tight_layout()""",
        ),
        (
            "md",
            r"""
## Colour swatches

colour-science turns each spectrum into CIE XYZ (D65, CIE 1931 2° observer; outside 400–700 nm the spectrum is
held at its end values) and then sRGB. One row per series, finest grain on the left.""",
        ),
        (
            "code",
            r'''
import colour

CMFS = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
D65 = colour.SDS_ILLUMINANTS["D65"]
SHAPE = colour.SpectralShape(360, 780, 5)


def xyz(m):
    """CIE XYZ (Y = 1 for a perfect reflector) of a spectrum on GRID, via colour-science."""
    sd = colour.SpectralDistribution(dict(zip(GRID, m.values)), name="sample")
    sd = sd.copy().extrapolate(SHAPE, extrapolator_kwargs={"method": "Constant"}).align(SHAPE)
    return colour.sd_to_XYZ(sd, CMFS, D65) / 100.0


colours = {}
for name, ms in on_grid.items():
    order = np.argsort([m.grain_size_um for m in ms])
    colours[name] = [(ms[i].grain_size_um, xyz(ms[i])) for i in order]

n_cols = max(len(v) for v in colours.values())
fig, ax = plt.subplots(figsize=(1.1 * n_cols + 2.5, 0.9 * len(colours) + 0.4))
for row, (name, items) in enumerate(colours.items()):
    for col, (d, XYZ) in enumerate(items):
        rgb = np.clip(colour.XYZ_to_sRGB(XYZ), 0.0, 1.0)
        ax.add_patch(plt.Rectangle((col, -row - 0.9), 0.92, 0.8, color=rgb))
        ax.text(col + 0.46, -row - 1.0, f"{d:g} µm", ha="center", va="top", fontsize=6)
ax.set_xlim(0, n_cols)
ax.set_ylim(-len(colours) - 0.2, 0.1)
ax.set_yticks([-r - 0.5 for r in range(len(colours))], list(colours), fontsize=8)
ax.set_xticks([])
ax.set_title("sRGB (D65, CIE 1931 2°), finest grain on the left", fontsize=9)
fig.tight_layout()''',
        ),
        (
            "md",
            r"""
## Peak wavelength and brightness against grain size

Brightness is the luminance Y (a perfect white is 1). The peak is the wavelength of the largest reflectance on
the 5 nm grid inside a window around the pigment's visible maximum (the artificial pigments also rise towards
700 nm, which is not a peak of the blue or green band). So a peak "moving" by less than 5 nm is not resolved here.""",
        ),
        (
            "code",
            r"""
WINDOW = (420.0, 620.0)  # the blue-green band of azurite and malachite
inside = (GRID >= WINDOW[0]) & (GRID <= WINDOW[1])

trend = {}
for name, ms in on_grid.items():
    d = np.array([m.grain_size_um for m in ms])
    Y = np.array([xyz(m)[1] for m in ms])
    peak = np.array([GRID[inside][np.argmax(m.values[inside])] for m in ms])
    o = np.argsort(d)
    trend[name] = (d[o], Y[o], peak[o])

fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
for name, (d, Y, peak) in trend.items():
    a1.plot(d, Y, "o-", label=name)
    a2.plot(d, peak, "o-", label=name)
for a in (a1, a2):
    a.set_xscale("log")
    a.set_xlabel("grain size (µm)")
a1.set_ylabel("luminance Y")
a2.set_ylabel(f"peak wavelength in {WINDOW[0]:.0f}-{WINDOW[1]:.0f} nm (nm)")
a1.legend(fontsize=7)
fig.tight_layout()""",
        ),
        (
            "md",
            r"""
## The paper's claims, checked on these data

1. *Finer is brighter*: Y should fall monotonically as the grain size grows.
2. *The peak moves*: the paper reports natural gunjo #9 peaking near 500 nm and #14 near 520 nm, i.e. a finer
   grain peaking at a **longer** wavelength.""",
        ),
        (
            "code",
            r"""
print(f"{'series':32s} {'finer brighter':>15s} {'Y (fine -> coarse)':>26s} {'peak (fine -> coarse), nm':>28s}")
for name, (d, Y, peak) in trend.items():
    mono = bool(np.all(np.diff(Y) < 0))
    print(f"{name:32s} {str(mono):>15s} {Y[0]:12.3f} -> {Y[-1]:.3f}   {peak[0]:12.0f} -> {peak[-1]:.0f}"
          f"   (all: {', '.join(f'{p:.0f}' for p in peak)})")""",
        ),
        (
            "md",
            r"""
### The peak of the synthetic series, without the noise

The synthetic set was generated with the model, so its noise-free spectra (`synth.make_series(noise=False)`,
the model evaluated at the truth) show what the model's grain laws can do to a peak. Here on a 1 nm grid:""",
        ),
        (
            "code",
            r"""
from naraehon_fit import synth

FINE = np.arange(WINDOW[0], WINDOW[1] + 0.5, 1.0)
clean, truth = synth.make_series("gunjo-artificial", noise=False, wavelength_nm=FINE)
for m in sorted(clean, key=lambda m: m.grain_size_um):
    print(f"#{m.grain:<3d} {m.grain_size_um:6g} µm: peak {FINE[np.argmax(m.values)]:.0f} nm, "
          f"max R = {m.values.max():.4f}")""",
        ),
        (
            "md",
            r"""
### What the data show

* **Finer is brighter** holds on every series, synthetic and real: the luminance Y falls monotonically with
  the grain size (the table above; for the USGS malachite Y roughly halves from the < 5 µm fines to the
  250–1200 µm fraction).
* **The peak moves**: on the synthetic set it does not. The noise-free spectra of all nine artificial gunjo
  grains peak at the same wavelength on a 1 nm grid: the synthetic truth uses the `scattering` grain law,
  which scales σ_s′ by one factor at all wavelengths, so under wide illumination the albedo's maximum, and the
  peak, stay put (only the finite 0.5 mm spot breaks this, by less than 1 nm; see
  `data/measurements/synthetic/README.md`). A noisy grain whose peak is one 5 nm step off is noise.
  The real malachite's peak does move, from ~530 nm for the coarse fractions to ~540 nm for the fines — finer
  peaks at a longer wavelength, the paper's direction — but by one AVIRIS band (~10 nm apart), which is the
  resolution of these data, not a measured shift. The ~20 nm shift the paper reports for natural gunjo #9 →
  #14 is something this model's grain laws cannot produce; it would need a wavelength-dependent grain law.""",
        ),
    ]


def _cells_02():
    return [
        (
            "md",
            r"""
# 02 — Fitting a pigment, its residuals, its posterior, and what the data determine

The synthetic artificial gunjo series (`configs/gunjo.yaml`: nine grains, #6–#14, generated with the
`scattering` law; SYNTHETIC data). To keep this notebook quick the fit uses a coarse 50 nm grid (7
wavelengths) and the posterior a chain far too short to converge: it shows the workflow, not a result. For the
real thing run `fit-pigment --config configs/gunjo.yaml`.""",
        ),
        ("code", SETUP),
        (
            "code",
            r"""
cfg = nf.load_config(REPO / "configs" / "gunjo.yaml", data_root=REPO / "data" / "measurements" / "synthetic")
measurements = cfg.load_measurements()
# the config's options, with a coarser wavelength grid (pydantic validates the change)
fit_options = nf.FitOptions.model_validate({**cfg.fit.model_dump(), "wavelength_nm": {"start": 400, "stop": 700, "step": 50}})
# the config's 12-coefficient B-spline for alpha' needs more than 7 wavelengths: one value per wavelength here
model = cfg.model.model_copy(update={"spectral_basis": "grid"})
print(model.grain_law, "law;", len(measurements), "grains;", fit_options.wavelength_nm)""",
        ),
        (
            "md",
            r"""
## The least-squares fit

`fit_pigment` fits one shared parameter set (α′(λ) per wavelength, σ_s′(λ) on a smooth basis, η, m_ref, β and
the grain law's γ) to the whole series, with Levenberg–Marquardt and Dogleg from the same start (the lower
cost is kept), on residuals weighted by the measurement std.""",
        ),
        (
            "code",
            r"""
result = nf.fit_pigment(measurements, model, fit_options)
print(f"converged: {result.converged}; {result.solver['steps']} steps; status: {result.solver['status']}; "
      f"seconds: " + ", ".join(f"{k} {v:.1f}" for k, v in result.timings.items()))
print(f"chi2 = {2 * result.cost:.1f} for {result.problem.n_data} points and {result.n_params} parameters; "
      f"rank {result.solver['rank']} of {result.n_params}")
print(f"\n{'parameter':10s} {'value':>12s} {'1 sigma':>12s}  unit")
for name, q in result.quantities.items():
    if np.ndim(q.value) == 0:
        s = "fixed" if q.fixed else ("undetermined" if not bool(q.determined) else f"{float(q.sigma):.3g}")
        print(f"{name:10s} {float(q.value):12.5g} {s:>12s}  {q.unit}")""",
        ),
        (
            "md",
            r"""
## The residuals

Data and model per grain (top) and the residuals in units of the measurement std (bottom): a good fit leaves
residuals of order 1 without structure in wavelength.""",
        ),
        (
            "code",
            r"""
prob = result.problem
wl = result.wavelength_nm
order = np.argsort(prob.d_um)
shade = plt.cm.viridis(np.linspace(0.9, 0.1, len(order)))
fig, (ax, axr) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1.4]})
for c, i in zip(shade, order):
    ax.plot(wl, prob.y[i], "o", ms=4, color=c)
    ax.plot(wl, result.model_spectra[i], "-", color=c, label=f"{prob.d_um[i]:g} µm")
    axr.plot(wl, (prob.y[i] - result.model_spectra[i]) * prob.weight[i], "o-", ms=3, color=c)
axr.axhline(0, color="k", lw=0.6)
ax.set_ylabel("reflectance factor")
axr.set_ylabel("(data - model) / std")
axr.set_xlabel("wavelength (nm)")
ax.legend(fontsize=7, ncol=3, frameon=False)
ax.set_title("gunjo, artificial (SYNTHETIC): data (points) and fit (lines)", fontsize=10)
fig.tight_layout()""",
        ),
        (
            "md",
            r"""
## Against the truth

The synthetic set knows its truth (`truth.json`, also `synth.truth_dict`): the fitted scalars with their 1σ
against it (a pull within ±3 is what the noise allows).""",
        ),
        (
            "code",
            r"""
from naraehon_fit import synth

truth = synth.truth_dict("gunjo-artificial")
print(f"truth: {truth['grain_law']} law, d_ref = {truth['d_ref_um']:g} µm (fit: {result.params.d_ref_um:g} µm)")
for name in ("eta", "m_ref", "beta", "gamma"):
    q = result.quantities[name]
    if q.fixed or not bool(q.determined):
        print(f"{name:6s} fitted {float(q.value):.4g} ({'fixed' if q.fixed else 'undetermined'}), truth {truth[name]:.4g}")
        continue
    print(f"{name:6s} fitted {float(q.value):.4g} ± {float(q.sigma):.2g}, truth {truth[name]:.4g}, "
          f"pull {(float(q.value) - truth[name]) / float(q.sigma):+.2f}")""",
        ),
        (
            "md",
            r"""
## The posterior

`sample_posterior` runs emcee from a small ball around the least-squares solution (the log-density jit-compiled
and vmapped over walkers). The chain here is capped at a few dozen steps, so it is reported as **not
converged**: that is the honest outcome of a chain this short, and the numbers below only illustrate the report.""",
        ),
        (
            "code",
            r"""
post_options = nf.PosteriorOptions.model_validate({
    "convergence": {"max_steps": 40, "check_every": 20},   # tiny, for the notebook's runtime
    "prior_draws": 200, "predictive_draws": 20, "seed": 0,
})
post = nf.sample_posterior(result, post_options, out_dir=OUT)
summary = post.to_json()
print(f"converged: {summary['converged']} ({summary['status']})")
print(f"{summary['steps']} steps x {summary['chains']} walkers, acceptance {summary['acceptance_fraction']:.2f}, "
      f"min ESS {summary['min_ess']:.0f}; seconds: " + ", ".join(f"{k} {v:.1f}" for k, v in summary["timings"].items()))
for name, q in summary["quantities"].items():
    if isinstance(q["median"], (int, float)):
        print(f"  {name:14s} {q['median']:.4g}  68%: [{q['p16']:.4g}, {q['p84']:.4g}] {q['unit']}")""",
        ),
        (
            "md",
            r"""
The corner plot of the non-spectral parameters and of α′ and σ_t′ at a few wavelengths (written by
`write_corner`, the same figure as `fit-pigment`'s `corner.png`).""",
        ),
        (
            "code",
            r"""
from IPython.display import Image, display

display(Image(filename=str(nf.write_corner(post, OUT / "corner.png"))))""",
        ),
        (
            "md",
            r"""
## The identifiability report, and what it means for a renderer

Two views of the same question, *which numbers did the data fix?*

* the least-squares fit: directions of the Jacobian with (numerically) zero singular value, and the quantities
  whose gradient lies along them or that the data press against a bound of their range ("undetermined", "at a
  bound"), or whose 1σ exceeds half their value ("poorly determined");
* the posterior: quantities whose posterior is hardly narrower than their prior ("set by the prior"),
  strongly correlated pairs, singular directions of the Fisher information, parameters at a bound.""",
        ),
        (
            "code",
            r"""
print("least squares, undetermined:     ", result.undetermined() or "none")
print("least squares, at a bound:       ", result.at_bounds() or "none")
print("least squares, poorly determined:", result.poorly_determined() or "none")
ident = summary["identifiability"]
print("posterior, set by the prior:     ", ident["set_by_prior"] or "none")
if "common_scale" in ident:
    cs = ident["common_scale"]
    print(f"  the common length scale of sigma_a and sigma_s': posterior/prior width "
          f"{cs['posterior_over_prior_width']:.2f} -> set by the prior: {cs['set_by_prior']}")
print("posterior, |corr| >", ident["corr_threshold"], ":", ident["n_correlated_pairs"], "pair(s)",
      [(p["a"], p["b"], round(p["corr"], 3)) for p in ident["correlated_pairs"][:5]])
print("Fisher information, singular directions:", len(ident["fisher"]["singular_directions"]))
print("at a bound:", [(b["parameter"], b["bound"]) for b in ident["at_bound"]] or "none")""",
        ),
        (
            "md",
            r"""
**Reading it for a renderer.** Under illumination wider than the diffusion length, the reflectance depends on
σ_a and σ_s′ only through the albedo α′ = σ_s′/σ_t′ (and η): the *colour* of the pigment is fixed by the data,
its *length scale* (how far light travels under the surface, i.e. how much a sharp edge blurs) is not, unless a
finite spot, the grain law across sizes, or a prior fixes it (MODEL.md). This series was measured with a 0.5 mm
spot, comparable to the diffusion length, so here the data carry some length information; where the report
says the common scale is "set by the prior", a renderer should:

* take α′(λ) (or the library's RGB albedo) as measured;
* treat σ_t′ (the blur radius) as an assumption — the prior ties the mean free path to a few grain sizes — and
  choose it for the scene rather than trust it;
* expect η and the roughness m to be the best-constrained scalars (they set the specular lobe and ρ_dt), and
  prefer posterior percentiles to a least-squares 1σ when sampling materials.

With a chain this short none of these numbers is a result: run `fit-pigment` with the default posterior
settings (it samples until N > 50 τ) for that.""",
        ),
    ]


def _cells_03():
    return [
        (
            "md",
            r"""
# 03 — Grain laws on the real malachite series, an unmeasured grain, and an export for renderers

The USGS malachite HS254 series (real measurements; four sieve fractions, their representative sizes assumed
as `configs/malachite_usgs.yaml` explains). The fits use a 30 nm grid (11 wavelengths) to keep this notebook
quick; the config's own grid is 10 nm.""",
        ),
        ("code", SETUP),
        (
            "code",
            r"""
with warnings.catch_warnings():
    warnings.simplefilter("ignore", nf.InputWarning)  # the AVIRIS overlap and the empty last band, see the config
    cfg = nf.load_config(REPO / "configs" / "malachite_usgs.yaml")
    measurements = cfg.load_measurements()
fit_options = nf.FitOptions.model_validate({**cfg.fit.model_dump(), "wavelength_nm": {"start": 400, "stop": 700, "step": 30}})
for m in measurements:
    print(f"{m.sample['label']:24s} {m.grain_size_um:6g} µm   ({m.sample.get('grain_size_note', '')})")""",
        ),
        (
            "md",
            r"""
## Comparing the grain laws

`compare_laws` fits the three laws to the same data, best (lowest BIC) first:

* `paper`: R_d × (d_ref/d), the paper's R_d/σ_p;
* `power`: R_d × (d_ref/d)^k, k fitted;
* `scattering`: σ_s′ ∝ (d_ref/d)^γ, γ fitted, no darkening factor.

A law that only scales R_d cannot move a spectral peak; `scattering` changes the albedo with the size.
Look at the roughness exponent β as well. At the (assumed) 30°/0° geometry the half vector lies 15° from the
normal, so the rough boundary's glint is largest near m = tan 15° ≈ 0.27 and fades for rougher or smoother
surfaces: the roughness law shows in the data as a white, desaturating addition, and three or four fractions
constrain it only weakly. That is why the shipped config fixes β = −1 (chosen from the full series; see its
comments). A β at its bound (±3) in a free fit means the fit pushed the roughness law as far as it may go; the
Beckmann m that such a fit predicts for coarse grains (`roughness_m` in the export below) is then not a
measured quantity.""",
        ),
        (
            "code",
            r"""
laws = nf.compare_laws(measurements, cfg.model, fit_options)
print(f"{'law':12s} {'cost':>10s} {'BIC':>10s} {'params':>7s} {'median dE2000':>14s} {'max dE2000':>11s} {'steps':>6s}")
for law, r in laws:
    if isinstance(r, nf.FitResult):
        de = nf.delta_e2000(r.wavelength_nm, r.model_spectra, r.problem.y)  # CIEDE2000, D65 / CIE 1931 2°
        print(f"{law:12s} {r.cost:10.4g} {r.bic:10.4g} {r.n_params:7d} {np.median(de):14.3f} {np.max(de):11.3f}"
              f" {r.solver['steps']:6d}")
    else:
        print(f"{law:12s} failed: {r}")
print("\nthe scalars of each law (value, and whether the least-squares covariance determines it):")
for law, r in laws:
    if isinstance(r, nf.FitResult):
        print(f"  {law:11s}", "  ".join(f"{k} = {float(q.value):.4g}{'' if bool(q.determined) else ' (undetermined)'}"
                                        for k, q in r.quantities.items() if np.ndim(q.value) == 0 and not q.fixed))""",
        ),
        (
            "md",
            r"""
### Which law to carry forward

A BIC difference below 2 is not evidence for one model over another (Kass & Raftery 1995). Among the laws
within 2 of the lowest BIC we carry forward, for the prediction and the export below, the first whose scalar
parameters are all determined by the data; if there is none, the lowest-BIC law.""",
        ),
        (
            "code",
            r"""
fitted = [(law, r) for law, r in laws if isinstance(r, nf.FitResult)]
tied = [(law, r) for law, r in fitted if r.bic - fitted[0][1].bic < 2.0]


def scalars_determined(r):
    return all(bool(q.determined) for q in r.quantities.values() if np.ndim(q.value) == 0 and not q.fixed)


best_law, best = next(((law, r) for law, r in tied if scalars_determined(r)), fitted[0])
print("lowest BIC:", fitted[0][0], "| within dBIC < 2:",
      ", ".join(f"{law} ({r.bic - fitted[0][1].bic:+.1f})" for law, r in tied), "| carried forward:", best_law)""",
        ),
        (
            "code",
            r"""
fig, axes = plt.subplots(1, len(laws), figsize=(4.2 * len(laws), 3.4), sharey=True)
for ax, (law, r) in zip(axes, laws):
    if not isinstance(r, nf.FitResult):
        ax.set_title(f"{law}: failed")
        continue
    p = r.problem
    shade = plt.cm.viridis(np.linspace(0.9, 0.1, len(p.d_um)))
    for c, i in zip(shade, np.argsort(p.d_um)):
        ax.plot(r.wavelength_nm, p.y[i], "o", ms=3, color=c)
        ax.plot(r.wavelength_nm, r.model_spectra[i], "-", color=c, label=f"{p.d_um[i]:g} µm")
    ax.set_title(f"{law} (BIC {r.bic:.4g})", fontsize=9)
    ax.set_xlabel("wavelength (nm)")
axes[0].set_ylabel("reflectance factor")
axes[0].legend(fontsize=7, frameon=False)
fig.tight_layout()""",
        ),
        (
            "md",
            r"""
## Predicting a grain that was never measured

Iwa-enogu are sold by grain number; Table 1 gives the mean size of #7–#14. The law carried forward predicts the spectrum
of any size: here #9 (50 µm) and #12 (10 µm), which fall between the measured fractions. `predict` accepts a
`FitResult`, a `FittedModel` or a `fit.json` path.""",
        ),
        (
            "code",
            r"""
fig, ax = plt.subplots(figsize=(7, 4))
p = best.problem
for i in np.argsort(p.d_um):
    ax.plot(best.wavelength_nm, p.y[i], "o", ms=3, color="0.6")
    ax.plot(best.wavelength_nm, best.model_spectra[i], "-", color="0.6", lw=0.8)
for grain, colour_ in ((12, "tab:green"), (9, "tab:olive")):
    d = nf.grain_size_um(grain)
    spectrum = nf.predict(best, d)
    ax.plot(best.wavelength_nm, spectrum, "-", lw=2, color=colour_, label=f"#{grain} = {d:g} µm (predicted)")
ax.set_xlabel("wavelength (nm)")
ax.set_ylabel("reflectance factor")
ax.set_title(f"malachite HS254: measured fractions (grey) and predicted grains, {best_law} law", fontsize=9)
ax.legend(fontsize=8)
fig.tight_layout()""",
        ),
        (
            "md",
            r"""
## Exporting a library for renderers

`save_fit` writes the `fit.json` (and `fit.png`) that `fit-pigment` writes, here with the law comparison in it;
`export` is `fit-pigment export`: fits into the JSON parameter library, renderer files and OpenEXR tables. A
scene file says what is needed, so only that is computed: here the malachite at its measured fractions plus
grains #9 and #12, RGB colour, and the swatch previews.""",
        ),
        (
            "code",
            r"""
fit_json = nf.save_fit(best, OUT / "malachite", comparison=laws, config_path=cfg.path)
print("wrote", fit_json)
scene = OUT / "scene.yaml"
scene.write_text(
    f"renderer: exr\ncolour: rgb\ntables: [swatches]\n"
    f"pigments:\n  - name: {cfg.pigment}\n    grain_sizes_um: [2.5, 19.2, 136, 548]\n    grains: [9, 12]\n"
)
written = nf.export(fit_json, OUT / "export", format="exr", scene=scene)
print(sorted(p.name for p in written))""",
        ),
        (
            "code",
            r"""
from naraehon_fit import library

lib = library.load(OUT / "export" / "library.json")
print(lib.pigments)
for g in lib.pigment(cfg.pigment)["grains"]:
    print(f"grain {g['grain']!s:>4s} {g['grain_size_um']:6g} µm: m = {g['roughness_m']:.3f}, "
          f"rgb albedo = {np.round(g['rgb']['albedo'], 4).tolist()}")""",
        ),
        (
            "md",
            r"""
## The swatches, read back from the EXR

The preview is a linear-sRGB float EXR (scene-referred, 1 = perfect white), one tile per grain, the tile order
in its header. Read it with OpenEXR and display it with the sRGB transfer function (colour-science).""",
        ),
        (
            "code",
            r"""
import colour
import OpenEXR

exr = OpenEXR.File(str(OUT / "export" / "swatches.exr"))
header = exr.header()
linear = np.asarray(exr.channels()["RGB"].pixels, dtype=np.float64)
print(linear.shape, header["swatch_tiles"])
fig, ax = plt.subplots(figsize=(1.2 * linear.shape[1] / header["tile_px"] + 1, 1.8))
ax.imshow(np.clip(colour.cctf_encoding(np.clip(linear, 0, 1), "sRGB"), 0, 1), interpolation="nearest")
ax.set_xticks([(j + 0.5) * header["tile_px"] for j in range(len(header["swatch_tiles"]))],
              [t.split(":", 1)[1].split("@")[1] for t in header["swatch_tiles"]], fontsize=7)
ax.set_yticks([])
ax.set_title("malachite HS254 swatches from swatches.exr (finer is brighter)", fontsize=9)
fig.tight_layout()""",
        ),
        (
            "md",
            r"""
## Notes

* Everything above is the public API of `naraehon_fit` (`compare_laws`, `delta_e2000`, `predict`, `save_fit`,
  `export`, `library.load`); `save_fit` and `export` are what the `fit-pigment` and `fit-pigment export`
  commands call, so the files are the same as the command line's.
* The fits here use a 30 nm grid; `fit-pigment --config configs/malachite_usgs.yaml --compare-laws` fits the
  config's 10 nm grid.""",
        ),
    ]


NOTEBOOKS = {
    "01_spectra.ipynb": _cells_01,
    "02_fit_and_posterior.ipynb": _cells_02,
    "03_grain_mapping_and_export.ipynb": _cells_03,
}


def build(name: str):
    """The notebook ``name`` as an nbformat v4 node, outputs empty, execution counts null."""
    import nbformat

    nb = nbformat.v4.new_notebook()
    nb.metadata = {
        "kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
        "language_info": {"name": "python"},
    }
    cells = []
    for i, (kind, src) in enumerate(NOTEBOOKS[name]()):
        src = src.strip("\n")
        cell = nbformat.v4.new_markdown_cell(src) if kind == "md" else nbformat.v4.new_code_cell(src)
        cell.id = f"c{i:02d}"  # stable ids: regenerating gives the same bytes
        cells.append(cell)
    nb.cells = cells
    return nb


def render(name: str) -> str:
    import nbformat

    return nbformat.writes(build(name)) + "\n"


def main(argv=None) -> int:
    import os
    import tempfile

    for name in NOTEBOOKS:
        path = HERE / name
        text = render(name)
        fd, tmp = tempfile.mkstemp(dir=HERE, suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
