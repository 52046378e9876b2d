"""Writing files so that nothing is ever half-written, and hashing them: the one home of both.

Every output of the package (fit.json, plots, exports, EXR tables, chain files, the program cache) is written
through :func:`write_bytes_atomic`, :func:`write_text_atomic` or :func:`write_atomic`: into a temporary file in the
destination's folder, flushed and fsynced, then renamed over the destination with ``os.replace`` (atomic on
POSIX and Windows). A reader sees the old file or the new one, never a mixture; an interrupted write leaves the
old file and no temporary file behind.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import pathlib
import tempfile
from collections.abc import Callable

__all__ = ["sha256_bytes", "sha256_file", "write_atomic", "write_bytes_atomic", "write_text_atomic"]

_CHUNK = 1 << 20


def write_atomic(
    path: str | os.PathLike[str], write: Callable[[str], object], *, keep_suffix: bool = True
) -> pathlib.Path:
    """Call ``write(tmp_path)`` to fill a temporary file next to ``path``, then rename it to ``path``.

    For writers that want a file name (OpenEXR, h5py). With ``keep_suffix`` the temporary file ends in
    ``.tmp`` + ``path``'s suffix, for libraries that choose the format by suffix; else it ends in ``.tmp``.
    Returns ``path``.
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = ".tmp" + (path.suffix if keep_suffix else "")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> pathlib.Path:
    """Write ``data`` to ``path`` atomically (temporary file in the same folder, fsync, ``os.replace``)."""
    return write_atomic(path, lambda tmp: pathlib.Path(tmp).write_bytes(data), keep_suffix=False)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> pathlib.Path:
    """Write ``text`` (UTF-8, line ends as given) to ``path`` atomically (:func:`write_bytes_atomic`)."""
    return write_bytes_atomic(path, text.encode("utf-8"))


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
