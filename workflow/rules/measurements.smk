rule measurements:
    input:
        orbits=f"{RESULTS}/orbits.nc",
        jitter=f"{RESULTS}/jitter/{{mode}}_{{modulation}}.nc",
    output:
        nc=f"{RESULTS}/measurements/{{mode}}_{{modulation}}.nc",
    params:
        code=CODE_HASH,  # rerun when the tqpipe source changes (params trigger)
        stage=stage_params.measurement_params(config),
    log:
        f"{LOGS}/measurements/{{mode}}_{{modulation}}.log",
    benchmark:
        f"{BENCH}/measurements/{{mode}}_{{modulation}}.tsv"
    threads: 1
    resources:
        **job_resources("measurements"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/measurements.py"
