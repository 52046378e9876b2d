"""What a fit writes: ``fit.json`` (numbers, uncertainties, provenance) and ``fit.png`` (data, model, residuals).

Every file is written atomically (a temporary file in the same folder, then ``os.replace``), so a reader never
sees half a file and a failed run leaves the previous complete output in place. colour-science and matplotlib
are imported lazily, inside the functions that need them.
"""

from __future__ import annotations

import contextlib
import datetime
import functools
import hashlib
import json
import math
import os
import pathlib
import tempfile
from collections.abc import Sequence
from typing import Any

import numpy as np
from jaxtyping import Float  # not jaxtyping.ArrayLike: that one imports JAX, which the helper process must not
from numpy.typing import ArrayLike

__all__ = ["delta_e2000", "lab_d65", "fit_document", "write_outputs", "atomic_write_bytes", "FIT_JSON_VERSION"]

FIT_JSON_VERSION = 1


def _f64(v) -> np.ndarray:
    """A plain float64 numpy array: what is sent to the helper process (a JAX array would import JAX there)."""
    return np.asarray(v, dtype=np.float64)


# --- colour -------------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=1)
def _xyz_fine() -> np.ndarray:
    """(3, n) weights cmf(lambda) D65(lambda) on 360-830 nm at 1 nm (CIE 1931 2°, colour-science's tables),
    normalised so that a perfect reflector has Y = 100."""
    import colour

    shape = colour.SpectralShape(360, 830, 1)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].copy().align(shape)
    d65 = colour.SDS_ILLUMINANTS["D65"].copy().align(shape)
    w = cmfs.values.T * d65.values[None, :]
    return 100.0 * w / w[1].sum()


def _xyz_weights(wavelength_nm: np.ndarray) -> np.ndarray:
    """(3, n_wl): XYZ = W @ R for a reflectance R sampled on ``wavelength_nm``, interpolated linearly onto 1 nm
    and held constant beyond the grid's ends (a 400-700 nm grid misses little of the visible's weight)."""
    from naraehon_fit.outputs.colour import fine_interpolation_matrix

    return _xyz_fine() @ fine_interpolation_matrix(wavelength_nm)


def lab_d65(wavelength_nm: np.ndarray, reflectance: np.ndarray) -> np.ndarray:
    """CIELAB (D65, CIE 1931 2°) of reflectance spectra (..., n_wl) sampled on ``wavelength_nm`` (nm)."""
    import colour

    xyz = np.asarray(reflectance, dtype=np.float64) @ _xyz_weights(wavelength_nm).T
    white = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"]
    return colour.XYZ_to_Lab(xyz / 100.0, white)


def delta_e2000(
    wavelength_nm: Float[ArrayLike, " n_wl"],
    a: Float[ArrayLike, "*batch n_wl"],
    b: Float[ArrayLike, "*batch n_wl"],
) -> Float[np.ndarray, "*batch"]:
    """CIEDE2000 colour difference (colour-science; dimensionless, ~1 = just noticeable) between reflectance-factor
    spectra ``a`` and ``b`` (..., n_wl; 1 = perfect white diffuser) sampled on ``wavelength_nm`` (nm, increasing),
    under D65 and the CIE 1931 2° observer. The spectra are interpolated linearly onto 1 nm over 360-830 nm and
    held at their end values beyond the grid."""
    from naraehon_fit.startup.helper import run

    # in the fit-pigment helper process when there is one (_offload.py): colour-science is imported there
    return run(_colour_delta_e2000, _f64(wavelength_nm), _f64(a), _f64(b))


