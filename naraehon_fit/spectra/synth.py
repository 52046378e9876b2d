"""The SYNTHETIC example set: the paper's sample list as Ocean Optics-style raw-count files, from stated truth.

``python -m naraehon_fit.synth [--out DIR] [--seed N]`` (or ``naraehon-synth``) writes, deterministically from
the seed, ``data/measurements/synthetic/``: for each series (natural gunjo #9, #14; natural rokusho #5, #14;
artificial gunjo #6-#14; artificial gunryoku #6, #7, #9, #10, #11, #13) one OceanView-style raw-counts file per
grain, a dark and a white reference per series, the white standard's reflectance, and ``truth.json``.

How a file is made (everything here is an assumption of the generator, not a measurement):

1. Truth parameters per pigment (:data:`TRUTH`): sigma_a(lambda) = a0 + sum_j A_j exp(-((lambda - c_j)/w_j)^2/2)
   (mm^-1), sigma_s'(lambda) at d_ref = s0 (lambda/550 nm)^-b (mm^-1), eta, m_ref, beta, k, gamma, the grain
   law, d_ref = the finest grain of the series.
2. The reflectance factor R(lambda) of each grain size from :func:`naraehon_fit.physics.pigment.predict_spectrum` (the
   function the fitter fits), geometry 45 deg incidence / 0 deg view, 0.5 mm spot radius (the paper's 1 mm
   pinhole; its angles are not given: 45/0 is an ASSUMPTION). No instrument scale (scale 1).
3. Counts of a simulated halogen-lamp + CCD spectrometer, 350-1000 nm at 1 nm: dark D = bias + dark current +
   fixed pattern; white W = D + L(lambda) R_white(lambda); sample S = D + L(lambda) R(lambda), L the lamp x
   detector response (3000 K Planck x a silicon-CCD response). Noise: Gaussian with the variance of
   :class:`naraehon_fit.spectra.counts.CountsNoise` (shot noise, 1 e-/count, plus 15 counts read noise, averaged
   over the scans of each file: 10 for samples, 50 for references). Counts are written with 2 decimals.

Reading a sample back with its dark and white gives (S - D)/(W - D) R_white = R plus noise, with the standard
deviation propagated from the same noise model (:func:`naraehon_fit.spectra.counts.reduce_counts`).
"""

from __future__ import annotations

import argparse
import json
import pathlib
from collections.abc import Sequence
from typing import Any

import jax.numpy as jnp
import numpy as np

from naraehon_fit.files import write_text_atomic
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.grains import grain_size_table
from naraehon_fit.physics.pigment import PigmentParameters, predict_spectrum
from naraehon_fit.spectra.counts import CountsNoise, reduce_counts
from naraehon_fit.spectra.measurement import Measurement, Provenance

__all__ = [
    "GEOMETRY",
    "NOISE",
    "SERIES",
    "TRUTH",
    "grain_sizes_um",
    "main",
    "make_series",
    "sigma_a_truth",
    "sigma_s_truth",
    "truth_dict",
    "truth_parameters",
    "white_reflectance",
    "write_example_set",
]

#: native wavelength grid of the simulated spectrometer, nm (1 nm steps: a simplification of a real CCD's
#: ~0.3-0.4 nm, unevenly spaced pixels).
NATIVE_NM = (350.0, 1000.0, 1.0)

#: the goniophotometer (paper section 3): 1 mm pinhole -> 0.5 mm spot radius; 45/0 degrees is an ASSUMPTION.
GEOMETRY = {
    "incidence_deg": 45.0,
    "view_deg": 0.0,
    "azimuth_deg": 180.0,
    "spot_radius_mm": 0.5,
    "kind": "bidirectional",
}

#: counts noise model (electrons per count, read noise, electronic bias; scans averaged per file kind).
NOISE = {"gain_e_per_count": 1.0, "read_noise_counts": 15.0, "bias_counts": 1500.0}
SCANS = {"sample": 10, "dark": 50, "white": 50}
INTEGRATION_S = 0.1
WHITE_PEAK_COUNTS = 45000.0  # W - D at the response maximum
DARK_CURRENT_COUNTS = 40.0

