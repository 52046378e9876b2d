"""Building the parameter library from fits: per pigment (one fit.json) and per grain size.

One library holds any number of pigments and, per pigment, any number of grains (the measured ones by default;
any grain number of Table 1 or any size in µm on request, predicted by the fitted grain law). Per grain it holds:

* the model's coefficients sigma_a(λ), sigma_s'(λ, d) in mm^-1 on the fit's wavelength grid, eta, the Beckmann
  m(d), the grain law's darkening factor (d_ref/d)^k;
* ``render``: the same medium as a renderer needs it, the darkening folded into the albedo. A renderer has no
  "darkening" knob, so the reduced albedo alpha_r is chosen so that the dipole's total diffuse reflectance is
  the darkened one, R(alpha_r) = (d_ref/d)^k R(alpha') (:func:`~naraehon_fit.optics.albedo_from_total`), at the
  same reduced extinction sigma_t' = sigma_a + sigma_s' (R: the fit transport's level, inverted with the render
  transport's: the fit's own, or adding-doubling for a re-mapped dipole fit); sigma_a = (1 - alpha_r) sigma_t',
  sigma_s = alpha_r sigma_t' with an isotropic phase function (g = 0, so sigma_s is sigma_s'). For a law
  without darkening the factor is 1 and ``render`` equals the model;
* ``rgb``: a linear-sRGB reduction. Per channel c, the albedo alpha_c is the one whose model reflectance factor
  (rough boundary + dipole, at the reference geometry under wide illumination) equals the linear-sRGB value of
  the spectral reflectance factor, channel c: exact, because the boundary terms do not depend on wavelength
  (scalar eta) and the sRGB reduction is linear. Averaging alpha(λ) over a band does not do this (the
  reflectance is non-linear in alpha). sigma_t'_c only sets the blur length: the channel-response-weighted
  geometric mean of sigma_t'(λ) (an approximation, stated in the file);
* ``swatch``: the spectral reflectance factor at the fit's measurement geometry, as linear sRGB, sRGB and
  CIELAB (D65, CIE 1931 2°);
* uncertainties (posterior percentiles where the fit has them, else the least-squares 1 sigma) and the
  identifiability flags, at the pigment level where they are defined.

The document is validated against the shipped JSON Schema on write and on read
(:mod:`naraehon_fit.outputs.library.model`).
"""

from __future__ import annotations

import datetime
import functools
import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from naraehon_fit.errors import InputError
from naraehon_fit.files import write_text_atomic
from naraehon_fit.fit import FittedModel
from naraehon_fit.outputs.colour import lab_from_linear_srgb, linear_srgb, linear_srgb_weights, srgb_encode
from naraehon_fit.outputs.fitfile import FitFile, read_fit
from naraehon_fit.outputs.library.model import (
    CONVENTIONS,
    SCHEMA_ID,
    SCHEMA_VERSION,
    Conventions,
    Generator,
    GeometryBlock,
    GrainEntry,
    GrainRequest,
    Identifiability,
    LibraryDocument,
    ParameterEntry,
    PigmentEntry,
    RenderMedium,
    RgbBlock,
    SourceFit,
    SpectralBlock,
    Swatch,
    validate,
)
from naraehon_fit.physics import rho_dt_hemispherical_average
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.physics.grains import roughness_from_grain
from naraehon_fit.physics.pigment import PigmentParameters, law_coefficients, resolve_rho_dt_method
from naraehon_fit.physics.reflectance import reflectance_components
from naraehon_fit.physics.transport import get_transport, transport_names
from naraehon_fit.version import __version__

Normalization = Literal["unit", "paper"]
RhoDtMethod = Literal["quadrature", "table", "auto"]

__all__ = [
    "COLOUR_MODES",
    "RGB_METHOD",
    "build_document",
    "build_library",
    "grain_table",
    "pigment_entry",
    "write_library",
]

COLOUR_MODES = ("spectral", "rgb", "both")

RGB_METHOD = (
    "per-channel inversion: model RF(alpha_c) = linear sRGB of the spectral RF at the reference geometry under "
    "wide illumination (albedo_from_total); sigma_t_c = channel-response-weighted geometric mean of sigma_t'(λ) "
    "(sets the blur length only); out_of_range: a channel's target lies outside what a non-negative albedo below "
    "1 can reach (an out-of-gamut diffuse colour), clipped"
)

_IDENTIFIABILITY_NOTE = (
    "under illumination much wider than the diffusion length the reflectance depends on sigma_a "
    "and sigma_s' only through alpha' (MODEL.md): their scale is fixed by the finite spot, the grain "
    "law or a prior, as the 'determined' flags of each parameter say"
)

