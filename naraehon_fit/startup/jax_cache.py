"""JAX's persistent compilation cache for the command line: a second run loads the compiled programs.

The folder is ``$NARAEHON_FIT_CACHE_DIR`` (``off``, ``none``, ``0`` or empty: no cache), else
``$XDG_CACHE_HOME/naraehon_fit/jax`` (default ``~/.cache/naraehon_fit/jax``). The program cache
(:mod:`naraehon_fit.startup.programs`) keeps its files inside it.

JAX writes its entries in place (not atomically) and never replaces one that exists, so an entry truncated by a
killed process or a full disk, or overwritten with garbage, would be read, fail and be recompiled on every run.
:func:`enable_compilation_cache` therefore checks each entry once (it must decompress), removes the damaged ones
with a :class:`CacheWarning` (JAX then compiles and stores them again), and records what it checked in
``naraehon_fit_verified.json`` in the folder.
"""

from __future__ import annotations

import json
import os
import pathlib
import time
import warnings
import zlib
from collections.abc import Callable

import jax

from naraehon_fit.files import write_text_atomic

__all__ = ["CacheWarning", "compilation_cache_dir", "discard_damaged_entries", "enable_compilation_cache"]

_SUFFIX = "-cache"  # JAX's LRU cache: <key>-cache
_VERIFIED = "naraehon_fit_verified.json"
#: entries younger than this (s) are checked by a later run: another process may be writing them now
SETTLE_S = 10.0


class CacheWarning(UserWarning):
    """A cache entry (JAX's compilation cache, the program cache) was damaged: it was removed and is rebuilt."""


def _decompress() -> Callable[[bytes], bytes]:
    """The decompressor of JAX's cache entries: zstd where JAX finds one (Python 3.14, or zstandard), else zlib."""
    try:
        from compression import zstd  # pyright: ignore[reportMissingImports]  # Python >= 3.14

        return zstd.decompress  # pyright: ignore[reportUnknownMemberType, reportUnknownVariableType]
    except ImportError:
        pass
    try:
        import zstandard  # pyright: ignore[reportMissingImports]

        return zstandard.ZstdDecompressor().decompress  # pyright: ignore[reportUnknownMemberType]
    except ImportError:
        return zlib.decompress


def _checked(folder: pathlib.Path) -> dict[str, list[int]]:
    """The entries checked before: name -> [size, mtime_ns] (an unreadable record: none)."""
    try:
        data = json.loads((folder / _VERIFIED).read_text("utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def discard_damaged_entries(folder: str | os.PathLike[str]) -> list[str]:
    """Remove the entries of JAX's cache in ``folder`` that do not decompress, each with a :class:`CacheWarning`;
    returns their names. An entry is checked once (by name, size and mtime); one younger than :data:`SETTLE_S`
    is left for a later run."""
    where = pathlib.Path(folder)
    done = _checked(where)
    now, damaged, decompress, changed = time.time_ns(), [], _decompress(), False
    for p in sorted(where.glob(f"*{_SUFFIX}")):
        try:
            st = p.stat()
            if done.get(p.name) == [st.st_size, st.st_mtime_ns] or now - st.st_mtime_ns < SETTLE_S * 1e9:
                continue
            ok = _decompresses(decompress, p.read_bytes())
        except OSError:  # removed meanwhile by another process
            continue
        changed = True
        if ok:
            done[p.name] = [st.st_size, st.st_mtime_ns]
            continue
        damaged.append(p.name)
        p.unlink(missing_ok=True)
        done.pop(p.name, None)
        warnings.warn(f"JAX compilation cache: removed the damaged entry {p} (it is compiled again)", CacheWarning)
    if changed:
        present = {p.name for p in where.glob(f"*{_SUFFIX}")}
        try:
            write_text_atomic(where / _VERIFIED, json.dumps({k: v for k, v in done.items() if k in present}))
        except OSError:  # a read-only or full cache folder: checked again next time
            pass
    return damaged


def _decompresses(decompress: Callable[[bytes], bytes], data: bytes) -> bool:
    try:
        decompress(data)
    except Exception:  # noqa: BLE001 - zlib.error, zstd errors: the entry is damaged
        return False
    return True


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
    :func:`compilation_cache_dir`, after removing its damaged entries (:func:`discard_damaged_entries`).
    Returns the folder, or None where it is off or cannot be created."""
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
    discard_damaged_entries(d)
    return d
