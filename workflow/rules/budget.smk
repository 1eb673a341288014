rule noise_budget:
    input:
        orbits=result(ORBITS),
        jitter=result(JITTER),
    output:
        figure=in_report(result(NOISE_BUDGET_FIGURE), "noise_budget", "Noise budget", variant="{mode}_{modulation}"),
        nc=result(BUDGET),
    params:
        **rule_params(stage=stage_params.budget_params(config), dpi=config["figures"]["dpi"]),
    log:
        job_record("log", BUDGET),
    benchmark:
        job_record("benchmark", BUDGET)
    threads: 1
    resources:
        **job_resources("budget"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/noise_budget.py"
