"""What Snakemake asks at DAG build and around each job: config validation, variants, job resources, the run lock, the script runner."""
