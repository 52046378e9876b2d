"""The JSON parameter library: fitted pigments, per grain size, ready for a renderer (issue 6, part 1).

One library file holds any number of pigments (one per ``fit.json``) and, per pigment, any number of grains
(the measured ones by default; any grain number of Table 1 or any size in µm on request, predicted by the
fitted grain law). Per grain it holds:

* the model's coefficients sigma_a(λ), sigma_s'(λ, d) in mm^-1 on the fit's wavelength grid, eta, the Beckmann
  m(d), the grain law's darkening factor (d_ref/d)^k;
* ``render``: the same medium as a renderer needs it, the darkening folded into the albedo. A renderer has no
  "darkening" knob, so the reduced albedo alpha_r is chosen so that the dipole's total diffuse reflectance is
  the darkened one, R(alpha_r) = (d_ref/d)^k R(alpha') (:func:`~naraehon_fit.optics.albedo_from_total`), at the
  same reduced extinction sigma_t' = sigma_a + sigma_s'; sigma_a = (1 - alpha_r) sigma_t',
  sigma_s = alpha_r sigma_t' with an isotropic phase function (g = 0, so sigma_s is sigma_s'). For the
  ``scattering`` law the factor is 1 and ``render`` equals the model;
* ``rgb``: a linear-sRGB reduction. Per channel c, the albedo alpha_c is the one whose model reflectance factor
  (rough boundary + dipole, at the reference geometry under wide illumination) equals the linear-sRGB value of
  the spectral reflectance factor, channel c: exact, because the boundary terms do not depend on wavelength
  (scalar eta) and the sRGB reduction is linear. Averaging alpha(λ) over a band does not do this (the
  reflectance is non-linear in alpha). sigma_t'_c only sets the blur length: the channel-response-weighted
  geometric mean of sigma_t'(λ) (an approximation, stated in the file);
* ``swatch``: the spectral reflectance factor at the fit's measurement geometry, as linear sRGB, sRGB and
  CIELAB (D65, CIE 1931 2°), via colour-science;
* uncertainties (posterior percentiles where the fit has them, else the least-squares 1 sigma) and the
  identifiability flags, at the pigment level where they are defined.

The file is validated against the JSON Schema shipped in ``naraehon_fit/data/library.schema.json`` on write and
on read.
"""

from __future__ import annotations

import dataclasses
import datetime
import functools
import hashlib
import json
import math
import os
from collections.abc import Callable, Sequence
from importlib import resources
from typing import Any

import numpy as np

from naraehon_fit.spectra.measurement import write_text_atomic

from naraehon_fit.errors import InputError

__all__ = [
    "SCHEMA_ID",
    "SCHEMA_VERSION",
    "GrainRequest",
    "build_library",
    "write_library",
    "load",
    "validate",
    "schema",
]

SCHEMA_ID = "naraehon_fit.library"
SCHEMA_VERSION = 1

CONVENTIONS = {
    "wavelength": "nm",
    "coefficients": "mm^-1 (sigma_a, sigma_s, sigma_s_prime, sigma_t)",
    "lengths": "mm",
    "grain_size": "µm (mean particle size)",
    "angles": "degrees; polar angles from the surface normal (+z); azimuth 180 = mirror configuration",
    "reflectance_factor": "pi x BRDF, relative to a perfect Lambertian reflector (dimensionless)",
    "roughness": "Beckmann m (RMS slope); D = exp(-tan^2 d / m^2) / (pi m^2 cos^4 d) (unit-normalised)",
    "eta": "relative refractive index of the pigment layer (inside / outside)",
    "phase_function": "isotropic (g = 0): sigma_s of a renderer is the reduced sigma_s' here",
    "colour": "linear sRGB (IEC 61966-2-1 primaries, D65 white), sRGB-encoded values in [0,1] and 8-bit, "
    "CIELAB with the D65 white of the CIE 1931 2° observer",
    "uncertainty": "'sigma' is the least-squares 1 sigma (SVD pseudo-inverse of the Jacobian); null where the "
    "data do not determine a quantity ('determined' false). 'posterior' holds the fit's posterior percentiles "
    "(median, p16, p84, p2.5, p97.5, in the parameter's unit; ess) when it has them, and whether its chain "
    "met the convergence rule ('chain_converged')",
}