#: grain sizes (µm) the generator and the shipped configs use where Table 1 has none (ASSUMPTIONS: a
#: continuation of Table 1's roughly geometric progression 100, 70, 50 ... towards coarser grains).
ASSUMED_SIZES_UM = {5: 170.0, 6: 130.0}

# Truth parameters. Absorption bands: azurite (Cu2+ in carbonate) absorbs in the orange-red and weakly in the
# violet, transmitting blue (reflectance peak ~470-500 nm); malachite absorbs in the red and the blue-violet,
# transmitting green (~520-540 nm). The artificial pigments' absorption falls off beyond ~650 nm, so their
# reflectance rises towards 700 nm. sigma_s' at d_ref of a 5 µm powder ~100 mm^-1; under the scattering law
# sigma_s' ~ d^-gamma with gamma = 1 (geometric optics: scattering cross-section per volume ~ 1/d).
TRUTH: dict[str, dict[str, Any]] = {
    "gunjo-artificial": {
        "mineral": "azurite (artificial stand-in)",
        "grains": [6, 7, 8, 9, 10, 11, 12, 13, 14],
        "file_stem": "gunjo_a",
        "law": "scattering",
        "sigma_a": {"a0": 0.03, "bands": [[8.0, 405.0, 40.0], [40.0, 610.0, 45.0]]},
        "sigma_s_prime": {"s0": 90.0, "b": 0.5},
        "eta": 1.73,
        "m_ref": 0.2,
        "beta": 0.3,
        "k": 1.0,
        "gamma": 1.0,
    },
    "gunjo-natural": {
        "mineral": "azurite",
        "grains": [9, 14],
        "file_stem": "gunjo_n",
        "law": "scattering",
        "sigma_a": {"a0": 0.04, "bands": [[10.0, 420.0, 40.0], [45.0, 660.0, 80.0]]},
        "sigma_s_prime": {"s0": 110.0, "b": 0.5},
        "eta": 1.73,
        "m_ref": 0.25,
        "beta": 0.3,
        "k": 1.0,
        "gamma": 1.0,
    },
    "rokusho-natural": {
        "mineral": "malachite",
        "grains": [5, 14],
        "file_stem": "rokusho_n",
        "law": "power",
        "sigma_a": {"a0": 0.05, "bands": [[20.0, 440.0, 45.0], [50.0, 740.0, 90.0]]},
        "sigma_s_prime": {"s0": 110.0, "b": 0.5},
        "eta": 1.85,
        "m_ref": 0.25,
        "beta": 0.3,
        "k": 0.7,
        "gamma": 1.0,
    },
    "gunryoku-artificial": {
        "mineral": "malachite (artificial stand-in)",
        "grains": [6, 7, 9, 10, 11, 13],
        "file_stem": "gunryoku_a",
        "law": "scattering",
        "sigma_a": {"a0": 0.03, "bands": [[18.0, 445.0, 40.0], [40.0, 640.0, 45.0]]},
        "sigma_s_prime": {"s0": 90.0, "b": 0.5},
        "eta": 1.85,
        "m_ref": 0.2,
        "beta": 0.3,
        "k": 1.0,
        "gamma": 1.0,
    },
}
SERIES = tuple(TRUTH)


def _canonical(name: str) -> str:
    n = name.lower().removesuffix("-synthetic").removesuffix("_synthetic")
    aliases = {"gunjo": "gunjo-artificial", "rokusho": "rokusho-natural", "gunryoku": "gunryoku-artificial"}
    n = aliases.get(n, n)
    if n not in TRUTH:
        raise ValueError(f"unknown synthetic pigment {name!r}: valid names are {sorted(TRUTH)}")
    return n


def native_wavelengths_nm() -> np.ndarray:
    a, b, s = NATIVE_NM
    return a + s * np.arange(round((b - a) / s) + 1)


