"""Writing files so that nothing is ever half-written, and hashing them: the one home of both.

Every output of the package (fit.json, plots, exports, EXR tables, chain files, the program cache) is written
through :func:`write_bytes_atomic`, :func:`write_text_atomic` or :func:`write_atomic`: into a temporary file in the
destination's folder, flushed and fsynced, then renamed over the destination with ``os.replace`` (atomic on
POSIX and Windows). A reader sees the old file or the new one, never a mixture; an interrupted write leaves the
old file and no temporary file behind. A write that fails (a full disk, a read-only folder) raises
:class:`WriteFailed` naming the file, after removing its temporary file. A process killed mid-write (SIGKILL)
cannot remove its temporary file: the next write of the same file removes those of dead processes (temporary
names hold the host and the process id).

Input files read whole go through :func:`read_input`: regular files of at most :data:`MAX_INPUT_BYTES` only (a
device, a pipe or a larger file is an InputError naming it, before anything is read).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import pathlib
import re
import socket
import stat
import tempfile
from collections.abc import Callable

from naraehon_fit.errors import InputError

__all__ = [
    "MAX_INPUT_BYTES",
    "WriteFailed",
    "read_input",
    "safe_name",
    "sha256_bytes",
    "sha256_file",
    "write_atomic",
    "write_bytes_atomic",
    "write_text_atomic",
]

_CHUNK = 1 << 20
#: the largest input file read whole (spectra, configs, fit.json, libraries): 64 MiB, some thousand times the
#: largest real one (a USGS spectrum with 2151 bands is ~100 kB)
MAX_INPUT_BYTES = 64 << 20


class WriteFailed(InputError, OSError):
    """An output could not be written (a full disk, a read-only or missing folder, permissions): an
    :class:`~naraehon_fit.errors.InputError` (the command line exits with status 2) and an ``OSError`` (callers
    that tolerate a failed write, such as the program cache, catch it as one). Nothing was half-written."""

    def __str__(self) -> str:  # the message naming the file (OSError's own would be "[Errno N] ..." alone)
        return str(self.args[0]) if self.args else ""


def _tmp_prefix(path: pathlib.Path) -> str:
    """The start of the temporary names of ``path``'s writes from this process: the host and the process id."""
    host = "".join(c if c.isalnum() else "-" for c in socket.gethostname())[:32]
    return f".{path.name}.{host}-{os.getpid()}."


def _alive(pid: int) -> bool:
    """Whether process ``pid`` of this host runs (on Windows always True: its os.kill would end the process)."""
    if os.name == "nt":  # pragma: no cover - no POSIX signal 0 there; stale files are left
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # PermissionError: another user's live process
        return True
    return True


def _remove_stale(path: pathlib.Path) -> None:
    """Remove the temporary files of ``path`` left by processes of this host that died mid-write."""
    start = _tmp_prefix(path).rsplit("-", 1)[0] + "-"  # .NAME.HOST-
    with contextlib.suppress(OSError):
        for p in path.parent.glob(f"{_glob_escape(start)}*.tmp*"):
            pid = p.name[len(start) :].split(".", 1)[0]
            if pid.isdigit() and not _alive(int(pid)):
                with contextlib.suppress(OSError):
                    p.unlink()


def _glob_escape(name: str) -> str:
    """``name`` with the characters glob treats specially escaped."""
    return "".join(f"[{c}]" if c in "*?[" else c for c in name)


def write_atomic(
    path: str | os.PathLike[str], write: Callable[[str], object], *, keep_suffix: bool = True
) -> pathlib.Path:
    """Call ``write(tmp_path)`` to fill a temporary file next to ``path``, then rename it to ``path``.

    For writers that want a file name (OpenEXR, h5py). With ``keep_suffix`` the temporary file ends in
    ``.tmp`` + ``path``'s suffix, for libraries that choose the format by suffix; else it ends in ``.tmp``.
    Returns ``path``. An ``OSError`` on the way (a full disk, a read-only folder) is raised as
    :class:`WriteFailed` naming ``path``, once the temporary file is removed; ``path`` is then unchanged.
    """
    path = pathlib.Path(path)
    suffix = ".tmp" + (path.suffix if keep_suffix else "")
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _remove_stale(path)
        fd, tmp = tempfile.mkstemp(prefix=_tmp_prefix(path), suffix=suffix, dir=path.parent)
        os.close(fd)
        write(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        if isinstance(e, OSError) and not isinstance(e, WriteFailed):
            err = WriteFailed(f"cannot be written ({e.strerror or e}); nothing was written", file=str(path))
            err.errno, err.strerror = e.errno, e.strerror
            raise err from e
        raise
    return path


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> pathlib.Path:
    """Write ``data`` to ``path`` atomically (temporary file in the same folder, fsync, ``os.replace``)."""
    return write_atomic(path, lambda tmp: pathlib.Path(tmp).write_bytes(data), keep_suffix=False)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> pathlib.Path:
    """Write ``text`` (UTF-8, line ends as given) to ``path`` atomically (:func:`write_bytes_atomic`)."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def read_input(path: str | os.PathLike[str], what: str = "file", limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of the input file ``path``, read whole. Missing, a folder, not a regular file (a device, a pipe),
    unreadable or larger than ``limit`` bytes (default :data:`MAX_INPUT_BYTES`): an InputError naming it (``what``
    names the kind of file in the message)."""
    file = os.fspath(path)
    try:
        st = os.stat(file)
        if stat.S_ISDIR(st.st_mode):
            raise InputError(f"is a folder, not a {what}", file=file)
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"is not a regular file (a device or a pipe?), not a {what}", file=file)
        if st.st_size > limit:
            raise InputError(f"{what} of {st.st_size} bytes: at most {limit} bytes are read", file=file)
        with open(file, "rb") as fh:
            data = fh.read(limit + 1)
    except FileNotFoundError:
        raise InputError(f"{what} not found", file=file) from None
    except PermissionError:
        raise InputError("permission denied", file=file) from None
    except OSError as e:
        raise InputError(f"cannot be read ({e.strerror or e})", file=file) from None
    if len(data) > limit:  # grew while read
        raise InputError(f"{what} larger than {limit} bytes: at most {limit} bytes are read", file=file)
    return data


#: names Windows reserves for devices, whatever the extension
_RESERVED = {"CON", "PRN", "AUX", "NUL", *(f"COM{i}" for i in range(10)), *(f"LPT{i}" for i in range(10))}


def safe_name(text: str, max_length: int = 64) -> str:
    """A file-name component made from a name a stranger chose (a pigment, a label): every run of characters
    outside ``[A-Za-z0-9_]`` becomes ``_`` (no separator, dot, NUL or drive survives, so it cannot leave its
    folder), no leading or trailing ``_``, not a Windows device name (``CON`` -> ``CON_``), and at most
    ``max_length`` characters (a longer one keeps its start and ends in 8 hex digits of the name's SHA-256).
    May be empty (the caller supplies a default)."""
    base = re.sub(r"[^A-Za-z0-9_]+", "_", text).strip("_")
    if base.upper() in _RESERVED:
        base += "_"
    if len(base) > max_length:
        base = base[: max_length - 9] + "_" + hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()[:8]
    return base


def sha256_bytes(data: bytes) -> str:
    """The SHA-256 hex digest of ``data``."""
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: str | os.PathLike[str]) -> str:
    """The SHA-256 hex digest of the file at ``path`` (read in 1 MiB chunks). Raises ``OSError`` if unreadable."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(_CHUNK), b""):
            h.update(chunk)
    return h.hexdigest()
