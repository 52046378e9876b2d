"""The formats :func:`~naraehon_fit.read_measurement` reads, by name, and the format a file's extension implies.

Adding a format is one module defining a :class:`~naraehon_fit.spectra.readers.base.TableFormat` (or a
:class:`~naraehon_fit.spectra.readers.base.MeasurementFormat`) and one entry in :data:`READERS`.
"""

from __future__ import annotations

import os
import pathlib

from naraehon_fit.errors import InputError
from naraehon_fit.spectra.readers.base import MeasurementFormat, TableFormat
from naraehon_fit.spectra.readers.delimited import CSV, TSV
from naraehon_fit.spectra.readers.json_measurement import JSON
from naraehon_fit.spectra.readers.oceanoptics import OCEANVIEW, SPECTRASUITE

__all__ = ["FORMATS", "READERS", "get_format", "infer_format"]

READERS: dict[str, TableFormat | MeasurementFormat] = {f.name: f for f in (CSV, TSV, OCEANVIEW, SPECTRASUITE, JSON)}
#: the format names, in the order error messages list them.
FORMATS = tuple(READERS)


def infer_format(path: str | os.PathLike) -> str:
    """The format name a file's extension implies (``.txt`` and ``.dat`` are OceanView exports)."""
    ext = pathlib.Path(path).suffix.lower()
    for name, fmt in READERS.items():
        if ext in fmt.suffixes:
            return name
    raise InputError(
        f"cannot tell the format from the extension {ext!r}; give format: one of {FORMATS}", file=str(path)
    )


def get_format(name: str, path: str | os.PathLike) -> TableFormat | MeasurementFormat:
    """The reader of format ``name`` (an InputError naming ``path`` and the valid names if there is none)."""
    try:
        return READERS[name]
    except KeyError:
        raise InputError(f"format {name!r}: valid values are {FORMATS}", file=str(path)) from None
