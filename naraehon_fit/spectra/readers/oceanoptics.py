"""Ocean Optics text exports: OceanView and SpectraSuite.

``Key: Value`` header lines, then ``>>>>>Begin Spectral Data<<<<<`` (OceanView) or ``>>>>>Begin Processed
Spectral Data<<<<<`` (SpectraSuite), then tab-separated wavelength (nm) and value rows, optionally
``>>>>>End ... Data<<<<<``. Raw counts become a reflectance factor with a dark and a white reference of the same
spectrometer (:func:`naraehon_fit.spectra.counts.reduce_counts`).
"""

from __future__ import annotations

import math
import os

import numpy as np

from naraehon_fit.errors import InputError
from naraehon_fit.spectra.readers.base import Columns, Table, TableFormat, number, read_lines

__all__ = ["OCEANVIEW", "SPECTRASUITE", "read_oceanoptics"]

_BEGIN = (">>>>>begin spectral data<<<<<", ">>>>>begin processed spectral data<<<<<")
_PIXEL_KEYS = ("number of pixels in spectrum", "number of pixels in processed spectrum")
_SCANS_KEYS = ("scans to average", "spectra averaged")


def read_oceanoptics(path: str | os.PathLike) -> Table:
    """Read an Ocean Optics OceanView or SpectraSuite text export (wavelength, value), header as a dict.

    Header keys are lower-cased. ``Number of Pixels in Spectrum`` / ``Number of Pixels in Processed Spectrum``,
    when present, must match the rows read (a truncated export is an error). ``XAxis mode: Pixels`` is an
    error (wavelengths are needed).

    **Returns:** the :class:`~naraehon_fit.spectra.readers.base.Table` (wavelengths in nm, ``scans`` from the
    header).
    """
    file = str(path)
    raw = read_lines(path)
    header, start = _header(raw, file)
    if header.get("xaxis mode", "wavelengths").lower().startswith("pixel"):
        raise InputError("x axis is in pixels; export with 'XAxis mode: Wavelengths'", file=file, key="XAxis mode")
    wl, val, lines = [], [], []
    for j in range(start, len(raw)):
        s = raw[j].strip()
        if not s:
            continue
        if s.startswith(">>>>>"):
            break
        cells = s.split()  # tabs, or runs of tabs and spaces (columns aligned by hand)
        if len(cells) != 2:
            raise InputError(
                f"expected two tab-separated columns (wavelength, value), found {len(cells)}", file=file, line=j + 1
            )
        w = number(cells[0], file, j + 1, "wavelength")
        if math.isnan(w):
            raise InputError("column 'wavelength': empty cell", file=file, line=j + 1)
        wl.append(w)
        val.append(number(cells[1], file, j + 1, "value"))
        lines.append(j + 1)
    if not wl:
        raise InputError("no data rows after the Begin Spectral Data line", file=file, line=start)
    _check_pixel_count(header, len(wl), file)
    return Table(
        file=file,
        wavelength_nm=np.asarray(wl),
        values=np.asarray(val),
        std=None,
        header=header,
        lines=np.asarray(lines),
        column="value",
        scans=_scans(header, file),
    )


def _header(raw: list[str], file: str) -> tuple[dict[str, str], int]:
    """The ``Key: Value`` header (keys lower-cased, ``#`` lines joined as ``comment``) and the first data line."""
    header: dict[str, str] = {}
    for j, text in enumerate(raw):
        s = text.strip()
        if s.lower() in _BEGIN:
            return header, j + 1
        if s.startswith("#"):
            header["comment"] = (header.get("comment", "") + " " + s.lstrip("# ")).strip()
            continue
        if ":" in s:
            k, v = s.split(":", 1)
            header[k.strip().lower()] = v.strip()
    raise InputError(
        "no '>>>>>Begin Spectral Data<<<<<' (OceanView) or '>>>>>Begin Processed Spectral Data<<<<<' "
        "(SpectraSuite) line: not an Ocean Optics text export",
        file=file,
    )


def _check_pixel_count(header: dict[str, str], rows: int, file: str) -> None:
    for key in _PIXEL_KEYS:
        if key in header:
            try:
                n = int(header[key])
            except ValueError:
                raise InputError(f"header '{key}' is not an integer: {header[key]!r}", file=file) from None
            if n != rows:
                raise InputError(
                    f"header says {n} pixels but {rows} data rows were read (truncated export?)", file=file
                )


def _scans(header: dict[str, str], file: str) -> int:
    scans = 1
    for key in _SCANS_KEYS:
        if key in header:
            try:
                scans = int(header[key].split()[0])
            except (ValueError, IndexError):
                raise InputError(f"header '{key}' is not an integer: {header[key]!r}", file=file) from None
    return scans


def _read(path: str | os.PathLike, columns: Columns) -> Table:
    if columns.value is not None or columns.std is not None:
        raise InputError("'column'/'std_column' do not apply to Ocean Optics exports", file=str(path))
    return read_oceanoptics(path)


OCEANVIEW = TableFormat("oceanview", (".txt", ".dat"), _read)
SPECTRASUITE = TableFormat("spectrasuite", (), _read)
