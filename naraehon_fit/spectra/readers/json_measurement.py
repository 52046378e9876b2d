"""The project's own JSON form of a measurement (:meth:`naraehon_fit.Measurement.to_json`)."""

from __future__ import annotations

import os

from naraehon_fit.spectra.measurement import Measurement
from naraehon_fit.spectra.readers.base import MeasurementFormat

__all__ = ["JSON"]


def _load(path: str | os.PathLike) -> Measurement:
    return Measurement.from_json(path)


JSON = MeasurementFormat("json", (".json",), _load)
