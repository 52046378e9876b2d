"""A cache of traced-and-lowered programs (``jax.export``), one step before JAX's persistent compilation cache.

JAX's persistent compilation cache saves the XLA compile of a program, but every new process still traces the
Python function and lowers it to StableHLO before it can look the compiled program up. For the fit that
tracing is most of a warm run (the solver loops of optimistix around the model: seconds, against tens of
milliseconds for the solve itself). This module serialises the lowered program with :mod:`jax.export` and, in a
later process, calls the deserialised program instead: no tracing, and the XLA compile it then asks for is the
one the persistent cache holds.

The cache is used only where JAX's persistent compilation cache is configured (``jax_compilation_cache_dir``:
the command line turns it on, see :mod:`naraehon_fit.startup.jax_cache`); its files go to a ``naraehon_fit_programs``
folder inside that directory. A program is keyed by everything that goes into it: the caller's description of
the problem (its static structure and constants), the shapes and dtypes of the arguments, the source of this
package and its data tables, the versions of jax, jaxlib, optimistix, equinox and lineax, the x64 flag and the
backend. A change to any of them is a new key. Each file begins with a magic and the SHA-256 of the program
after it: a file that is truncated, overwritten or cannot be deserialised is removed with a
:class:`~naraehon_fit.startup.jax_cache.CacheWarning`, and the program traced and stored again.
Files are written atomically (temporary file, then rename); beyond ``MAX_PROGRAMS`` files the least recently
used are removed.

Within one process every program called is also kept, compiled, in memory (``MAX_IN_MEMORY``, least recently used
dropped), with the cache on or off: without it each call of the fit would trace (cache off) or compile (cache on:
``jax.jit`` of a deserialised program is a new function) its program again, seconds for a solve of milliseconds.
"""

from __future__ import annotations

import collections
import functools
import hashlib
import importlib.metadata
import pathlib
import warnings
from collections.abc import Callable, Iterable
from typing import Any

import jax
from jax import export

from naraehon_fit.files import write_bytes_atomic
from naraehon_fit.startup.jax_cache import CacheWarning

_PACKAGE = pathlib.Path(__file__).resolve().parents[1]  # naraehon_fit/
_DEPENDENCIES = ("jax", "jaxlib", "optimistix", "equinox", "lineax")
SUBDIR = "naraehon_fit_programs"
MAX_PROGRAMS = 64  # the most recently used programs kept (each ~0.5 MB for the gunjo fit)
#: the most recently called programs this process keeps compiled (a second fit of the same structure in a notebook
#: or a battery then neither traces nor compiles): (cache folder, key) -> the jitted program
MAX_IN_MEMORY = 32
_MEMORY: collections.OrderedDict[tuple[str, str], Callable] = collections.OrderedDict()
_MAGIC = b"naraehon_fit program 1\n"  # then the SHA-256 (32 bytes) of the serialised program, then the program


def _pack(program: bytes) -> bytes:
    """The file's bytes: magic, digest, program."""
    return _MAGIC + hashlib.sha256(program).digest() + program


def _unpack(data: bytes) -> bytes:
    """The program of a file's bytes; ValueError when the magic or the digest does not match (a damaged file)."""
    n = len(_MAGIC)
    program = data[n + 32 :]
    if not data.startswith(_MAGIC) or hashlib.sha256(program).digest() != data[n : n + 32]:
        raise ValueError("not a program file of this package, or truncated or overwritten")
    return program


def program_cache_dir() -> pathlib.Path | None:
    """The folder of cached programs, or None where JAX's persistent compilation cache is off."""
    d = jax.config.jax_compilation_cache_dir  # pyright: ignore[reportAttributeAccessIssue] (a jax flag)
    if not d:
        return None
    return pathlib.Path(d) / SUBDIR


@functools.lru_cache(maxsize=1)
def _environment_digest() -> str:
    """sha256 of the package source, its data files, the dependency versions and the numeric configuration."""
    h = hashlib.sha256()
    for p in sorted(_PACKAGE.rglob("*.py")):
        h.update(str(p.relative_to(_PACKAGE)).encode())
        h.update(p.read_bytes())
    for p in sorted((_PACKAGE / "data").glob("*")):
        st = p.stat()
        h.update(f"{p.name}:{st.st_size}:{st.st_mtime_ns}".encode())
    for name in _DEPENDENCIES:
        try:
            version = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:  # pragma: no cover - all are dependencies
            version = "?"
        h.update(f"{name}={version}".encode())
    x64 = jax.config.jax_enable_x64  # pyright: ignore[reportAttributeAccessIssue] (a jax flag)
    h.update(f"x64={x64};backend={jax.default_backend()}".encode())
    return h.hexdigest()


