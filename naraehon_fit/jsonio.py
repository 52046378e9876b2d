"""The one strict JSON loader of the package: every JSON file it reads (measurements, fit.json, libraries) goes
through :func:`read_json`.

A file from a stranger is refused with an :class:`~naraehon_fit.errors.InputError` naming the file (and the line,
where there is one) when it is missing, a folder or unreadable, is not UTF-8, is not valid JSON, nests too deeply,
repeats a key within one object (``json`` would silently keep the last), or holds the non-standard literals
``NaN``, ``Infinity`` and ``-Infinity`` (the package never writes them: a missing value is ``null``).
"""

from __future__ import annotations

import json
import os
import pathlib
from typing import Any

from naraehon_fit.errors import InputError

__all__ = ["parse_json", "read_bytes", "read_json"]


def read_bytes(path: str | os.PathLike[str], what: str = "file") -> bytes:
    """The bytes of ``path``; a missing, folder or unreadable path is an InputError naming it (``what`` names the
    kind of file in the message, e.g. ``"fit file"``)."""
    file = os.fspath(path)
    try:
        return pathlib.Path(file).read_bytes()
    except FileNotFoundError:
        raise InputError(f"{what} not found", file=file) from None
    except IsADirectoryError:
        raise InputError(f"is a folder, not a {what}", file=file) from None
    except PermissionError:
        raise InputError("permission denied", file=file) from None
    except OSError as e:
        raise InputError(f"cannot be read ({e.strerror or e})", file=file) from None


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON (a missing value is null)")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r} in one object")
        out[key] = value
    return out


def parse_json(data: bytes | str, file: str | None = None) -> Any:
    """The JSON value of ``data`` (UTF-8 bytes or text), strictly (see the module docstring).

    **Raises:** :class:`~naraehon_fit.errors.InputError` naming ``file`` and, for a syntax error, the line.
    """
    try:
        text = data.decode("utf-8") if isinstance(data, bytes) else data
    except UnicodeDecodeError as e:
        raise InputError(f"not UTF-8 text (byte {e.start})", file=file) from None
    try:
        return json.loads(text, parse_constant=_no_constant, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as e:
        raise InputError(f"not valid JSON: {e.msg} (column {e.colno})", file=file, line=e.lineno) from None
    except RecursionError:
        raise InputError("not valid JSON here: nested too deeply", file=file) from None
    except ValueError as e:
        raise InputError(f"not valid JSON here: {e}", file=file) from None


def read_json(path: str | os.PathLike[str], what: str = "file") -> Any:
    """:func:`parse_json` of the file at ``path`` (errors as :func:`read_bytes` and :func:`parse_json`)."""
    return parse_json(read_bytes(path, what), os.fspath(path))
