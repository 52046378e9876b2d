"""A SYNTHETIC test page (``fit-pigment synth-page --out DIR [--pigments synthetic|real]``): regions of shipped
pigments at varying grain sizes, rendered by the model under several lights with noise, written as raw camera
frames with white and dark references, together with the truth maps and a page config that maps it.

How it is made (also written into its README.md, its files' metadata and truth.npz):

* the pigments are one of :data:`PIGMENT_SETS`: the truths of the shipped SYNTHETIC example set
  (:mod:`naraehon_fit.spectra.synth`; ``synthetic``, the default), or the models fitted to the REAL USGS grain
  series of malachite, hematite, glauconite and cuprite (``real``: the shipped library
  ``naraehon_fit/data/real_pigments.json``, copied beside the page; the page is still SYNTHETIC, its pigments' models
  are fits of real measurements);
* the page is split into Voronoi regions, one pigment each; within a region the grain size varies log-linearly
  along the columns over ``grain_range_um``; a one-pixel-wide paper border between regions is masked out;
* the exposure scale varies smoothly (0.875 at the corners to 1 at the centre: vignetting, paper tilt);
* each pixel's reflectance factor is the model's own (:func:`naraehon_fit.physics.pigment.predict_spectrum`,
  evaluated per pixel, not the page tables), times the scale, times (1 + ``noise`` × a standard normal);
* raw frames: dark + (white − dark) × R / R_white, where the white frame falls off from the page's centre by up
  to 20% (uneven light) and dark is a constant 0.02 with 0.001 noise.
"""

from __future__ import annotations

import dataclasses
import pathlib
import shutil
from collections.abc import Callable, Sequence

import numpy as np

from naraehon_fit.errors import InputError
from naraehon_fit.files import write_atomic, write_text_atomic
from naraehon_fit.page.pigments import PagePigment, library_file_models, real_library_path, synthetic_model
from naraehon_fit.page.tables import camera_geometry, pigment_spectra

__all__ = [
    "DEFAULT_LIGHTS",
    "DEFAULT_PIGMENTS",
    "PIGMENT_SETS",
    "PigmentSet",
    "SyntheticPage",
    "make_page",
    "write_page",
]

DEFAULT_PIGMENTS = ("gunjo-artificial", "gunjo-natural", "rokusho-natural", "gunryoku-artificial")
#: (azimuth, elevation) of the lights, degrees
DEFAULT_LIGHTS = ((0.0, 35.0), (120.0, 50.0), (240.0, 65.0))
WHITE_REFLECTANCE = 0.99
SYNTHETIC_NOTE = "SYNTHETIC page made by naraehon_fit.page.synthetic (model-rendered, not a capture)"


@dataclasses.dataclass(frozen=True)
class PigmentSet:
    """Pigments a synthetic page can be painted with.

    Attributes:
        about: what they are, for the page's README.
        load: their forward models (all of the set, in order).
        library: the library file that holds them (copied beside the page, which maps it), or None for the
            SYNTHETIC example truths (named in page.yaml as ``synthetic:`` entries).
    """

    about: str
    load: Callable[[], list[PagePigment]]
    library: Callable[[], pathlib.Path] | None = None


def _synthetic_truths() -> list[PagePigment]:
    return [PagePigment(n, synthetic_model(n), f"synthetic:{n}", True) for n in DEFAULT_PIGMENTS]


#: the pigment sets of :func:`make_page`, by name
PIGMENT_SETS: dict[str, PigmentSet] = {
    "synthetic": PigmentSet("the truths of the shipped SYNTHETIC example set", _synthetic_truths),
    "real": PigmentSet(
        "models FITTED to the REAL USGS Spectral Library 7 grain series (the shipped library "
        "naraehon_fit/data/real_pigments.json, copied here as real_pigments.json: fitted parameters, not "
        "measurements)",
        lambda: library_file_models(real_library_path()),
        real_library_path,
    ),
}


def _pigments_of(pigment_set: str, names: Sequence[str] | None) -> list[PagePigment]:
    """The pigments ``names`` (all by default) of the set ``pigment_set`` (InputError naming the valid ones)."""
    if pigment_set not in PIGMENT_SETS:
        raise InputError(f"pigment set {pigment_set!r}: valid sets are {sorted(PIGMENT_SETS)}", key="--pigments")
    every = {p.name: p for p in PIGMENT_SETS[pigment_set].load()}
    if names is None:
        return list(every.values())
    unknown = [n for n in names if n not in every]
    if unknown:
        raise InputError(f"{unknown} not in pigment set {pigment_set!r}: it holds {list(every)}", key="--pigments")
    return [every[n] for n in names]


@dataclasses.dataclass(frozen=True, eq=False)
class SyntheticPage:
    """The page's calibrated reflectance (rows, cols, lights, bands) and its truth (per pixel; -1/NaN off the
    pigment regions)."""

    wavelength_nm: np.ndarray
    lights: tuple[tuple[float, float], ...]
    reflectance: np.ndarray
    pigment: np.ndarray
    grain_size_um: np.ndarray
    scale: np.ndarray
    mask: np.ndarray
    names: tuple[str, ...]
    noise: float
    seed: int
    pigment_set: str = "synthetic"


