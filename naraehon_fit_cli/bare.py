"""Bare packages for the helper process: ``naraehon_fit``'s packages without their ``__init__``.

Every ``__init__`` of ``naraehon_fit`` and of its subpackages re-exports names whose modules import JAX. The
helper process (:mod:`naraehon_fit.startup.helper`) must not import JAX (it imports colour-science while the
main process imports JAX), yet it imports modules inside those packages. :func:`install` puts a finder first on
``sys.meta_path`` that makes every ``naraehon_fit`` package an empty module with its ``__path__`` (so that its
submodules import as usual) and leaves plain modules to the normal import system.

Standard library only; used only in the helper process.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys

__all__ = ["BarePackages", "install"]

PACKAGE = "naraehon_fit"


class BarePackages(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds the packages of :data:`PACKAGE` and loads them without running their ``__init__``."""

    def find_spec(self, fullname, path, target=None):
        if fullname != PACKAGE and not fullname.startswith(PACKAGE + "."):
            return None
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        if spec is None or spec.submodule_search_locations is None:
            return None  # a plain module (or not found): the usual finders load it
        spec.loader = self
        return spec

    def create_module(self, spec):
        return None  # the default module, with __path__ from the spec

    def exec_module(self, module) -> None:
        pass  # the package's __init__ is not run


def install() -> None:
    """Put :class:`BarePackages` first on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, BarePackages) for f in sys.meta_path):
        sys.meta_path.insert(0, BarePackages())
