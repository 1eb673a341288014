rule measurements:
    input:
        orbits=rules.orbits.output.nc,
        jitter=rules.jitter.output.nc,
    output:
        nc=result(MEASUREMENTS),
    params:
        **rule_params(stage=stage_params.measurement_params(config)),
    log:
        job_record("log", MEASUREMENTS),
    benchmark:
        job_record("benchmark", MEASUREMENTS)
    threads: 1
    resources:
        **job_resources("measurements"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/measurements.py"