def _regions(rows: int, cols: int, n_regions: int, n_pigments: int, rng: np.random.Generator):
    seeds = rng.uniform([0, 0], [rows, cols], size=(n_regions, 2))
    rr, cc = np.mgrid[0:rows, 0:cols]
    dist = (rr[..., None] - seeds[:, 0]) ** 2 + (cc[..., None] - seeds[:, 1]) ** 2
    order = np.sort(dist, axis=-1)
    region = np.argmin(dist, axis=-1)
    border = np.sqrt(order[..., 1]) - np.sqrt(order[..., 0]) < 1.0
    pig_of_region = np.arange(n_regions) % n_pigments
    rng.shuffle(pig_of_region)
    return pig_of_region[region], ~border


def make_page(
    rows: int = 64,
    cols: int = 96,
    *,
    pigments: Sequence[str] | None = None,
    pigment_set: str = "synthetic",
    lights: Sequence[tuple[float, float]] = DEFAULT_LIGHTS,
    wavelength_nm: np.ndarray | None = None,
    grain_range_um: tuple[float, float] = (4.0, 150.0),
    noise: float = 0.01,
    n_regions: int = 12,
    seed: int = 0,
) -> SyntheticPage:
    """Render a synthetic page (see the module's doc) with the pigments ``pigments`` (names; all by default) of
    the set ``pigment_set`` (:data:`PIGMENT_SETS`); ``noise`` is relative (0.01 = 1%)."""
    models = _pigments_of(pigment_set, pigments)
    rng = np.random.default_rng(seed)
    wl = np.linspace(420.0, 680.0, 16) if wavelength_nm is None else np.asarray(wavelength_nm, dtype=np.float64)
    pig, mask = _regions(rows, cols, n_regions, len(models), rng)
    lo, hi = np.log(grain_range_um[0]), np.log(grain_range_um[1])
    phase = rng.uniform(0, 1, size=len(models))
    frac = (np.arange(cols)[None, :] / max(cols - 1, 1) + phase[pig]) % 1.0
    d = np.exp(lo + (hi - lo) * frac)
    rr, cc = np.mgrid[0:rows, 0:cols]
    scale = 0.975 + 0.125 * np.cos(np.pi * (rr / rows - 0.5)) * np.cos(np.pi * (cc / cols - 0.5)) - 0.1
    refl = np.zeros((rows, cols, len(lights), wl.size))
    for i, p in enumerate(models):
        sel = pig == i
        u = np.log(d[sel])
        for j, (az, el) in enumerate(lights):
            v, _ = pigment_spectra(p, camera_geometry(az, el), wl, u)
            refl[sel, j] = v * scale[sel, None]
    refl *= 1.0 + noise * rng.standard_normal(refl.shape)
    return SyntheticPage(
        wavelength_nm=wl,
        lights=tuple((float(a), float(e)) for a, e in lights),
        reflectance=refl,
        pigment=np.where(mask, pig, -1),
        grain_size_um=np.where(mask, d, np.nan),
        scale=np.where(mask, scale, np.nan),
        mask=mask,
        names=tuple(p.name for p in models),
        noise=noise,
        seed=seed,
        pigment_set=pigment_set,
    )


def _raw_frames(page: SyntheticPage, rng: np.random.Generator):
    rows, cols = page.mask.shape
    rr, cc = np.mgrid[0:rows, 0:cols]
    falloff = 1.0 - 0.2 * (((rr - rows / 2) / rows) ** 2 + ((cc - cols / 2) / cols) ** 2) * 2
    dark = 0.02 + 0.001 * rng.standard_normal((rows, cols, page.wavelength_nm.size))
    for j in range(len(page.lights)):
        white = dark + falloff[..., None] * np.linspace(0.6, 0.9, page.wavelength_nm.size)
        raw = dark + (white - dark) * page.reflectance[:, :, j] / WHITE_REFLECTANCE
        yield j, raw.astype(np.float32), white.astype(np.float32), dark.astype(np.float32)


def _write_tiff(path: pathlib.Path, cube: np.ndarray) -> None:
    import tifffile

    planar = "contig" if cube.ndim == 3 else None
    write_atomic(
        path,
        lambda tmp: tifffile.imwrite(
            tmp, cube, description=SYNTHETIC_NOTE, photometric="minisblack", planarconfig=planar
        ),
    )


def _write_envi(path: pathlib.Path, cube: np.ndarray, wl: np.ndarray) -> None:
    from spectral.io import envi

    meta = {"wavelength": [f"{w:g}" for w in wl], "wavelength units": "nm", "description": SYNTHETIC_NOTE}
    envi.save_image(str(path), cube, metadata=meta, force=True, interleave="bil", ext=".img")


