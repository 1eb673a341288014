# Cluster profile for snakemake-executor-plugin-slurm (pip install -e ".[cluster]"):
#   snakemake --profile profiles/slurm --workflow-profile none [--configfile ...]
# --workflow-profile none: otherwise Snakemake also loads profiles/default (the workflow
# profile, read on top of this one), whose local caps -- 2 cores, mem_mb=22000 in total --
# would then limit how many jobs are in the queue at once.
# Written for the local cluster of workflow/cluster/local-slurm.sh (account "tqpipe",
# partition "main"); on another cluster override the two, e.g.
#   --default-resources slurm_account=myacct slurm_partition=short mem_mb=4000 runtime=60
executor: slurm
# jobs in the queue at once; SLURM decides how many run (the node's CPUs and memory)
jobs: 20
rerun-incomplete: true
printshellcmds: true
# every rule sets threads, mem_mb and runtime itself (tqpipe.dag.resources, from the duration);
# these only fill what a rule leaves out. Each job goes out as
#   sbatch -A tqpipe -p main -t <runtime> --mem <mem_mb> --ntasks=1 --cpus-per-task=<threads>
default-resources:
  - slurm_account="tqpipe"
  - slurm_partition="main"
  - mem_mb=4000
  - runtime=60
# the plugin waits 40 s before its first status query by default, and after a query that
# finds nothing finished it waits 10 s longer each time (up to 180 s): most jobs of the reduced
# DAG take 20-60 s, so start short
slurm-init-seconds-before-status-checks: 2
