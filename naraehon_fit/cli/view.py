"""``fit-pigment view --maps M --out page.html``: a self-contained WebGL2 page that relights the mapped page as
the light is dragged, with zoom and a per-pixel readout (:mod:`naraehon_fit.page.viewer`).

Exit status 0, or 2 for usage and input errors (printed on stderr).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from naraehon_fit.cli.messages import print_error
from naraehon_fit.errors import InputError

__all__ = ["main"]

PROG = "fit-pigment view"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog=PROG, description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--maps", required=True, help="a map's output folder (or its maps.zarr)")
    ap.add_argument("--out", required=True, help="the HTML file to write")
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:
        return 0 if e.code == 0 else 2
    from naraehon_fit.page import PageStore
    from naraehon_fit.page.viewer import write_viewer

    try:
        print(write_viewer(PageStore.open(args.maps), args.out))
    except InputError as e:
        print_error(PROG, "error", e, rich=False)
        return 2
    return 0
