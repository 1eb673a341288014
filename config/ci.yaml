# Reduced DAG for CI: deep-merged onto config/config.yaml by
#   snakemake --cores 2 --configfile config/ci.yaml
duration: 7200.0       # s (2 hours)
variants:
  modes: [single]
  modulations: ["off"]