def grain_sizes_um(pigment: str) -> dict[int, float]:
    """Grain number -> size (µm) of a series: Table 1, or :data:`ASSUMED_SIZES_UM` for #5 and #6."""
    table = grain_size_table()
    return {g: float(table[g]) if g in table else ASSUMED_SIZES_UM[g] for g in TRUTH[_canonical(pigment)]["grains"]}


def sigma_a_truth(pigment: str, wavelength_nm) -> np.ndarray:
    t = TRUTH[_canonical(pigment)]["sigma_a"]
    wl = np.asarray(wavelength_nm, dtype=np.float64)
    out = np.full(wl.shape, t["a0"])
    for amp, centre, width in t["bands"]:
        out = out + amp * np.exp(-0.5 * ((wl - centre) / width) ** 2)
    return out


def sigma_s_truth(pigment: str, wavelength_nm) -> np.ndarray:
    t = TRUTH[_canonical(pigment)]["sigma_s_prime"]
    wl = np.asarray(wavelength_nm, dtype=np.float64)
    return t["s0"] * (wl / 550.0) ** (-t["b"])


def truth_parameters(pigment: str, wavelength_nm):
    """The truth as :class:`naraehon_fit.PigmentParameters` on any wavelength grid (nm)."""
    name = _canonical(pigment)
    t = TRUTH[name]
    return PigmentParameters(
        sigma_a=jnp.asarray(sigma_a_truth(name, wavelength_nm)),
        sigma_s_prime=jnp.asarray(sigma_s_truth(name, wavelength_nm)),
        eta=jnp.asarray(t["eta"]),
        m_ref=jnp.asarray(t["m_ref"]),
        beta=jnp.asarray(t["beta"]),
        k=jnp.asarray(t["k"]),
        gamma=jnp.asarray(t["gamma"]),
        d_ref_um=min(grain_sizes_um(name).values()),
    )


def truth_dict(pigment: str) -> dict[str, Any]:
    """Everything needed to recompute the synthetic spectra without this module's arrays."""
    name = _canonical(pigment)
    t = TRUTH[name]
    wl = native_wavelengths_nm()
    sizes = grain_sizes_um(name)
    return {
        "pigment": name,
        "synthetic": True,
        "mineral": t["mineral"],
        "grain_law": t["law"],
        "beckmann_normalization": "unit",
        "d_ref_um": min(sizes.values()),
        "eta": t["eta"],
        "m_ref": t["m_ref"],
        "beta": t["beta"],
        "k": t["k"],
        "gamma": t["gamma"],
        "instrument_scale": 1.0,
        "sigma_a_formula": "a0 + sum_j A_j exp(-0.5 ((lambda_nm - c_j)/w_j)^2) [mm^-1], bands = [A_j, c_j, w_j]",
        "sigma_a_parameters": t["sigma_a"],
        "sigma_s_prime_formula": "s0 (lambda_nm / 550)^-b [mm^-1] at d_ref_um",
        "sigma_s_prime_parameters": t["sigma_s_prime"],
        "geometry": dict(GEOMETRY),
        "geometry_note": "spot radius from the paper's 1 mm pinhole; 45 deg incidence / 0 deg view is an assumption",
        "grains": [
            {
                "grain": g,
                "grain_size_um": d,
                "file": f"{t['file_stem']}_{g:02d}.txt",
                "grain_size_assumed": g in ASSUMED_SIZES_UM,
            }
            for g, d in sizes.items()
        ],
        "dark": f"dark_{t['file_stem']}.txt",
        "white": f"white_{t['file_stem']}.txt",
        "wavelength_nm": wl.tolist(),
        "sigma_a_mm": sigma_a_truth(name, wl).tolist(),
        "sigma_s_prime_mm": sigma_s_truth(name, wl).tolist(),
    }


# ---------------------------------------------------------------------------------------------------------------
# the simulated instrument
def white_reflectance(wavelength_nm) -> np.ndarray:
    """Reflectance of the (synthetic) white standard: a PTFE-like 0.99 falling slightly towards the UV."""
    wl = np.asarray(wavelength_nm, dtype=np.float64)
    return 0.99 - 0.02 * np.exp(-(wl - 350.0) / 60.0)


