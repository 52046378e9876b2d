"""Measured spectra: the typed :class:`Measurement`, the readers of instrument files, the SYNTHETIC generator."""

from naraehon_fit.spectra.counts import CountsNoise as CountsNoise, reduce_counts as reduce_counts
from naraehon_fit.spectra.measurement import Measurement as Measurement, Provenance as Provenance
from naraehon_fit.spectra.readers import InputWarning as InputWarning, read_measurement as read_measurement
