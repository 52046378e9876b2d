"""How the data shipped with the package are built (run from the repository root, e.g.
``python tools/build_rho_dt_table.py``). Not part of the installed package."""
