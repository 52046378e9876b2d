"""The ``fit-pigment`` command line (started by the stdlib-only launcher :mod:`naraehon_fit_cli`)."""
