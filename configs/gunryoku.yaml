# Artificial gunryoku #6, #7, #9, #10, #11, #13: SYNTHETIC data (naraehon_fit.synth, seed 0), not measurements.
# The files were made by predict_spectrum from the truth in data/measurements/synthetic/truth.json
# (series 'gunryoku-artificial', grain law 'scattering', d_ref = finest grain), as simulated Ocean Optics raw counts with noise.
# Regenerate with: python -m naraehon_fit.synth
pigment: gunryoku-artificial-synthetic
description: "SYNTHETIC Artificial gunryoku #6, #7, #9, #10, #11, #13; truth in truth.json, series gunryoku-artificial"
data_root: ../data/measurements/synthetic
defaults:
  format: oceanview
  dark: dark_gunryoku_a.txt
  white: white_gunryoku_a.txt
  white_reflectance: white_standard_reflectance.csv   # the (synthetic) white standard's R_white(lambda)
  # noise model of the simulated spectrometer (shot noise + read noise), for the per-point std
  noise: {gain_e_per_count: 1.0, read_noise_counts: 15.0, bias_counts: 1500.0}
  # The paper's goniophotometer: 1 mm pinhole -> spot radius 0.5 mm. Its angles are not given in the paper:
  # 45 deg incidence / 0 deg view is an ASSUMPTION (the same one the generator made).
  geometry: {incidence_deg: 45, view_deg: 0, azimuth_deg: 180, spot_radius_mm: 0.5, kind: bidirectional}
measurements:
  - file: gunryoku_a_06.txt
    grain: 6
    grain_size_um: 130   # ASSUMPTION: Table 1 gives no size for #6
    grain_size_note: "assumed 130 um (Table 1 has no size for #6; continues its geometric progression)"
  - file: gunryoku_a_07.txt
    grain: 7
  - file: gunryoku_a_09.txt
    grain: 9
  - file: gunryoku_a_10.txt
    grain: 10
  - file: gunryoku_a_11.txt
    grain: 11
  - file: gunryoku_a_13.txt
    grain: 13
model:
  grain_law: scattering     # the law the synthetic truth was generated with
  beckmann_normalization: unit
fit:
  wavelength_nm: {start: 400, stop: 700, step: 10}
output: ../out/gunryoku-artificial-synthetic
