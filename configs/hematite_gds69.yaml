# REAL data, MINIMAL form (no model: block: fit-pigment chooses the grain law and eta model by
# cross-validation): the USGS Spectral Library 7 hematite GDS69 grain-size series (Kokaly et al. 2017, USGS
# Data Series 1035, doi:10.5066/F7RR1WDJ), AVIRIS-1995 convolved, absolute reflectance (AREF), 0..1. Hematite is
# bengara, the red earth of Japanese painting. One sample sieved into seven fractions (the 45-60 um fraction is
# not in the library). The data are read from ../shared/data beside the clone (--data-root or NARAEHON_DATA).
#
# What the series shows: it is NOT "finer is brighter" in the visible (the finest fraction is the darkest up to
# ~700 nm: 0.040 against 0.081 for 150-250 um at 481 nm), while beyond ~750 nm, where hematite absorbs weakly,
# the finest is the brightest. A 400-700 nm fit sees the first regime only.
#
# Grain sizes (ASSUMED, per entry): the geometric mean of each sieve range, sqrt(lo * hi); the < 10 um fraction
# has no lower bound and is taken at 5 um, the middle of 0-10 um (as the malachite configs take 2.5 um for < 5 um).
#
# Instrument: all seven records are Beckman (BECKb: integrating sphere, directional-hemispherical, specular
# included). USGS gives no angle per record; we ASSUME 8 deg incidence, USGS's usual for the Beckman, and
# illumination much wider than the diffusion length (spot_radius_mm null).
pigment: hematite-usgs-gds69
description: "USGS splib07 hematite GDS69 grain-size series, 7 fractions (real measurements, Beckman records)"
data_root: ../../shared/data
defaults:
  format: csv
  file: usgs_splib07/splib07_av95_grain_series.csv
  wavelength_column: wavelength_nm
  wavelength_overlap: drop
  unit: fraction
  geometry: {incidence_deg: 8, view_deg: 0, spot_radius_mm: null, kind: hemispherical}
  sample: {source: "USGS splib07, AVIRIS-1995 convolution, AREF", sample_id: GDS69}
measurements:
  - column: "Hematite GDS69.g <10um BECKb AREF"
    label: "GDS69.g < 10 um"
    grain_size_um: 5.0
    grain_size_note: "fraction < 10 um; 5 um assumed (middle of 0-10 um)"
  - column: "Hematite GDS69.f 10-20um BECKb AREF"
    label: "GDS69.f 10-20 um"
    grain_size_um: 14.1
    grain_size_note: "fraction 10-20 um; geometric mean of the bounds"
  - column: "Hematite GDS69.e 20-30um BECKb AREF"
    label: "GDS69.e 20-30 um"
    grain_size_um: 24.5
    grain_size_note: "fraction 20-30 um; geometric mean of the bounds"
  - column: "Hematite GDS69.d 30-45um BECKb AREF"
    label: "GDS69.d 30-45 um"
    grain_size_um: 36.7
    grain_size_note: "fraction 30-45 um; geometric mean of the bounds"
  - column: "Hematite GDS69.c 60-104um BECKb AREF"
    label: "GDS69.c 60-104 um"
    grain_size_um: 79.0
    grain_size_note: "fraction 60-104 um; geometric mean of the bounds"
  - column: "Hematite GDS69.b 104-150u BECKb AREF"
    label: "GDS69.b 104-150 um"
    grain_size_um: 124.9
    grain_size_note: "fraction 104-150 um; geometric mean of the bounds"
  - column: "Hematite GDS69.a 150-250u BECKb AREF"
    label: "GDS69.a 150-250 um"
    grain_size_um: 193.6
    grain_size_note: "fraction 150-250 um; geometric mean of the bounds"
fit:
  wavelength_nm: {start: 400, stop: 700, step: 10}
output: ../out/hematite-usgs-gds69
