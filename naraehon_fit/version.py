"""The package version (one place: ``naraehon_fit.__version__`` and the files the package writes read it here)."""

__all__ = ["__version__"]

__version__ = "0.1.0"
