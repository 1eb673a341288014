rule estimate:
    input:
        orbits=f"{RESULTS}/orbits.nc",
        jitter=f"{RESULTS}/jitter/{{mode}}_{{modulation}}.nc",
        measurements=f"{RESULTS}/measurements/{{mode}}_{{modulation}}.nc",
        tdi=f"{RESULTS}/tdi/{{mode}}_{{modulation}}.nc",
    output:
        nc=f"{RESULTS}/estimates/{{mode}}_{{modulation}}_{{channel}}_{{band}}{{bias}}.nc",
    params:
        stage=stages.estimate_params(config),
        dws_bias=lambda wildcards: dws_bias(wildcards),
    log:
        f"{LOGS}/estimates/{{mode}}_{{modulation}}_{{channel}}_{{band}}{{bias}}.log",
    benchmark:
        f"{BENCH}/estimates/{{mode}}_{{modulation}}_{{channel}}_{{band}}{{bias}}.tsv"
    resources:
        mem_mb=4000,
    conda:
        "../envs/tqpipe.yaml"
    script:
        "../scripts/estimate.py"
