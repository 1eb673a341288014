# Data defects: a 2-hour single/off run of C3_14 with a data gap of 10 % of the record and a
# readout glitch, deep-merged onto config/config.yaml by
#   snakemake --cores 2 --configfile config/defects.yaml
# The gap is masked by every estimator (results/estimates/*: gap_masked_fraction,
# gap_sigma_factor); the glitch fails the fits' glitch self-check, which claims.md reports.
# Remove the glitch to see the gap alone (docs/estimation.md#data-gaps).
duration: 7200.0
estimation:
  estimators: [ls, corrected, iv, fd]
instrument:
  gaps:
    - {start: 3000.0, length: 720.0}
  glitches:
    - {time: 5000.0, mosa: "12", amplitude: 1.0e-8, duration: 10.0}
variants:
  modes: [single]
  modulations: ["off"]
  channels: [C3_14]
  bands: [hf, lf]
figures:
  noise_budget: {variants: [single_off], duration: 3600.0}
  channel_comparisons: {}
