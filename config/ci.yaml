# Reduced DAG for CI: deep-merged onto config/config.yaml by
#   snakemake --cores 2 --configfile config/ci.yaml
duration: 7200.0       # s (2 hours)
variants:
  modes: [single]
  modulations: ["off"]
  channels: [C3_14]
  bands: [hf]
  dws_bias_check: {enabled: true, mode: single, modulation: "off", channel: C3_14, band: hf}
figures:
  noise_budget: {variants: [single_off], duration: 3600.0}
