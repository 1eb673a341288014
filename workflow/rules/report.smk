rule report:
    input:
        unpack(report_inputs),
    output:
        summary=in_report(f"{RESULTS}/summary.csv", "summary", "Tables", table="summary.csv"),
        feasibility=in_report(f"{RESULTS}/feasibility.csv", "feasibility", "Tables", table="feasibility.csv"),
        claims=in_report(f"{RESULTS}/claims.md", "claims", "Tables", table="claims.md"),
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
