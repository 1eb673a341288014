# Local profile: snakemake --profile workflow/profiles/default
cores: 2
rerun-incomplete: true
printshellcmds: true
keep-going: false
resources:
  - mem_mb=22000
