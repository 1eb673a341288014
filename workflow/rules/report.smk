rule report:
    input:
        unpack(report_inputs),
    output:
        **table_report(REPORT_TABLES),
        **report_figures(),
    params:
        **rule_params(stage=report_params(), dpi=config["figures"]["dpi"]),
    log:
        job_record("log", "report"),
    benchmark:
        job_record("benchmark", "report")
    threads: 1
    resources:
        **job_resources("report"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/report.py"