def _write_bands(pattern: pathlib.Path, cube: np.ndarray, wl: np.ndarray) -> None:
    for b, w in enumerate(wl):
        _write_tiff(pathlib.Path(str(pattern).replace("{nm}", f"{w:g}")), np.ascontiguousarray(cube[:, :, b]))


def _write_exr(path: pathlib.Path, cube: np.ndarray, wl: np.ndarray) -> None:
    import OpenEXR

    chans = {f"{w:g}nm": np.ascontiguousarray(cube[:, :, b]) for b, w in enumerate(wl)}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage, "comment": SYNTHETIC_NOTE}
    write_atomic(path, lambda tmp: OpenEXR.File(header, chans).write(tmp))


_NAMES = {
    "tiff": "{kind}_{j}.tif",
    "envi": "{kind}_{j}.hdr",
    "bands": "{kind}_{j}_b{{nm}}.tif",
    "exr": "{kind}_{j}.exr",
}


def _write_cube(fmt: str, path: pathlib.Path, cube: np.ndarray, wl: np.ndarray) -> None:
    if fmt == "tiff":
        _write_tiff(path, cube)
    elif fmt == "envi":
        _write_envi(path, cube, wl)
    elif fmt == "bands":
        _write_bands(path, cube, wl)
    else:
        _write_exr(path, cube, wl)


def _config_text(page: SyntheticPage, fmt: str, names: list[tuple[str, str, str]]) -> str:
    lines = [
        f"# {SYNTHETIC_NOTE}; seed {page.seed}, noise {page.noise:g} (relative). Truth in truth.npz.",
        "page: synthetic-page",
        f'description: "{SYNTHETIC_NOTE}"',
        f"wavelengths_nm: [{', '.join(f'{w:g}' for w in page.wavelength_nm)}]",
        f"white_reflectance: {WHITE_REFLECTANCE}",
        "mask: mask.tif",
        "captures:",
    ]
    for (az, el), (cap, white, dark) in zip(page.lights, names):
        lines += [
            f"  - file: {cap}",
            f"    format: {fmt}",
            f"    light: {{azimuth_deg: {az:g}, elevation_deg: {el:g}}}",
            f"    white: {white}",
            f"    dark: {dark}",
        ]
    lines.append("library:")
    library = PIGMENT_SETS[page.pigment_set].library
    if library is None:
        lines += [f"  - synthetic: {n}" for n in page.names]
    else:
        lines += [f"  - library: {library().name}", f"    pigments: [{', '.join(page.names)}]"]
    lines += ["grain_size_um: {min: 2, max: 300}", "chunk: {rows: 32, cols: 32}", "output: out"]
    return "\n".join(lines) + "\n"


def write_page(out: str | pathlib.Path, page: SyntheticPage, fmt: str = "tiff") -> pathlib.Path:
    """Write ``page`` into folder ``out`` as raw frames in format ``fmt`` (tiff, envi, bands, exr), a mask, the
    truth (truth.npz), a README and page.yaml; returns page.yaml's path."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(page.seed + 1)
    names = []
    for j, raw, white, dark in _raw_frames(page, rng):
        trio = tuple(_NAMES[fmt].format(kind=k, j=j) for k in ("capture", "white", "dark"))
        for name, cube in zip(trio, (raw, white, dark)):
            _write_cube(fmt, out / name, cube, page.wavelength_nm)
        names.append(trio)
    _write_tiff(out / "mask.tif", page.mask.astype(np.uint8))
    library = PIGMENT_SETS[page.pigment_set].library
    if library is not None:
        src = library()
        write_atomic(out / src.name, lambda tmp: shutil.copyfile(src, tmp))
    np.savez_compressed(
        out / "truth.npz",
        note=SYNTHETIC_NOTE,
        pigment=page.pigment,
        grain_size_um=page.grain_size_um,
        scale=page.scale,
        mask=page.mask,
        names=np.array(page.names),
        wavelength_nm=page.wavelength_nm,
        lights=np.array(page.lights),
        noise=page.noise,
        seed=page.seed,
        pigment_set=page.pigment_set,
        reflectance=page.reflectance,
    )
    write_text_atomic(out / "README.md", _readme(page, fmt))
    return write_text_atomic(out / "page.yaml", _config_text(page, fmt, names))


def _readme(page: SyntheticPage, fmt: str) -> str:
    doc = (__doc__ or "").split("How it is made", 1)[-1]
    rows, cols = page.mask.shape
    return (
        f"# SYNTHETIC page ({rows} x {cols} pixels, {len(page.lights)} lights, {page.wavelength_nm.size} bands)\n\n"
        f"Not a capture: made by `naraehon_fit.page.synthetic` (seed {page.seed}, relative noise {page.noise:g}), "
        f"written as {fmt} frames. Pigments: {', '.join(page.names)} "
        f"({PIGMENT_SETS[page.pigment_set].about}).\n\nHow it is made{doc}\n"
        "`truth.npz` holds the truth maps (pigment index, grain_size_um, scale, mask) and the noisy calibrated "
        "reflectance; `page.yaml` maps the page: `fit-pigment map --config page.yaml`.\n"
    )
