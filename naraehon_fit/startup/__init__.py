"""Start-up machinery of the ``fit-pigment`` command line: what makes a fit from the shell start fast.

Each piece is here because BENCHMARKS.md, section "fit", measures what it saves (warm and cold runs, with and
without the helper); nothing else in the package defers its imports for start-up time.

* the launcher :mod:`naraehon_fit_cli` (outside this package, standard library only): starts the helper process
  before the main process imports JAX, and ends the process without the interpreter's teardown once
  everything is written;
* :mod:`.helper`: the colour helper process (imports colour-science and matplotlib on the second core while the
  main process imports JAX, then resamples the spectra, computes CIEDE2000 and renders fit.png). The helper
  imports the package's numpy-only modules without running any package ``__init__`` (those import JAX): the
  launcher's boot code makes every ``naraehon_fit`` package a bare one (``naraehon_fit_cli.bare``);
* :mod:`.jax_cache`: JAX's persistent compilation cache (a second run skips XLA's compile);
* :mod:`.programs`: the cache of traced-and-lowered programs (a second run skips tracing as well).

This package's ``__init__`` imports nothing: the helper process imports :mod:`.helper` without JAX.
"""