@dataclasses.dataclass(frozen=True)
class GrainRequest:
    """A grain to export: a grain number (size from Table 1 unless given) and/or a size in µm."""

    grain: int | None = None
    grain_size_um: float | None = None

    def size(self) -> float:
        from naraehon_fit.physics.grains import grain_size_um

        try:
            return grain_size_um(self.grain, self.grain_size_um)
        except ValueError as e:
            raise InputError(str(e), key="grains") from None


# --- schema ------------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=1)
def schema() -> dict:
    """The library's JSON Schema (shipped in the package)."""
    return json.loads(resources.files("naraehon_fit").joinpath("data/library.schema.json").read_text("utf-8"))


def validate(doc: Any, *, file: str | None = None) -> None:
    """Validate a library document against the shipped schema; raises InputError naming the first bad key."""
    import jsonschema

    validator = jsonschema.Draft202012Validator(schema())
    errors = sorted(validator.iter_errors(doc), key=lambda e: list(e.absolute_path))
    if errors:
        e = errors[0]
        where = "/".join(str(p) for p in e.absolute_path) or "(top level)"
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise InputError(f"does not match the library schema v{SCHEMA_VERSION}: {e.message}{more}", file=file,
                         key=where)


# --- reading fits ------------------------------------------------------------------------------------------


def _sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _read_fit_doc(path: str) -> dict:
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except FileNotFoundError:
        raise InputError("fit file not found", file=path) from None
    except json.JSONDecodeError as e:
        raise InputError(f"not valid JSON ({e.msg})", file=path, line=e.lineno) from None


def _pigment_name(doc: dict, path: str) -> str:
    for key in ("pigment", "name"):
        v = doc.get(key)
        if isinstance(v, str) and v:
            return v
        if isinstance(v, dict) and isinstance(v.get("name"), str):
            return v["name"]
    prov = doc.get("provenance")
    if isinstance(prov, dict) and isinstance(prov.get("pigment"), str):
        return prov["pigment"]
    return os.path.basename(os.path.dirname(os.path.abspath(path))) or "pigment"


def _finite_or_none(x):
    if isinstance(x, list):
        return [_finite_or_none(v) for v in x]
    if isinstance(x, (int, float)) and not isinstance(x, bool):
        return float(x) if math.isfinite(float(x)) else None
    return x


