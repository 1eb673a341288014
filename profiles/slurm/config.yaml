# Cluster profile (requires the snakemake-executor-plugin-slurm package):
#   snakemake --profile profiles/slurm --workflow-profile none
# (--workflow-profile none: otherwise Snakemake also loads profiles/default, whose local
# limits -- 2 cores, 22 GB in total -- would cap the cluster run)
executor: slurm
jobs: 50
rerun-incomplete: true
default-resources:
  - mem_mb=4000
  - runtime=60