# --- the per-grain computation -------------------------------------------------------------------------------


def _wide(geometry: Geometry) -> Geometry:
    """``geometry`` under illumination much wider than the diffusion length (no spot radius)."""
    return Geometry(geometry.incidence_deg, geometry.view_deg, geometry.azimuth_deg, None, geometry.kind)


def _rgb_set(
    w, target, geom_ref, eta_c, m, sigma_t, normalization: Normalization, rho_dt_method: RhoDtMethod, render: str
):
    """The RGB channels' albedo (the render transport's inverse of the target, boundary removed: RF = spec +
    t_i t_o R, and the dipole's alpha' = 1 has R = 1, so (0, 1) gives t_i t_o) and sigma_t'."""
    spec_c, t_io = reflectance_components(geom_ref, 0.0, 1.0, eta_c, m, normalization, rho_dt_method=rho_dt_method)
    r_c = (target - spec_c) / t_io
    transport = get_transport(render)
    mu_ref = math.cos(math.radians(geom_ref.incidence_deg))
    r_max = transport.max_level(eta_c, mu_ref)
    out_of_range = jnp.any(r_c <= 0.0) | jnp.any(r_c >= r_max)
    r_c = jnp.clip(r_c, 1e-9, r_max - 1e-12)
    albedo_c = transport.albedo_from_level(r_c, eta_c, mu_ref)
    wpos = jnp.maximum(w, 0.0)
    wpos = wpos / jnp.sum(wpos, axis=1, keepdims=True)
    sigma_t_c = jnp.exp(wpos @ jnp.log(sigma_t))
    return {"r_c": r_c, "out_of_range": out_of_range, "albedo_c": albedo_c, "sigma_t_c": sigma_t_c}


@functools.partial(
    jax.jit, static_argnames=("law", "normalization", "geom_fit", "geom_ref", "rho_dt_method", "transport", "render")
)
def _grain_core(
    params: PigmentParameters,
    eta_c,
    d,
    w,
    *,
    law: str,
    normalization: Normalization,
    geom_fit: Geometry,
    geom_ref: Geometry,
    rho_dt_method: RhoDtMethod = "quadrature",
    transport: str = "dipole",
    render: str = "dipole",
) -> dict[str, Array]:
    """Everything for one grain size d (µm): the model's and the render medium (its albedo reproduces the fit
    ``transport``'s level with the ``render`` transport's), the swatch's spectral RF at the fit geometry, and the
    RGB reduction at the reference geometry (see the module doc)."""
    eta = params.eta
    sa, ss, dark = (jnp.asarray(x) for x in law_coefficients(params, law, d))
    m = roughness_from_grain(d, params.m_ref, params.d_ref_um, params.beta)
    fit_t, render_t = get_transport(transport), get_transport(render)
    mu_ref = math.cos(math.radians(geom_ref.incidence_deg))
    total = dark * fit_t.level(sa, ss, eta, mu_ref)
    r_max = render_t.max_level(eta, mu_ref)
    saturated = jnp.any(total >= r_max - 1e-12)
    total = jnp.minimum(total, r_max - 1e-12)
    albedo_r = render_t.albedo_from_level(total, eta, mu_ref)
    sigma_t = sa + ss
    spec_f, sub_f = reflectance_components(
        geom_fit, sa, ss, eta, m, normalization, rho_dt_method=rho_dt_method, transport=fit_t
    )
    rf_swatch = spec_f + dark * sub_f
    # the spectral RF at the reference geometry, wide illumination (darkening folded into albedo_r)
    spec_l, sub_l = reflectance_components(
        geom_ref, 1.0 - albedo_r, albedo_r, eta, m, normalization, rho_dt_method=rho_dt_method, transport=render_t
    )
    target = w @ (spec_l + sub_l)
    rgb = _rgb_set(w, target, geom_ref, eta_c, m, sigma_t, normalization, rho_dt_method, render)
    return {
        "sigma_s_prime": ss,
        "m": m,
        "darkening": jnp.asarray(dark, sa.dtype),
        "total": total,
        "saturated": saturated,
        "albedo_r": albedo_r,
        "sigma_t": sigma_t,
        "rf_swatch": rf_swatch,
        "target": target,
        "tbar": rho_dt_hemispherical_average(m, jnp.mean(eta), normalization),
        **rgb,
    }


def _scalar_eta(eta: np.ndarray, w: np.ndarray) -> float:
    """A single eta for an RGB channel set: the luminance-weighted mean of eta(λ) (exact for a scalar eta)."""
    if eta.ndim == 0:
        return float(eta)
    wy = np.maximum(w, 0.0)
    return float(np.sum(wy * eta) / np.sum(wy))


