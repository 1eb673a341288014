rule jitter:
    input:
        orbits=rules.orbits.output.nc,
    output:
        nc=result(JITTER),
    params:
        **rule_params(stage=stage_params.jitter_params(config)),
    log:
        job_record("log", JITTER),
    benchmark:
        job_record("benchmark", JITTER)
    threads: 1
    resources:
        **job_resources("jitter"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/jitter.py"


# The DWS sensing noise alone through the loop of a mode: the noise Gram of the corrected
# estimator. It depends on the mode, not on the modulation of the data it corrects.
rule jitter_noise_only:
    input:
        orbits=rules.orbits.output.nc,
    output:
        nc=result(NOISE_ONLY_JITTER),
    params:
        **rule_params(stage=stage_params.jitter_params(config)),
    log:
        job_record("log", NOISE_ONLY_JITTER),
    benchmark:
        job_record("benchmark", NOISE_ONLY_JITTER)
    threads: 1
    resources:
        **job_resources("jitter"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/jitter_noise_only.py"


rule jitter_figures:
    input:
        unpack(jitter_figure_inputs),
    output:
        **jitter_figure_report(),
    params:
        **rule_params(dpi=config["figures"]["dpi"]),
    log:
        job_record("log", "jitter_figures"),
    benchmark:
        job_record("benchmark", "jitter_figures")
    threads: 1
    resources:
        **job_resources("jitter_figures"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/jitter_figures.py"
