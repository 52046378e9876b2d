"""What every reader shares: the columns read from a file (:class:`Table`), the columns asked for, the cells.

A format is a :class:`TableFormat` (its file holds columns that :func:`~naraehon_fit.read_measurement` turns
into a :class:`~naraehon_fit.Measurement`: units, order, range, reduction, checks) or a
:class:`MeasurementFormat` (its file holds a whole measurement). Formats are found by name in
:mod:`naraehon_fit.spectra.readers.registry`.
"""

from __future__ import annotations

import codecs
import dataclasses
import math
import os
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from naraehon_fit.errors import InputError
from naraehon_fit.files import read_input
from naraehon_fit.spectra.measurement import Measurement

__all__ = ["Columns", "MeasurementFormat", "Table", "TableFormat", "number", "read_lines"]


@dataclasses.dataclass(frozen=True)
class Table:
    """Columns read from a file before they become a Measurement (internal).

    ``lines[i]`` is the 1-based line number of row i in the file."""

    file: str
    wavelength_nm: np.ndarray
    values: np.ndarray
    std: np.ndarray | None
    header: dict[str, str]
    lines: np.ndarray
    column: str
    scans: int = 1


class Columns(NamedTuple):
    """The columns asked for by name (None: the reader's default)."""

    value: str | None = None
    wavelength: str | None = None
    std: str | None = None


@dataclasses.dataclass(frozen=True)
class TableFormat:
    """A format whose file holds a wavelength column and a value column: ``read(path, columns) -> Table``."""

    name: str
    suffixes: tuple[str, ...]
    read: Callable[[str | os.PathLike, Columns], Table]


@dataclasses.dataclass(frozen=True)
class MeasurementFormat:
    """A format whose file holds a whole measurement: ``load(path) -> Measurement``."""

    name: str
    suffixes: tuple[str, ...]
    load: Callable[[str | os.PathLike], Measurement]


#: the byte-order marks of the Unicode encodings a spreadsheet's "Unicode text" export uses (UTF-32 first: its
#: little-endian mark begins with UTF-16's).
_BOMS = (
    (codecs.BOM_UTF32_LE, "utf-32"),
    (codecs.BOM_UTF32_BE, "utf-32"),
    (codecs.BOM_UTF16_LE, "utf-16"),
    (codecs.BOM_UTF16_BE, "utf-16"),
)


def read_lines(path: str | os.PathLike) -> list[str]:
    """The file's lines (UTF-8, with or without BOM, UTF-16 or UTF-32 with a BOM, else Latin-1); missing, folder,
    not a regular file, larger than :data:`~naraehon_fit.files.MAX_INPUT_BYTES` or empty: InputError."""
    data = read_input(path)
    bom = next((enc for mark, enc in _BOMS if data.startswith(mark)), None)
    try:
        text = data.decode(bom or "utf-8-sig")
    except UnicodeDecodeError as e:
        if bom is not None:
            raise InputError(f"not valid {bom} text after its byte-order mark ({e.reason})", file=str(path)) from None
        text = data.decode("latin-1")
    if not text.strip():
        raise InputError("file is empty", file=str(path))
    return text.splitlines()


def number(cell: str, file: str, line: int, column: str) -> float:
    """A float from a cell; empty cells are NaN here (decided by the caller), words are errors."""
    c = cell.strip()
    if c == "":
        return math.nan
    try:
        x = float(c)
    except ValueError:
        raise InputError(f"column '{column}': {c!r} is not a number", file=file, line=line) from None
    if not math.isfinite(x):
        raise InputError(
            f"column '{column}': {c!r} is not a finite number (NaN/Inf are not allowed)", file=file, line=line
        )
    return x
