rule report:
    input:
        unpack(report_inputs),
    output:
        summary=f"{RESULTS}/summary.csv",
        feasibility=f"{RESULTS}/feasibility.csv",
        claims=f"{RESULTS}/claims.md",
        **report_figures(),
    params:
        code=CODE_HASH,  # rerun when the tqpipe source changes (params trigger)
        stage=report_params(),
        dpi=config["figures"]["dpi"],
    log:
        f"{LOGS}/report.log",
    benchmark:
        f"{BENCH}/report.tsv"
    threads: 1
    resources:
        **job_resources("report"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/report.py"
