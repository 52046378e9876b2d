"""Readers of measured spectra into :class:`~naraehon_fit.Measurement`, one module per format, found by name.

* ``csv`` / ``tsv``: :mod:`~naraehon_fit.spectra.readers.delimited`;
* ``oceanview`` / ``spectrasuite``: :mod:`~naraehon_fit.spectra.readers.oceanoptics` (raw counts with a dark and
  a white reference: :mod:`naraehon_fit.spectra.counts`);
* ``json``: :mod:`~naraehon_fit.spectra.readers.json_measurement`.

:func:`read_measurement` (:mod:`~naraehon_fit.spectra.readers.read`) reads a file in any of them and applies the
checks of :mod:`~naraehon_fit.spectra.readers.checks`; the formats are registered in
:mod:`~naraehon_fit.spectra.readers.registry`.
"""

from naraehon_fit.errors import InputWarning as InputWarning
from naraehon_fit.files import sha256_file as sha256_file
from naraehon_fit.spectra.counts import CountsNoise as CountsNoise, reduce_counts as reduce_counts
from naraehon_fit.spectra.readers.base import Table as Table
from naraehon_fit.spectra.readers.checks import (
    NEGATIVE_FLOOR as NEGATIVE_FLOOR,
    NEGATIVE_FLOOR_STD as NEGATIVE_FLOOR_STD,
    NEGATIVE_SIGMAS as NEGATIVE_SIGMAS,
    PERCENT_THRESHOLD as PERCENT_THRESHOLD,
)
from naraehon_fit.spectra.readers.delimited import read_table as read_table
from naraehon_fit.spectra.readers.oceanoptics import read_oceanoptics as read_oceanoptics
from naraehon_fit.spectra.readers.read import read_measurement as read_measurement
from naraehon_fit.spectra.readers.registry import FORMATS as FORMATS, READERS as READERS

__all__ = [
    "FORMATS",
    "NEGATIVE_FLOOR",
    "NEGATIVE_FLOOR_STD",
    "NEGATIVE_SIGMAS",
    "PERCENT_THRESHOLD",
    "READERS",
    "CountsNoise",
    "InputWarning",
    "Table",
    "read_measurement",
    "read_oceanoptics",
    "read_table",
    "reduce_counts",
    "sha256_file",
]
