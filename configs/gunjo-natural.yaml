# Natural gunjo (azurite) #9 and #14: SYNTHETIC data (naraehon_fit.synth, seed 0), not measurements.
# The files were made by predict_spectrum from the truth in data/measurements/synthetic/truth.json
# (series 'gunjo-natural', grain law 'scattering', d_ref = finest grain), as simulated Ocean Optics raw counts with noise.
# Regenerate with: python -m naraehon_fit.synth
pigment: gunjo-natural-synthetic
description: "SYNTHETIC Natural gunjo (azurite) #9 and #14; truth in truth.json, series gunjo-natural"
data_root: ../data/measurements/synthetic
defaults:
  format: oceanview
  dark: dark_gunjo_n.txt
  white: white_gunjo_n.txt
  white_reflectance: white_standard_reflectance.csv   # the (synthetic) white standard's R_white(lambda)
  # noise model of the simulated spectrometer (shot noise + read noise), for the per-point std
  noise: {gain_e_per_count: 1.0, read_noise_counts: 15.0, bias_counts: 1500.0}
  # The paper's goniophotometer: 1 mm pinhole -> spot radius 0.5 mm. Its angles are not given in the paper:
  # 45 deg incidence / 0 deg view is an ASSUMPTION (the same one the generator made).
  geometry: {incidence_deg: 45, view_deg: 0, azimuth_deg: 180, spot_radius_mm: 0.5, kind: bidirectional}
measurements:
  - file: gunjo_n_09.txt
    grain: 9
  - file: gunjo_n_14.txt
    grain: 14
model:
  grain_law: scattering     # the law the synthetic truth was generated with
  beckmann_normalization: unit
fit:
  wavelength_nm: {start: 400, stop: 700, step: 10}
output: ../out/gunjo-natural-synthetic
