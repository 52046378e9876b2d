"""The Python side of what ``fit-pigment`` writes: :func:`save_fit` (a fit's ``fit.json``, ``fit.png`` and,
with a posterior, ``corner.png``) and :func:`export` (``fit-pigment export``: fits -> the JSON library,
renderer files and OpenEXR tables).

The command line calls the same functions (:mod:`naraehon_fit.cli.main`, :mod:`naraehon_fit.outputs.export`), so a file
written from Python and one written by the command are the same document. matplotlib, colour-science and
OpenEXR are imported inside the functions that need them, so that ``import naraehon_fit`` stays fast.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Sequence
from typing import Any

import numpy as np
from jaxtyping import Float

from naraehon_fit.errors import InputError
from naraehon_fit.files import sha256_file, write_bytes_atomic
from naraehon_fit.fit import FitResult
from naraehon_fit.outputs.colour import delta_e2000
from naraehon_fit.outputs.fitfile import fit_document, write_outputs
from naraehon_fit.outputs.plots import submit_cv_plot, submit_plot
from naraehon_fit.posterior import write_corner

__all__ = ["export", "law_row", "save_fit", "write_fit"]


def law_row(law: str, result: Any) -> dict[str, Any]:
    """One row of fit.json's ``law_comparison``: a :class:`~naraehon_fit.FitResult` (cost, BIC, the CIEDE2000
    colour difference between data and model, D65 / CIE 1931 2°) or a :class:`~naraehon_fit.FitFailed`."""

    if isinstance(result, FitResult):
        de = delta_e2000(result.wavelength_nm, result.model_spectra, result.problem.y)
        return {
            "law": law,
            "converged": True,
            "cost": result.cost,
            "bic": result.bic,
            "n_parameters": result.n_params,
            "median_delta_e2000": float(np.median(de)),
            "max_delta_e2000": float(np.max(de)),
            "steps": result.solver["steps"],
        }
    return {"law": law, "converged": False, "status": getattr(result, "status", str(result)), "cost": None, "bic": None}


def _comparison_rows(comparison) -> list[dict[str, Any]] | None:
    """``compare_laws`` output ((law, FitResult | FitFailed) pairs) or ready rows (dicts) -> rows."""
    if comparison is None:
        return None
    rows = []
    for i, item in enumerate(comparison):
        if isinstance(item, dict):
            rows.append(item)
        elif isinstance(item, (tuple, list)) and len(item) == 2 and isinstance(item[0], str):
            rows.append(law_row(item[0], item[1]))
        else:
            raise TypeError(
                f"comparison[{i}]: expected a (law, FitResult | FitFailed) pair from compare_laws or a dict row, "
                f"got {type(item).__name__}"
            )
    return rows


# long: the keyword per fit.json section or output file, each documented; the body is short
def write_fit(
    result: Any,
    out_dir: str | os.PathLike,
    *,
    posterior: Any = None,
    comparison: Sequence[Any] | None = None,
    config_path: str | os.PathLike | None = None,
    config_sha256: str | None = None,
    delta_e: Float[np.ndarray, " n_meas"] | None = None,
    notes: Sequence[str] = (),
    timings: dict[str, Any] | None = None,
    plot: bool = True,
    corner: bool = True,
    cross_validation: Any = None,
    model_choice: Any = None,
) -> list[pathlib.Path]:
    """:func:`save_fit`, returning every file written (``fit.png``, ``fit.json``, ``corner.png``, ``cv.png``, in
    that order; the command line prints this list)."""

    if not isinstance(result, FitResult):
        raise TypeError(f"result must be a FitResult (from fit_pigment or compare_laws), got {type(result).__name__}")
    out = pathlib.Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError("the output folder is an existing file", file=str(out), key="out_dir")
    rows = _comparison_rows(comparison)
    notes = list(notes)
    if posterior is not None and not posterior.converged:
        notes.append(f"the posterior did not converge: {posterior.chain.reason}")
    if config_path is not None and config_sha256 is None:
        try:
            config_sha256 = sha256_file(config_path)
        except OSError as e:
            raise InputError(
                f"cannot read the config to record its sha256 ({e.strerror})", file=str(config_path), key="config_path"
            ) from None
    if delta_e is None:
        delta_e = delta_e2000(result.wavelength_nm, result.model_spectra, result.problem.y)
    png_job = None
    if plot:  # rendered meanwhile in the fit-pigment helper process, when there is one
        png_job = submit_plot(result, delta_e, band=None if posterior is None else posterior.predictive)
    cv_job = None if cross_validation is None or not plot else submit_cv_plot(cross_validation)
    doc = fit_document(
        result,
        config_path=None if config_path is None else str(config_path),
        config_sha256=config_sha256,
        comparison=rows,
        posterior=None if posterior is None else posterior.to_json(),
        delta_e=delta_e,
        notes=notes,
        timings=timings,
        cross_validation=None if cross_validation is None else cross_validation.to_json(),
        model_choice=None if model_choice is None else model_choice.to_json(),
    )
    png = None if png_job is None else png_job.result()
    cv_png = None if cv_job is None else cv_job.result()
    written = write_outputs(out, doc, png)
    if posterior is not None and corner:
        written.append(write_corner(posterior, out / "corner.png"))
    if cv_png is not None:
        written.append(write_bytes_atomic(out / "cv.png", cv_png))
    return written


# long: the keyword per fit.json section or output file, each documented; the body is short
def save_fit(
    result: Any,
    out_dir: str | os.PathLike,
    *,
    posterior: Any = None,
    comparison: Sequence[Any] | None = None,
    config_path: str | os.PathLike | None = None,
    config_sha256: str | None = None,
    delta_e: Float[np.ndarray, " n_meas"] | None = None,
    notes: Sequence[str] = (),
    timings: dict[str, Any] | None = None,
    plot: bool = True,
    corner: bool = True,
    cross_validation: Any = None,
    model_choice: Any = None,
) -> pathlib.Path:
    """Write a fit the way ``fit-pigment`` does: ``out_dir/fit.json``, ``out_dir/fit.png`` and, with a
    posterior, ``out_dir/corner.png``. Each file is written atomically (temporary file, then ``os.replace``),
    and everything is rendered before the first file is replaced.

    ``fit.json`` holds the fitted quantities in physical units (sigma_a, sigma_s' in mm^-1, grain sizes in µm,
    wavelengths in nm) with their 1 sigma, the data and model spectra (reflectance factor, 1 = perfect white
    diffuser), the CIEDE2000 colour difference per spectrum (D65, CIE 1931 2°), the identifiability report and
    provenance; :func:`naraehon_fit.load_fit` and ``fit-pigment predict`` / ``export`` read it.

    Args:
        result: a converged :class:`~naraehon_fit.FitResult`.
        out_dir: the output folder (created if missing).
        posterior: a :class:`~naraehon_fit.PosteriorResult` of this fit, or None: adds fit.json's ``posterior``
            section, the 95% predictive band to fit.png and writes corner.png; a chain that did not converge is
            noted in fit.json's ``notes``.
        comparison: the output of :func:`~naraehon_fit.compare_laws` ((law, result) pairs) for fit.json's
            ``law_comparison``, or None.
        config_path: the config file the fit came from, recorded in the provenance with its sha256
            (``config_sha256``, computed from the file when not given).
        delta_e: the CIEDE2000 difference per measurement, if already computed (else computed here).
        notes: free-text notes for fit.json.
        timings: extra timings (seconds) merged into fit.json's ``timings``.
        plot: write fit.png (data, model, residuals).
        corner: with a posterior, write corner.png (:func:`~naraehon_fit.write_corner`).
        cross_validation: a :class:`~naraehon_fit.fit.CrossValidation` of this fit (fit.json's
            ``cross_validation`` and, with ``plot``, ``cv.png``: each left-out prediction against its data), or None.
        model_choice: the :class:`~naraehon_fit.fit.ModelChoice` that chose this fit's model (``model_choice``).

    Returns:
        The path of ``fit.json``.
    """
    written = write_fit(
        result,
        out_dir,
        posterior=posterior,
        comparison=comparison,
        config_path=config_path,
        config_sha256=config_sha256,
        delta_e=delta_e,
        notes=notes,
        timings=timings,
        plot=plot,
        corner=corner,
        cross_validation=cross_validation,
        model_choice=model_choice,
    )
    return next(p for p in written if p.name == "fit.json")


def export(
    fits: str | os.PathLike | Sequence[str | os.PathLike],
    out: str | os.PathLike,
    *,
    format: str | None = None,
    scene: Any = None,
    colour: str | None = None,
    remap: bool = False,
) -> list[pathlib.Path]:
    """``fit-pigment export`` from Python: fits -> the JSON parameter library, renderer files and OpenEXR tables.

    Args:
        fits: one ``fit.json`` path (written by ``fit-pigment`` or :func:`save_fit`) or several, one pigment each.
        out: the library file for ``format="json"``; a folder (holding ``library.json`` and the renderer's
            files) for the other formats.
        format: ``json``, ``pbrt``, ``mitsuba``, ``blender`` or ``exr``; default the scene's ``renderer``, else
            ``json``.
        scene: a scene YAML file (see :mod:`naraehon_fit.outputs.scene`: pigments and grains -- grain numbers or sizes
            in µm, the latter predicted by the fitted grain law --, renderer, colour mode, tables), or None for
            every pigment at its measured grains.
        colour: ``spectral``, ``rgb`` or ``both``, overriding the scene's and the format's default.
        remap: for a fit made with the dipole, re-fit the render albedo so that adding-doubling, the transport a
            path tracer solves, reproduces the fit (``fit-pigment export --remap``); without it the renderer files
            say by how much a path tracer will differ.

    Returns:
        The files written. The library's quantities are in mm^-1 (sigma_a, sigma_s'), µm (grain sizes), nm
        (wavelengths); RGB values are linear sRGB (D65).

    Raises:
        InputError: a missing or invalid fit or scene, an unknown format, a scene naming a pigment no fit holds.
    """
    # the library's modules (jsonschema, the scene's YAML) load on first use: `import naraehon_fit` stays fast
    from naraehon_fit.outputs.export import export as _export
    from naraehon_fit.outputs.scene import Scene, load_scene

    if isinstance(fits, (str, os.PathLike)):
        fits = [fits]
    if scene is not None and not isinstance(scene, Scene):
        scene = load_scene(scene)
    written = _export([os.fspath(f) for f in fits], os.fspath(out), fmt=format, scene=scene, colour=colour, remap=remap)
    return [pathlib.Path(p) for p in written]
