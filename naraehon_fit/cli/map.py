"""``fit-pigment map --config page.yaml``: per-pixel pigment, grain size and optical parameters of a whole page.

    fit-pigment map --config page.yaml [--restart] [--scheduler ADDRESS|local:N] [--quiet]

Writes ``<output>/maps.zarr`` (resumable while ``maps.partial.zarr``: a killed run continues from its last
finished tile when run again), ``maps.exr``, ``maps.png`` and ``page.json`` (:mod:`naraehon_fit.page`).

JAX's persistent compilation cache is on, as for a fit. Exit status 0, or 2 for usage and input errors (printed on stderr, also with ``--quiet``; nothing is written).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

from naraehon_fit.cli.messages import print_error
from naraehon_fit.cli.progress import progress_bar
from naraehon_fit.errors import InputError

__all__ = ["main"]

PROG = "fit-pigment map"


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=PROG, description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--config", required=True, help="the page config (YAML)")
    ap.add_argument("--restart", action="store_true", help="discard an unfinished map of other inputs")
    ap.add_argument("--scheduler", default=None, help="a Dask scheduler address (tcp://host:8786) or local:N")
    ap.add_argument("--quiet", action="store_true", help="no progress and no summary")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``fit-pigment map`` with ``argv``; returns the exit status."""
    try:
        args = _parser().parse_args(argv)
    except SystemExit as e:
        return 0 if e.code == 0 else 2
    from naraehon_fit.page import load_page_config, map_page
    from naraehon_fit.startup.jax_cache import enable_compilation_cache

    enable_compilation_cache()  # a second map of the page (or a resumed one) loads its programs
    try:
        cfg = load_page_config(args.config)
        with progress_bar(PROG, args.quiet) as progress:
            result = map_page(cfg, restart=args.restart, scheduler=args.scheduler, progress=progress)
    except InputError as e:
        print_error(PROG, "error", e, rich=False)
        return 2
    if not args.quiet:
        s = result.summary
        rows = [
            f"  {p['name']}: {p['pixels']} px, median d {_fmt(p['median_grain_size_um'])} µm" for p in s["pigments"]
        ]
        t = s["timings"]
        print(
            f"{s['page']}: {s['pixels_fitted']} pixels fitted in {t['total_s']:.1f} s "
            f"({_fmt(t['pixels_per_s'])} px/s), median ΔE2000 {_fmt(s['median_delta_e2000'])}"
        )
        print("\n".join(rows))
        print(json.dumps([str(f) for f in [result.store, *result.files]]))
    return 0


def _fmt(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.3g}"