def lamp_response_counts(wavelength_nm) -> np.ndarray:
    """Counts per unit reflectance: 3000 K Planck radiance x a silicon CCD response, peak WHITE_PEAK_COUNTS/R_w."""
    wl = np.asarray(wavelength_nm, dtype=np.float64)
    lam = wl * 1e-9
    c2 = 1.438777e-2  # m K
    planck = lam**-5 / np.expm1(c2 / (lam * 3000.0))
    ccd = np.exp(-0.5 * ((wl - 600.0) / 160.0) ** 2)
    x = planck * ccd
    grid = native_wavelengths_nm()
    lg = grid * 1e-9
    xmax = np.max(lg**-5 / np.expm1(c2 / (lg * 3000.0)) * np.exp(-0.5 * ((grid - 600.0) / 160.0) ** 2))
    return WHITE_PEAK_COUNTS * x / xmax


def _noise():
    return CountsNoise(**NOISE)


def _rng(seed: int, pigment: str) -> np.random.Generator:
    return np.random.default_rng([int(seed), SERIES.index(_canonical(pigment))])


def _simulate_counts(pigment: str, seed: int, noise: bool):
    """True and recorded counts of dark, white and every sample of a series (dict), on the native grid."""
    name = _canonical(pigment)
    wl = native_wavelengths_nm()
    rng = _rng(seed, name)
    params = truth_parameters(name, wl)
    geom = Geometry(**GEOMETRY)
    L = lamp_response_counts(wl)
    fixed_pattern = rng.normal(0.0, 8.0, wl.shape)  # per-pixel dark offset, same in every file of the series
    D_true = NOISE["bias_counts"] + DARK_CURRENT_COUNTS + fixed_pattern
    W_true = D_true + L * white_reflectance(wl)
    model = _noise()

    def record(x, scans):
        if not noise:
            return x.copy()
        return x + rng.normal(0.0, 1.0, x.shape) * np.sqrt(model.variance(x, scans))

    D = record(D_true, SCANS["dark"])
    W = record(W_true, SCANS["white"])
    samples = {}
    for g, d in grain_sizes_um(name).items():
        R = np.asarray(predict_spectrum(params, geom, d, TRUTH[name]["law"], "unit"), dtype=np.float64)
        S_true = D_true + L * R
        samples[g] = {"R_true": R, "S": record(S_true, SCANS["sample"]), "grain_size_um": d}
    return wl, D, W, samples


def make_series(pigment_name: str, *, noise: bool = True, seed: int = 0, wavelength_nm: Sequence[float] | None = None):
    """The synthetic series of one pigment in memory: ``(list[Measurement], truth dict)``.

    ``noise=True``: the values are what reading the shipped files gives (counts with noise, reduced with their
    dark and white, std propagated), without the 2-decimal rounding of the files. ``noise=False``: the values are
    exactly :func:`predict_spectrum` of the truth, with the std the noise model gives the noise-free counts.
    ``wavelength_nm``: a grid (nm) to resample onto (linear; within 350-1000 nm); default the native 1 nm grid.
    """
    name = _canonical(pigment_name)
    wl, D, W, samples = _simulate_counts(name, seed, noise)
    rw = white_reflectance(wl)
    scans = (SCANS["sample"], SCANS["dark"], SCANS["white"])
    truth = truth_dict(name)
    out = []
    for g, s in samples.items():
        R, std = reduce_counts(s["S"], D, W, rw, noise=_noise(), scans=scans)
        if not noise:
            R = s["R_true"]
        m = Measurement(
            wavelength_nm=wl,
            values=R,
            std=std,
            geometry=Geometry(**GEOMETRY),
            grain=g,
            grain_size_um=s["grain_size_um"],
            sample={"pigment": name, "synthetic": True, "noise": bool(noise), "seed": int(seed)},
            provenance=Provenance(path=f"<synthetic {name} #{g} seed {seed}>", sha256="", format="synthetic"),
        )
        if wavelength_nm is not None:
            m = m.resample(np.asarray(wavelength_nm, dtype=np.float64))
        out.append(m)
    return out, truth


