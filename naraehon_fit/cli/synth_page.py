"""``fit-pigment synth-page --out DIR``: write a SYNTHETIC test page (:mod:`naraehon_fit.page.synthetic`).

    fit-pigment synth-page --out DIR [--rows R] [--cols C] [--noise 0.01] [--seed 0] [--format tiff|envi|bands|exr]
                           [--pigments synthetic|real]

Prints the path of the page config it wrote (map it with ``fit-pigment map --config``). Exit status 0, or 2.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from naraehon_fit.cli.messages import print_error
from naraehon_fit.errors import InputError

__all__ = ["main"]

PROG = "fit-pigment synth-page"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog=PROG, description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--out", required=True, help="the folder to write")
    ap.add_argument("--rows", type=int, default=64)
    ap.add_argument("--cols", type=int, default=96)
    ap.add_argument("--noise", type=float, default=0.01, help="relative noise (0.01 = 1%%)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--format", choices=("tiff", "envi", "bands", "exr"), default="tiff")
    ap.add_argument(
        "--pigments",
        default="synthetic",
        metavar="SET",
        help="the pigment set (naraehon_fit.page.synthetic.PIGMENT_SETS): synthetic (the SYNTHETIC example "
        "truths, default) or real (the models fitted to the real USGS grain series)",
    )
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:
        return 0 if e.code == 0 else 2
    from naraehon_fit.page.synthetic import make_page, write_page

    try:
        if not (4 <= args.rows <= 8192 and 4 <= args.cols <= 8192):
            raise InputError("--rows and --cols: valid range is 4-8192", key="--rows")
        if not 0 <= args.noise < 0.5:
            raise InputError(f"--noise {args.noise}: valid range is [0, 0.5)", key="--noise")
        page = make_page(args.rows, args.cols, noise=args.noise, seed=args.seed, pigment_set=args.pigments)
        print(write_page(args.out, page, args.format))
    except InputError as e:
        print_error(PROG, "error", e, rich=False)
        return 2
    return 0
