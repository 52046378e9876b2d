# REAL data: the USGS Spectral Library 7 malachite HS254 grain-size series (Kokaly et al. 2017, USGS Data
# Series 1035, doi:10.5066/F7RR1WDJ), AVIRIS-1995 convolved, absolute reflectance (AREF), 0..1.
# The data are not copied into this repository: they are read from ../shared/data beside the clone
# (override with --data-root or NARAEHON_DATA).
#
# Grain sizes. A USGS fraction is a sieve range, not a mean size; the representative size chosen per
# fraction (an ASSUMPTION, stated per entry) is the geometric mean of its bounds, sqrt(lo * hi):
#   74-250 um -> 136 um; 250-1200 um -> 548 um;
#   "< 74 um": the < 5 um fines of the same sample are their own record (HS254.1B), so the lower bound is
#     taken as 5 um -> sqrt(5 * 74) = 19.2 um;
#   "< 5 um": no lower bound is known; we take 2.5 um, the middle of 0-5 um.
#
# Geometry. The ASD records (ASDFR) were measured with a bidirectional fore-optic set-up; USGS gives no angles
# per record. We ASSUME 30 deg incidence / 0 deg (nadir) view, and illumination much wider than the
# diffusion length (a lamp spot of centimetres: spot_radius_mm null, the dipole's total). With wide
# illumination sigma_a and sigma_s' are identified only through the grain law tying the fractions together.
#
# The Beckman record of the 74-250 um fraction (HS254.3B BECKb) is left out: it is the same fraction as the
# ASD record below, measured with an integrating sphere (directional-hemispherical, specular included), and
# including it would give one fraction double weight with a different instrument. To use it, add:
#   - file: usgs_splib07/splib07_av95_pigment_minerals.csv
#     column: "Malachite HS254.3B BECKb AREF"
#     grain_size_um: 136
#     geometry: {incidence_deg: 8, view_deg: 0, spot_radius_mm: null, kind: hemispherical}  # ASSUMED 8 deg
#
# The AVIRIS bands of the file come from overlapping spectrometers (687.0 nm is followed by 664.3 nm, 1268.99 nm
# by 1252.36 nm): wavelength_overlap: drop keeps the first spectrometer's bands and drops the later overlapping
# ones with a warning. The last band (2508.2 nm) is empty in the ASD records: outside the fit range it is
# dropped with a warning.
pigment: malachite-usgs-hs254
description: "USGS splib07 malachite HS254 grain-size series (real measurements, ASD records)"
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
# Model choices, each justified by the data (BIC over the shared-parameter fit; BENCHMARKS.md, "fit"):
# - eta_model: cauchy. Malachite is dispersive; a scalar eta costs 0.00255 -> 0.00098 in cost (BIC -1064 -> -1178
#   with d_ref below and beta free; -1108 -> -1180 with beta = -1). eta_bounds.hi = 2.3 keeps A + B/lambda^2
#   <= 2.93 on the grid (B < 0.1 um^2), inside the [1, 3] domain of the tabulated rho_dt, so the fit uses the table.
# - d_ref_um: 136, the middle of the series in log size. Under the scattering law d_ref is only the point where
#   sigma_s'_ref and m_ref are quoted (a reparametrisation); with d_ref at the finest fraction (2.5 um) the fitted
#   roughness there lies far beyond m_ref_bounds (m ~ 50: the fines' boundary is effectively fully diffuse) and
#   the fit stops at the bound. Under the paper/power laws (--compare-laws) d_ref is part of the model (MODEL.md
#   note 4): their darkening factor (d_ref/d)^k then exceeds 1 for the finer fractions.
# - fixed beta = -1: the roughness law m = m_ref (d/d_ref)^beta with m d constant (one roughness length,
#   m_ref d_ref = 86 um, for every fraction). A MODEL CHOICE MADE FROM THE FULL SERIES: fitted freely on all four
#   fractions beta = -1.07 +- 0.05, so -1 lies within 1.5 sigma; fixing it lowers BIC (-1177.8 -> -1180.4) at the
#   same median dE2000 (0.61 -> 0.64). Why it is fixed: with one fraction left out, three fractions cannot
#   determine beta together with m_ref and eta(lambda); free, beta wanders to +0.10 (19.2 um left out) or -0.17
#   (136 um left out), which puts the left-out fraction's m near the maximum of the Torrance-Sparrow glint of this
#   30/0 deg geometry (half vector at 15 deg: pi f_r peaks near m = tan 15 deg = 0.27, about 0.13 at eta 1.77,
#   against 0.048 at m = 0.68 and < 0.001 for m > 5), an additive white that desaturates the prediction. The
#   < 74 um fraction is the most chromatic of the series (CIE C* 17.5 against 13.7 at < 5 um and 15.0 at
#   74-250 um), so its prediction is where that shows.
#   Left-out predictions (BENCHMARKS.md, "fit"): dE2000 1.41 (< 74 um) and 1.65 (74-250 um) with beta = -1,
#   against 2.54 and 2.38 with beta free; beta in [-1.2, -1.0] keeps both <= 2, beta = -0.8 does not (1.66, 5.40).
#   The assumed size of the < 74 um fraction matters as much: 14.5 um (with 128 and 495 um for the coarser
#   fractions, volume-weighted harmonic means of log-uniform fractions) gives 1.68 / 1.21, 10 um or 30 um give
#   2.58 / 7.62 and 1.96 / 8.23.
model:
  grain_law: scattering
  beckmann_normalization: unit
  eta_model: cauchy
  eta_bounds: {lo: 1.0, hi: 2.3}
  d_ref_um: 136
  fixed: {beta: -1.0}
fit:
  wavelength_nm: {start: 400, stop: 700, step: 10}
output: ../out/malachite-usgs-hs254