# ---------------------------------------------------------------------------------------------------------------
# writing the files (they name the generator by its public name, naraehon_fit.synth)
def _oceanview_text(kind: str, title: str, wl: np.ndarray, counts: np.ndarray, scans: int, serial: str) -> str:
    lines = [
        f"Data from {title} Node",
        "",
        "# SYNTHETIC DATA, NOT A MEASUREMENT: generated by naraehon_fit.synth (python -m naraehon_fit.synth)",
        f"# {kind}: simulated raw counts of a halogen-lamp goniophotometer, forward model predict_spectrum",
        "# and truth parameters in truth.json; noise: shot (1 e-/count) + 15 counts read noise",
        "Date: Thu Jan 01 00:00:00 UTC 2026",
        "User: naraehon_fit.synth (SYNTHETIC)",
        f"Spectrometer: {serial}",
        "Trigger mode: 0",
        f"Integration Time (sec): {INTEGRATION_S:.6E}",
        f"Scans to average: {scans}",
        "Electric dark correction enabled: false",
        "Nonlinearity correction enabled: false",
        "Boxcar width: 0",
        "XAxis mode: Wavelengths",
        f"Number of Pixels in Spectrum: {wl.size}",
        ">>>>>Begin Spectral Data<<<<<",
    ]
    lines += [f"{w:.2f}\t{c:.2f}" for w, c in zip(wl, counts)]
    return "\n".join(lines) + "\n"


def write_example_set(out_dir: str | pathlib.Path, seed: int = 0) -> list[pathlib.Path]:
    """Write every series' files, the white-standard reflectance and truth.json into ``out_dir``
    (atomically, file by file). Returns the paths written."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []

    def put(fname: str, text: str):
        write_text_atomic(out / fname, text)
        written.append(out / fname)

    wl = native_wavelengths_nm()
    serial = "SYN00000 (SYNTHETIC)"
    truth_all = {
        "description": "SYNTHETIC example set of naraehon_fit: truth parameters the files were generated from",
        "generator": "naraehon_fit.synth.write_example_set",
        "seed": int(seed),
        "noise_model": {**NOISE, "scans": SCANS, "white_peak_counts": WHITE_PEAK_COUNTS},
        "white_reflectance_file": "white_standard_reflectance.csv",
        "series": {},
    }
    for name in SERIES:
        t = TRUTH[name]
        _, D, W, samples = _simulate_counts(name, seed, noise=True)
        put(
            f"dark_{t['file_stem']}.txt",
            _oceanview_text("dark reference", f"dark_{t['file_stem']}", wl, D, SCANS["dark"], serial),
        )
        put(
            f"white_{t['file_stem']}.txt",
            _oceanview_text("white reference", f"white_{t['file_stem']}", wl, W, SCANS["white"], serial),
        )
        for g, s in samples.items():
            stem = f"{t['file_stem']}_{g:02d}"
            put(
                f"{stem}.txt",
                _oceanview_text(
                    f"{name} grain #{g} ({s['grain_size_um']:g} um)", stem, wl, s["S"], SCANS["sample"], serial
                ),
            )
        truth_all["series"][name] = truth_dict(name)
    rw = white_reflectance(wl)
    put(
        "white_standard_reflectance.csv",
        "# SYNTHETIC: reflectance of the simulated white standard, naraehon_fit.synth.white_reflectance\n"
        "# unit: fraction\nwavelength_nm,reflectance\n" + "".join(f"{w:.2f},{r:.10f}\n" for w, r in zip(wl, rw)),
    )
    put("truth.json", json.dumps(truth_all, indent=1) + "\n")
    return written


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="naraehon-synth", description="Write the SYNTHETIC example measurement set.")
    ap.add_argument("--out", default="data/measurements/synthetic", help="output folder (default %(default)s)")
    ap.add_argument("--seed", type=int, default=0, help="random seed (default %(default)s)")
    a = ap.parse_args(argv)
    paths = write_example_set(a.out, a.seed)
    print(f"wrote {len(paths)} files to {a.out} (SYNTHETIC, seed {a.seed})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
