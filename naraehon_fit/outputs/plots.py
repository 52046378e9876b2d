"""``fit.png``: data (points) and model (lines) per grain, residuals below, an optional posterior band; ``cv.png``:
each left-out spectrum against its cross-validated prediction.

:func:`render_png` runs in the fit-pigment helper process when there is one (:mod:`naraehon_fit.startup.helper`):
this module must not import JAX, and it takes plain numpy arrays and strings (:func:`plot_inputs`). matplotlib is
imported inside :func:`render_png`: it costs about half a second that ``import naraehon_fit`` should not pay.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from naraehon_fit.startup.helper import submit

__all__ = ["cv_plot_inputs", "plot_inputs", "render_cv_png", "render_png", "submit_cv_plot", "submit_plot"]


def _f64(v) -> np.ndarray:
    """A plain float64 numpy array: what is sent to the helper process (a JAX array would import JAX there)."""
    return np.asarray(v, dtype=np.float64)


def plot_inputs(result: Any, delta_e: np.ndarray, band: dict | None = None) -> dict[str, Any]:
    """What :func:`render_png` draws, as plain numpy arrays and strings (picklable: the helper process renders it).

    **Arguments:**
        result: a :class:`~naraehon_fit.FitResult`.
        delta_e: CIEDE2000 per measurement (shown in the legend).
        band: a posterior predictive band ("p2.5", "p97.5", shaped like the data), or None.
    """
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
    below; ``band`` ("p2.5", "p97.5", shaped like ``data``) a shaded 95% posterior predictive band.

    **Returns:** the PNG file's bytes.
    """
    import io

    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib import cm
    from matplotlib.figure import Figure

    wl = wavelength_nm
    fig = Figure(figsize=(8.0, 6.5), dpi=100)
    ax, axr = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1.2]})
    colours = cm.viridis(np.linspace(0.0, 0.9, len(labels)))  # type: ignore[attr-defined]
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
    # fixed margins for this fixed figure size (tight_layout would draw the figure twice)
    fig.subplots_adjust(left=0.085, right=0.985, top=0.955, bottom=0.075, hspace=0.06)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def submit_plot(result: Any, delta_e: np.ndarray, band: dict | None = None):
    """Start rendering fit.png (in the fit-pigment helper process when there is one); ``.result()`` is the PNG."""
    return submit(render_png, **plot_inputs(result, delta_e, band))


def cv_plot_inputs(cv: Any) -> dict[str, Any]:
    """What :func:`render_cv_png` draws, from a :class:`~naraehon_fit.fit.CrossValidation` (plain arrays and
    strings; a failed fold's prediction is NaN)."""
    preds = cv.predictions
    nan = np.full(cv.wavelength_nm.shape, np.nan)
    labels = [
        f"{p.grain_size_um:g} µm  "
        + ("fold failed" if p.delta_e2000 is None else f"ΔE={p.delta_e2000:.2f}  rms={p.relative_rms:.1%}")
        for p in preds
    ]
    med = cv.median_delta_e2000
    return {
        "wavelength_nm": _f64(cv.wavelength_nm),
        "d_um": _f64([p.grain_size_um for p in preds]),
        "data": _f64([p.data for p in preds]),
        "prediction": _f64([nan if p.prediction is None else p.prediction for p in preds]),
        "labels": labels,
        "title": f"cross-validation ({cv.scheme}, {cv.n_folds} folds), law {cv.grain_law}, eta {cv.eta_model}: "
        f"median left-out ΔE2000 {med:.2f}",
    }


def render_cv_png(wavelength_nm, d_um, data, prediction, labels, title) -> bytes:
    """cv.png from :func:`cv_plot_inputs`: each left-out measurement (points) against its prediction by the fit
    of the other fractions (lines), finest first, data - prediction below.

    **Returns:** the PNG file's bytes.
    """
    import io

    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib import cm
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 6.5), dpi=100)
    ax, axr = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1.2]})
    colours = cm.viridis(np.linspace(0.0, 0.9, len(labels)))  # type: ignore[attr-defined]
    for c, i in zip(colours, np.argsort(d_um)):
        ax.plot(wavelength_nm, data[i], "o", ms=3, color=c)
        ax.plot(wavelength_nm, prediction[i], "--", lw=1.2, color=c, label=labels[i])
        axr.plot(wavelength_nm, data[i] - prediction[i], "-", lw=1.0, color=c)
    ax.set_ylabel("reflectance factor (points: data, dashed: left-out prediction)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, ncol=2, frameon=False)
    axr.axhline(0.0, color="k", lw=0.6)
    axr.set_ylabel("data − prediction")
    axr.set_xlabel("wavelength (nm)")
    fig.subplots_adjust(left=0.085, right=0.985, top=0.955, bottom=0.075, hspace=0.06)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def submit_cv_plot(cv: Any):
    """Start rendering cv.png (in the fit-pigment helper process when there is one); ``.result()`` is the PNG."""
    return submit(render_cv_png, **cv_plot_inputs(cv))
