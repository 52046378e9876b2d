"""Whole pages (issue 17 §4): map throughput in this process and on a Dask LocalCluster, peak memory against
page size, and the viewer's frame rate in headless Chromium.

All on SYNTHETIC pages (:mod:`naraehon_fit.page.synthetic`): 16 bands (420-680 nm), 3 lights, 1% noise.

* **throughput**: a ``--size`` x ``--size`` page; library of 6 entries (the 4 shipped synthetic pigments, two of
  them twice under other names: the per-pixel cost depends on the number of entries, not on what they hold);
  one warm-up map, then ``--runs`` maps; pixels per second of the tiles' phase (median, range) and the one-off
  tabulation per page (``prepare_s``). Then the same page on ``local:2`` (2 single-threaded worker processes).
  Accuracy is reported on the same page with the 4 distinct pigments (pigment right, median grain error), and on
  a page of the same layout painted with the 4 REAL pigments (``make_page(pigment_set="real")``: the shipped
  library fitted to the USGS grain series of malachite, hematite, glauconite and cuprite).
* **memory**: ``fit-pigment map`` as a child process on pages of ``--memory-mp`` megapixels (the larger pages tile
  the 1-megapixel page's frames, so the pixels repeat; the work per pixel does not), its own peak RSS (VmHWM).
* **viewer**: a 2048 x 2048 map (the throughput page's maps tiled) in ``fit-pigment view``'s page, frames per
  second while the light moves (``requestAnimationFrame``, ``gl.finish`` each frame), ``--runs`` times; headless
  Chromium renders WebGL2 with SwiftShader (the CPU), as on a machine without a GPU. Beside each run, in the same
  page and window, the floor: the same canvas only cleared each frame (what the browser's compositor allows).

    python -m benchmarks.bench_page [--runs 5] [--size 512] [--memory-mp 1,16] [--smoke]
"""

from __future__ import annotations

import argparse
import os
import pathlib
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]
EXTRA = (
    "  - {synthetic: gunjo-artificial, name: gunjo-artificial-b}\n"
    "  - {synthetic: rokusho-natural, name: rokusho-natural-b}\n"
)


