# REAL data, MINIMAL form (no model: block: fit-pigment chooses the grain law and eta model by
# cross-validation): the USGS Spectral Library 7 glauconite HS313 grain-size series (Kokaly et al. 2017, USGS
# Data Series 1035, doi:10.5066/F7RR1WDJ), AVIRIS-1995 convolved, absolute reflectance (AREF), 0..1. Glauconite
# is the mineral of green earth. Three fractions of one sample; it darkens steadily with grain size (0.262 at the
# finest against 0.062 at the coarsest, 520 nm). The data are read from ../shared/data beside the clone.
#
# Grain sizes (ASSUMED, per entry). The HS fractions follow the HS254 malachite series' preparation (.1B < 5 um,
# .2B < 74 um, .3B 74-250 um, .4B 250-1200 um); the representative size is the geometric mean of the bounds,
# and the < 5 um fraction, with no lower bound, is taken at 2.5 um (the middle of 0-5 um), as for HS254.
#
# Instrument records: the three ASD records (ASDFRc, a bidirectional fore-optic set-up; USGS gives no angles per
# record): we ASSUME 30 deg incidence / 0 deg view, as for HS254, and illumination much wider than the diffusion
# length (spot_radius_mm null). The Beckman record of the 74-250 um fraction (HS313.3B BECKc,
# directional-hemispherical) is left out: one instrument for the whole series.
pigment: glauconite-usgs-hs313
description: "USGS splib07 glauconite HS313 grain-size series, 3 fractions (real measurements, ASD records)"
data_root: ../../shared/data
defaults:
  format: csv
  file: usgs_splib07/splib07_av95_grain_series.csv
  wavelength_column: wavelength_nm
  wavelength_overlap: drop
  unit: fraction
  geometry: {incidence_deg: 30, view_deg: 0, azimuth_deg: 180, spot_radius_mm: null, kind: bidirectional}
  sample: {source: "USGS splib07, AVIRIS-1995 convolution, AREF", sample_id: HS313}
measurements:
  - column: "Glauconite HS313.1B ASDFRc AREF"
    label: "HS313.1B < 5 um"
    grain_size_um: 2.5
    grain_size_note: "fraction < 5 um (HS254's preparation); 2.5 um assumed (middle of 0-5 um)"
  - column: "Glauconite HS313.3B ASDFRc AREF"
    label: "HS313.3B 74-250 um"
    grain_size_um: 136
    grain_size_note: "fraction 74-250 um (HS254's preparation); geometric mean of the bounds"
  - column: "Glauconite HS313.4B ASDFRc AREF"
    label: "HS313.4B 250-1200 um"
    grain_size_um: 548
    grain_size_note: "fraction 250-1200 um (HS254's preparation); geometric mean of the bounds"
fit:
  wavelength_nm: {start: 400, stop: 700, step: 10}
output: ../out/glauconite-usgs-hs313
