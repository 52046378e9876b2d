"""The one strict JSON loader of the package: every JSON file it reads (measurements, fit.json, libraries) goes
through :func:`read_json`.

A file from a stranger is refused with an :class:`~naraehon_fit.errors.InputError` naming the file (and the line,
where there is one) when it is missing, a folder, a device or pipe, unreadable or too large, is not UTF-8, is not valid JSON, nests too deeply,
repeats a key within one object (``json`` would silently keep the last), or holds the non-standard literals
``NaN``, ``Infinity`` and ``-Infinity`` (the package never writes them: a missing value is ``null``).
"""

from __future__ import annotations

import json
import os
from typing import Any

from naraehon_fit.errors import InputError
from naraehon_fit.files import read_input

__all__ = ["parse_json", "read_json"]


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
    """:func:`parse_json` of the file at ``path``, read by :func:`naraehon_fit.files.read_input` (a regular file
    of at most ``MAX_INPUT_BYTES``; ``what`` names the kind of file in its messages)."""
    return parse_json(read_input(path, what), os.fspath(path))
