"""Start-up machinery of the command line (the colour helper process, the traced-program cache).

This package's ``__init__`` imports nothing: the helper process imports :mod:`.helper` without JAX.
"""
