"""``fit-pigment render --maps M --light AZ,EL``: the mapped page relit (:mod:`naraehon_fit.page.render`).

    fit-pigment render --maps DIR [--light AZ,EL] [--view ZENITH,AZ] [--crop ROW,COL,H,W] [--scale N] --out PATH

Writes ``PATH.png`` (sRGB) and ``PATH.exr`` (linear sRGB, float32). Exit status 0, or 2 for usage and input
errors (printed on stderr).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from naraehon_fit.cli.messages import print_error
from naraehon_fit.errors import InputError

__all__ = ["main", "parse_numbers"]

PROG = "fit-pigment render"


def parse_numbers(text: str, n: int, option: str) -> tuple[float, ...]:
    """``n`` comma-separated numbers of ``option`` (InputError naming it otherwise)."""
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if len(values) != n:
        raise InputError(f"{option} {text!r}: give {n} comma-separated numbers", key=option)
    return values


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=PROG, description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--maps", required=True, help="a map's output folder (or its maps.zarr)")
    ap.add_argument("--light", default="0,45", help="light azimuth,elevation in degrees (default 0,45)")
    ap.add_argument("--view", default=None, help="view zenith,azimuth in degrees (default the capture's)")
    ap.add_argument("--crop", default=None, help="row,col,height,width of a window, pixels")
    ap.add_argument("--scale", type=int, default=1, help="integer magnification (each pixel repeated)")
    ap.add_argument("--out", required=True, help="output path without suffix (.png and .exr are written)")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = _parser().parse_args(argv)
    except SystemExit as e:
        return 0 if e.code == 0 else 2
    from naraehon_fit.page import PageStore
    from naraehon_fit.page.render import Crop, render, write_render

    try:
        store = PageStore.open(args.maps)
        light = parse_numbers(args.light, 2, "--light")
        view = parse_numbers(args.view, 2, "--view") if args.view else None
        crop = None
        if args.crop:
            r, c, h, w = (int(v) for v in parse_numbers(args.crop, 4, "--crop"))
            crop = Crop(r, c, h, w)
        rgb = render(store, (light[0], light[1]), None if view is None else (view[0], view[1]), crop, args.scale)
        files = write_render(rgb, args.out, {"light": args.light, "maps": str(store.path)})
    except InputError as e:
        print_error(PROG, "error", e, rich=False)
        return 2
    for f in files:
        print(f)
    return 0
