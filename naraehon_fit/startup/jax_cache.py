"""JAX's persistent compilation cache for the command line: a second run loads the compiled programs.

The folder is ``$NARAEHON_FIT_CACHE_DIR`` (``off``, ``none``, ``0`` or empty: no cache), else
``$XDG_CACHE_HOME/naraehon_fit/jax`` (default ``~/.cache/naraehon_fit/jax``). The program cache
(:mod:`naraehon_fit.startup.programs`) keeps its files inside it.
"""

from __future__ import annotations

import os

import jax

__all__ = ["compilation_cache_dir", "enable_compilation_cache"]


def compilation_cache_dir() -> str | None:
    """The folder of JAX's persistent compilation cache (see the module docstring), None where it is off."""
    d = os.environ.get("NARAEHON_FIT_CACHE_DIR")
    if d is not None and d.strip().lower() in ("", "off", "none", "0"):
        return None
    if d is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        d = os.path.join(base, "naraehon_fit", "jax")
    return d


def enable_compilation_cache() -> str | None:
    """Turn JAX's persistent compilation cache on for every program (however short its compile), in
    :func:`compilation_cache_dir`. Returns the folder, or None where it is off or cannot be created."""
    d = compilation_cache_dir()
    if d is None:
        return None
    try:
        os.makedirs(d, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", d)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    except Exception:  # noqa: BLE001  # pragma: no cover - a read-only home must not stop a fit
        return None
    return d
