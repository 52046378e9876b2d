"""The outputs of a finished map beside its store: ``maps.exr`` (every per-pixel map as a float32 channel, for
renderers and image tools), ``maps.png`` (a figure: pigment, grain size, its relative 1σ, ΔE2000) and
``page.json`` (what was found, per pigment, and how long it took). Each is written atomically."""

from __future__ import annotations

import io
import json
import pathlib
from typing import TYPE_CHECKING, Any

import numpy as np

from naraehon_fit.files import write_atomic, write_bytes_atomic, write_text_atomic
from naraehon_fit.page.store import PIXEL_MAPS, PageStore

if TYPE_CHECKING:
    from naraehon_fit.page.mapping import PreparedPage

__all__ = ["PIGMENT_COLOURS", "write_maps_exr", "write_maps_png", "write_outputs"]

#: the categorical colours of the pigment map (matplotlib's tab10), by pigment index
PIGMENT_COLOURS = "tab10"
#: the most map pixels along a side of maps.png (larger maps are shown with a stride, said in the title)
FIGURE_PIXELS = 1000


def _median(v: np.ndarray) -> float | None:
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else None


def page_summary(store: PageStore, page: PreparedPage, timings: dict[str, Any]) -> dict[str, Any]:
    """page.json's document: per pigment its pixel count and median grain size, σ and ΔE; the whole page's.
    (Maps are read as float32, for memory: the medians are exact to float32's 7 digits.)"""
    pig = store.read("pigment")
    fitted = pig >= 0

    def values(name: str) -> np.ndarray:
        return np.asarray(store.group[name][...], dtype=np.float32)

    d, sd, de = values("grain_size_um"), values("grain_size_sigma_um"), values("delta_e2000")
    per = []
    for i, p in enumerate(page.pigments):
        sel = pig == i
        per.append(
            {
                "name": p.name,
                "source": p.source,
                "synthetic": p.synthetic,
                "pixels": int(sel.sum()),
                "median_grain_size_um": _median(d[sel]),
                "median_grain_size_sigma_um": _median(sd[sel]),
                "median_delta_e2000": _median(de[sel]),
            }
        )
    del d, sd
    n = int(fitted.sum())
    total_s = timings["prepare_s"] + timings["tiles_s"]
    return {
        "page": page.config.page,
        "store": str(store.path),
        "rows": int(pig.shape[0]),
        "cols": int(pig.shape[1]),
        "pixels_fitted": n,
        "pigments": per,
        "median_delta_e2000": _median(de[fitted]),
        "median_rms": _median(values("rms")[fitted]),
        "pixels_at_range_edge": int(np.count_nonzero(store.read("at_range_edge")[fitted])),
        "timings": {
            **timings,
            "pixels_per_s": n / timings["tiles_s"] if timings["tiles_s"] > 0 else None,
            "total_s": total_s,
        },
        "attrs": {k: v for k, v in store.attrs.items() if k != "pigments"},
    }


def write_maps_exr(store: PageStore, path: pathlib.Path) -> pathlib.Path:
    """Every per-pixel map as a float32 channel (NaN kept: 'no fit'; ``pigment`` -1 there), the pigment names and
    wavelengths in the header (``pigments``, ``wavelength_nm``, JSON strings)."""
    import OpenEXR

    chans = {n: np.asarray(store.group[n][...], dtype=np.float32) for n in PIXEL_MAPS}
    attrs = store.attrs
    header = {
        "compression": OpenEXR.ZIP_COMPRESSION,
        "type": OpenEXR.scanlineimage,
        "pigments": json.dumps([p["name"] for p in attrs["pigments"]]),
        "wavelength_nm": json.dumps(attrs["wavelength_nm"]),
        "generator": str(attrs["generator"]),
    }
    write_atomic(path, lambda tmp: OpenEXR.File(header, chans).write(tmp))
    return path


def write_maps_png(store: PageStore, names: list[str], path: pathlib.Path) -> pathlib.Path:
    """A 2 x 2 figure: the pigment map (legend), grain size (log colour), its relative 1σ, ΔE2000."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap, LogNorm
    from matplotlib.patches import Patch

    # a figure shows at most ~1000 pixels a side: larger maps are read with a stride
    shape = store.group["pigment"].shape
    step = max(1, -(-max(shape) // FIGURE_PIXELS))
    win = (slice(None, None, step), slice(None, None, step))
    pig = np.asarray(store.group["pigment"][win], dtype=np.float32)
    pig[pig < 0] = np.nan
    d = np.asarray(store.group["grain_size_um"][win], dtype=np.float32)
    rel = np.asarray(store.group["grain_size_sigma_um"][win], dtype=np.float32) / d
    de = np.asarray(store.group["delta_e2000"][win], dtype=np.float32)
    cmap = plt.get_cmap(PIGMENT_COLOURS)
    colours = [cmap(i % 10) for i in range(len(names))]
    fig, axes = plt.subplots(2, 2, figsize=(11, 9), constrained_layout=True)
    ax = axes[0, 0]
    ax.imshow(pig, cmap=ListedColormap(colours), vmin=-0.5, vmax=len(names) - 0.5, interpolation="nearest")
    ax.legend(handles=[Patch(color=c, label=n) for c, n in zip(colours, names)], fontsize=7, loc="upper right")
    ax.set_title("pigment" + (f" (every {step}th pixel)" if step > 1 else ""))
    finite = d[np.isfinite(d)]
    norm = LogNorm(vmin=float(finite.min()), vmax=float(finite.max())) if finite.size else None
    for a, img, title, kw in (
        (axes[0, 1], d, "grain size (µm)", {"norm": norm, "cmap": "viridis"}),
        (axes[1, 0], rel, "grain size 1σ / d", {"cmap": "magma"}),
        (axes[1, 1], de, "ΔE2000 (fit vs data, mean over lights)", {"cmap": "inferno"}),
    ):
        im = a.imshow(img, interpolation="nearest", **kw)
        fig.colorbar(im, ax=a, shrink=0.8)
        a.set_title(title)
    for a in axes.flat:
        a.set_xlabel("column")
        a.set_ylabel("row")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_bytes_atomic(path, buf.getvalue())
    return path


def write_outputs(
    store: PageStore, page: PreparedPage, timings: dict[str, Any]
) -> tuple[dict[str, Any], list[pathlib.Path]]:
    """Write maps.exr, maps.png and page.json beside ``store``; returns page.json's document and the files."""
    out = store.path.parent
    summary = page_summary(store, page, timings)
    names = [p.name for p in page.pigments]
    files = [write_maps_exr(store, out / "maps.exr"), write_maps_png(store, names, out / "maps.png")]
    files.append(write_text_atomic(out / "page.json", json.dumps(summary, indent=2) + "\n"))
    return summary, files