def grain_table(fm: FittedModel, sizes_um: Sequence[float], render: str | None = None) -> dict[str, Any]:
    """Per-grain arrays (leading axis = grain) of a fitted model at grain sizes ``sizes_um`` (µm); ``render``:
    the transport the render medium is made for (default the fit's own, ``fm.transport``).

    **Returns:** sigma_a (n_wl,), sigma_s_prime, eta, m, darkening, albedo_r, sigma_t, total (the darkened total
    diffuse reflectance), rf_swatch (spectral RF at the fit geometry), target (linear sRGB of the spectral RF at
    the reference geometry), albedo_c, sigma_t_c, r_c (RGB set), eta_c, w (the sRGB weights); empty for no sizes.
    """
    wl = np.asarray(fm.wavelength_nm, dtype=np.float64)
    params = fm.parameters()
    w = linear_srgb_weights(wl)
    eta = np.asarray(params.eta, dtype=np.float64)
    eta_c = _scalar_eta(eta, w[1])
    d = np.asarray([float(x) for x in sizes_um], dtype=np.float64)
    if d.size == 0:
        return {}
    lo, hi = float(min(np.min(eta), eta_c)), float(max(np.max(eta), eta_c))
    geoms = (fm.geometry, _wide(fm.geometry))
    method = resolve_rho_dt_method("auto", list(geoms), (lo, hi))
    # one compilation per pigment (scalar d), not one per number of grains
    outs = [
        _grain_core(
            params,
            jnp.asarray(eta_c),
            jnp.asarray(dd),
            jnp.asarray(w),
            law=fm.grain_law,
            normalization=fm.normalization,
            geom_fit=geoms[0],
            geom_ref=geoms[1],
            rho_dt_method=method,
            transport=fm.transport,
            render=fm.transport if render is None else render,
        )
        for dd in d
    ]
    res: dict[str, Any] = {k: np.stack([np.asarray(o[k]) for o in outs]) for k in outs[0]}
    res["sigma_a"] = np.broadcast_to(np.asarray(params.sigma_a, dtype=np.float64), res["sigma_s_prime"].shape)
    res["eta"] = eta
    res["eta_c"] = eta_c
    res["w"] = w
    return res


# --- the entries ---------------------------------------------------------------------------------------------


def _tolist(a) -> Any:
    a = np.asarray(a, dtype=np.float64)
    return float(a) if a.ndim == 0 else a.tolist()


def _swatch(rf: Float[np.ndarray, " n_wl"], wl: np.ndarray, geometry: Geometry) -> Swatch:
    lin = linear_srgb(rf, wl)
    enc = srgb_encode(lin)
    return Swatch(
        geometry=GeometryBlock.model_validate(geometry.to_dict()),
        reflectance_factor=rf.tolist(),
        linear_srgb=lin.tolist(),
        srgb=enc.tolist(),
        srgb8=[int(round(255.0 * v)) for v in enc],  # noqa: RUF046 - v is a numpy float
        cielab_d65=lab_from_linear_srgb(lin).tolist(),
        out_of_gamut=bool(np.any(lin < 0.0) or np.any(lin > 1.0)),
    )


def _spectral_block(t: dict[str, Any], i: int) -> SpectralBlock:
    a, st = t["albedo_r"][i], t["sigma_t"][i]
    return SpectralBlock(
        sigma_a_mm=t["sigma_a"][i].tolist(),
        sigma_s_prime_mm=t["sigma_s_prime"][i].tolist(),
        render=RenderMedium(
            albedo=a.tolist(),
            sigma_t_mm=st.tolist(),
            sigma_a_mm=((1.0 - a) * st).tolist(),
            sigma_s_mm=(a * st).tolist(),
            total_diffuse_reflectance=t["total"][i].tolist(),
        ),
    )


def _rgb_block(t: dict[str, Any], i: int, geom_ref: Geometry) -> RgbBlock:
    ac, stc = t["albedo_c"][i], t["sigma_t_c"][i]
    return RgbBlock(
        albedo=ac.tolist(),
        sigma_t_mm=stc.tolist(),
        sigma_a_mm=((1.0 - ac) * stc).tolist(),
        sigma_s_mm=(ac * stc).tolist(),
        total_diffuse_reflectance=t["r_c"][i].tolist(),
        eta=float(t["eta_c"]),
        target_linear_srgb=t["target"][i].tolist(),
        reference_geometry=GeometryBlock.model_validate(geom_ref.to_dict()),
        out_of_range=bool(t["out_of_range"][i]),
        method=RGB_METHOD,
    )


