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


# the figures of each estimate, one job per variant: drawn beside the other estimates as soon as
# the variant's are done, not in the report job at the end of the DAG
for _variant, _stems in estimate_figure_groups().items():

    rule:
        name:
            f"estimate_figures_{_variant}"
        input:
            **{stem: estimate_file(stem) for stem in _stems},
        output:
            **report_figures(estimate_figure_paths(_stems)),
        params:
            **rule_params(stage=estimate_figure_params(), dpi=config["figures"]["dpi"]),
        log:
            job_record("log", f"estimate_figures/{_variant}"),
        benchmark:
            job_record("benchmark", f"estimate_figures/{_variant}")
        threads: 1
        resources:
            **job_resources("estimate_figures"),
        conda:
            "../envs/tqpipe.yaml"
        script:
            "../scripts/estimate_figures.py"
