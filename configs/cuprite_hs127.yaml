# REAL data, MINIMAL form (no model: block: fit-pigment chooses the grain law and eta model by
# cross-validation): the USGS Spectral Library 7 cuprite HS127 grain-size series (Kokaly et al. 2017, USGS Data
# Series 1035, doi:10.5066/F7RR1WDJ), AVIRIS-1995 convolved, absolute reflectance (AREF), 0..1. Cuprite is red
# copper oxide. Three fractions of one sample; it hardly changes with grain size in the visible. The data are
# read from ../shared/data beside the clone (--data-root or NARAEHON_DATA).
#
# Grain sizes (ASSUMED, per entry). The HS fractions follow the HS254 malachite series' preparation (.1B < 5 um,
# .2B < 74 um, .3B 74-250 um, .4B 250-1200 um); the representative size is the geometric mean of the bounds. The
# < 74 um fraction is taken to have had its < 5 um fines removed as in HS254 (a .1B fraction; its record is not
# in the library), so its lower bound is 5 um: sqrt(5 * 74) = 19.2 um.
#
# Instrument records: the three ASD records (ASDFRb, a bidirectional fore-optic set-up; USGS gives no angles per
# record): we ASSUME 30 deg incidence / 0 deg view, as for HS254, and illumination much wider than the diffusion
# length (spot_radius_mm null). The Beckman record of the 74-250 um fraction (HS127.3B BECKb,
# directional-hemispherical) is left out: one instrument for the whole series.
pigment: cuprite-usgs-hs127
description: "USGS splib07 cuprite HS127 grain-size series, 3 fractions (real measurements, ASD records)"
data_root: ../../shared/data
defaults:
  format: csv
  file: usgs_splib07/splib07_av95_grain_series.csv
  wavelength_column: wavelength_nm
  wavelength_overlap: drop
  unit: fraction
  geometry: {incidence_deg: 30, view_deg: 0, azimuth_deg: 180, spot_radius_mm: null, kind: bidirectional}
  sample: {source: "USGS splib07, AVIRIS-1995 convolution, AREF", sample_id: HS127}
measurements:
  - column: "Cuprite HS127.2B ASDFRb AREF"
    label: "HS127.2B < 74 um"
    grain_size_um: 19.2
    grain_size_note: "fraction < 74 um (HS254's preparation); sqrt(5 * 74) um assumed (fines < 5 um removed)"
  - column: "Cuprite HS127.3B ASDFRb AREF"
    label: "HS127.3B 74-250 um"
    grain_size_um: 136
    grain_size_note: "fraction 74-250 um (HS254's preparation); geometric mean of the bounds"
  - column: "Cuprite HS127.4B ASDFRb AREF"
    label: "HS127.4B 250-1200 um"
    grain_size_um: 548
    grain_size_note: "fraction 250-1200 um (HS254's preparation); geometric mean of the bounds"
fit:
  wavelength_nm: {start: 400, stop: 700, step: 10}
output: ../out/cuprite-usgs-hs127
