"""Inputs of the export tests and benchmark (all SYNTHETIC).

* :func:`write_real_fit` / :func:`run_real_export`: a REAL fit. Spectra made with the forward model from the
  synthetic truth of :mod:`naraehon_fit.spectra.synth`, plus seeded Gaussian noise, fitted by
  :func:`naraehon_fit.fit_pigment`, given a short posterior by :func:`naraehon_fit.sample_posterior`, and
  written by :func:`naraehon_fit.save_fit` (what ``fit-pigment`` calls). Then the export command
  (``fit-pigment export``) runs on that fit.json in every format, and once from a scene file. The session
  fixture ``real_export`` (tests/conftest.py) does this once per test run.
* :func:`truth_fit_doc` / :func:`write_truth_fit`: fit.json-shaped files that hold the generator's truth (no
  fit). Every number in them has a closed-form source (synth's formulas), so a test can check exported
  coefficients against those formulas. They are also cheap, which the benchmark's 4-pigment library needs.
"""

from __future__ import annotations

import json
import os

import numpy as np

from naraehon_fit import synth

WL = np.arange(400.0, 701.0, 20.0)

# --- the real fit ---------------------------------------------------------------------------------------------

#: the synth truth that makes the spectra, and the series: grains 9, 11, 14 = 50, 15, 5 µm
REAL_SOURCE = "gunjo-artificial"
REAL_PIGMENT = "gunjo-artificial"  # the pigment name fit.json and the library carry
REAL_GRAINS = (9, 11, 14)
#: the fit grid: 8 wavelengths, 400-680 nm every 40 nm
REAL_GRID = {"start": 400.0, "stop": 680.0, "step": 40.0}
REAL_LAW = "power"  # darkening (d_ref/d)^k with k fitted: the render albedo then differs from the model's
#: eta and m_ref held fixed at the truth, so that grain 14 (d = d_ref: m = m_ref) is exactly the point of the
#: Mitsuba tables in BENCHMARKS.md (eta 1.73, Beckmann m 0.2). beta, k and the spectra are fitted.
REAL_FIXED = {"eta": 1.73, "m_ref": 0.2}
REAL_SEED = 0
#: a short emcee chain (not converged, and fit.json says so): enough to carry real posterior percentiles
REAL_POSTERIOR_STEPS = 40


def real_series():
    """The SYNTHETIC series of the real fit: ``predict_spectrum`` (the forward model, power law) of synth's
    gunjo-artificial truth on the fit grid for grains 9, 11, 14 at synth.GEOMETRY (45/0 deg, 0.5 mm spot),
    plus Gaussian noise of std 0.002 + 0.01 R (seed REAL_SEED); that std is given to the fit as the data's."""
    import jax

    from naraehon_fit import Geometry, Measurement, Provenance
    from naraehon_fit.physics.pigment import predict_spectrum

    wl = np.arange(REAL_GRID["start"], REAL_GRID["stop"] + 0.5 * REAL_GRID["step"], REAL_GRID["step"])
    geom = Geometry(**synth.GEOMETRY)
    truth = synth.truth_parameters(REAL_SOURCE, wl)
    sizes = synth.grain_sizes_um(REAL_SOURCE)
    d = np.asarray([sizes[g] for g in REAL_GRAINS])
    clean = np.asarray(jax.jit(jax.vmap(lambda dd: predict_spectrum(truth, geom, dd, REAL_LAW)))(d))
    rng = np.random.default_rng(REAL_SEED)
    out = []
    for g, dd, r in zip(REAL_GRAINS, d, clean):
        std = 0.002 + 0.01 * r
        how = (
            f"SYNTHETIC: predict_spectrum of naraehon_fit.spectra.synth truth '{REAL_SOURCE}' ({REAL_LAW} law), "
            f"grain {g} ({dd:g} µm), + N(0, (0.002 + 0.01 R)^2) noise, seed {REAL_SEED} "
            "(tests/_export_fixtures.py)"
        )
        out.append(
            Measurement(
                wl,
                r + std * rng.standard_normal(r.shape),
                geom,
                std=std,
                grain=g,
                grain_size_um=float(dd),
                sample={"pigment": REAL_PIGMENT, "synthetic": True, "label": how},
                provenance=Provenance(
                    path=f"<synthetic {REAL_SOURCE} #{g} seed {REAL_SEED}>", sha256="", format="synthetic"
                ),
            )
        )
    return out


def _save_fit(result, directory, posterior):
    try:
        from naraehon_fit import save_fit
    except ImportError:  # a tree without the public save_fit: the two calls fit-pigment itself makes
        from naraehon_fit.outputs.fitfile import fit_document, write_outputs

        doc = fit_document(result, posterior=None if posterior is None else posterior.to_json())
        return str(write_outputs(directory, doc, None)[-1])
    return str(save_fit(result, directory, posterior=posterior, plot=False, corner=False))


