"""``fit-pigment``: fit a pigment's grain series from a config, predict a grain size from a fit, export fits.

    fit-pigment --config X.yaml [--out DIR] [--data-root DIR] [--no-posterior] [--resume] [--compare-laws]
                [--seed N] [--quiet]                                      (naraehon_fit.cli.fit)
    fit-pigment predict --fit DIR/fit.json --grain-size-um D [...]        (naraehon_fit.cli.predict)
    fit-pigment export --fit DIR/fit.json [...] --out PATH                (naraehon_fit.cli.export)
    fit-pigment map --config page.yaml [...]                              (naraehon_fit.cli.map)
    fit-pigment render --maps DIR --light AZ,EL [...] --out PATH          (naraehon_fit.cli.render)
    fit-pigment view --maps DIR --out page.html                           (naraehon_fit.cli.view)
    fit-pigment synth-page --out DIR [...]                                (naraehon_fit.cli.synth_page)

Exit status: 0 success, 3 when the posterior stopped at its step cap before converging (everything written,
flagged in fit.json), 2 usage or input errors (nothing written), 1 when the fit fails (the solver's status is
printed; nothing is written). Every error is printed on stderr, also with ``--quiet`` (which silences progress
and summaries only).

JAX's persistent compilation cache is on for a fit (:mod:`naraehon_fit.startup.jax_cache`), so a second run
skips compilation.
"""

from __future__ import annotations

import importlib
import sys
import time
from collections.abc import Sequence

from naraehon_fit.cli import fit
from naraehon_fit.startup.helper import Helper, using

__all__ = ["SUBCOMMANDS", "main"]

_T_START = time.perf_counter()

#: subcommand -> the module whose ``main(argv)`` runs it; anything else is the fit (:mod:`naraehon_fit.cli.fit`).
#: Imported when chosen: ``export`` imports colour-science and OpenEXR, which a fit's main process must not
#: import (the helper process imports colour-science meanwhile: BENCHMARKS.md, "fit").
SUBCOMMANDS = {
    "predict": "naraehon_fit.cli.predict",
    "export": "naraehon_fit.cli.export",
    "map": "naraehon_fit.cli.map",
    "render": "naraehon_fit.cli.render",
    "view": "naraehon_fit.cli.view",
    "synth-page": "naraehon_fit.cli.synth_page",
}


def main(argv: Sequence[str] | None = None, *, helper: Helper | None = None, t_start: float | None = None) -> int:
    """Entry point of ``fit-pigment``; returns the exit status.

    **Arguments:**

    - ``argv``: the arguments (default ``sys.argv[1:]``); a first argument naming a :data:`SUBCOMMANDS` entry
      runs that subcommand, anything else is a fit.
    - ``helper``: a :class:`naraehon_fit.startup.helper.Helper` (started by the ``naraehon_fit_cli`` launcher)
      to do the colour work of a fit in a second process; None does it here (subcommands never use it).
    - ``t_start``: when the process started (``time.perf_counter``), for fit.json's ``process_s``; default:
      when this module was imported.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in SUBCOMMANDS:
        if helper is not None:
            helper.close()
        return importlib.import_module(SUBCOMMANDS[argv[0]]).main(argv[1:])
    with using(helper):
        return fit.main(argv, t_start=_T_START if t_start is None else t_start)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
