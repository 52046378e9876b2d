"""The ``fit-pigment`` command's launcher: starts the colour helper process, then runs ``naraehon_fit.cli.main``.

A fit from the command line needs JAX and colour-science with matplotlib, each slow to import (BENCHMARKS.md,
"fit"). One process cannot import both at once; two can, on two cores. So before importing ``naraehon_fit``
(whose ``__init__`` imports JAX) this launcher starts a second Python process that imports colour-science and
matplotlib and then does the package's colour work for the fit (:mod:`naraehon_fit.startup.helper` has the why
and the protocol; :mod:`naraehon_fit.startup` lists the start-up machinery). This module imports only the
standard library, and lives outside ``naraehon_fit`` so that importing it does not import JAX.

Set ``NARAEHON_FIT_HELPER=0`` to do everything in one process (the results are the same).
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import time

__all__ = ["main", "start_helper"]

# Runs in the helper: make every ``naraehon_fit`` package a bare one (its submodules importable, its __init__
# not run, since those import JAX), then serve requests.
_BOOT = """\
import sys
from naraehon_fit_cli import bare
bare.install()
from naraehon_fit.startup import helper
sys.exit(helper.serve())
"""

_NO_HELPER_COMMANDS = ("predict", "export", "-h", "--help")


def _wants_helper(argv: list[str]) -> bool:
    if os.environ.get("NARAEHON_FIT_HELPER", "1").strip().lower() in ("0", "off", "no", "false"):
        return False
    if (os.cpu_count() or 1) < 2:  # one core: the imports would only take turns
        return False
    return not (argv and argv[0] in _NO_HELPER_COMMANDS) and not any(a in ("-h", "--help") for a in argv)


def start_helper() -> subprocess.Popen | None:
    """Start the helper process (stdin/stdout pipes for the protocol, its stderr discarded); None if it cannot
    be started (the fit then does its colour work itself)."""
    try:
        return subprocess.Popen(
            [sys.executable, "-c", _BOOT],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            close_fds=True,
        )
    except OSError:
        return None


def main() -> int:
    """Entry point of ``fit-pigment``: exits the process with the command's status (see ``naraehon_fit.cli.main``)."""
    t_start = time.perf_counter()
    argv = sys.argv[1:]
    process = start_helper() if _wants_helper(argv) else None
    # Imported only now, after the helper started: naraehon_fit imports JAX (the overlap: BENCHMARKS.md, "fit").
    from naraehon_fit.cli.main import main as cli_main
    from naraehon_fit.startup.helper import Helper

    rc = cli_main(argv, helper=None if process is None else Helper(process), t_start=t_start)
    # Every output is written and closed (atomically) by now. Skip the interpreter's teardown, which frees JAX's
    # runtime and thousands of modules (its time: BENCHMARKS.md, "fit"): flush what Python buffers, then leave.
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    logging.shutdown()
    os._exit(rc)
