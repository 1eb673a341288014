rule jitter:
    input:
        orbits=f"{RESULTS}/orbits.nc",
    output:
        nc=f"{RESULTS}/jitter/{{mode}}_{{modulation}}.nc",
    params:
        code=CODE_HASH,  # rerun when the tqpipe source changes (params trigger)
        stage=stage_params.jitter_params(config),
    log:
        f"{LOGS}/jitter/{{mode}}_{{modulation}}.log",
    benchmark:
        f"{BENCH}/jitter/{{mode}}_{{modulation}}.tsv"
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
        orbits=f"{RESULTS}/orbits.nc",
    output:
        nc=f"{RESULTS}/jitter/{{mode}}_noise_only.nc",
    params:
        code=CODE_HASH,  # rerun when the tqpipe source changes (params trigger)
        stage=stage_params.jitter_params(config),
    log:
        f"{LOGS}/jitter/{{mode}}_noise_only.log",
    benchmark:
        f"{BENCH}/jitter/{{mode}}_noise_only.tsv"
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
        code=CODE_HASH,  # rerun when the tqpipe source changes (params trigger)
        dpi=config["figures"]["dpi"],
    log:
        f"{LOGS}/jitter_figures.log",
    benchmark:
        f"{BENCH}/jitter_figures.tsv"
    threads: 1
    resources:
        **job_resources("jitter_figures"),
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/jitter_figures.py"
