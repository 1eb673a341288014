# Overlay: a two-seed Monte Carlo on top of the config before it, e.g. the reduced DAG
#   snakemake --profile profiles/slurm --workflow-profile none --configfile config/ci.yaml benchmarks/configs/two_seeds.yaml
monte_carlo:
  enabled: true
  seeds: 2
