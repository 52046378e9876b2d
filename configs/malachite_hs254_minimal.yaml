# REAL data, MINIMAL form: the USGS Spectral Library 7 malachite HS254 grain-size series (Kokaly et al. 2017,
# USGS Data Series 1035, doi:10.5066/F7RR1WDJ), AVIRIS-1995 convolved, absolute reflectance (AREF), 0..1: the
# same measurements, sizes and geometry as malachite_usgs.yaml, but no model: block. fit-pigment then chooses
# the grain law and the eta model itself by cross-validation (d_ref at the log-middle of the series, beta free;
# fit.json's model_choice says what it chose and why). malachite_usgs.yaml is the same series with the model
# chosen by hand. The data are read from ../shared/data beside the clone (--data-root or NARAEHON_DATA).
#
# Grain sizes (ASSUMED, per entry): the geometric mean of each sieve range, sqrt(lo * hi); the < 74 um fraction
# has its < 5 um fines removed (they are HS254.1B), so its lower bound is 5 um; the < 5 um fraction has no lower
# bound and is taken at 2.5 um, the middle of 0-5 um.
#
# Instrument records: the four ASD records (ASDFRb, a bidirectional fore-optic set-up; USGS gives no angles per
# record): we ASSUME 30 deg incidence / 0 deg view and illumination much wider than the diffusion length
# (spot_radius_mm null). The Beckman record of the 74-250 um fraction (BECKb, directional-hemispherical) is left
# out: one instrument for the whole series.
pigment: malachite-usgs-hs254-minimal
description: "USGS splib07 malachite HS254 grain-size series (real measurements, ASD records), model chosen automatically"
data_root: ../../shared/data
defaults:
  format: csv
  file: usgs_splib07/splib07_av95_pigment_minerals.csv
  wavelength_column: wavelength_nm
  wavelength_overlap: drop
  unit: fraction
  geometry: {incidence_deg: 30, view_deg: 0, azimuth_deg: 180, spot_radius_mm: null, kind: bidirectional}
  sample: {source: "USGS splib07, AVIRIS-1995 convolution, AREF", sample_id: HS254}
measurements:
  - column: "Malachite HS254.1B ASDFRb AREF"
    label: "HS254.1B < 5 um"
    grain_size_um: 2.5
    grain_size_note: "fraction < 5 um; 2.5 um assumed (middle of 0-5 um)"
  - column: "Malachite HS254.2B ASDFRb AREF"
    label: "HS254.2B < 74 um"
    grain_size_um: 19.2
    grain_size_note: "fraction < 74 um; sqrt(5 * 74) um assumed (the < 5 um fines are HS254.1B)"
  - column: "Malachite HS254.3B ASDFRb AREF"
    label: "HS254.3B 74-250 um"
    grain_size_um: 136
    grain_size_note: "fraction 74-250 um; geometric mean of the bounds"
  - column: "Malachite HS254.4B ASDFRb AREF"
    label: "HS254.4B 250-1200 um"
    grain_size_um: 548
    grain_size_note: "fraction 250-1200 um; geometric mean of the bounds"
fit:
  wavelength_nm: {start: 400, stop: 700, step: 10}
output: ../out/malachite-usgs-hs254-minimal
