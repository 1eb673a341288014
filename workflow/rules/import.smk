# input.lisainstrument: the orbit, jitter and measurement products of the run's one variant
# come from a lisainstrument 2.x file (tqpipe.interop.lisainstrument); TDI and estimation follow.
rule import_lisainstrument:
    input:
        h5=IMPORTED,
    output:
        orbits=f"{RESULTS}/orbits.nc",
        jitter=f"{RESULTS}/jitter/{VARIANTS[0]}.nc",
        measurements=f"{RESULTS}/measurements/{VARIANTS[0]}.nc",
    params:
        code=CODE_HASH,  # rerun when the tqpipe source changes (params trigger)
        stage=stage_params.import_params(config),
        # made from the imported products: removed before the import, so that a failed import
        # leaves nothing an earlier input made (a constant list: it never reruns the import itself)
        derived=[f"{RESULTS}/{p}" for p in ("tdi", "estimates", "budget", "figures", "summary.csv",
                                              "feasibility.csv", "claims.md")],
    log:
        f"{LOGS}/import_lisainstrument.log",
    benchmark:
        f"{BENCH}/import_lisainstrument.tsv"
    threads: 1
    resources:
        **job_resources("import_lisainstrument"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/import_lisainstrument.py"
