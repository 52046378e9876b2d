"""CSV / TSV (and semicolon) tables with a header row naming their columns.

Optional ``# key: value`` lines before the header row become the table's header (recognised keys: ``unit``
(``fraction`` | ``percent``), ``wavelength_unit`` (``nm`` | ``um`` | ``angstrom``); all others become sample
metadata). A standard-deviation column is optional.
"""

from __future__ import annotations

import csv
import math
import os

import numpy as np

from naraehon_fit.errors import InputError
from naraehon_fit.spectra.readers.base import Columns, Table, TableFormat, number, read_lines

__all__ = ["CSV", "TSV", "read_table"]

_WAVELENGTH_PREFIXES = ("wavelength", "wl", "lambda")


def read_table(
    path: str | os.PathLike,
    *,
    column: str | None = None,
    wavelength_column: str | None = None,
    std_column: str | None = None,
    delimiter: str | None = None,
) -> Table:
    """Read a delimited text table (CSV, TSV, semicolon) with a header row naming its columns.

    Empty cells are returned as NaN (the caller drops them outside the fit range or rejects them inside);
    non-numeric or NaN/Inf cells are errors naming line and column. The wavelength column defaults to the
    first column whose name starts with ``wavelength`` (or ``wl``/``lambda``), else the first column.

    **Arguments:** ``column`` (the value column; default the only column left), ``wavelength_column``,
    ``std_column`` (optional), ``delimiter`` (default: guessed from the header row).

    **Returns:** the :class:`~naraehon_fit.spectra.readers.base.Table` (wavelengths in the file's unit).
    """
    file = str(path)
    raw = read_lines(path)
    header, i = _comment_header(raw, file)
    head_line = raw[i]
    if delimiter is None:
        delimiter = "\t" if "\t" in head_line else (";" if head_line.count(";") > head_line.count(",") else ",")
    names = [n.strip() for n in _cells(head_line, delimiter, file, i + 1)]
    if len(names) < 2:
        raise InputError(
            f"header row {head_line!r} has fewer than two columns (delimiter {delimiter!r})", file=file, line=i + 1
        )
    iw, iv, istd = _column_indices(names, Columns(column, wavelength_column, std_column), file, i + 1)
    wl, val, sd, lines = [], [], [], []
    for j in range(i + 1, len(raw)):
        text = raw[j]
        if not text.strip() or text.lstrip().startswith("#"):
            continue
        cells = _cells(text, delimiter, file, j + 1)
        if len(cells) < len(names):
            cells = cells + [""] * (len(names) - len(cells))
        w = number(cells[iw], file, j + 1, names[iw])
        if math.isnan(w):
            raise InputError(f"column '{names[iw]}': empty wavelength cell", file=file, line=j + 1)
        wl.append(w)
        val.append(number(cells[iv], file, j + 1, names[iv]))
        if istd is not None:
            sd.append(number(cells[istd], file, j + 1, names[istd]))
        lines.append(j + 1)
    if not wl:
        raise InputError("no data rows after the header row", file=file, line=i + 1)
    return Table(
        file=file,
        wavelength_nm=np.asarray(wl),
        values=np.asarray(val),
        std=np.asarray(sd) if istd is not None else None,
        header=header,
        lines=np.asarray(lines),
        column=names[iv],
    )


def _cells(text: str, delimiter: str, file: str, line: int) -> list[str]:
    """The cells of one row; a row the csv module cannot split (a cell over its 128 KiB limit) is an InputError."""
    try:
        return next(csv.reader([text], delimiter=delimiter))
    except csv.Error as e:
        raise InputError(f"unreadable row: {e}", file=file, line=line) from None


def _comment_header(raw: list[str], file: str) -> tuple[dict[str, str], int]:
    """The ``# key: value`` lines (keys lower-cased) before the header row, and the header row's index."""
    header: dict[str, str] = {}
    i = 0
    while i < len(raw) and (raw[i].lstrip().startswith("#") or not raw[i].strip()):
        body = raw[i].lstrip().lstrip("#").strip()
        if ":" in body:
            k, v = body.split(":", 1)
            header[k.strip().lower()] = v.strip()
        i += 1
    if i >= len(raw):
        raise InputError("no header row with column names and no data (only comments)", file=file)
    return header, i


def _column_indices(names: list[str], columns: Columns, file: str, line: int) -> tuple[int, int, int | None]:
    """Indices of the wavelength, value and (optional) standard-deviation columns."""

    def index(name: str, role: str) -> int:
        if name in names:
            return names.index(name)
        raise InputError(f"{role} column {name!r} not found; columns are {names}", file=file, line=line)

    if columns.wavelength is None:
        cand = [k for k, n in enumerate(names) if n.lower().startswith(_WAVELENGTH_PREFIXES)]
        iw = cand[0] if cand else 0
    else:
        iw = index(columns.wavelength, "wavelength")
    istd = index(columns.std, "std") if columns.std is not None else None
    if columns.value is None:
        others = [k for k in range(len(names)) if k not in (iw, istd)]
        if len(others) != 1:
            raise InputError(
                f"several value columns: choose one with 'column' (columns are {names})", file=file, line=line
            )
        return iw, others[0], istd
    return iw, index(columns.value, "value"), istd


def _read_csv(path: str | os.PathLike, columns: Columns) -> Table:
    return read_table(path, column=columns.value, wavelength_column=columns.wavelength, std_column=columns.std)


def _read_tsv(path: str | os.PathLike, columns: Columns) -> Table:
    return read_table(
        path, column=columns.value, wavelength_column=columns.wavelength, std_column=columns.std, delimiter="\t"
    )


CSV = TableFormat("csv", (".csv",), _read_csv)
TSV = TableFormat("tsv", (".tsv", ".tab"), _read_tsv)
