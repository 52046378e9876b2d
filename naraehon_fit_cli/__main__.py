"""``python -m naraehon_fit_cli``: the same as the ``fit-pigment`` command."""

from naraehon_fit_cli import main

main()