def _parameters(doc: dict) -> dict:
    # fit.json's "posterior" is PosteriorResult.to_json(): per quantity (physical units) the median, p16, p84,
    # p2.5, p97.5 and ess under "quantities"; "converged" is the chain's stopping rule
    post = doc.get("posterior") if isinstance(doc.get("posterior"), dict) else {}
    post_params = post.get("quantities") if isinstance(post.get("quantities"), dict) else {}
    post_converged = bool(post.get("converged", False))
    out = {}
    for name, q in doc.get("parameters", {}).items():
        if not isinstance(q, dict) or "value" not in q:
            continue
        entry = {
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
        out[name] = entry
    return out


def _undetermined(params: dict) -> list[str]:
    out = []
    for name, q in params.items():
        det = q["determined"]
        det = det if isinstance(det, list) else [det]
        bad = sum(1 for d in det if d is False)
        if bad:
            out.append(name if len(det) == 1 else f"{name} ({bad}/{len(det)} wavelengths)")
    return out


# --- the per-grain computation -----------------------------------------------------------------------------


def _wide(geometry):
    from naraehon_fit.physics.geometry import Geometry

    return Geometry(geometry.incidence_deg, geometry.view_deg, geometry.azimuth_deg, None, geometry.kind)


def _law_terms(law, d, d_ref_um, k, gamma):
    """(sigma_s' multiplier, darkening) of a grain law at size d (µm)."""
    from naraehon_fit.physics.grains import darkening_factor

    if law == "scattering":
        return darkening_factor(d, d_ref_um, gamma), 1.0
    if law == "power":
        return 1.0, darkening_factor(d, d_ref_um, k)
    if law == "paper":
        return 1.0, darkening_factor(d, d_ref_um, 1.0)
    raise InputError(f"grain law {law!r}: valid values are 'paper', 'power' and 'scattering'", key="model.grain_law")


@functools.partial(
    __import__("jax").jit, static_argnames=("law", "normalization", "geom_fit", "geom_ref", "rho_dt_method")
)
def _grain_core(sa, ss_ref, eta, eta_c, m_ref, beta, k, gamma, d_ref_um, d, w, *, law, normalization, geom_fit,
                geom_ref, rho_dt_method="quadrature"):
    """Everything for one grain size d (µm): the model's and the render medium, the swatch's
    spectral RF at the fit geometry, and the RGB reduction at the reference geometry (see the module doc)."""
    import jax
    import jax.numpy as jnp

    from naraehon_fit.physics.grains import roughness_from_grain
    from naraehon_fit.physics.reflectance import reflectance_components
    from naraehon_fit.physics import albedo_from_total, dipole_total, rho_dt_hemispherical_average

    def one(dd):
        s_mult, dark = _law_terms(law, dd, d_ref_um, k, gamma)
        ss = ss_ref * s_mult
        m = roughness_from_grain(dd, m_ref, d_ref_um, beta)
        total = dark * dipole_total(sa, ss, eta)
        saturated = jnp.any(total >= 1.0 - 1e-12)
        total = jnp.minimum(total, 1.0 - 1e-12)
        albedo_r = albedo_from_total(total, eta)
        sigma_t = sa + ss
        spec_f, sub_f = reflectance_components(geom_fit, sa, ss, eta, m, normalization, rho_dt_method=rho_dt_method)
        rf_swatch = spec_f + dark * sub_f
        # the spectral RF at the reference geometry, wide illumination (darkening folded into albedo_r)
        spec_l, sub_l = reflectance_components(
            geom_ref, 1.0 - albedo_r, albedo_r, eta, m, normalization, rho_dt_method=rho_dt_method
        )
        target = w @ (spec_l + sub_l)
        # the RGB set's boundary: RF = spec + t_i t_o R (alpha' = 1 has R = 1: (0, 1) gives t_i t_o itself)
        spec_c, t_io = reflectance_components(geom_ref, 0.0, 1.0, eta_c, m, normalization, rho_dt_method=rho_dt_method)
        r_c = (target - spec_c) / t_io
        out_of_range = jnp.any(r_c <= 0.0) | jnp.any(r_c >= 1.0)
        r_c = jnp.clip(r_c, 1e-9, 1.0 - 1e-12)
        albedo_c = albedo_from_total(r_c, eta_c)
        wpos = jnp.maximum(w, 0.0)
        wpos = wpos / jnp.sum(wpos, axis=1, keepdims=True)
        sigma_t_c = jnp.exp(wpos @ jnp.log(sigma_t))
        return dict(
            sigma_s_prime=ss, m=m, darkening=jnp.asarray(dark, sa.dtype), total=total, saturated=saturated,
            albedo_r=albedo_r, sigma_t=sigma_t, rf_swatch=rf_swatch, target=target, r_c=r_c,
            out_of_range=out_of_range, albedo_c=albedo_c, sigma_t_c=sigma_t_c,
            tbar=rho_dt_hemispherical_average(m, jnp.mean(eta), normalization),
        )

    del jax
    return one(d)


def _scalar_eta(eta: np.ndarray, w: np.ndarray) -> float:
    """A single eta for an RGB channel set: the luminance-weighted mean of eta(λ) (exact for a scalar eta)."""
    if eta.ndim == 0:
        return float(eta)
    wy = np.maximum(w, 0.0)
    return float(np.sum(wy * eta) / np.sum(wy))


def grain_table(fm, sizes_um: Sequence[float]) -> dict[str, np.ndarray]:
    """Per-grain arrays (leading axis = grain) for a :class:`~naraehon_fit.fit.predict.FittedModel` and sizes (µm).

    Keys: sigma_a (n_wl,), sigma_s_prime, eta, m, darkening, albedo_r, sigma_t, total (the darkened total
    diffuse reflectance), rf_swatch (spectral RF at the fit geometry), target (linear sRGB of the spectral RF at
    the reference geometry), albedo_c, sigma_t_c, r_c (RGB set), eta_c, w (the sRGB weights).
    """
    import jax.numpy as jnp

    from naraehon_fit.outputs.colour import linear_srgb_weights

    wl = np.asarray(fm.wavelength_nm, dtype=np.float64)
    p = fm.parameters()
    w = linear_srgb_weights(wl)
    eta = np.asarray(p.eta, dtype=np.float64)
    eta_c = _scalar_eta(eta, w[1])
    d = np.asarray([float(x) for x in sizes_um], dtype=np.float64)
    if d.size == 0:
        return {}
    args = (jnp.asarray(p.sigma_a), jnp.asarray(p.sigma_s_prime), jnp.asarray(eta), jnp.asarray(eta_c),
            jnp.asarray(fm.m_ref), jnp.asarray(fm.beta), jnp.asarray(fm.k), jnp.asarray(fm.gamma),
            jnp.asarray(float(fm.d_ref_um)))
    from naraehon_fit.physics.pigment import resolve_rho_dt_method

    lo, hi = float(min(np.min(eta), eta_c)), float(max(np.max(eta), eta_c))
    kw = dict(law=fm.grain_law, normalization=fm.normalization,
              geom_fit=fm.geometry, geom_ref=_wide(fm.geometry),
              rho_dt_method=resolve_rho_dt_method("auto", [fm.geometry, _wide(fm.geometry)], (lo, hi)))
    # one compilation per pigment (scalar d), not one per number of grains
    outs = [_grain_core(*args, jnp.asarray(dd), jnp.asarray(w), **kw) for dd in d]
    res = {k: np.stack([np.asarray(o[k]) for o in outs]) for k in outs[0]}
    res["sigma_a"] = np.broadcast_to(np.asarray(p.sigma_a, dtype=np.float64), res["sigma_s_prime"].shape)
    res["eta"] = eta
    res["eta_c"] = eta_c
    res["w"] = w
    return res


def _swatch_block(rf: np.ndarray, wl: np.ndarray, geometry) -> dict:
    from naraehon_fit.outputs.colour import lab_from_linear_srgb, linear_srgb, srgb_encode

    lin = linear_srgb(rf, wl)
    enc = srgb_encode(lin)
    return {
        "geometry": geometry.to_dict(),
        "reflectance_factor": rf.tolist(),
        "linear_srgb": lin.tolist(),
        "srgb": enc.tolist(),
        "srgb8": [int(round(255.0 * v)) for v in enc],
        "cielab_d65": lab_from_linear_srgb(lin).tolist(),
        "out_of_gamut": bool(np.any(lin < 0.0) or np.any(lin > 1.0)),
    }


RGB_METHOD = (
    "per-channel inversion: model RF(alpha_c) = linear sRGB of the spectral RF at the reference geometry under "
    "wide illumination (albedo_from_total); sigma_t_c = channel-response-weighted geometric mean of sigma_t'(λ) "
    "(sets the blur length only); out_of_range: a channel's target lies outside what a non-negative albedo below "
    "1 can reach (an out-of-gamut diffuse colour), clipped"
)


def _tolist(a):
    a = np.asarray(a, dtype=np.float64)
    return float(a) if a.ndim == 0 else a.tolist()


def _grain_entries(fm, reqs: Sequence[GrainRequest], measured_sizes: set, colour: str) -> list[dict]:
    wl = np.asarray(fm.wavelength_nm, dtype=np.float64)
    sizes = [r.size() for r in reqs]
    t = grain_table(fm, sizes)
    geom_ref = _wide(fm.geometry)
    out = []
    for i, (r, d) in enumerate(zip(reqs, sizes)):
        entry: dict[str, Any] = {
            "grain": r.grain,
            "grain_size_um": d,
            "measured": round(d, 9) in measured_sizes,
            "eta": _tolist(t["eta"]),
            "roughness_m": float(t["m"][i]),
            "darkening": float(t["darkening"][i]),
            "render_saturated": bool(t["saturated"][i]),
            "hemispherical_transmittance": float(t["tbar"][i]),
        }
        if colour in ("spectral", "both"):
            a, st = t["albedo_r"][i], t["sigma_t"][i]
            entry["spectral"] = {
                "sigma_a_mm": t["sigma_a"][i].tolist(),
                "sigma_s_prime_mm": t["sigma_s_prime"][i].tolist(),
                "render": {
                    "albedo": a.tolist(),
                    "sigma_t_mm": st.tolist(),
                    "sigma_a_mm": ((1.0 - a) * st).tolist(),
                    "sigma_s_mm": (a * st).tolist(),
                    "total_diffuse_reflectance": t["total"][i].tolist(),
                },
            }
        if colour in ("rgb", "both"):
            ac, stc = t["albedo_c"][i], t["sigma_t_c"][i]
            entry["rgb"] = {
                "albedo": ac.tolist(),
                "sigma_t_mm": stc.tolist(),
                "sigma_a_mm": ((1.0 - ac) * stc).tolist(),
                "sigma_s_mm": (ac * stc).tolist(),
                "total_diffuse_reflectance": t["r_c"][i].tolist(),
                "eta": float(t["eta_c"]),
                "target_linear_srgb": t["target"][i].tolist(),
                "reference_geometry": geom_ref.to_dict(),
                "out_of_range": bool(t["out_of_range"][i]),
                "method": RGB_METHOD,
            }
        entry["swatch"] = _swatch_block(t["rf_swatch"][i], wl, fm.geometry)
        out.append(entry)
    return out


def _pigment_entry(path: str, grains: Sequence[GrainRequest] | None, colour: str) -> dict:
    from naraehon_fit.fit.predict import load_fit

    path = os.fspath(path)
    doc = _read_fit_doc(path)
    fm = load_fit(path)
    wl = np.asarray(fm.wavelength_nm, dtype=np.float64)
    measured = []
    for s in doc.get("spectra", []):
        g = s.get("grain")
        d = s.get("grain_size_um")
        measured.append(GrainRequest(int(g) if g is not None else None, float(d) if d is not None else None))
    measured_sizes = {round(r.size(), 9) for r in measured}
    if grains is None:
        seen, reqs = set(), []
        for r in measured:
            if round(r.size(), 9) not in seen:
                seen.add(round(r.size(), 9))
                reqs.append(r)
    else:
        reqs = list(grains)
        # a grain number that was measured with an explicit (e.g. assumed) size uses that size
        by_grain = {r.grain: r for r in measured if r.grain is not None}
        reqs = [by_grain.get(r.grain, r) if (r.grain is not None and r.grain_size_um is None) else r for r in reqs]
    params = _parameters(doc)
    entries = _grain_entries(fm, reqs, measured_sizes, colour)
    prov = doc.get("provenance", {})
    # fit-pigment records synthetic input in provenance.synthetic (from the measurements' sample metadata)
    synthetic = (bool(doc.get("synthetic", False)) or (isinstance(prov, dict) and bool(prov.get("synthetic")))
                 or "synthetic" in _pigment_name(doc, path).lower())
    return {
        "name": _pigment_name(doc, path),
        "source_fit": {"path": os.path.abspath(path), "sha256": _sha256(path)},
        "fit_provenance": prov if isinstance(prov, dict) else {"value": prov},
        "synthetic": synthetic,
        "grain_law": fm.grain_law,
        "d_ref_um": fm.d_ref_um,
        "beckmann_normalization": fm.normalization,
        "eta_model": "cauchy" if fm.eta_cauchy is not None else "scalar",
        "measurement_geometry": fm.geometry.to_dict(),
        "wavelength_nm": wl.tolist(),
        "parameters": params,
        "identifiability": {
            "undetermined": _undetermined(params),
            "note": "under illumination much wider than the diffusion length the reflectance depends on sigma_a "
            "and sigma_s' only through alpha' (MODEL.md): their scale is fixed by the finite spot, the grain "
            "law or a prior, as the 'determined' flags of each parameter say",
        },
        "grains": entries,
    }


def build_library(
    fit_paths: Sequence[str | os.PathLike],
    *,
    grains: dict[str, Sequence[GrainRequest]] | None = None,
    colour: str = "both",
    progress: Callable[[str], None] | None = None,
) -> dict:
    """The library document for ``fit_paths`` (validated).

    Args:
        fit_paths: ``fit.json`` files, one pigment each.
        grains: pigment name -> the grains to export (default: the measured grains of each fit). Pigments not
            named are skipped when ``grains`` is given.
        colour: ``"spectral"``, ``"rgb"`` or ``"both"`` (which per-grain blocks to compute).
        progress: called with a short message before each pigment is computed (the command's progress display).
    """
    if colour not in ("spectral", "rgb", "both"):
        raise InputError(f"colour mode {colour!r}: valid values are 'spectral', 'rgb' and 'both'", key="colour")
    from naraehon_fit import __version__

    say = progress or (lambda msg: None)
    pigments = []
    for p in fit_paths:
        p = os.fspath(p)
        name = _pigment_name(_read_fit_doc(p), p)
        if grains is not None and name not in grains:
            continue
        say(f"pigment {name}")
        pigments.append(_pigment_entry(p, None if grains is None else grains[name], colour))
    doc = {
        "schema": SCHEMA_ID,
        "schema_version": SCHEMA_VERSION,
        "generator": {
            "package": "naraehon_fit",
            "version": __version__,
            "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        },
        "conventions": dict(CONVENTIONS),
        "colour_mode": colour,
        "pigments": pigments,
    }
    validate(doc)
    return doc


_atomic_write_text = write_text_atomic


def write_library(doc: dict, path: str | os.PathLike) -> str:
    """Validate ``doc`` and write it to ``path`` atomically; returns the path."""
    path = os.fspath(path)
    validate(doc, file=path)
    _atomic_write_text(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return path


@dataclasses.dataclass(frozen=True)
class Library:
    """A validated library document. ``doc`` is the JSON; ``grain(pigment, grain=..., size=...)`` finds an entry."""

    doc: dict
    path: str | None = None

    @property
    def pigments(self) -> list[str]:
        return [p["name"] for p in self.doc["pigments"]]

    def pigment(self, name: str) -> dict:
        for p in self.doc["pigments"]:
            if p["name"] == name:
                return p
        raise KeyError(f"no pigment {name!r} in the library (has: {', '.join(self.pigments)})")

    def grain(self, pigment: str, grain: int | None = None, grain_size_um: float | None = None) -> dict:
        p = self.pigment(pigment)
        for g in p["grains"]:
            if (grain is not None and g["grain"] == grain) or (
                grain_size_um is not None and math.isclose(g["grain_size_um"], grain_size_um, rel_tol=1e-9)
            ):
                return g
        raise KeyError(f"pigment {pigment!r} has no grain {grain if grain is not None else grain_size_um}")


def load(path: str | os.PathLike) -> Library:
    """Read and validate a library file written by ``fit-pigment export``."""
    path = os.fspath(path)
    doc = _read_fit_doc(path)
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA_ID:
        raise InputError(f"not a naraehon_fit library (key 'schema' must be {SCHEMA_ID!r})", file=path, key="schema")
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise InputError(
            f"library schema version {doc.get('schema_version')!r}; this version of naraehon_fit reads "
            f"version {SCHEMA_VERSION}",
            file=path,
            key="schema_version",
        )
    validate(doc, file=path)
    return Library(doc, path)
