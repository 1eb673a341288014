rule tdi:
    input:
        orbits=f"{RESULTS}/orbits.nc",
        measurements=f"{RESULTS}/measurements/{{mode}}_{{modulation}}.nc",
        catalogue=CATALOGUE_EXTRA,
    output:
        nc=f"{RESULTS}/tdi/{{mode}}_{{modulation}}.nc",
    params:
        code=CODE_HASH,  # rerun when the tqpipe source changes (params trigger)
        stage=stage_params.tdi_params(config),
    log:
        f"{LOGS}/tdi/{{mode}}_{{modulation}}.log",
    benchmark:
        f"{BENCH}/tdi/{{mode}}_{{modulation}}.tsv"
    threads: 1
    resources:
        **job_resources("tdi"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/tdi.py"
