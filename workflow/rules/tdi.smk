# orbits and measurements: from the simulation rules or from import_lisainstrument
rule tdi:
    input:
        orbits=result(ORBITS),
        measurements=result(MEASUREMENTS),
        catalogue=CATALOGUE_EXTRA,
    output:
        nc=result(TDI),
    params:
        **rule_params(stage=stage_params.tdi_params(config)),
    log:
        job_record("log", TDI),
    benchmark:
        job_record("benchmark", TDI)
    threads: 1
    resources:
        **job_resources("tdi"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/tdi.py"
