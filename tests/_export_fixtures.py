"""fit.json-shaped files for the export tests, made from the SYNTHETIC truth of naraehon_fit.synth (no fitting:
the parameters are the generator's truth, so every exported number has a known source)."""

from __future__ import annotations

import json
import os

import numpy as np

from naraehon_fit import synth

WL = np.arange(400.0, 701.0, 20.0)


def truth_fit_doc(pigment: str = "gunjo-artificial", wavelength_nm=WL, *, posterior: bool = False) -> dict:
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
        "synthetic": True,
        "note": "SYNTHETIC: fit.json-shaped fixture holding the truth of naraehon_fit.synth (no fit was run)",
        "model": {"grain_law": t["grain_law"], "d_ref_um": t["d_ref_um"], "beckmann_normalization": "unit",
                  "eta_model": "scalar"},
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
    doc["parameters"]["sigma_a"]["determined"][0] = False  # one flagged wavelength, to see it carried through
    doc["parameters"]["sigma_a"]["sigma"][0] = None
    if posterior:
        doc["posterior"] = {"parameters": {"eta": {"p16": float(p.eta) - 0.01, "p50": float(p.eta),
                                                   "p84": float(p.eta) + 0.01}}}
    return doc


def write_truth_fit(directory, pigment: str = "gunjo-artificial", **kw) -> str:
    os.makedirs(directory, exist_ok=True)
    path = os.path.join(os.fspath(directory), "fit.json")
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(truth_fit_doc(pigment, **kw), fh)
    return path
