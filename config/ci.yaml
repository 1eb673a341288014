# Reduced DAG for CI: deep-merged onto config/config.yaml by
#   snakemake --cores 2 --configfile config/ci.yaml
duration: 7200.0       # s (2 hours)
estimation:
  estimators: [ls, corrected, iv, fd]   # every estimator through the DAG (estimator_comparison.png)
variants:
  modes: [single]
  modulations: ["off"]
  channels: [C3_14, S16a]   # a search-found 16-link null too
  bands: [hf, lf]        # lf: the band whose edges used to ring (0.01-0.1 Hz, 1034 s settling edge)
  dws_bias_check: {enabled: true, mode: single, modulation: "off", channel: C3_14, band: hf}
figures:
  noise_budget: {variants: [single_off], duration: 3600.0}
  channel_comparisons:
    residual_ci_16_link:
      variant: single_off
      band: hf
      channels: [C3_14, S16a]
sweep:                 # a one-point sweep: exercises the sweep DAG and results/sensitivity.*
  enabled: true
  estimates: [single_off_C3_14]
  parameters:
    - {name: isi_readout, paths: [noise.readout_isi_carrier.level, noise.readout_isi_sideband.level], factors: [0.2]}
