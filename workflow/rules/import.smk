# input.lisainstrument: the orbit, jitter and measurement products of the run's one variant
# come from a lisainstrument 2.x file (tqpipe.interop.lisainstrument); TDI and estimation follow.
rule import_lisainstrument:
    input:
        h5=IMPORTED,
    output:
        orbits=result(ORBITS),
        jitter=variant_product(JITTER, VARIANTS[0]),
        measurements=variant_product(MEASUREMENTS, VARIANTS[0]),
    params:
        **rule_params(stage=stage_params.import_params(config)),
        # made from the imported products: removed before the import, so that a failed import
        # leaves nothing an earlier input made (a constant list: it never reruns the import itself)
        derived=[result(p) for p in ("tdi", "estimates", "budget", "figures", "summary.csv", "feasibility.csv",
                                     "allocation.csv", "claims.md")],
    log:
        job_record("log", "import_lisainstrument"),
    benchmark:
        job_record("benchmark", "import_lisainstrument")
    threads: 1
    resources:
        **job_resources("import_lisainstrument"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/import_lisainstrument.py"
