rule noise_budget:
    input:
        orbits=f"{RESULTS}/orbits.nc",
        jitter=f"{RESULTS}/jitter/{{mode}}_{{modulation}}.nc",
    output:
        figure=in_report(f"{RESULTS}/figures/noise_budget_{{mode}}_{{modulation}}.png", "noise_budget", "Noise budget",
                         variant="{mode}_{modulation}"),
        nc=f"{RESULTS}/budget/{{mode}}_{{modulation}}.nc",
    params:
        code=CODE_HASH,  # rerun when the tqpipe source changes (params trigger)
        stage=stage_params.budget_params(config),
        dpi=config["figures"]["dpi"],
    log:
        f"{LOGS}/budget/{{mode}}_{{modulation}}.log",
    benchmark:
        f"{BENCH}/budget/{{mode}}_{{modulation}}.tsv"
    threads: 1
    resources:
        **job_resources("budget"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/noise_budget.py"