def program_key(parts: Iterable[bytes | str], args) -> str:
    """The cache key of a program: the caller's parts, the arguments' shapes and dtypes and the environment."""
    h = hashlib.sha256(_environment_digest().encode())
    for part in parts:
        h.update(part if isinstance(part, bytes) else part.encode())
        h.update(b"\0")
    for a in jax.tree_util.tree_leaves(args):
        h.update(f"{getattr(a, 'shape', ())}:{getattr(a, 'dtype', type(a))}".encode())
    return h.hexdigest()


def _touch(path: pathlib.Path) -> None:
    try:
        path.touch()
    except OSError:  # pragma: no cover - a read-only cache
        pass


def _prune(where: pathlib.Path, keep: int = MAX_PROGRAMS) -> None:
    """Remove all but the ``keep`` most recently used programs."""
    try:
        files = sorted(where.glob("*.jaxexport"), key=lambda p: p.stat().st_mtime_ns, reverse=True)
        for p in files[keep:]:
            p.unlink(missing_ok=True)
    except OSError:  # pragma: no cover - a concurrent prune, or a read-only cache
        pass


def call_cached(
    make: Callable[[], Any],
    parts: Iterable[bytes | str],
    *args,
    stats: dict | None = None,
):
    """``make()(*args)``, through the in-process memo and the program cache where it is on.

    Args:
        make: builds the jitted function (only called when the program has to be traced).
        parts: what identifies the program besides its arguments' shapes: every static choice and every
            constant the function closes over (the caller's responsibility; see the module docstring).
        *args: the arrays to call it with.
        stats: optional dict; receives ``program_cache`` = ``"memory"`` (this process has called the program
            before: neither traced nor compiled again), ``"hit"``, ``"stored"`` or ``"off"``.

    Returns:
        The function's outputs.
    """
    where = program_cache_dir()
    info = stats if stats is not None else {}
    key = program_key(parts, args)
    memo = (str(where), key)
    if memo in _MEMORY:
        _MEMORY.move_to_end(memo)
        info["program_cache"] = "memory"
        return _MEMORY[memo](*args)
    fn, info["program_cache"] = _load_or_build(make, where, key, args)
    _MEMORY[memo] = fn
    while len(_MEMORY) > MAX_IN_MEMORY:
        _MEMORY.popitem(last=False)
    return fn(*args)


def clear_memory() -> None:
    """Forget the programs this process has called (the next call of each loads or traces it again)."""
    _MEMORY.clear()


def _load_or_build(make: Callable[[], Any], where: pathlib.Path | None, key: str, args) -> tuple[Callable, str]:
    """(the jitted program, how it was got: ``hit``, ``stored``, ``off`` or ``not stored (...)``)."""
    if where is None:
        return make(), "off"
    path = where / f"{key}.jaxexport"
    if path.exists():
        try:
            exported = export.deserialize(bytearray(_unpack(path.read_bytes())))
            _touch(path)
            return jax.jit(exported.call), "hit"
        except FileNotFoundError:  # removed meanwhile by another process's prune
            pass
        except Exception as e:  # noqa: BLE001 - a truncated or incompatible file: trace again and replace it
            path.unlink(missing_ok=True)
            warnings.warn(f"program cache: removed the damaged entry {path} ({e}); tracing again", CacheWarning)
    # The program is only ever read back by this installation (the key holds every version), so the custom
    # calls' cross-version compatibility that jax.export checks for does not matter here.
    exported = export.export(make(), disabled_checks=[export.DisabledSafetyCheck.custom_call("ALL")])(*args)
    try:
        write_bytes_atomic(path, _pack(bytes(exported.serialize())))
        _prune(where)
        status = "stored"
    except (OSError, ImportError) as e:  # pragma: no cover - a read-only cache must not stop a fit
        status = f"not stored ({type(e).__name__}: {e})"
    return jax.jit(exported.call), status
