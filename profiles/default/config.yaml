# Default profile: Snakemake loads profiles/default/ by itself (no --profile needed).
cores: 2
# a job killed mid-run (kill -9, power cut) is rerun by the next plain `snakemake` instead of
# stopping with IncompleteFilesException
rerun-incomplete: true
# no lock files: a killed run leaves no stale lock behind, so the next plain `snakemake`
# resumes without `--unlock`. The price: a second snakemake started in the same folder while
# one runs is not refused -- do not start two at once.
nolock: true
printshellcmds: true
keep-going: false
resources:
  - mem_mb=22000
