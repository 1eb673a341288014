# Smallest DAG that still runs every stage kind (orbits, jitter, measurements, TDI, estimate,
# summary/claims): the whole-DAG reproducibility tests (tests/test_reliability.py) run it
# several times. Deep-merged onto config/config.yaml by
#   snakemake --configfile config/reliability.yaml
duration: 3600.0       # s (1 hour)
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