def _grain_entries(
    fm: FittedModel, reqs: Sequence[GrainRequest], measured_sizes: set[float], colour: str, render: str
) -> list[GrainEntry]:
    wl = np.asarray(fm.wavelength_nm, dtype=np.float64)
    sizes = [r.size() for r in reqs]
    t = grain_table(fm, sizes, render)
    geom_ref = _wide(fm.geometry)
    out = []
    for i, (r, d) in enumerate(zip(reqs, sizes)):
        blocks: dict[str, Any] = {}
        if colour in ("spectral", "both"):
            blocks["spectral"] = _spectral_block(t, i)
        if colour in ("rgb", "both"):
            blocks["rgb"] = _rgb_block(t, i, geom_ref)
        entry = GrainEntry(
            grain=r.grain,
            grain_size_um=d,
            measured=round(d, 9) in measured_sizes,
            eta=_tolist(t["eta"]),
            roughness_m=float(t["m"][i]),
            darkening=float(t["darkening"][i]),
            render_saturated=bool(t["saturated"][i]),
            hemispherical_transmittance=float(t["tbar"][i]),
            swatch=_swatch(t["rf_swatch"][i], wl, fm.geometry),
            **blocks,
        )
        out.append(entry)
    return out


def _finite_or_none(x):
    if isinstance(x, list):
        return [_finite_or_none(v) for v in x]
    if isinstance(x, (int, float)) and not isinstance(x, bool):
        return float(x) if math.isfinite(float(x)) else None
    return x


def _parameters(doc: dict[str, Any]) -> dict[str, ParameterEntry]:
    """The pigment's parameters: fit.json's value, 1 sigma and flags, and its posterior percentiles if any."""
    # fit.json's "posterior" is PosteriorResult.to_json(): per quantity (physical units) the median, p16, p84,
    # p2.5, p97.5 and ess under "quantities"; "converged" is the chain's stopping rule
    post: dict[str, Any] = doc["posterior"] if isinstance(doc.get("posterior"), dict) else {}
    post_params: dict[str, Any] = post["quantities"] if isinstance(post.get("quantities"), dict) else {}
    post_converged = bool(post.get("converged", False))
    out = {}
    for name, q in doc.get("parameters", {}).items():
        if not isinstance(q, dict) or "value" not in q:
            continue
        entry: dict[str, Any] = {
            "value": _finite_or_none(q["value"]),
            "sigma": _finite_or_none(q.get("sigma")),
            "unit": str(q.get("unit", "1")),
            "determined": q.get("determined", True),
            "fixed": bool(q.get("fixed", False)),
            "uncertainty_source": "least_squares_1sigma",
        }
        pq = post_params.get(name)
        if isinstance(pq, dict) and not entry["fixed"]:
            entry["posterior"] = {k: _finite_or_none(v) for k, v in pq.items() if k != "description"}
            entry["posterior"]["chain_converged"] = post_converged
            entry["uncertainty_source"] = "posterior"
        out[name] = ParameterEntry(**entry)
    return out


def _undetermined(params: dict[str, ParameterEntry]) -> list[str]:
    out = []
    for name, q in params.items():
        det = q.determined if isinstance(q.determined, list) else [q.determined]
        bad = sum(1 for d in det if d is False)
        if bad:
            out.append(name if len(det) == 1 else f"{name} ({bad}/{len(det)} wavelengths)")
    return out


def _requested_grains(fit: FitFile, grains: Sequence[GrainRequest] | None) -> tuple[list[GrainRequest], set[float]]:
    """The grains to export (default: the measured ones, each size once) and the measured sizes (rounded, µm)."""
    measured = [GrainRequest(s.grain, s.grain_size_um) for s in fit.document.spectra]
    measured_sizes = {round(r.size(), 9) for r in measured}
    if grains is None:
        seen, reqs = set(), []
        for r in measured:
            if round(r.size(), 9) not in seen:
                seen.add(round(r.size(), 9))
                reqs.append(r)
        return reqs, measured_sizes
    # a grain number that was measured with an explicit (e.g. assumed) size uses that size
    by_grain = {r.grain: r for r in measured if r.grain is not None}
    reqs = [by_grain.get(r.grain, r) if (r.grain is not None and r.grain_size_um is None) else r for r in grains]
    return reqs, measured_sizes


