rule orbits:
    output:
        nc=f"{RESULTS}/orbits.nc",
        figure=in_report(f"{RESULTS}/figures/orbits.png", "orbits", "Orbits"),
    params:
        code=CODE_HASH,  # rerun when the tqpipe source changes (params trigger)
        stage=stage_params.orbit_params(config),
        dpi=config["figures"]["dpi"],
    log:
        f"{LOGS}/orbits.log",
    benchmark:
        f"{BENCH}/orbits.tsv"
    threads: 1
    resources:
        **job_resources("orbits"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/orbits.py"
