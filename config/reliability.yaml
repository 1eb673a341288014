# Smallest DAG that still runs every stage kind (orbits, jitter, measurements, TDI, estimate,
# summary/claims): the whole-DAG reproducibility tests (tests/test_reliability.py) run it
# several times. Deep-merged onto config/config.yaml by
#   snakemake --configfile config/reliability.yaml
duration: 3600.0       # s (1 hour)
noise:
  f_min: 1.0e-4       # Hz, below 1/duration (2.8e-4 Hz): the noise synthesis pads the data by 12
                      # e-folds of f_min, 19 100 s instead of 191 000 s; the runs compare bytes, not spectra
tdi:
  channels: [X, Y, Z, C3_14_r1, C3_14_r2, C3_14_r3]
variants:
  modes: [single]
  modulations: ["off"]
  channels: [C3_14]
  bands: [hf]
  dws_bias_check: {enabled: false}
figures:
  dpi: 50
  noise_budget: {variants: []}
