# Cluster profile (requires the snakemake-executor-plugin-slurm package):
#   snakemake --profile profiles/slurm
executor: slurm
jobs: 50
rerun-incomplete: true
default-resources:
  - mem_mb=4000
  - runtime=60
