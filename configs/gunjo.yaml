# Artificial gunjo #6-#14 (the main demo): SYNTHETIC data (naraehon_fit.synth, seed 0), not measurements.
# The files were made by predict_spectrum from the truth in data/measurements/synthetic/truth.json
# (series 'gunjo-artificial', grain law 'scattering', d_ref = finest grain), as simulated Ocean Optics raw counts with noise.
# Regenerate with: python -m naraehon_fit.synth
pigment: gunjo-artificial-synthetic
description: "SYNTHETIC Artificial gunjo #6-#14 (the main demo); truth in truth.json, series gunjo-artificial"
data_root: ../data/measurements/synthetic
defaults:
  format: oceanview
  dark: dark_gunjo_a.txt
  white: white_gunjo_a.txt
  white_reflectance: white_standard_reflectance.csv   # the (synthetic) white standard's R_white(lambda)
  # noise model of the simulated spectrometer (shot noise + read noise), for the per-point std
  noise: {gain_e_per_count: 1.0, read_noise_counts: 15.0, bias_counts: 1500.0}
  # The paper's goniophotometer: 1 mm pinhole -> spot radius 0.5 mm. Its angles are not given in the paper:
  # 45 deg incidence / 0 deg view is an ASSUMPTION (the same one the generator made).
  geometry: {incidence_deg: 45, view_deg: 0, azimuth_deg: 180, spot_radius_mm: 0.5, kind: bidirectional}
measurements:
  - file: gunjo_a_06.txt
    grain: 6
    grain_size_um: 130   # ASSUMPTION: Table 1 gives no size for #6
    grain_size_note: "assumed 130 um (Table 1 has no size for #6; continues its geometric progression)"
  - file: gunjo_a_07.txt
    grain: 7
  - file: gunjo_a_08.txt
    grain: 8
  - file: gunjo_a_09.txt
    grain: 9
  - file: gunjo_a_10.txt
    grain: 10
  - file: gunjo_a_11.txt
    grain: 11
  - file: gunjo_a_12.txt
    grain: 12
  - file: gunjo_a_13.txt
    grain: 13
  - file: gunjo_a_14.txt
    grain: 14
model:
  grain_law: scattering     # the law the synthetic truth was generated with
  beckmann_normalization: unit
  # alpha'(lambda) as a 12-coefficient cubic B-spline in log(lambda) (knots ~33 nm apart) rather than one value per
  # wavelength: the data prefer it (BIC 409 against 426 for the 31 free values; 10 coefficients misfit, BIC 1244),
  # and its 20 parameters suit the default sampler (emcee mixes poorly far above ~30 dimensions), so the
  # posterior samples this very model instead of refitting another one.
  spectral_basis: bspline
  n_basis: 12
  sigma_s_bounds_per_mm: {lo: 0.01, hi: 10000.0}
fit:
  wavelength_nm: {start: 400, stop: 700, step: 10}
output: ../out/gunjo-artificial-synthetic
