# GW signal through the chain (config `gw:`): the estimate of gw.report with and without the
# signal the measurement stage added, in one job (tqpipe.stages.gw, tqpipe.study.gw).
rule gw:
    input:
        unpack(gw_inputs),
        catalogue=CATALOGUE_EXTRA,
    output:
        **table_report({"csv": GW_TABLE}, caption="gw"),
    params:
        **rule_params(stage=stage_params.gw_params(config)),
    log:
        job_record("log", "gw"),
    benchmark:
        job_record("benchmark", "gw")
    threads: 1
    resources:
        **job_resources("gw"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/gw.py"