def _page(folder: pathlib.Path, size: int, *, six: bool, tile: int = 128) -> pathlib.Path:
    from naraehon_fit.page.synthetic import make_page, write_page

    cfg = folder / "page.yaml"
    if not cfg.exists():
        write_page(folder, make_page(size, size, n_regions=max(12, size // 16), seed=7), "tiff")
    text = cfg.read_text().replace("chunk: {rows: 32, cols: 32}", f"chunk: {{rows: {tile}, cols: {tile}}}")
    out = folder / ("page6.yaml" if six else "page.yaml")
    if six:
        text = text.replace("grain_size_um:", EXTRA + "grain_size_um:").replace("output: out", "output: out6")
    out.write_text(text)
    return out


def _accuracy(folder: pathlib.Path, cfg_path: pathlib.Path) -> tuple[float, float]:
    """(fraction of pixels with the right pigment, median relative grain-size error) of a page mapped afresh."""
    from naraehon_fit.page import PageStore, load_page_config, map_page

    store = PageStore.open(map_page(load_page_config(cfg_path), restart=True).store)
    truth = np.load(folder / "truth.npz")
    m = truth["mask"]
    acc = float(np.mean(store.read("pigment")[m] == truth["pigment"][m]))
    return acc, float(np.median(np.abs(store.read("grain_size_um")[m] / truth["grain_size_um"][m] - 1)))


def _real_page(folder: pathlib.Path, size: int) -> pathlib.Path:
    """The same page painted with the real pigments (the shipped library fitted to the USGS grain series)."""
    from naraehon_fit.page.synthetic import make_page, write_page

    page = make_page(size, size, n_regions=max(12, size // 16), seed=7, pigment_set="real")
    cfg = write_page(folder, page, "tiff")
    cfg.write_text(cfg.read_text().replace("chunk: {rows: 32, cols: 32}", "chunk: {rows: 128, cols: 128}"))
    return cfg


def _stats(v: list[float]) -> str:
    return f"{statistics.median(v):,.0f} [{min(v):,.0f}-{max(v):,.0f}]"


def throughput(folder: pathlib.Path, size: int, runs: int) -> list[str]:
    from naraehon_fit.page import load_page_config, map_page

    acc, err = _accuracy(folder, _page(folder, size, six=False))
    real = folder / "real"
    acc_real, err_real = _accuracy(real, _real_page(real, size))
    cfg6 = load_page_config(_page(folder, size, six=True))
    map_page(cfg6, restart=True)  # warm-up: compiles the 6-entry program
    rate, prep = [], []
    for _ in range(runs):
        s = map_page(cfg6, restart=True).summary
        rate.append(s["timings"]["pixels_per_s"])
        prep.append(s["timings"]["prepare_s"])
    dask_rate = []
    for _ in range(max(2, runs // 2)):
        s = map_page(cfg6, restart=True, scheduler="local:2").summary
        dask_rate.append(s["timings"]["pixels_per_s"])
    n = s["pixels_fitted"]
    return [
        f"Page {size} x {size} ({n:,} pixels fitted), 16 bands, 3 lights, tiles 128 x 128.",
        "",
        "| what | value |",
        "|---|---|",
        f"| accuracy, 4 distinct pigments: pigment right | {acc:.4f} of pixels (target >= 0.99) |",
        f"| accuracy: median grain-size error | {err:.4f} (target <= 0.10) |",
        (
            f"| accuracy, 4 REAL pigments (the shipped library fitted to the USGS grain series): pigment right | "
            f"{acc_real:.4f} of pixels (target >= 0.99) |"
        ),
        f"| accuracy, real pigments: median grain-size error | {err_real:.4f} (target <= 0.10) |",
        f"| in-process, 6 entries: pixels/s, median [range] of {runs} | {_stats(rate)} (target >= 20,000) |",
        f"| tabulation per page (prepare_s), median of {runs} | {statistics.median(prep):.1f} s |",
        (
            f"| Dask local:2 (2 worker processes), pixels/s of {len(dask_rate)} (cluster start and each worker's "
            f"compile included) | {_stats(dask_rate)} |"
        ),
        f"| a 2000 x 3000 page at the in-process median | {6e6 / statistics.median(rate) / 60:.1f} min |",
    ]


def _tile_frames(src: pathlib.Path, dst: pathlib.Path, k: int) -> pathlib.Path:
    """The 1-megapixel page's frames tiled k x k (written tile by tile: never the whole frame in memory)."""
    import tifffile

    dst.mkdir(parents=True, exist_ok=True)
    for f in src.glob("*.tif"):
        a = tifffile.imread(f)
        shape = (a.shape[0] * k, a.shape[1] * k) + a.shape[2:]
        with tifffile.TiffWriter(dst / f.name, bigtiff=True) as w:
            w.write(
                _tiles_of(a, k),
                shape=shape,
                dtype=a.dtype,
                tile=(a.shape[0] // 4, a.shape[1] // 4),
                photometric="minisblack",
                planarconfig="contig" if a.ndim == 3 else None,
            )
    for name in ("page.yaml", "truth.npz", "README.md"):
        if (src / name).exists():
            shutil.copy(src / name, dst / name)
    return dst / "page.yaml"


def _tiles_of(a: np.ndarray, k: int):
    """The k x k tiling of ``a`` as TIFF tiles (row-major, each tile a quarter of a's side)."""
    t0, t1 = a.shape[0] // 4, a.shape[1] // 4
    for i in range(4 * k):
        for j in range(4 * k):
            r, c = (i % 4) * t0, (j % 4) * t1
            yield a[r : r + t0, c : c + t1]


#: runs ``fit-pigment map`` and prints the process's own peak RSS (VmHWM, which exec resets; ``ru_maxrss`` from
#: ``wait4`` would also count the parent's pages resident at the fork, here the generated page's gigabytes)
_CHILD = (
    "import sys\n"
    "from naraehon_fit.cli.main import main\n"
    "rc = main(sys.argv[1:])\n"
    "hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM:')][0].split()[1]\n"
    "print('VmHWM_kB', hwm, file=sys.stderr)\n"
    "sys.exit(rc)\n"
)


def _peak_rss_mib(args: list[str]) -> tuple[float, float]:
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _CHILD, *args], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"fit-pigment {args} exited {proc.returncode}: {proc.stderr[-2000:]}")
    kb = next(line.split()[1] for line in proc.stderr.splitlines() if line.startswith("VmHWM_kB"))
    return int(kb) / 1024.0, time.perf_counter() - t


def memory(folder: pathlib.Path, sizes_mp: list[int]) -> list[str]:
    base = folder / "mp1"
    _page(base, 1024, six=True)
    rows = ["| page | pixels | peak RSS (MiB) | wall (s) |", "|---|---|---|---|"]
    for mp in sizes_mp:
        k = round(mp**0.5)
        cfg = base / "page6.yaml" if k == 1 else _tile_frames(base, folder / f"mp{mp}", k)
        if k > 1:
            _page(cfg.parent, 1024 * k, six=True)
            cfg = cfg.parent / "page6.yaml"
        rss, wall = _peak_rss_mib(["map", "--config", str(cfg), "--quiet", "--restart"])
        rows.append(f"| {1024 * k} x {1024 * k} | {(1024 * k) ** 2:,} | {rss:,.0f} | {wall:.0f} |")
    return [
        "Peak resident memory of `fit-pigment map` (a child process: its VmHWM; target <= 2 GB):",
        "",
        *rows,
    ]


def viewer_fps(folder: pathlib.Path, runs: int, side: int = 2048) -> list[str]:
    import zarr

    from naraehon_fit.page import PageStore
    from naraehon_fit.page.viewer import write_viewer

    src = PageStore.open(folder / "out")
    big = folder / "big" / "maps.zarr"
    g = zarr.open_group(str(big), mode="w")
    for name in src.group.array_keys():
        a = np.asarray(src.group[name][...])
        reps = (side // a.shape[0] + 1, side // a.shape[1] + 1) + (1,) * (a.ndim - 2)
        t = np.tile(a, reps)[:side, :side]
        g.create_array(name, shape=t.shape, dtype=t.dtype, chunks=(256, 256) + t.shape[2:])[...] = t
    g.attrs.update(src.attrs)
    t0 = time.perf_counter()
    html = write_viewer(PageStore.open(big), folder / "big" / "page.html")
    build_s = time.perf_counter() - t0
    from naraehon_fit.page.browser import chromium_paths

    if None in chromium_paths():
        return ["Viewer: NOT MEASURED (Debian's chromium and chromium-driver are not installed)."]
    rows = [
        (
            "| window (canvas = window less the 230 px panel) | viewer, frames per second, median [range] | "
            "floor: the same canvas only cleared, frames per second |"
        ),
        "|---|---|---|",
    ]
    version = "?"
    for w, h in ((1280, 800), (1920, 1080), (side + 230, side)):
        fps, floor, version = _fps(html, (w, h), runs)
        rows.append(f"| {w} x {h} | {_fps_stats(fps)} | {_fps_stats(floor)} |")
    return [
        (
            f"Viewer: a {side} x {side} map, page of {html.stat().st_size / 1e6:.1f} MB written in {build_s:.1f} s; "
            f"Chromium {version} headless, WebGL2 on SwiftShader (the CPU: no GPU here), the map fitted to the "
            f"window; frames per second while the light moves ({runs} x 3 s; target >= 30):"
        ),
        "",
        *rows,
    ]


def _fps_stats(v: list[float]) -> str:
    return f"{statistics.median(v):.1f} [{min(v):.1f}-{max(v):.1f}]"


def _fps(html: pathlib.Path, window: tuple[int, int], runs: int) -> tuple[list[float], list[float], str]:
    from naraehon_fit.page.browser import headless_chromium

    d = headless_chromium(window)
    try:
        d.get(html.as_uri())
        for _ in range(600):
            if d.execute_script("return document.getElementById('status').textContent"):
                break
            time.sleep(0.1)

        def measure(ms: int, floor: bool) -> float:
            js = f"window.viewer.measureFps({ms}, {str(floor).lower()}).then(arguments[arguments.length-1])"
            return float(d.execute_async_script(js))

        measure(1000, False)  # warm-up, not counted
        fps, floor = [], []
        for _ in range(runs):  # interleaved: the two see the same load
            fps.append(measure(3000, False))
            floor.append(measure(3000, True))
        return fps, floor, str(d.capabilities.get("browserVersion", "?"))
    finally:
        d.quit()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--memory-mp", default="1,16", help="page sizes of the memory table, megapixels (squares)")
    ap.add_argument("--parts", default="throughput,memory,viewer", help="which parts to run (comma-separated)")
    ap.add_argument("--smoke", action="store_true", help="a 64 x 64 page, one run, no memory table: NOT figures")
    args = ap.parse_args(argv)
    if args.smoke:
        args.runs, args.size, args.memory_mp = 1, 64, ""
    import naraehon_fit  # noqa: F401 (float64)

    with tempfile.TemporaryDirectory(prefix="bench_page_") as tmp:
        folder = pathlib.Path(tmp)
        lines = [f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores.", ""]
        parts = set(args.parts.split(","))
        if parts & {"throughput", "viewer"}:
            lines += [*throughput(folder, args.size, args.runs), ""]
        sizes = [int(x) for x in args.memory_mp.split(",") if x.strip()]
        if sizes and "memory" in parts:
            lines += [*memory(folder, sizes), ""]
        if "viewer" in parts:
            lines += viewer_fps(folder, args.runs, 256 if args.smoke else 2048)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