def _is_synthetic(fit: FitFile) -> bool:
    # fit-pigment records synthetic input in provenance.synthetic (from the measurements' sample metadata)
    prov = fit.raw.get("provenance", {})
    return (
        bool(fit.raw.get("synthetic", False))
        or (isinstance(prov, dict) and bool(prov.get("synthetic")))
        or "synthetic" in fit.pigment_name.lower()
    )


def pigment_entry(
    fit: FitFile, grains: Sequence[GrainRequest] | None, colour: str, remap: bool = False
) -> PigmentEntry:
    """The library entry of one fit: its parameters and the grains asked for (default: the measured ones);
    ``remap``: render media of a dipole fit made for adding-doubling (:func:`build_document`)."""
    fm = fit.model
    path_traced = [n for n in transport_names() if get_transport(n).path_traced]
    render = path_traced[0] if remap and fm.transport not in path_traced else fm.transport
    reqs, measured_sizes = _requested_grains(fit, grains)
    params = _parameters(fit.raw)
    prov = fit.raw.get("provenance", {})
    return PigmentEntry(
        name=fit.pigment_name,
        source_fit=SourceFit(path=os.path.abspath(fit.path), sha256=fit.sha256),
        fit_provenance=prov if isinstance(prov, dict) else {"value": prov},
        synthetic=_is_synthetic(fit),
        grain_law=fm.grain_law,
        d_ref_um=fm.d_ref_um,
        beckmann_normalization=fm.normalization,
        eta_model="cauchy" if fm.eta_cauchy is not None else "scalar",
        measurement_geometry=GeometryBlock.model_validate(fm.geometry.to_dict()),
        wavelength_nm=np.asarray(fm.wavelength_nm, dtype=np.float64).tolist(),
        parameters=params,
        identifiability=Identifiability(undetermined=_undetermined(params), note=_IDENTIFIABILITY_NOTE),
        grains=_grain_entries(fm, reqs, measured_sizes, colour, render),
        transport=fm.transport,
        render_transport=render,
    )


def build_document(
    fits: Sequence[FitFile],
    *,
    grains: Mapping[str, Sequence[GrainRequest] | None] | None = None,
    colour: str = "both",
    progress: Callable[[str], None] | None = None,
    remap: bool = False,
) -> LibraryDocument:
    """The typed library of fits already read (:func:`~naraehon_fit.outputs.fitfile.read_fit`).

    **Arguments:**
        fits: one per pigment.
        grains: pigment name -> the grains to export (None: its measured grains). Pigments not named are
            skipped when ``grains`` is given.
        colour: ``"spectral"``, ``"rgb"`` or ``"both"`` (which per-grain blocks to compute).
        progress: called with a short message before each pigment is computed.
        remap: for a fit whose transport a path tracer does not solve (the dipole), the render albedo whose
            adding-doubling level is the fit's.

    **Raises:** :class:`~naraehon_fit.InputError` for an unknown colour mode or grain.
    """
    if colour not in COLOUR_MODES:
        raise InputError(f"colour mode {colour!r}: valid values are 'spectral', 'rgb' and 'both'", key="colour")

    say = progress or (lambda msg: None)
    pigments = []
    for fit in fits:
        name = fit.pigment_name
        if grains is not None and name not in grains:
            continue
        say(f"pigment {name}")
        pigments.append(pigment_entry(fit, None if grains is None else grains[name], colour, remap))
    return LibraryDocument(
        schema=SCHEMA_ID,
        schema_version=SCHEMA_VERSION,
        generator=Generator(
            package="naraehon_fit",
            version=__version__,
            created_utc=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        ),
        conventions=Conventions.model_validate(CONVENTIONS),
        colour_mode=colour,
        pigments=pigments,
    )


def build_library(
    fit_paths: Sequence[str | os.PathLike[str]],
    *,
    grains: Mapping[str, Sequence[GrainRequest] | None] | None = None,
    colour: str = "both",
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """The library document (JSON values, validated) of the ``fit.json`` files ``fit_paths``, one pigment each.

    Arguments as :func:`build_document`.
    """
    doc = build_document([read_fit(p) for p in fit_paths], grains=grains, colour=colour, progress=progress)
    data = doc.to_json()
    validate(data)
    return data


def write_library(doc: LibraryDocument | dict[str, Any], path: str | os.PathLike[str]) -> str:
    """Validate a library document against the shipped schema and write it to ``path`` atomically.

    **Returns:** the path written. **Raises:** :class:`~naraehon_fit.InputError` (nothing is written).
    """
    path = os.fspath(path)
    data = doc.to_json() if isinstance(doc, LibraryDocument) else doc
    validate(data, file=path)
    write_text_atomic(path, json.dumps(data, indent=1, allow_nan=False) + "\n")
    return path
