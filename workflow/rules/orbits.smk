rule orbits:
    output:
        nc=result(ORBITS),
        figure=in_report(result(ORBITS_FIGURE), "orbits", "Orbits"),
    params:
        **rule_params(stage=stage_params.orbit_params(config), dpi=config["figures"]["dpi"]),
    log:
        job_record("log", ORBITS),
    benchmark:
        job_record("benchmark", ORBITS)
    threads: 1
    resources:
        **job_resources("orbits"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/orbits.py"