def write_real_fit(directory) -> str:
    """Fit :func:`real_series` and write ``directory/fit.json`` the way fit-pigment does; returns its path."""
    from naraehon_fit import PosteriorOptions, fit_pigment, sample_posterior
    from naraehon_fit.fit.options import FitOptions, ModelOptions
    from naraehon_fit.posterior.options import ConvergenceOptions

    result = fit_pigment(
        real_series(), ModelOptions(grain_law=REAL_LAW, fixed=REAL_FIXED), FitOptions(wavelength_nm=REAL_GRID)
    )
    post = sample_posterior(
        result,
        PosteriorOptions(
            walkers=32,
            seed=REAL_SEED,
            prior_draws=200,
            predictive_draws=20,
            convergence=ConvergenceOptions(max_steps=REAL_POSTERIOR_STEPS, check_every=10),
        ),
    )
    return _save_fit(result, os.fspath(directory), post)


#: the scene of the scene-driven export: two measured grains and one size in between (predicted by the fitted
#: law), RGB, the profile and swatch tables under another light and view
REAL_SCENE = f"""# scene for tests/_export_fixtures.py (SYNTHETIC fit)
renderer: mitsuba
colour: rgb
pigments:
  - name: {REAL_PIGMENT}
    grains: [14, 9]
    grain_sizes_um: [20]
tables: [profile, swatches]
swatch_geometry: {{incidence_deg: 30, view_deg: 10, azimuth_deg: 180}}
"""


def run_real_export(directory) -> dict:
    """:func:`write_real_fit`, then ``fit-pigment export`` on it: json (default), pbrt, mitsuba, blender, exr
    and the scene-driven export of REAL_SCENE. Returns the paths (``fit``, ``json``, one folder per format,
    ``scene`` and ``scene_file``) and the files each run wrote (``written``: format -> list)."""
    from naraehon_fit.outputs.export import export

    d = os.fspath(directory)
    fit = write_real_fit(os.path.join(d, "fit"))
    out = {"fit": fit, "json": os.path.join(d, "library.json"), "written": {}}
    out["written"]["json"] = export([fit], out["json"])
    for fmt in ("pbrt", "mitsuba", "blender", "exr"):
        out[fmt] = os.path.join(d, fmt)
        out["written"][fmt] = export([fit], out[fmt], fmt=fmt)
    from naraehon_fit.outputs.scene import load_scene

    out["scene_file"] = os.path.join(d, "scene.yaml")
    with open(out["scene_file"], "w", encoding="utf-8") as fh:
        fh.write(REAL_SCENE)
    out["scene"] = os.path.join(d, "scene")
    out["written"]["scene"] = export([fit], out["scene"], scene=load_scene(out["scene_file"]))
    return out


def shared_real_export(base) -> dict:
    """:func:`run_real_export` once for all processes sharing the folder ``base`` (pytest-xdist workers): the
    first to take the lock computes it into ``base/real_export`` and records the result; the others wait, then
    read that record."""
    import fcntl

    base = os.fspath(base)
    record = os.path.join(base, "real_export.json")
    with open(os.path.join(base, "real_export.lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if os.path.exists(record):
                with open(record, encoding="utf-8") as fh:
                    return json.load(fh)
            out = run_real_export(os.path.join(base, "real_export"))
            with open(record + ".tmp", "w", encoding="utf-8") as fh:
                json.dump(out, fh)
            os.replace(record + ".tmp", record)
            return out
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


# --- truth-holding fit.json files ------------------------------------------------------------------------------


def truth_fit_doc(pigment: str = "gunjo-artificial", wavelength_nm=WL) -> dict:
    t = synth.truth_dict(pigment)
    p = synth.truth_parameters(pigment, wavelength_nm)
    n = len(wavelength_nm)

    def q(value, unit, rel=0.05, fixed=False):
        v = np.asarray(value, dtype=float)
        s = np.abs(v) * rel
        if v.ndim:
            return {"value": v.tolist(), "sigma": s.tolist(), "determined": [True] * n, "unit": unit, "fixed": fixed}
        return {"value": float(v), "sigma": float(s), "determined": True, "unit": unit, "fixed": fixed}

    doc = {
        "converged": True,
        "pigment": t["pigment"] + "-synthetic",
        "note": "SYNTHETIC: fit.json-shaped fixture holding the truth of naraehon_fit.spectra.synth (no fit was run)",
        "model": {
            "grain_law": t["grain_law"],
            "d_ref_um": t["d_ref_um"],
            "beckmann_normalization": "unit",
            "eta_model": "scalar",
        },
        "wavelength_nm": list(map(float, wavelength_nm)),
        "parameters": {
            "sigma_a": q(p.sigma_a, "mm^-1"),
            "sigma_s_prime": q(p.sigma_s_prime, "mm^-1"),
            "eta": q(p.eta, "1", 0.01),
            "m_ref": q(p.m_ref, "1"),
            "beta": q(p.beta, "1"),
            "k": q(p.k, "1", 0.0, fixed=True),
            "gamma": q(p.gamma, "1"),
        },
        "spectra": [
            {"file": g["file"], "grain": g["grain"], "grain_size_um": g["grain_size_um"], "geometry": t["geometry"]}
            for g in t["grains"]
        ],
        "provenance": {"generator": "tests/_export_fixtures.py", "synthetic": True},
    }
    return doc


def write_truth_fit(directory, pigment: str = "gunjo-artificial", **kw) -> str:
    os.makedirs(directory, exist_ok=True)
    path = os.path.join(os.fspath(directory), "fit.json")
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(truth_fit_doc(pigment, **kw), fh)
    return path