def _colour_delta_e2000(wavelength_nm: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    import colour

    return np.asarray(colour.delta_E(lab_d65(wavelength_nm, a), lab_d65(wavelength_nm, b), method="CIE 2000"))


# --- writing ------------------------------------------------------------------------------------------------


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temp file in the same folder, fsync, os.replace)."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _finite(x):
    """JSON-safe: NaN/Inf -> None, numpy -> Python."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, np.ndarray):
        return _finite(x.tolist())
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _sha256_file(path: str) -> str | None:
    try:
        h = hashlib.sha256()
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
        return h.hexdigest()
    except OSError:
        return None


def _versions() -> dict[str, str]:
    from importlib import metadata

    out = {}
    for pkg in ("naraehon_fit", "jax", "jaxlib", "optimistix", "equinox", "numpy", "colour-science"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "unknown"
    return out


def spectrum_entries(result, delta_e: np.ndarray) -> list[dict[str, Any]]:
    prob = result.problem
    out = []
    for i, m in enumerate(prob.measurements):
        resid = result.model_spectra[i] - prob.y[i]
        prov = m.provenance
        out.append(
            {
                "file": prov.path if prov is not None else None,
                "sha256": (prov.sha256 or None) if prov is not None else None,
                "label": (m.sample or {}).get("label"),
                "grain": m.grain,
                "grain_size_um": float(prob.d_um[i]),
                "geometry": m.geometry.to_dict(),
                "data": prob.y[i],
                "std": None if not prob.weighted else 1.0 / prob.weight[i],
                "model": result.model_spectra[i],
                "rms": float(np.sqrt(np.mean(resid**2))),
                "max_abs_residual": float(np.max(np.abs(resid))),
                "delta_e2000": float(delta_e[i]),
            }
        )
    return out


def _identifiability(result) -> dict[str, Any]:
    names = result.problem.param.names
    dirs = []
    v = result.null_directions
    for j in range(v.shape[1] if v.ndim == 2 else 0):
        col = v[:, j]
        top = np.argsort(-np.abs(col))[:4]
        dirs.append({names[i]: float(col[i]) for i in top if abs(col[i]) > 1e-3})
    sv = result.singular_values
    return {
        "rank": int(result.solver["rank"]),
        "n_parameters": int(result.n_params),
        "rcond": float(result.solver.get("rcond", 0.0)),
        "singular_values": sv,
        "condition_number": float(sv[0] / sv[result.solver["rank"] - 1]) if result.solver["rank"] else None,
        "singular_directions": dirs,
        "undetermined": result.undetermined(),
        "at_bound": result.at_bounds(),
        "poorly_determined": result.poorly_determined(),
        "note": (
            "A quantity is 'undetermined' (sigma null) when its gradient lies on a singular direction of the "
            "Jacobian, or it sits at a bound of its range (at_bound: the data push it against the bound): the "
            "data do not fix it and the reported value is only where the solver stopped. Under "
            "illumination much wider than the diffusion length only alpha' is determined, not sigma_a and "
            "sigma_s' separately (MODEL.md). 'poorly determined': 1 sigma above half the value."
        ),
    }


def fit_document(
    result,
    *,
    config_path: str | None = None,
    config_sha256: str | None = None,
    comparison: Sequence[dict[str, Any]] | None = None,
    timings: dict[str, float] | None = None,
    posterior: Any = None,
    delta_e: np.ndarray | None = None,
    notes: Sequence[str] = (),
) -> dict[str, Any]:
    """The fit.json document of a converged fit (a dict of JSON-safe values)."""
    prob = result.problem
    if delta_e is None:
        delta_e = delta_e2000(prob.wavelength_nm, result.model_spectra, prob.y)
    model = prob.param.model
    files = []
    for m in prob.measurements:
        p = m.provenance
        if p is not None and p.path and p.path not in [f["path"] for f in files]:
            files.append({"path": p.path, "sha256": p.sha256 or _sha256_file(p.path)})
        if p is not None:
            for key in ("dark", "white", "white_reflectance"):
                ref = (p.extra or {}).get(key)
                if isinstance(ref, dict) and ref.get("path") and ref["path"] not in [f["path"] for f in files]:
                    files.append({"path": ref["path"], "sha256": ref.get("sha256")})
    doc = {
        "fit_json_version": FIT_JSON_VERSION,
        "converged": bool(result.converged),
        "pigment": (prob.measurements[0].sample or {}).get("pigment"),
        "wavelength_nm": prob.wavelength_nm,
        "model": {
            **model.model_dump(mode="json"),
            "d_ref_um": prob.param.d_ref_um,
            "parametrisation": (
                "alpha'(lambda) = sigmoid(a) "
                f"({'per wavelength' if model.spectral_basis == 'grid' else f'cubic B-spline in log lambda, {model.n_basis} coefficients'}); "
                "sigma_s'(lambda) log-sigmoid in "
                f"({model.sigma_s_bounds_per_mm.lo}, {model.sigma_s_bounds_per_mm.hi}) mm^-1 "
                f"({'per wavelength' if model.scattering_basis == 'grid' else f'cubic B-spline in log lambda, {model.n_scattering_basis} coefficients'}); "
                "sigma_a = sigma_s' (1 - alpha')/alpha'"
            ),
        },
        "parameters": {name: q.to_json() for name, q in result.quantities.items()},
        "spectra": spectrum_entries(result, delta_e),
        "statistics": {
            "cost": result.cost,
            "chi2": 2.0 * result.cost,
            "n_data": prob.n_data,
            "n_parameters": result.n_params,
            "bic": result.bic,
            "weighted": prob.weighted,
            "residual_scale": result.residual_scale,
            "median_delta_e2000": float(np.median(delta_e)),
            "max_delta_e2000": float(np.max(delta_e)),
        },
        "solver": result.solver,
        "identifiability": _identifiability(result),
        "law_comparison": list(comparison) if comparison else None,
        "posterior": posterior,
        "timings": {**result.timings, **(timings or {})},
        "provenance": {
            "config": config_path,
            "config_sha256": config_sha256,
            "data": files,
            "versions": _versions(),
            "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "synthetic": any(bool((m.sample or {}).get("synthetic")) for m in prob.measurements),
        },
        "notes": list(notes),
    }
    return _finite(doc)


def plot_inputs(result, delta_e: np.ndarray, band: dict | None = None) -> dict[str, Any]:
    """What :func:`render_png` draws, as plain numpy arrays and strings (picklable: the fit-pigment helper
    process renders it)."""
    prob = result.problem
    labels = []
    for i, m in enumerate(prob.measurements):
        lab = f"#{m.grain} " if m.grain is not None else ""
        labels.append(lab + f"{prob.d_um[i]:g} µm  ΔE={float(delta_e[i]):.2f}")
    synthetic = any(bool((m.sample or {}).get("synthetic")) for m in prob.measurements)
    title = f"{(prob.measurements[0].sample or {}).get('pigment', '')}  law: {result.grain_law}"
    return {
        "wavelength_nm": _f64(prob.wavelength_nm),
        "d_um": _f64(prob.d_um),
        "data": _f64(prob.y),
        "model": _f64(result.model_spectra),
        "labels": labels,
        "title": title + ("  (SYNTHETIC data)" if synthetic else ""),
        "band": None if band is None else {k: _f64(band[k]) for k in ("p2.5", "p97.5")},
    }


def render_png(wavelength_nm, d_um, data, model, labels, title, band=None) -> bytes:
    """fit.png from :func:`plot_inputs`: data (points) and model (lines) per grain, finest first, residuals
    below; ``band`` ("p2.5", "p97.5", shaped like ``data``) a shaded 95% posterior predictive band. PNG bytes."""
    import io

    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.cm as cm
    from matplotlib.figure import Figure

    wl = wavelength_nm
    fig = Figure(figsize=(8.0, 6.5), dpi=100)
    ax, axr = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1.2]})
    colours = cm.viridis(np.linspace(0.0, 0.9, len(labels)))
    for c, i in zip(colours, np.argsort(d_um)):
        ax.plot(wl, data[i], "o", ms=3, color=c)
        ax.plot(wl, model[i], "-", lw=1.2, color=c, label=labels[i])
        if band is not None:
            ax.fill_between(wl, band["p2.5"][i], band["p97.5"][i], color=c, alpha=0.25, lw=0)
        axr.plot(wl, data[i] - model[i], "-", lw=1.0, color=c)
    ax.set_ylabel("reflectance factor")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, ncol=2, frameon=False)
    axr.axhline(0.0, color="k", lw=0.6)
    axr.set_ylabel("data − model")
    axr.set_xlabel("wavelength (nm)")
    # fixed margins for this fixed figure size (tight_layout would draw the figure twice: ~80 ms)
    fig.subplots_adjust(left=0.085, right=0.985, top=0.955, bottom=0.075, hspace=0.06)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def submit_plot(result, delta_e: np.ndarray, band: dict | None = None):
    """Start rendering fit.png (in the fit-pigment helper process when there is one); ``.result()`` is the PNG."""
    from naraehon_fit.startup.helper import submit

    return submit(render_png, **plot_inputs(result, delta_e, band))


def write_outputs(out_dir: str | os.PathLike, doc: dict[str, Any], png: bytes | None) -> list[pathlib.Path]:
    """Write fit.json (and fit.png) into ``out_dir``, each atomically. Everything is rendered before the first
    file is replaced, so a failure leaves the previous outputs untouched."""
    out = pathlib.Path(out_dir)
    data = (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode()
    written = []
    out.mkdir(parents=True, exist_ok=True)
    if png is not None:
        atomic_write_bytes(out / "fit.png", png)
        written.append(out / "fit.png")
    atomic_write_bytes(out / "fit.json", data)
    written.append(out / "fit.json")
    return written
